"""``maresim serve MISSION --imc plant|vehicle``: IMC over UDP on a link (docs/sil.md, "IMC over UDP"). One
thread, one socket (maresim.link.udp_transport), a mode's codec and the link's clock (maresim.link.link): plant
mode (maresim.link.imc_plant), maresim the physics of a DUNE vehicle; vehicle mode (maresim.link.imc_vehicle),
maresim's own controllers commanded as a DUNE vehicle is.

The lockstep trigger: a complete set of the four thruster ids (SetThrusterActuation 0-3, in any order, a later one
of an id replacing an earlier) since the last tick is one command; the plant then advances one control period and
the SimulatedState of the new tick goes back. In vehicle mode, a client's Heartbeat advances the plant one
EstimatedState period (VehicleCodec.trigger_ticks control periods) and the EstimatedState, VehicleState and
PlanControlState of the new tick go back. A client is sent the current state when it is first heard, so that it
has a state to answer. On a paced clock (realtime, scaled) each tick is the link's, and its state goes out as it is
flown (plant: every tick; vehicle: the EstimatedState every trigger_ticks ticks, 20 Hz, the VehicleState and
PlanControlState with each Heartbeat and after each plan request).

Where it sends: to every address an IMC message came from (the clients, at most MAX_CLIENTS, the one heard least
recently replaced) and to each static peer. Heartbeat every second and Announce every ANNOUNCE_PERIOD s of wall
time (and both at once to a new client). It ends when the run does (its legs, max_time, an abort), when no client
message has come for ``idle`` s after the first (the client stopped), when none came within ``wait`` s, or on
``stop()``; whatever the client did, ``serve_imc`` then writes the run folder.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from ..errors import InputError, SimulationError, describe_value
from ..flight.simulation import Simulation
from ..mission.loading import LoadedMission
from ..output_folder import OutputFolder, using
from .command_queue import DEFAULT_CAPACITY
from .imc_plant import DEFAULT_SYSTEM_ID, PlantCodec, imc_version, require_thrust_legs
from .link import Link
from .udp_transport import UdpEndpoint, parse_peer

#: The port maresim listens on by default (DUNE's own is 6002, Neptus' 6001).
DEFAULT_PORT = 6100
#: Wall seconds between Heartbeats and between Announces.
HEARTBEAT_PERIOD, ANNOUNCE_PERIOD = 1.0, 10.0
#: Wall seconds without a client message, after the first, that end a serve by default.
DEFAULT_IDLE = 10.0
#: Clients kept as destinations; datagrams read before the clock is looked at again.
MAX_CLIENTS, BATCH = 16, 256
#: The IMC modes of `maresim serve`.
IMC_MODES = ("plant", "vehicle")
#: Wall seconds between two feeds of a live view (serve --live).
LIVE_PERIOD = 0.1
#: Why a serve ended (ImcServer.ended).
ENDINGS = ("done", "idle", "no client", "stopped", "interrupted")
#: The file of the serve's own record in the run folder, beside what maresim run writes.
SERVE_NAME = "serve.json"


def _seconds(name: str, value, *, allow_none: bool) -> float | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value > 0.0):
        raise InputError([f"{name} = {describe_value(value)}: must be a number of seconds > 0"
                          + (" (or None: wait for ever)" if allow_none else "")], source="maresim serve")
    return float(value)


class ImcServer:
    """``loaded`` served over IMC on ``host``:``port`` (0: the OS chooses; ``address`` says where), in ``mode``
    "plant" (a mission with thrust legs; PlantCodec) or "vehicle" (maresim.link.vehicle's legs; VehicleCodec), on a
    Link of ``clock``/``rate`` with ``latency``, ``jitter``, ``deadman``, ``queue`` (maresim.link.Link; plant mode
    only: vehicle mode refuses a latency, jitter or deadman, its commands are legs, not references). Sends to the
    clients heard and to ``peers`` (HOST:PORT texts or pairs)."""

    def __init__(self, loaded: LoadedMission, *, mode: str = "plant", host: str = "127.0.0.1",
                 port: int = DEFAULT_PORT, clock: str = "lockstep", rate: float = 1.0, peers: Iterable = (),
                 latency: float = 0.0, jitter: float = 0.0, deadman: float | None = None,
                 queue: int = DEFAULT_CAPACITY, idle: float = DEFAULT_IDLE, wait: float | None = None,
                 system_id: int = DEFAULT_SYSTEM_ID, epoch: float | None = None, live=None) -> None:
        if mode not in IMC_MODES:
            raise InputError([f"imc = {describe_value(mode)}: must be one of {', '.join(IMC_MODES)}"],
                             source="maresim serve")
        self.mode = mode
        epoch = time.time() if epoch is None else epoch
        if mode == "plant":
            require_thrust_legs(loaded)
        else:
            given = {"latency": latency, "jitter": jitter} | ({"deadman": deadman} if deadman is not None else {})
            bad = [f"{name} = {value!r}: vehicle mode takes none (its client sets legs, not references; "
                   f"leave --{name} out)" for name, value in given.items() if value]
            if bad:
                raise InputError(bad, source="maresim serve --imc vehicle")
        self.idle, self.wait = _seconds("idle", idle, allow_none=False), _seconds("wait", wait, allow_none=True)
        self.peers = tuple(parse_peer(peer) if isinstance(peer, str) else tuple(peer) for peer in peers)
        if mode == "plant":
            self.commander = None
            self.link = Link(Simulation(loaded), clock=clock, rate=rate, deadman=deadman, latency=latency,
                             jitter=jitter, queue=queue)
            self.codec = PlantCodec(self.link, system_id=system_id, epoch=epoch)
            self._trigger_ticks, self._every = 1, 1
            self._states = self._tick_states = lambda: [self.codec.simulated_state()]
            self._periodic = lambda: []
        else:
            from .imc_vehicle import VehicleCodec
            from .vehicle import VehicleCommander

            self.commander = VehicleCommander(loaded)
            self.link = Link(self.commander.simulation, clock=clock, rate=rate, deadman=math.inf, queue=queue,
                             external=False)
            self.codec = VehicleCodec(self.link, self.commander, system_id=system_id, epoch=epoch)
            self._trigger_ticks = self._every = self.codec.trigger_ticks
            self._states = self.codec.state_messages
            self._tick_states = lambda: [self.codec.estimated_state()]
            self._periodic = lambda: [self.codec.vehicle_state(), self.codec.plan_control_state()]
        #: A maresim.link.live.LiveView fed the rows flown every LIVE_PERIOD s of wall time (serve --live), or None.
        self.live = live
        self.endpoint = UdpEndpoint(host, port)
        self.address = self.endpoint.address
        self.clients: dict[tuple[str, int], float] = {}  # address -> wall time last heard
        self.ended: str | None = None
        self._stopping = False

    def __enter__(self) -> ImcServer:
        return self

    def __exit__(self, *exc_info) -> None:
        self.endpoint.close()

    def stop(self) -> None:
        """End serve() within a second (safe from another thread or a signal handler)."""
        self._stopping = True

    def destinations(self) -> list[tuple[str, int]]:
        return list(dict.fromkeys((*self.clients, *self.peers)))

    def _heard(self, source: tuple[str, int], now: float) -> bool:
        """Keep ``source`` as a client; True when it is new."""
        clients = self.clients
        new = source not in clients
        if new and len(clients) >= MAX_CLIENTS:
            del clients[min(clients, key=clients.get)]
        clients[source] = now
        return new

    def _greet(self, destinations) -> None:
        codec, send = self.codec, self.endpoint.send
        send(codec.announce(self.address), destinations)
        send(codec.heartbeat(), destinations)

    def serve(self) -> ImcServer:
        """Serve until the run ends, the client stops (``idle``), none comes (``wait``) or stop(); ``ended`` says
        which (ENDINGS)."""
        link, codec, endpoint = self.link, self.codec, self.endpoint
        lockstep = not link.clock.paced
        send, states, trigger_ticks, every = endpoint.send, self._states, self._trigger_ticks, self._every
        outbox = getattr(codec, "outbox", None)
        clock = time.monotonic
        started = clock()
        last_heard = math.nan
        next_heartbeat, heartbeats = started, 0
        if not lockstep:
            link.start()
        next_live = started
        while True:
            if self.live is not None and clock() >= next_live:
                before = clock()
                self.feed_live()
                next_live = clock() + LIVE_PERIOD
                spent = next_live - LIVE_PERIOD - before  # the live view's own time (its start) is no silence
                started, last_heard = started + spent, last_heard + spent
            if link.done:
                self.ended = "done"
                break
            if self._stopping:
                self.ended = "stopped"
                break
            now = clock()
            if last_heard != last_heard:  # no client yet
                if self.wait is not None and now - started >= self.wait:
                    self.ended = "no client"
                    break
                give_up = started + self.wait if self.wait is not None else math.inf
            else:
                if now - last_heard >= self.idle:
                    self.ended = "idle"
                    break
                give_up = last_heard + self.idle
            if now >= next_heartbeat:
                destinations = self.destinations()
                if heartbeats % round(ANNOUNCE_PERIOD / HEARTBEAT_PERIOD) == 0:
                    send(codec.announce(self.address), destinations)
                send(codec.heartbeat(), destinations)
                for data in self._periodic():
                    send(data, destinations)
                heartbeats += 1
                next_heartbeat += HEARTBEAT_PERIOD
                if next_heartbeat <= now:  # a stall of more than a period: the next one a period from now
                    next_heartbeat = now + HEARTBEAT_PERIOD
            timeout = min(next_heartbeat, give_up, next_live if self.live is not None else math.inf) - now
            if not lockstep:
                timeout = min(timeout, link.seconds_to_next_tick())
            for data, source in endpoint.receive(max(0.0, timeout), BATCH):
                message = codec.decode(data)
                if message is None:
                    continue
                heard = last_heard = clock()
                new = self._heard(source, heard)
                if new:
                    self._greet((source,))
                triggered = codec.handle(message)
                if outbox:
                    destinations = self.destinations()
                    for data in outbox:
                        send(data, destinations)
                    outbox.clear()
                if new and self.commander is not None:
                    triggered = False  # vehicle mode: a new console's first Heartbeat is its greeting, not a tick
                if triggered and lockstep and not link.done:
                    link.advance(trigger_ticks)
                    for data in states():
                        send(data, self.destinations())
                elif new and lockstep:  # a state to answer (a trigger's own state goes back above)
                    for data in states():
                        send(data, (source,))
            if not lockstep and not link.done and link.seconds_to_next_tick() == 0.0:
                link.tick()
                if every == 1 or link.simulation.rows % every == 0:
                    for data in self._tick_states():
                        send(data, self.destinations())
        return self

    def feed_live(self, last: bool = False) -> None:
        """The rows flown since the last feed to the live view (vehicle mode: with the legs written so far)."""
        self.live.feed(self.link.simulation, None if self.commander is None else self.commander.written(), last)

    def result(self):
        """The run as flown (vehicle mode: its legs those the client wrote, maresim.link.vehicle)."""
        return self.link.result() if self.commander is None else self.commander.result()

    def record(self) -> dict:
        """What the serve was and what it counted (serve.json)."""
        link = self.link
        vehicle = {} if self.commander is None else {"vehicle": self.commander.counters.as_dict(),
                                                      "refused_by_message": dict(self.codec.refusals)}
        return {"imc": {"mode": self.mode, "version": imc_version(), "system_id": self.codec.system_id}, **vehicle,
                "address": list(self.address), "peers": [list(peer) for peer in self.peers],
                "clock": link.clock.kind, "rate": link.clock.rate, "ended": self.ended,
                "link": link.counters.as_dict(), "codec": self.codec.counters.as_dict(),
                "sent": self.endpoint.sent, "send_errors": self.endpoint.send_errors,
                "events": [{"t": e.t, "kind": e.kind, "message": e.message} for e in link.log.events]}


@dataclasses.dataclass(frozen=True)
class ServeOutcome:
    """A serve as it ended: ``server`` (its link, codec, counters, ``ended``), the run's ``result`` (as
    maresim.fly returns it) and the files written."""

    server: ImcServer
    result: object
    written: list[Path]


def serve_imc(loaded: LoadedMission, out_dir: str | Path | OutputFolder, *, mode: str = "plant",
              on_ready: Callable[[tuple[str, int]], None] | None = None, csv: bool = False, plots: bool = True,
              live_port: int | None = None, on_live: Callable[[int], object] | None = None,
              **options) -> ServeOutcome:
    """Serve ``loaded`` over IMC (ImcServer in ``mode`` with ``options``), calling ``on_ready(address)``
    once listening, until it ends (ImcServer.serve; Ctrl-C too: ``ended`` "interrupted"), with ``live_port`` the
    flight shown live in Foxglove as it flies (maresim.link.live.LiveView; ``on_live(port)`` once it listens, at
    the first rows); then write
    ``out_dir`` as ``maresim run`` does (maresim.flight.mission_run.write_outputs: the log, the figures with
    ``plots``, summary.json, whose ``complete`` is false for a run the client left unfinished) and SERVE_NAME
    (ImcServer.record). A run the integrator stopped is written as flown, then its SimulationError raised."""
    from ..flight.mission_run import write_outputs

    live = None
    if live_port is not None:  # the live view of the run served (maresim.link.live; checks the port first)
        from .live import LiveView

        live = LiveView(loaded, port=live_port, on_ready=on_live)
    try:
        with ImcServer(loaded, mode=mode, live=live, **options) as server:
            if on_ready is not None:
                on_ready(server.address)
            try:
                server.serve()
            except KeyboardInterrupt:
                server.ended = "interrupted"
            if live is not None:
                server.feed_live(last=True)  # the last rows
    finally:
        if live is not None:
            live.close()
    failure = None
    try:
        result = server.result()
    except SimulationError as exc:  # the integrator stopped: what was flown is written, then the error raised
        if exc.partial is None:
            raise
        result, failure = exc.partial, exc
    with using(out_dir) as folder:
        written = write_outputs(result, folder, csv=csv, plots=plots and result.status != "failed")
        written.append(folder.write_text(SERVE_NAME, json.dumps(server.record(), indent=2, allow_nan=False)))
    if failure is not None:
        raise failure
    return ServeOutcome(server, result, written)
