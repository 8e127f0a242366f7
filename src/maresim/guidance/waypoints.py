"""Horizontal mode ``waypoints``: a path through points, segment by segment, with one of three laws.

The path is the segments p0 -> p1 -> ... -> p(n-1) (x north, y east; m); on each the cross-track error
e_d and the along-track distance are those of line.py (positive to the right of the segment).

Laws (``law``):
- ``paper``: the line law of eq. (39)-(50) on each segment, with its approach/proximity switching
  (line.py's ``line_guidance``; its integral restarts at every segment, as a new line leg's would);
- ``los``: lookahead line of sight, psi_d = psi_l - atan(e_d / Delta) (Fossen, Handbook of Marine Craft
  Hydrodynamics and Motion Control, 2011, eq. 10.73), Delta = gains ``los.lookahead``;
- ``ilos``: integral line of sight (Borhaug, Pavlov and Pettersen, CDC 2008; Lekkas and Fossen, 2014),
  psi_d = psi_l - atan((e_d + kappa y_int) / Delta) with d(y_int)/dt = Delta e_d / (Delta^2 + (e_d + kappa
  y_int)^2), gains ``ilos.lookahead`` and ``ilos.kappa``. At a switch the integral is carried to the next
  segment through the current it stands for: y_int holds the crab angle beta = atan(kappa y_int / Delta),
  i.e. a current c.n = u sin(beta) across the segment (n its right normal); that component replaces the
  same component of an earth-frame estimate c_hat (two slots of the leg memory), and the next segment's
  y_int starts from c_hat.n_next. Nothing but the vehicle's own integral goes into c_hat.
The heading loop of los and ilos is the heading mode's (gains ``heading``).

Switching rule (wheel-over point): the turn at point p(i+1), of course change dchi, is flown on a circle of
radius R = u / heading.max_r_ref (the fastest turn the guidance may ask for at speed u), which leaves
the segment R tan(|dchi| / 2) before the point; the leg switches to the next segment once the along-track
distance passes length - R tan(|dchi| / 2). On the last segment there is no turn and the leg has arrived
once past the end's normal, as a line leg.

Joining the path (``join``): with ``"first_point"`` (the default, the usual rule of waypoint guidance) a leg
that starts more than R from p0 first flies, with its law, the line from where it started to p0, until it
is past p0's normal on that line, then switches to the segment p0 -> p1 (the switch of the integral as at
any point); a start within R of p0 (a point inside the turning radius cannot be flown to without a loop)
joins p0 -> p1 at once. With ``"first_segment"`` it joins p0 -> p1 at once wherever it starts (the line law
of that segment brings it onto the segment at the nearest point, skipping p0). The loader refuses a turn that does not fit (the wheel-over
distances of both ends of a segment longer than the segment, or a turn sharper than MAX_TURN_DEG).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from ..compiled import inline_kernel
from ..control.gains import Gain, PathGain
from ..control.leg_blocks import HorizontalFields, HorizontalMemory, LegRow, Memory
from ..control.mode import Mode
from ..control.plan_geometry import PlanGeometry, Point, Polyline
from ..layout import Layout
from ..model.state import State
from ..validation import COORDINATE, LINE_LENGTH, Real, Vector2
from ..validation import record as _record
from .heading import heading_rate_reference
from .line import line_errors, line_guidance
from .path_distance import PathDistance
from .los import los_heading
from .switching import next_phase

#: The laws a waypoints or rows leg may fly; the leg table stores the position in this tuple.
LAWS = ("paper", "los", "ilos")
PAPER, LOS, ILOS = range(3)
#: The most points a leg may have. The points are not in the leg's row but in the mission's leg data table
#: (maresim.control.leg_blocks), so the compiled loop sets no bound; this one bounds the work done in Python
#: per point (the loader's checks, the summary's figures per segment, the plan view; docs/missions.md).
MAX_POINTS = 100_000
#: The sharpest turn at a point (deg): at 180 deg the wheel-over distance R tan(dchi / 2) is infinite.
MAX_TURN_DEG = 150.0
#: How a leg joins its path (docs/missions.md); the leg table stores the position in this tuple.
JOINS = ("first_point", "first_segment")
FIRST_POINT, FIRST_SEGMENT = range(2)
#: The stages of a leg in its memory (STAGE): its first tick not yet flown, flying to p0, on the path.
STARTING, TO_FIRST_POINT, ON_PATH = 0.0, 1.0, 2.0
#: ILOS: the largest |c.n| / u a carried integral may stand for (a current near u leaves no crab angle).
MAX_CURRENT_RATIO = 0.9
Law = Literal[LAWS]
Join = Literal[JOINS]


@_record
class HorizontalWaypoints:
    """Fly the path through ``points`` (x north, y east; m) at surge speed u (m/s) with ``law``."""

    mode: Literal["waypoints"] = "waypoints"
    points: tuple[Vector2, ...]
    u: Real
    law: Law = "paper"
    join: Join = "first_point"


#: The leg's row: its speed and codes; its points are its part of the leg data table, (x, y) m each.
class WaypointsLeg(HorizontalFields):
    """The waypoints leg's fields (m/s, codes)."""

    SPEED = 1
    LAW = 1
    JOIN = 1


