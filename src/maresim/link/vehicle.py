"""maresim's own controllers commanded as a DUNE vehicle is: held setpoints and plans of maneuvers, mapped to legs
written into the run mid-flight (docs/sil.md, "IMC over UDP: vehicle mode"). No protocol here: IMC's codec
(maresim.link.imc_vehicle) translates its messages into these calls.

The run is one Simulation of the mission with its legs replaced by SLOTS legs (the mission's vehicle, gains,
sensors, current, start, seed and safety kept). Slot 0 and every leg not yet written hold the setpoints, a leg
with no end: depth (the paper's depth controller, vertical mode ``depth``), heading at a surge speed (the heading
hold, horizontal mode ``heading``; 0 m/s at first: the start's depth and heading are held in place). Then:

- a new setpoint (``set_depth``, ``set_heading``, ``set_speed``) rewrites the hold leg in place when it is the
  active one (its memory kept, as a new reference to a running controller), and is kept for the hold after a plan;
- ``start_plan`` writes a plan's legs after the active one and a hold leg after them, then ends the active leg: a
  Goto is a ``goto`` leg until arrived (within its radius, section III.F); a StationKeeping is a ``goto`` leg until
  arrived within its radius, then one that holds the point (the paper's immobilization, eq. 60-64) for its
  duration (for ever when 0, until stopped); a FollowReference is a ``goto`` leg at the vehicle's position whose
  target each ``reference`` rewrites in place, until a reference says the maneuver is done;
- ``stop_plan`` writes a hold leg after the active one and ends it.

A run's legs are its slots, so a run takes at most SLOTS legs in all; a plan that does not fit is refused.
"""

from __future__ import annotations

import dataclasses
import math

from ..control.vertical_modes import VerticalDepth
from ..errors import InputError
from ..flight.simulation import Simulation
from ..guidance.goto import HorizontalGoto
from ..guidance.heading import HorizontalHeading
from ..mission.loading import LoadedMission
from ..mission.schema import Leg, Until

#: The legs of a vehicle-mode run (every setpoint hold, plan maneuver and stop takes one or two of them).
SLOTS = 1024
#: The radius of a Goto, which carries none (m: the goto leg's default tolerance).
GOTO_RADIUS = 2.0
#: What a plan's maneuver may be, and the legs each takes.
MANEUVERS = ("goto", "station_keeping", "follow_reference")
#: A refused plan's reasons (VehicleCounters.refused's keys).
REFUSALS = ("unknown maneuver", "not finite", "out of range", "bad plan", "no legs left", "not running", "ended")


class PlanRefused(InputError):
    """A plan or a command the vehicle will not fly: ``reason`` (REFUSALS) and a message naming the value."""

    def __init__(self, reason: str, message: str, counted: bool = False) -> None:
        super().__init__([message], source="vehicle")
        self.reason, self.message, self.counted = reason, message, counted


@dataclasses.dataclass(frozen=True, slots=True)
class Maneuver:
    """One maneuver of a plan, in maresim's frame: ``kind`` of MANEUVERS, its ``id`` (the plan's name of it), the
    point (``north``, ``east``, m from the origin) at ``depth`` (m) and ``speed`` (m/s), ``radius`` (m) and
    ``duration`` (s, 0: for ever; station keeping)."""

    kind: str
    id: str
    north: float
    east: float
    depth: float
    speed: float
    radius: float = GOTO_RADIUS
    duration: float = 0.0


@dataclasses.dataclass(slots=True)
class VehicleCounters:
    """Commands taken (``setpoints``, ``plans`` started, ``stops``, ``references``) and ``refused`` by reason."""

    setpoints: int = 0
    plans: int = 0
    stops: int = 0
    references: int = 0
    refused: dict[str, int] = dataclasses.field(default_factory=lambda: dict.fromkeys(REFUSALS, 0))

    def as_dict(self) -> dict:
        return {"setpoints": self.setpoints, "plans": self.plans, "stops": self.stops,
                "references": self.references, "refused": dict(self.refused)}


