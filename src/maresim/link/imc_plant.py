"""IMC's plant codec: maresim as the physics of a DUNE vehicle, in place of DUNE's own simulator task (Simulators.VSIM)
(docs/sil.md, "IMC over UDP"). It only translates: ``SetThrusterActuation`` in, ``SimulatedState``, ``Announce`` and
``Heartbeat`` out; the link (maresim.link.link) judges the commands and owns the clock.

The IMC version is imcpy's (LSTS's IMC, 5.4.30 with imcpy 1.1.2: ``imcpy.constants.VERSION``). Conventions:

- ``SetThrusterActuation`` ``id`` 0-3 are THRUSTER_NAMES' order (port, starboard, fore, aft); ``value`` in [-1, 1]
  is a fraction of that thruster's ``max_force`` (Link.bounds.thrust), handed to the link in newtons. The link
  refuses a value out of range or not finite whole (the plant holds the thrusts it had); an id out of 0-3 is
  counted here and dropped.
- ``SimulatedState``: ``lat``, ``lon`` (rad) the mission's ``[origin]`` (0, 0 without one: IMC's "unknown"),
  ``height`` 0, ``x``, ``y``, ``z`` the NED offsets from it (maresim's true x, y, depth), ``phi``, ``theta``, ``psi``
  wrapped to [-pi, pi], ``u``, ``v``, ``w`` through the water and ``p``, ``q``, ``r`` in the body frame, ``svx``,
  ``svy``, ``svz`` the mission's current (NED) at the state's time: DUNE's simulator's convention (its DVL
  simulator adds the stream to u, v, w for the velocity over the ground).
- Every message is stamped ``epoch`` + the mission time of the state it carries (``epoch`` the wall clock at the
  start by default), from system ``system_id`` to the broadcast address (0xFFFF, entity 0xFF).

What the codec cannot read is counted by reason (GARBAGE: too short, wrong sync, bad CRC, unknown message id)
and logged in the link's events; a message of a known type plant mode does not consume is counted by name.
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np

from ..errors import InputError
from ..flight.loop_inputs import current_profile
from ..model.current import current_at
from ..model.vehicle import THRUSTER_NAMES
from .link import Link
from .link_log import LinkEvent

#: Why a datagram is not a message (ImcCounters.garbage's keys), told from imcpy's refusal.
TOO_SHORT, WRONG_SYNC, BAD_CRC, UNKNOWN_ID, MALFORMED = ("too short", "wrong sync", "bad crc", "unknown message",
                                                         "malformed")
GARBAGE = (TOO_SHORT, WRONG_SYNC, BAD_CRC, UNKNOWN_ID, MALFORMED)
_REFUSAL_WORDS = (("too short", TOO_SHORT), ("synchronization", WRONG_SYNC), ("CRC", BAD_CRC),
                  ("identification number", UNKNOWN_ID))
#: The system id maresim speaks as: the first of IMC's "other vehicles, AUV" block (IMC_Addressing_Scheme 0x2000-).
DEFAULT_SYSTEM_ID = 0x2001
#: IMC's broadcast system and entity ids.
BROADCAST_ID, BROADCAST_ENTITY = 0xFFFF, 0xFF
#: Announce's system type: an underwater vehicle (IMC's SystemType UUV).
UUV = 2


def imcpy_module():
    """imcpy (the ``imc`` extra), or an InputError that says how to install it."""
    try:
        import imcpy
    except ImportError:
        raise InputError(["IMC over UDP needs imcpy: pip install maresim[imc]"], source="maresim serve --imc") from None
    return imcpy


def imc_version() -> str:
    """The IMC version imcpy speaks (e.g. "5.4.30")."""
    return str(imcpy_module().constants.VERSION)


def thrust_legs(loaded) -> tuple[int, ...]:
    """The legs with an external part of ``control = "thrust"`` (the ones plant mode's thrusts reach)."""
    return tuple(index for index, leg in enumerate(loaded.mission.legs)
                 if any(part is not None and part.mode == "external" and getattr(part, "control", None) == "thrust"
                        for part in (leg.horizontal, leg.vertical)))


def require_thrust_legs(loaded) -> tuple[int, ...]:
    """thrust_legs, or an InputError for a mission that has none."""
    legs = thrust_legs(loaded)
    if not legs:
        raise InputError(['legs: no leg has an external part with control = "thrust", so the thrusts of IMC\'s '
                          'SetThrusterActuation would reach nothing; give a leg horizontal = { mode = "external", '
                          'control = "thrust" } (port, starboard) and/or vertical = { mode = "external", control = '
                          '"thrust" } (fore, aft)'],
                         source=f"maresim serve --imc plant: mission {loaded.mission.name!r}")
    return legs


@dataclasses.dataclass(slots=True)
class ImcCounters:
    """What the codec received: ``datagrams``; ``messages`` read, by name; ``garbage`` by reason (GARBAGE);
    ``bad_thruster_id`` (a SetThrusterActuation id out of 0-3); ``ignored`` (known messages plant mode does not
    consume, by name); ``own`` (this system's own messages come back); ``sets`` (complete sets of four thrusts,
    the lockstep trigger); ``states`` (SimulatedState messages made)."""

    datagrams: int = 0
    messages: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    garbage: dict[str, int] = dataclasses.field(default_factory=lambda: dict.fromkeys(GARBAGE, 0))
    bad_thruster_id: int = 0
    ignored: collections.Counter = dataclasses.field(default_factory=collections.Counter)
    own: int = 0
    sets: int = 0
    states: int = 0

    def as_dict(self) -> dict:
        return {"datagrams": self.datagrams, "messages": dict(self.messages), "garbage": dict(self.garbage),
                "bad_thruster_id": self.bad_thruster_id, "ignored": dict(self.ignored), "own": self.own,
                "sets": self.sets, "states": self.states}


def wrapped(angle: float) -> float:
    """``angle`` (rad) in [-pi, pi], as IMC's Euler angles are."""
    return math.remainder(angle, 2.0 * math.pi)


class ImcCodec:
    """What every IMC codec of a link does: reads datagrams (``decode``: garbage counted by reason), addresses and
    stamps its messages (from ``system_id``, ``epoch`` + mission time), and makes Heartbeat and Announce. A mode's
    codec (PlantCodec, maresim.link.imc_vehicle.VehicleCodec) adds ``handle(message)``, what it consumes."""

    def __init__(self, link: Link, *, system_id: int = DEFAULT_SYSTEM_ID, epoch: float = 0.0) -> None:
        self._imc = imc = imcpy_module()
        self.link = link
        loaded = link.simulation.loaded
        self.system_id, self.epoch = system_id, float(epoch)
        origin = loaded.mission.origin
        self.origin_rad = (math.radians(origin.latitude), math.radians(origin.longitude)) if origin is not None \
            else (0.0, 0.0)
        self.counters = ImcCounters()
        self._deserialize, self._serialize = imc.Packet.deserialize, imc.Packet.serialize

    def _address(self, message) -> None:
        message.src, message.src_ent = self.system_id, 0
        message.dst, message.dst_ent = BROADCAST_ID, BROADCAST_ENTITY

    def _event(self, kind: str, message: str) -> None:
        self.link.log.events.append(LinkEvent(self.link.simulation.t, kind, message))

    def _ignored(self, message, consumed: str) -> None:
        """A message this mode does not consume: this system's own come back (``own``), others counted by name and
        logged once a type."""
        counters, name = self.counters, message.msg_name
        if message.src == self.system_id:
            counters.own += 1
            return
        if not counters.ignored[name]:
            self._event("ignored", f"{name}: {consumed} (counted, logged once)")
        counters.ignored[name] += 1

    def decode(self, data: bytes):
        """The message of one datagram, or None (counted by reason and logged) for one that is not IMC."""
        counters = self.counters
        counters.datagrams += 1
        try:
            return self._deserialize(data)
        except Exception as exc:  # imcpy raises RuntimeError; anything else it may raise is garbage alike
            text = str(exc)
            reason = next((kind for word, kind in _REFUSAL_WORDS if word in text), MALFORMED)
            counters.garbage[reason] += 1
            self._event("garbage", f"a datagram of {len(data)} bytes is not an IMC message ({reason}: {text})")
            return None

    def consume(self, data: bytes) -> bool:
        """Read a datagram (decode) and act on it (handle); True when it is the lockstep trigger."""
        message = self.decode(data)
        return message is not None and self.handle(message)

    def handle(self, message) -> bool:  # pragma: no cover - each mode's own
        raise NotImplementedError

    def heartbeat(self) -> bytes:
        message = self._imc.Heartbeat()
        self._address(message)
        message.timestamp = self.epoch + self.link.simulation.t
        return self._serialize(message)

    def announce(self, address: tuple[str, int]) -> bytes:
        """Announce: this system (a UUV named after the mission) at the origin, with its ``imc+udp`` service at
        ``address`` (where it listens)."""
        message = self._imc.Announce()
        self._address(message)
        message.timestamp = self.epoch + self.link.simulation.t
        message.sys_name = f"maresim-{self.link.simulation.loaded.mission.name}"
        message.sys_type, message.owner = UUV, BROADCAST_ID
        message.lat, message.lon = self.origin_rad
        message.height = 0.0
        host, port = address
        message.services = f"imc+udp://{host}:{port}/"
        return self._serialize(message)


class PlantCodec(ImcCodec):
    """Translates IMC for ``link`` (a Link over a mission with thrust legs: require_thrust_legs).

    ``consume(data)`` reads a datagram (``decode``, then ``handle``) and hands its thrusts to the link; it returns
    True when a complete set of the four thruster ids has arrived since the last set (the lockstep trigger: the
    caller advances the link one control period and sends ``simulated_state()``). On a lockstep link a set is one
    command; on a paced one each actuation is a command at once (the other thrusters held), applied at the next
    tick."""

    def __init__(self, link: Link, *, system_id: int = DEFAULT_SYSTEM_ID, epoch: float = 0.0) -> None:
        require_thrust_legs(link.simulation.loaded)
        super().__init__(link, system_id=system_id, epoch=epoch)
        loaded = link.simulation.loaded
        self.max_force = link.bounds.thrust
        self._lockstep = not link.clock.paced
        self._held = [0.0, 0.0, 0.0, 0.0]  # the fractions in effect (a Simulation's thrusts start at zero)
        self._pending: list[float | None] = [None, None, None, None]  # this set's, lockstep
        self._current = current_profile(loaded.mission, loaded.mission.max_time)
        self._current_now = np.zeros(3)
        self._actuation = self._imc.SetThrusterActuation
        self._state = self._imc.SimulatedState()
        self._address(self._state)

    # --- in ------------------------------------------------------------------------------------------------
    def handle(self, message) -> bool:
        """Act on a decoded message: a SetThrusterActuation's thrust to the link (see the class); others counted.
        True when it completes a set of the four thrusts (the lockstep trigger)."""
        counters = self.counters
        name = message.msg_name
        counters.messages[name] += 1
        if type(message) is not self._actuation:
            self._ignored(message, "plant mode consumes SetThrusterActuation only")
            return False
        thruster = int(message.id)
        if not 0 <= thruster < len(THRUSTER_NAMES):
            counters.bad_thruster_id += 1
            self._event("bad thruster id", f"SetThrusterActuation id = {thruster}: must be in [0, "
                                           f"{len(THRUSTER_NAMES) - 1}] ({', '.join(THRUSTER_NAMES)})")
            return False
        value = float(message.value)
        if not self._lockstep:
            self._command(self._held[:thruster] + [value] + self._held[thruster + 1:])
            return False
        pending = self._pending
        pending[thruster] = value
        if None in pending:
            return False
        self._pending = [None, None, None, None]
        counters.sets += 1
        self._command(pending)
        return True

    def _command(self, fractions: list[float]) -> None:
        limits = self.max_force
        if self.link.command(thrust=[value * limit for value, limit in zip(fractions, limits)]):
            self._held = fractions

    # --- out -----------------------------------------------------------------------------------------------
    def simulated_state(self) -> bytes:
        """The serialised SimulatedState of the link's state (the next tick's), stamped with its time."""
        s = self.link.state
        message = self._state
        message.timestamp = self.epoch + s.t
        message.lat, message.lon = self.origin_rad
        message.height = 0.0
        message.x, message.y, message.z = s.x, s.y, s.z
        message.phi, message.theta, message.psi = wrapped(s.phi), wrapped(s.theta), wrapped(s.psi)
        message.u, message.v, message.w = s.u, s.v, s.w
        message.p, message.q, message.r = s.p, s.q, s.r
        current = self._current_now
        current_at(s.t, self._current.times, self._current.velocities, current)
        message.svx, message.svy, message.svz = float(current[0]), float(current[1]), float(current[2])
        self.counters.states += 1
        return self._serialize(message)