FIELDS = Layout.of("waypoints leg", WaypointsLeg)
#: FROM_X, FROM_Y: where the leg started (m), the start of its line to p0; STAGE: one of STARTING ... ON_PATH.
class WaypointsMemory(HorizontalMemory):
    """The waypoints memory's fields."""

    SEGMENT = 1
    INT_PATH = 1
    CURRENT_N = 1
    CURRENT_E = 1
    FROM_X = 1
    FROM_Y = 1
    STAGE = 1


MEMORY = Layout.of("waypoints memory", WaypointsMemory)


@inline_kernel
def _point(leg, leg_data, index):
    """Point ``index`` of the leg's path: its part of the leg data table is x0, y0, x1, y1, ..."""
    address = int(leg[LegRow.DATA_ADDRESS]) + 2 * index
    return leg_data[address], leg_data[address + 1]


@inline_kernel
def _crab_current(y_int, speed, ctrl):
    """The current across a segment (m/s, to its right) that an ILOS integral y_int stands for."""
    ratio = ctrl[Gain.ILOS_KAPPA] * y_int / ctrl[Gain.ILOS_LOOKAHEAD]
    return speed * ratio / np.sqrt(1.0 + ratio * ratio)


@inline_kernel
def _integral_for(current, speed, ctrl):
    """The ILOS integral that holds the crab angle against ``current`` across a segment (inverse of the above)."""
    ratio = min(max(current / speed, -MAX_CURRENT_RATIO), MAX_CURRENT_RATIO)
    return ctrl[Gain.ILOS_LOOKAHEAD] / ctrl[Gain.ILOS_KAPPA] * ratio / np.sqrt(1.0 - ratio * ratio)


@inline_kernel
def _switch(memory, segment, psi_old, psi_new, speed, law, ctrl):
    """Move to ``segment``: the integral restarts (paper) or is carried through the current estimate (ilos)."""
    memory[WaypointsMemory.SEGMENT] = segment
    if law != ILOS:
        memory[WaypointsMemory.INT_PATH] = 0.0
        return
    n_old, e_old = -np.sin(psi_old), np.cos(psi_old)
    across = _crab_current(memory[WaypointsMemory.INT_PATH], speed, ctrl) - (
        memory[WaypointsMemory.CURRENT_N] * n_old + memory[WaypointsMemory.CURRENT_E] * e_old)
    memory[WaypointsMemory.CURRENT_N] += across * n_old
    memory[WaypointsMemory.CURRENT_E] += across * e_old
    memory[WaypointsMemory.INT_PATH] = _integral_for(
        -memory[WaypointsMemory.CURRENT_N] * np.sin(psi_new) + memory[WaypointsMemory.CURRENT_E] * np.cos(psi_new),
        speed, ctrl)