@dataclasses.dataclass(slots=True)
class _Plan:
    plan_id: str
    legs: dict[int, Maneuver]  # slot -> maneuver flown there
    first: int
    hold: int  # the slot of the hold after the plan
    outcome: str = "none"  # "none" while it runs, then "success" or "failure"


class VehicleCommander:
    """``loaded`` flown by its own controllers on setpoints and plans (see the module); ``simulation`` is the run
    (give it to a maresim.link.Link for a clock)."""

    def __init__(self, loaded: LoadedMission, *, slots: int = SLOTS) -> None:
        mission = loaded.mission
        safety = mission.safety
        self.max_depth = safety.max_depth if safety.max_depth is not None else loaded.vehicle.limits.rated_depth
        self.top_speed = loaded.vehicle.limits.top_speed
        self.depth = float(mission.start.position[2])
        self.heading = math.radians(mission.start.attitude_deg[2])
        self.speed = 0.0
        hold = self._hold_leg("hold")
        slotted = dataclasses.replace(mission, legs=tuple(dataclasses.replace(hold, name=f"hold {i}")
                                                          for i in range(slots)))
        self.simulation = Simulation(dataclasses.replace(loaded, mission=slotted))
        self.slots = slots
        self.counters = VehicleCounters()
        self.plan: _Plan | None = None  # the newest plan started (running or ended)
        self.external = False  # whether a client has set a setpoint (DUNE's EXTERNAL mode)
        self._holds = {0}  # the slots written as holds
        self._written = 1  # slots 0 .. _written - 1 have been written
        self._reference: int | None = None  # the slot of a FollowReference leg
        self._plan_id = ""  # the plan being read (its legs' names)

    # --- setpoints -------------------------------------------------------------------------------------------
    def _hold_leg(self, name: str) -> Leg:
        return Leg(name=name, vertical=VerticalDepth(depth=self.depth),
                   horizontal=HorizontalHeading(heading_deg=math.degrees(self.heading), u=self.speed))

    def _checked(self, name: str, value, low: float, high: float, unit: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self._refuse("not finite", f"{name} = {value!r}: must be a number")
        value = float(value)
        if not math.isfinite(value):
            self._refuse("not finite", f"{name} = {value!r}: must be finite")
        if not low <= value <= high:
            self._refuse("out of range", f"{name} = {value:g} {unit}: must be in [{low:g}, {high:g}] {unit}")
        return value

    def _refuse(self, reason: str, message: str):
        self.counters.refused[reason] += 1
        raise PlanRefused(reason, message, counted=True)

    def _going(self, what: str) -> None:
        if self.simulation.done:
            self._refuse("ended", f"{what}: the run has ended")

    def _setpoint(self, **value) -> None:
        self._going("setpoint")
        for name, number in value.items():
            setattr(self, name, number)
        self.counters.setpoints += 1
        self.external = True
        self._rewrite_holds()

    def _rewrite_holds(self) -> None:
        """The setpoints into the active hold leg (in place) and the hold waiting after a running plan."""
        simulation = self.simulation
        active = simulation.leg
        for slot in (active, self.plan.hold if self.plan is not None else None):
            if slot is not None and slot in self._holds and slot >= active and not simulation.done:
                simulation.write_leg(slot, self._hold_leg(simulation.leg_record(slot).name))

    def set_depth(self, depth) -> None:
        """Hold ``depth`` (m, in [0, the safety's max_depth or the vehicle's rated depth])."""
        self._setpoint(depth=self._checked("depth", depth, 0.0, self.max_depth, "m"))

    def set_heading(self, heading) -> None:
        """Hold ``heading`` (rad, 0 north, pi/2 east; any finite angle)."""
        self._setpoint(heading=math.remainder(self._checked("heading", heading, -math.inf, math.inf, "rad"),
                                              2.0 * math.pi))

    def set_speed(self, speed) -> None:
        """Hold surge ``speed`` (m/s, in [0, the vehicle's top speed])."""
        self._setpoint(speed=self._checked("speed", speed, 0.0, self.top_speed, "m/s"))

    # --- plans -----------------------------------------------------------------------------------------------
    def _legs_of(self, maneuver: Maneuver) -> list[Leg]:
        if maneuver.kind not in MANEUVERS:
            self._refuse("unknown maneuver", f"maneuver {maneuver.id!r}: {maneuver.kind!r} is not one of "
                                             f"{', '.join(MANEUVERS)}")
        where = f"maneuver {maneuver.id!r}"
        north = self._checked(f"{where} north", maneuver.north, -1e6, 1e6, "m")
        east = self._checked(f"{where} east", maneuver.east, -1e6, 1e6, "m")
        depth = self._checked(f"{where} depth", maneuver.depth, 0.0, self.max_depth, "m")
        speed = self._checked(f"{where} speed", maneuver.speed, 0.0, self.top_speed, "m/s")
        if speed == 0.0 and maneuver.kind != "follow_reference":
            self._refuse("out of range", f"{where} speed = 0 m/s: must be above 0 (up to {self.top_speed:g} m/s)")
        radius = self._checked(f"{where} radius", maneuver.radius, 0.1, 1e4, "m")
        duration = self._checked(f"{where} duration", maneuver.duration, 0.0, 1e7, "s")
        vertical = VerticalDepth(depth=depth)
        goto = HorizontalGoto(target=(north, east), u=max(speed, 1e-3), tolerance=radius)
        name = f"{self._plan_id} {maneuver.id}"
        if maneuver.kind == "goto":
            return [Leg(name=name, vertical=vertical, horizontal=goto, until=Until(arrived=True))]
        if maneuver.kind == "follow_reference":
            return [Leg(name=name, vertical=vertical, horizontal=goto)]
        hold = Leg(name=f"{name} hold", vertical=vertical, horizontal=goto,
                   until=Until(time=duration) if duration > 0.0 else Until())
        return [Leg(name=f"{name} approach", vertical=vertical, horizontal=goto, until=Until(arrived=True)), hold]

    def start_plan(self, plan_id: str, maneuvers: list[Maneuver]) -> None:
        """Fly ``maneuvers`` in order from the next tick, then hold the setpoints; PlanRefused (counted, nothing
        changed) for a plan that is empty, has a maneuver not of MANEUVERS or a value not finite or out of
        range, or does not fit in the slots left."""
        self._plan_id = plan_id
        self._going(f"plan {plan_id!r}")
        if not maneuvers:
            self._refuse("bad plan", f"plan {plan_id!r}: no maneuver")
        if any(m.kind == "follow_reference" for m in maneuvers[:-1]):
            self._refuse("bad plan", f"plan {plan_id!r}: a follow_reference maneuver must be the plan's last "
                                     f"(it ends only when a reference says so)")
        legs, owners = [], []
        for maneuver in maneuvers:
            for leg in self._legs_of(maneuver):
                legs.append(leg)
                owners.append(maneuver)
        first = self._first_free()
        if first + len(legs) + 1 > self.slots:
            self._refuse("no legs left", f"plan {plan_id!r}: its {len(legs)} legs and a hold do not fit in the "
                                         f"{self.slots - first} legs left of this run (a run has {self.slots})")
        self._holds = {slot for slot in self._holds if slot < first}  # the legs ahead are replaced
        for offset, leg in enumerate(legs):
            self.simulation.write_leg(first + offset, leg)
        hold = first + len(legs)
        self._write_hold(hold)
        if self.plan is not None and self.plan.outcome == "none":
            self.plan.outcome = "failure"  # replaced before its end
        self.plan = _Plan(plan_id, dict(zip(range(first, hold), owners)), first, hold)
        self._reference = hold - 1 if maneuvers[-1].kind == "follow_reference" else None
        self._written = hold + 1
        self.simulation.end_leg()
        self.counters.plans += 1

    def _first_free(self) -> int:
        return self.simulation.leg + 1

    def _write_hold(self, slot: int) -> None:
        self.simulation.write_leg(slot, self._hold_leg(f"hold {slot}"))
        self._holds.add(slot)

    def stop_plan(self) -> None:
        """End the running plan at the next tick (its outcome "failure", as a plan stopped before its end) and
        hold the setpoints; PlanRefused ("not running") when none runs."""
        self._going("stop")
        if self.plan_state() != "executing":
            self._refuse("not running", "stop: no plan is executing")
        slot = self._first_free()
        self._holds = {held for held in self._holds if held < slot}
        if slot >= self.slots:
            self._refuse("no legs left", "stop: no leg left in this run for the hold")
        self._write_hold(slot)
        self.plan.outcome = "failure"
        self.plan.hold = slot
        self._reference = None
        self._written = slot + 1
        self.simulation.end_leg()
        self.counters.stops += 1

    def reference(self, *, north=None, east=None, depth=None, speed=None, done: bool = False) -> None:
        """A new reference for a running follow_reference maneuver: the point (north, east; m), depth (m), speed
        (m/s), each None to keep; ``done`` ends the maneuver (the plan's hold follows). PlanRefused ("not
        running") when no follow_reference runs."""
        self._going("reference")
        slot = self._reference
        simulation = self.simulation
        if slot is None or simulation.leg > slot or self.plan_state() != "executing":
            self._refuse("not running", "reference: no follow_reference maneuver is executing")
        leg = simulation.leg_record(slot)
        goto = leg.horizontal
        north = goto.target[0] if north is None else self._checked("reference north", north, -1e6, 1e6, "m")
        east = goto.target[1] if east is None else self._checked("reference east", east, -1e6, 1e6, "m")
        depth = leg.vertical.depth if depth is None else self._checked("reference depth", depth, 0.0,
                                                                       self.max_depth, "m")
        speed = goto.u if speed is None else max(1e-3, self._checked("reference speed", speed, 0.0, self.top_speed,
                                                                     "m/s"))
        simulation.write_leg(slot, dataclasses.replace(leg, vertical=VerticalDepth(depth=depth),
                                                       horizontal=dataclasses.replace(goto, target=(north, east),
                                                                                      u=speed)))
        self.counters.references += 1
        if done:
            self._reference = None
            if simulation.leg == slot:
                simulation.end_leg()
            else:  # not begun yet (the leg before it ends at the next tick): it ends as it begins
                simulation.write_leg(slot, dataclasses.replace(simulation.leg_record(slot),
                                                               until=Until(time=simulation.control_period)))

    # --- what runs -------------------------------------------------------------------------------------------
    def plan_state(self) -> str:
        """"executing" while a plan's legs fly, else "ready" (after its end, its outcome in ``plan.outcome``)."""
        plan, leg = self.plan, self.simulation.leg
        if plan is None:
            return "ready"
        if plan.outcome == "none" and leg >= plan.hold:
            plan.outcome = "success"
        if plan.outcome == "none" and self.simulation.done:
            plan.outcome = "failure"
        return "executing" if plan.outcome == "none" else "ready"

    def maneuver(self) -> Maneuver | None:
        """The maneuver flying now (None between plans)."""
        if self.plan_state() != "executing":
            return None
        return self.plan.legs.get(self.simulation.leg)

    def written(self) -> LoadedMission:
        """The run's mission with the legs written so far (the slots never written left out)."""
        slotted = self.simulation.loaded
        count = max(self._written, self.simulation.leg + 1)
        return dataclasses.replace(slotted, mission=dataclasses.replace(slotted.mission,
                                                                        legs=slotted.mission.legs[:count]))

    def result(self):
        """The run as flown, its legs those written (the slots never written left out)."""
        simulation = self.simulation
        slotted = simulation.loaded
        simulation.loaded = self.written()
        try:
            return simulation.result()
        finally:
            simulation.loaded = slotted


__all__ = ["GOTO_RADIUS", "MANEUVERS", "Maneuver", "PlanRefused", "REFUSALS", "SLOTS", "VehicleCommander",
           "VehicleCounters"]
