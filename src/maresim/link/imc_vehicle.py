"""IMC's vehicle codec: maresim's own controllers commanded as a DUNE vehicle is (docs/sil.md, "IMC over UDP:
vehicle mode"). It only translates: DesiredZ, DesiredHeading, DesiredSpeed, PlanControl (START, STOP), FollowReference
and Reference in, to a VehicleCommander (maresim.link.vehicle: setpoints and plans as legs written into the run);
EstimatedState, VehicleState, PlanControlState and PlanControl's replies out, with the Heartbeat and Announce of
every IMC codec (maresim.link.imc_plant.ImcCodec).

- Positions: a maneuver's or a reference's ``lat``, ``lon`` (rad, WGS 84) become offsets from the mission's
  ``[origin]`` (maresim.report.mcap_export.ned_offsets: the tangent plane there; the origin 0, 0 without one,
  as the EstimatedState sent); ``z`` with ``z_units`` DEPTH only, speeds in METERS_PS only.
- DesiredHeading ``value`` is in rad (0 north, clockwise), DesiredZ's in m of depth, DesiredSpeed's in m/s.
- A PlanControl START takes a PlanSpecification (its maneuvers from ``start_man_id`` along the first transition out
  of each, or in the order listed when it has no transitions) or a lone Goto, StationKeeping or FollowReference;
  a FollowReference outside a plan starts one of its own. Every request is answered with a PlanControl of type
  SUCCESS or FAILURE (its ``info`` the reason), the same ``request_id``, ``op`` and ``plan_id``.
- EstimatedState is the estimate the controllers read (Simulation.state's ``measured``: the navigation's x, y
  with [positioning], depth, attitude and rates with the instruments' noise): ``lat``, ``lon`` the origin,
  ``x``, ``y``, ``z`` the NED offsets, ``depth`` = z, ``alt`` -1 (unknown), ``u``, ``v``, ``w`` through the
  water in the body frame, ``vx``, ``vy``, ``vz`` those in NED plus the estimated current (with [positioning]).
"""

from __future__ import annotations

import math

import numpy as np

from ..model.kinematics import rotation_matrix
from ..report.mcap_export import ned_offsets
from .imc_plant import DEFAULT_SYSTEM_ID, ImcCodec, wrapped
from .link import Link
from .vehicle import Maneuver, PlanRefused, VehicleCommander

#: EstimatedState's rate (Hz), as DUNE's navigation publishes it.
STATE_RATE = 20.0
#: The IMC maneuvers a plan may hold, by message name, and their kind in maresim.link.vehicle.
MANEUVER_KINDS = {"Goto": "goto", "StationKeeping": "station_keeping", "FollowReference": "follow_reference"}
#: The messages vehicle mode consumes.
CONSUMED = ("DesiredZ", "DesiredHeading", "DesiredSpeed", "PlanControl", "FollowReference", "Reference", "Heartbeat")
_DEPTH_UNITS, _METERS_PS = 1, 0  # IMC's ZUnits.DEPTH, SpeedUnits.METERS_PS
_NO_TYPE = 0xFFFF