@inline_kernel
def waypoints_references(nav, leg, leg_data, memory, current, dt, ctrl, external):
    """(u_ref, r_ref, psi_ref, e_d, phase) of a waypoints (or rows) leg."""
    speed, law, last = leg[WaypointsLeg.SPEED], int(leg[WaypointsLeg.LAW]), int(leg[LegRow.DATA_SIZE]) // 2 - 1
    if memory[WaypointsMemory.STAGE] == STARTING:
        px, py = _point(leg, leg_data, 0)
        far = np.hypot(nav[State.X] - px, nav[State.Y] - py) > speed / ctrl[Gain.MAX_R_REF]
        to_first = int(leg[WaypointsLeg.JOIN]) == FIRST_POINT and far
        memory[WaypointsMemory.STAGE] = TO_FIRST_POINT if to_first else ON_PATH
        memory[WaypointsMemory.FROM_X], memory[WaypointsMemory.FROM_Y] = nav[State.X], nav[State.Y]
    segment = int(memory[WaypointsMemory.SEGMENT])
    x1, y1 = _point(leg, leg_data, segment)
    x2, y2 = _point(leg, leg_data, segment + 1)
    if memory[WaypointsMemory.STAGE] == TO_FIRST_POINT:
        cross, along, length, psi_line = line_errors(nav[State.X], nav[State.Y], memory[WaypointsMemory.FROM_X],
                                                     memory[WaypointsMemory.FROM_Y], x1, y1)
        if along < length:  # fly the line from the start to p0
            x1, y1, x2, y2 = memory[WaypointsMemory.FROM_X], memory[WaypointsMemory.FROM_Y], x1, y1
        else:  # past p0's normal: onto p0 -> p1
            memory[WaypointsMemory.STAGE] = ON_PATH
            _switch(memory, 0, psi_line, np.arctan2(y2 - y1, x2 - x1), speed, law, ctrl)
            cross, along, length, psi_line = line_errors(nav[State.X], nav[State.Y], x1, y1, x2, y2)
    else:
        cross, along, length, psi_line = line_errors(nav[State.X], nav[State.Y], x1, y1, x2, y2)
    if memory[WaypointsMemory.STAGE] != ON_PATH:
        pass
    elif segment + 1 < last:
        x3, y3 = _point(leg, leg_data, segment + 2)
        ax, ay, bx, by = x2 - x1, y2 - y1, x3 - x2, y3 - y2
        # the wheel-over distance R tan(|dchi| / 2), with tan(|dchi| / 2) = |a x b| / (|a| |b| + a.b) of the
        # segments a and b (no trigonometry each tick; the loader keeps |dchi| <= MAX_TURN_DEG)
        half_turn = abs(ax * by - ay * bx) / (length * np.hypot(bx, by) + ax * bx + ay * by)
        if along >= length - speed / ctrl[Gain.MAX_R_REF] * half_turn:
            _switch(memory, segment + 1, psi_line, np.arctan2(by, bx), speed, law, ctrl)
            x1, y1, x2, y2 = x2, y2, x3, y3
            cross, along, length, psi_line = line_errors(nav[State.X], nav[State.Y], x1, y1, x2, y2)
    elif along >= length:
        memory[Memory.ARRIVED] = 1.0
    if law == PAPER:
        rate, psi_ref, cross, along, length, phase, integral = line_guidance(
            nav[State.X], nav[State.Y], nav[State.PSI], x1, y1, x2, y2, speed, memory[Memory.PHASE],
            memory[WaypointsMemory.INT_PATH], dt,
            ctrl)
        memory[WaypointsMemory.INT_PATH] = integral
    else:
        if law == ILOS:
            offset = cross + ctrl[Gain.ILOS_KAPPA] * memory[WaypointsMemory.INT_PATH]
            lookahead = ctrl[Gain.ILOS_LOOKAHEAD]
            memory[WaypointsMemory.INT_PATH] += dt * lookahead * cross / (lookahead * lookahead + offset * offset)
        else:
            offset, lookahead = cross, ctrl[Gain.LOS_LOOKAHEAD]
        psi_ref = los_heading(psi_line, offset, lookahead)
        rate = heading_rate_reference(nav[State.PSI], psi_ref, ctrl[Gain.HEADING_K_PSI], ctrl)
        phase = next_phase(memory[Memory.PHASE], cross, ctrl[Gain.LINE + PathGain.PROXIMITY],
                           ctrl[Gain.LINE + PathGain.APPROACH])
    memory[Memory.PHASE] = phase
    return speed, rate, psi_ref, cross, phase


def pack_path(speed: float, law: str, join: str) -> dict:
    """The leg-table fields of a path (its points are its leg data: path_data)."""
    return {"SPEED": speed, "LAW": LAWS.index(law), "JOIN": JOINS.index(join)}


def path_data(points) -> np.ndarray:
    """A path's part of the leg data table: x0, y0, x1, y1, ... (m; the loader keeps it within MAX_POINTS)."""
    return np.asarray(points, dtype=float).reshape(-1)


def path_error_of(x, y, geometry: dict):
    """The signed distance of positions (x, y) to the nearest segment of the path (positive to its right; the
    first segment among equally near ones), searched in a tree of the segments (maresim.guidance.path_distance)."""
    return PathDistance(geometry["points"]).signed(x, y)


def plan_of_path(geometry: dict) -> PlanGeometry:
    """The path through its points, its first point marked as its start and the others as waypoints
    (Mode.plan)."""
    points = geometry["points"]
    return PlanGeometry(polylines=[Polyline(points=points)],
                        points=[Point(at=point, kind="waypoint" if i else "start") for i, point in enumerate(points)])


def path_problems(key: str, points, speed: float, gains) -> list[str]:
    """The rules of a path: 2 to MAX_POINTS points, within the mission's coordinates, segments of at least
    LINE_LENGTH, and each turn within the vehicle's turning ability (its wheel-over distances fit)."""
    points = [tuple(point) for point in points]
    if not 2 <= len(points) <= MAX_POINTS:
        return [f"{key}: {len(points):,} points; a path has 2 to {MAX_POINTS:,} "
                f"(maresim.guidance.waypoints.MAX_POINTS, docs/missions.md)"]
    problems = [COORDINATE.problem(f"{key}[{i}][{j}]", value) for i, point in enumerate(points)
                for j, value in enumerate(point)]
    problems = [problem for problem in problems if problem]
    lengths = [math.dist(a, b) for a, b in zip(points[:-1], points[1:])]
    short = [i for i, length in enumerate(lengths) if length < LINE_LENGTH]
    for i in short:
        problems.append(f"{key}[{i + 1}] = {list(points[i + 1])}: must be at least {LINE_LENGTH:g} m from "
                        f"{key}[{i}] = {list(points[i])} (this segment is {lengths[i]:g} m long)")
    if problems or gains is None or not 0.0 < speed:
        return problems
    radius = speed / gains.heading.max_r_ref
    headings = [math.atan2(b[1] - a[1], b[0] - a[0]) for a, b in zip(points[:-1], points[1:])]
    turns = [abs(math.remainder(b - a, 2.0 * math.pi)) for a, b in zip(headings[:-1], headings[1:])]
    wheel_over = [0.0] + [radius * math.tan(0.5 * turn) for turn in turns] + [0.0]  # at each point
    for i, turn in enumerate(turns, start=1):
        if math.degrees(turn) > MAX_TURN_DEG:
            problems.append(f"{key}[{i}] = {list(points[i])}: the path turns {math.degrees(turn):.1f} deg there; "
                            f"at most {MAX_TURN_DEG:g} deg")
            return problems
    for i, length in enumerate(lengths):
        needed = wheel_over[i] + wheel_over[i + 1]
        if needed > length:
            problems.append(
                f"{key}[{i + 1}] = {list(points[i + 1])}: the segment from {key}[{i}] is {length:.3g} m long; its "
                f"turns need {needed:.3g} m (wheel-over distances R tan(turn / 2), R = u / heading.max_r_ref = "
                f"{radius:.3g} m at u = {speed:g} m/s): beyond the vehicle's turning ability")
    return problems


MODE = Mode(name="waypoints", record=HorizontalWaypoints, fields=FIELDS, memory=MEMORY, kernel=waypoints_references,
            guided=True, ends=("arrived",), metrics=("path", "segments"), gains_section="ilos",
            pack=lambda part: pack_path(part.u, part.law, part.join), data=lambda part: path_data(part.points),
            geometry=lambda part: {"points": [list(point) for point in part.points], "law": part.law,
                                   "join": part.join},
            path_error=path_error_of, plan=plan_of_path,
            problems=lambda key, part, vehicle, gains: path_problems(f"{key}.points", part.points, part.u, gains))