class VehicleCodec(ImcCodec):
    """Translates IMC for ``commander`` (a VehicleCommander) flown on ``link`` (a Link of ``external=False`` over
    the commander's simulation). ``handle(message)`` acts on a message; True for a client's Heartbeat (the lockstep
    trigger: the caller advances ``trigger_ticks`` control periods, one EstimatedState period, and sends
    ``state_messages()``). Replies wait in ``outbox`` (serialised) for the caller to send."""

    def __init__(self, link: Link, commander: VehicleCommander, *, system_id: int = DEFAULT_SYSTEM_ID,
                 epoch: float = 0.0) -> None:
        super().__init__(link, system_id=system_id, epoch=epoch)
        self.commander = commander
        origin = link.simulation.loaded.mission.origin
        self.origin = {"latitude": origin.latitude, "longitude": origin.longitude} if origin is not None \
            else {"latitude": 0.0, "longitude": 0.0}
        #: Control periods per EstimatedState (5 at 20 Hz with the shipped 10 ms period).
        self.trigger_ticks = max(1, round(1.0 / (STATE_RATE * link.simulation.control_period)))
        self.outbox: list[bytes] = []
        self._positioning = link.simulation.loaded.mission.positioning is not None
        self.refusals: dict[str, int] = dict.fromkeys(("DesiredZ", "DesiredHeading", "DesiredSpeed", "PlanControl",
                                                       "Reference"), 0)
        self._plan_names: dict[str, str] = {}  # a maneuver's id -> its IMC message name
        imc = self._imc
        self._handlers = {imc.DesiredZ: self._desired_z, imc.DesiredHeading: self._desired_heading,
                          imc.DesiredSpeed: self._desired_speed, imc.PlanControl: self._plan_control,
                          imc.FollowReference: self._follow_reference, imc.Reference: self._reference}

    # --- in ------------------------------------------------------------------------------------------------
    def handle(self, message) -> bool:
        """Act on a decoded message (see the class); True for a client's Heartbeat (the lockstep trigger)."""
        self.counters.messages[message.msg_name] += 1
        if message.src == self.system_id:
            self.counters.own += 1
            return False
        if type(message) is self._imc.Heartbeat:
            return True
        handler = self._handlers.get(type(message))
        if handler is None:
            self._ignored(message, f"vehicle mode consumes {', '.join(CONSUMED)}")
            return False
        try:
            try:
                handler(message)
            except PlanRefused:
                raise
            except (AttributeError, TypeError, ValueError, OverflowError) as exc:  # a field absent or of a wrong kind
                raise PlanRefused("bad plan", f"malformed ({type(exc).__name__}: {exc})") from None
        except PlanRefused as refused:
            if not refused.counted:
                self.commander.counters.refused[refused.reason] += 1
            self.refusals[message.msg_name] += 1
            self._event(refused.reason, f"{message.msg_name}: {refused.message}")
            if type(message) is self._imc.PlanControl:
                self._reply(message, ok=False, info=refused.message)
        return False

    def _desired_z(self, message) -> None:
        if int(message.z_units) != _DEPTH_UNITS:
            raise PlanRefused("bad plan", f"z_units = {int(message.z_units)}: vehicle mode takes DEPTH "
                                          f"({_DEPTH_UNITS})")
        self.commander.set_depth(float(message.value))

    def _desired_heading(self, message) -> None:
        self.commander.set_heading(float(message.value))

    def _desired_speed(self, message) -> None:
        _check_speed_units(message)
        self.commander.set_speed(float(message.value))

    def _point(self, message) -> tuple[float, float]:
        """The NED offsets (m) of a message's lat, lon (rad) from the origin."""
        lat, lon = float(message.lat), float(message.lon)
        if not (math.isfinite(lat) and math.isfinite(lon)):
            raise PlanRefused("not finite", f"lat, lon = {lat!r}, {lon!r} rad: must be finite")
        if abs(lat) > math.pi / 2:
            raise PlanRefused("out of range", f"lat = {lat!r} rad: must be in [-pi/2, pi/2]")
        return ned_offsets(self.origin, math.degrees(lat), math.degrees(lon))

    def _maneuver(self, name: str, data) -> Maneuver:
        kind = MANEUVER_KINDS.get(data.msg_name)
        if kind is None:
            raise PlanRefused("unknown maneuver", f"maneuver {name!r}: {data.msg_name} is not one of "
                                                  f"{', '.join(MANEUVER_KINDS)}")
        self._plan_names[name] = data.msg_name
        commander = self.commander
        if kind == "follow_reference":
            s = self.link.state
            x, y = s.measured[0], s.measured[1]
            return Maneuver(kind, name, x, y, commander.depth, commander.speed)
        if int(data.z_units) != _DEPTH_UNITS:
            raise PlanRefused("bad plan", f"maneuver {name!r}: z_units = {int(data.z_units)}: vehicle mode takes "
                                          f"DEPTH ({_DEPTH_UNITS})")
        _check_speed_units(data, f"maneuver {name!r}: ")
        north, east = self._point(data)
        if kind == "goto":
            return Maneuver(kind, name, north, east, float(data.z), float(data.speed))
        return Maneuver(kind, name, north, east, float(data.z), float(data.speed), radius=float(data.radius),
                        duration=float(data.duration))

    def _maneuvers(self, spec) -> list[Maneuver]:
        """A PlanSpecification's maneuvers in the order flown (see the module)."""
        by_id = {str(item.maneuver_id): item.data for item in spec.maneuvers}
        if not by_id:
            raise PlanRefused("bad plan", f"plan {spec.plan_id!r}: no maneuver")
        transitions = list(spec.transitions)
        if not transitions:
            order = list(by_id)
        else:
            start = str(spec.start_man_id) or next(iter(by_id))
            if start not in by_id:
                raise PlanRefused("bad plan", f"plan {spec.plan_id!r}: start_man_id {start!r} is not one of its "
                                              f"maneuvers ({', '.join(by_id)})")
            following = {}
            for transition in transitions:
                following.setdefault(str(transition.source_man), str(transition.dest_man))
            order, at = [], start
            while at is not None and at not in order:
                if at not in by_id:
                    raise PlanRefused("bad plan", f"plan {spec.plan_id!r}: a transition goes to {at!r}, not one of "
                                                  f"its maneuvers")
                order.append(at)
                at = following.get(at)
        return [self._maneuver(name, by_id[name]) for name in order]

    def _plan_control(self, message) -> None:
        imc = self._imc
        if int(message.type) != int(imc.PlanControl.TypeEnum.REQUEST):
            return  # a reply (ours come back, or another system's): nothing to do
        op = int(message.op)
        if op == int(imc.PlanControl.OperationEnum.START):
            arg = message.arg
            if arg is None:
                raise PlanRefused("bad plan", f"plan {message.plan_id!r}: START without a plan (arg)")
            self._plan_names = {}
            if arg.msg_name == "PlanSpecification":
                maneuvers = self._maneuvers(arg)
            else:
                maneuvers = [self._maneuver("1", arg)]
            self.commander.start_plan(str(message.plan_id), maneuvers)
            self._reply(message, ok=True, info="plan started")
        elif op == int(imc.PlanControl.OperationEnum.STOP):
            self.commander.stop_plan()
            self._reply(message, ok=True, info="plan stopped")
        else:
            operations = imc.PlanControl.OperationEnum
            raise PlanRefused("bad plan", f"op = {op}: vehicle mode takes START ({int(operations.START)}) and STOP "
                                          f"({int(operations.STOP)})")

    def _follow_reference(self, message) -> None:
        self._plan_names = {}
        self.commander.start_plan("follow reference", [self._maneuver("1", message)])

    def _reference(self, message) -> None:
        flags, bits = int(message.flags), self._imc.Reference.FlagsBits
        north = east = depth = speed = None
        if flags & int(bits.LOCATION):
            north, east = self._point(message)
        if flags & int(bits.Z):
            z = message.z
            if z is None or int(z.z_units) != _DEPTH_UNITS:
                raise PlanRefused("bad plan", f"Reference z: vehicle mode takes DEPTH ({_DEPTH_UNITS})")
            depth = float(z.value)
        if flags & int(bits.SPEED):
            if message.speed is None:
                raise PlanRefused("bad plan", "Reference speed: flagged but absent")
            _check_speed_units(message.speed, "Reference speed: ")
            speed = float(message.speed.value)
        self.commander.reference(north=north, east=east, depth=depth, speed=speed,
                                 done=bool(flags & int(bits.MANDONE)))

    def _reply(self, request, *, ok: bool, info: str) -> None:
        imc = self._imc
        reply = imc.PlanControl()
        self._address(reply)
        reply.timestamp = self.epoch + self.link.simulation.t
        reply.type = imc.PlanControl.TypeEnum.SUCCESS if ok else imc.PlanControl.TypeEnum.FAILURE
        reply.op, reply.request_id, reply.plan_id = request.op, request.request_id, request.plan_id
        reply.info = info
        self.outbox.append(self._serialize(reply))
        self.outbox.append(self.plan_control_state())

    # --- out -----------------------------------------------------------------------------------------------
    def estimated_state(self) -> bytes:
        """EstimatedState of the estimate the controllers read at the next tick (see the module)."""
        s = self.link.state
        x, y, z, phi, theta, psi, u, v, w, p, q, r = s.measured
        message = self._imc.EstimatedState()
        self._address(message)
        message.timestamp = self.epoch + s.t
        message.lat, message.lon = self.origin_rad
        message.height = 0.0
        message.x, message.y, message.z = x, y, z
        message.phi, message.theta, message.psi = wrapped(phi), wrapped(theta), wrapped(psi)
        message.u, message.v, message.w = u, v, w
        velocity = rotation_matrix(phi, theta, psi) @ np.array([u, v, w])
        if self._positioning:
            velocity[0] += s.current_x_est
            velocity[1] += s.current_y_est
        message.vx, message.vy, message.vz = (float(value) for value in velocity)
        message.p, message.q, message.r = p, q, r
        message.depth, message.alt = z, -1.0
        self.counters.states += 1
        return self._serialize(message)

    def _maneuver_now(self) -> tuple[Maneuver | None, int]:
        maneuver = self.commander.maneuver()
        if maneuver is None:
            return None, _NO_TYPE
        return maneuver, getattr(self._imc, self._plan_names.get(maneuver.id, "Goto"))().msg_id

    def vehicle_state(self) -> bytes:
        """VehicleState: MANEUVER while a plan runs, EXTERNAL on a client's setpoints, SERVICE before any, ERROR
        once the run has ended."""
        imc, commander = self._imc, self.commander
        modes = imc.VehicleState.OperationModeEnum
        maneuver, kind = self._maneuver_now()
        message = imc.VehicleState()
        self._address(message)
        message.timestamp = self.epoch + self.link.simulation.t
        if self.link.done:
            message.op_mode = modes.ERROR
        elif maneuver is not None:
            message.op_mode = modes.MANEUVER
        else:
            message.op_mode = modes.EXTERNAL if commander.external else modes.SERVICE
        message.maneuver_type = kind
        message.maneuver_stime, message.maneuver_eta = -1.0, _NO_TYPE
        message.error_count, message.error_ents, message.last_error, message.last_error_time = 0, "", "", -1.0
        return self._serialize(message)

    def plan_control_state(self) -> bytes:
        """PlanControlState: EXECUTING (the plan, its maneuver) or READY, with the last plan's outcome."""
        imc, commander = self._imc, self.commander
        states, outcomes = imc.PlanControlState.StateEnum, imc.PlanControlState.LastPlanOutcomeEnum
        executing = commander.plan_state() == "executing"
        maneuver, kind = self._maneuver_now()
        message = imc.PlanControlState()
        self._address(message)
        message.timestamp = self.epoch + self.link.simulation.t
        plan = commander.plan
        message.state = states.EXECUTING if executing else states.READY
        message.plan_id = plan.plan_id if plan is not None else ""
        message.man_id = maneuver.id if maneuver is not None else ""
        message.man_type = kind
        message.plan_eta = message.man_eta = -1
        message.plan_progress = -1.0
        message.last_outcome = {"none": outcomes.NONE, "success": outcomes.SUCCESS,
                                "failure": outcomes.FAILURE}[plan.outcome if plan is not None and not executing
                                                             else "none"]
        return self._serialize(message)

    def state_messages(self) -> list[bytes]:
        """What a lockstep trigger or a new client gets back: EstimatedState, VehicleState, PlanControlState."""
        return [self.estimated_state(), self.vehicle_state(), self.plan_control_state()]


def _check_speed_units(message, where: str = "") -> None:
    if int(message.speed_units) != _METERS_PS:
        raise PlanRefused("bad plan", f"{where}speed_units = {int(message.speed_units)}: vehicle mode takes "
                                      f"METERS_PS ({_METERS_PS})")


__all__ = ["CONSUMED", "MANEUVER_KINDS", "STATE_RATE", "VehicleCodec"]
