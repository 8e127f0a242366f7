"""Circle following (section III.E, eq. 51-57), with the paper's law and an improved one.

Radial error d - r_c, with d the distance to the centre; e_d of eq. (56) is it signed by the
direction (ccw +1, cw -1). The bearing to the centre is atan2(y_c - y, x_c - x) (docs/conventions.md).
- approach (eq. 52-54): head for the centre from outside, away from it from inside;
- proximity (eq. 55-57): the course bearing +- pi/2 (ccw: +, as seen on a north-up map) with the
  law of eq. (57), gains scaled by eq. (50);
- ``law = feedforward`` adds what eq. (57) lacks: the turn rate -direction V_g / r_c of the circle,
  and a heading corrected for the current across the course (crab angle asin(c_cross / u)).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..compiled import inline_kernel, kernel
from ..control.gains import Gain, PathGain
from ..control.leg_blocks import HorizontalFields, HorizontalMemory, Memory
from ..control.mode import Mode
from ..control.plan_geometry import Circle as PlanCircle
from ..control.plan_geometry import PlanGeometry, Point
from ..control.velocity import clip
from ..layout import Layout
from ..model.kinematics import wrap_angle
from ..model.state import State
from ..validation import RADIUS as RADIUS_RANGE  # CircleLeg.RADIUS is its slot
from ..validation import Positive, Real, Vector2
from ..validation import record as _record
from . import APPROACH, PROXIMITY
from .heading import heading_rate_reference
from .line import path_following_rate
from .switching import next_phase

#: The circle laws a leg may name (``law``); a leg table stores the position in this tuple.
CIRCLE_LAWS = ("paper", "feedforward")
FEEDFORWARD_LAW = CIRCLE_LAWS.index("feedforward")
#: Largest crab angle the improved law asks for (sin of it), for currents close to the speed.
MAX_CRAB_SINE = 0.9


@kernel
def circle_guidance(x, y, psi, xc, yc, radius, direction, speed, law, current_x, current_y, phase, integral, dt,
                    ctrl):
    """One tick of circle following; returns (r_ref, psi_ref, radial error d - r_c, phase, integral)."""
    radial = np.hypot(xc - x, yc - y) - radius
    bearing = np.arctan2(yc - y, xc - x)
    new_phase = next_phase(phase, radial, ctrl[Gain.CIRCLE + PathGain.PROXIMITY], ctrl[Gain.CIRCLE + PathGain.APPROACH])
    ratio = speed / ctrl[Gain.CIRCLE + PathGain.SPEED]
    if new_phase == APPROACH:
        psi_ref = bearing if radial > 0.0 else bearing + np.pi
        rate = heading_rate_reference(psi, psi_ref, ratio * ctrl[Gain.CIRCLE + PathGain.K_PSI], ctrl)
        return rate, psi_ref, radial, new_phase, 0.0
    course = bearing + direction * 0.5 * np.pi
    psi_ref = course
    feedforward = 0.0
    if law == FEEDFORWARD_LAW:
        c, s = np.cos(course), np.sin(course)
        across = -current_x * s + current_y * c
        along = current_x * c + current_y * s
        crab_sine = clip(across / speed, MAX_CRAB_SINE)
        psi_ref = course - np.arcsin(crab_sine)
        ground_speed = max(speed * np.sqrt(1.0 - crab_sine * crab_sine) + along, 0.0)
        feedforward = -direction * ground_speed / radius
    rate, integral = path_following_rate(psi, psi_ref, direction * radial, speed, integral, dt, ctrl, Gain.CIRCLE)
    return clip(rate + feedforward, ctrl[Gain.MAX_R_REF]), psi_ref, radial, new_phase, integral


@_record
class HorizontalCircle:
    """Follow a circle (centre x, y and radius in m), counter-clockwise or clockwise seen from above."""

    mode: Literal["circle"] = "circle"
    center: Vector2
    radius: Positive
    direction: Literal["ccw", "cw"] = "ccw"
    u: Real
    law: Literal[CIRCLE_LAWS] = "paper"


#: The sign of each direction as the kernels read it (ccw is counter-clockwise on a north-up map).
CIRCLE_DIRECTIONS = {"ccw": 1.0, "cw": -1.0}
class CircleLeg(HorizontalFields):
    """The circle leg's fields (m/s, m, +-1, code)."""

    SPEED = 1
    CENTER_X = 1
    CENTER_Y = 1
    RADIUS = 1
    DIRECTION = 1
    LAW = 1


FIELDS = Layout.of("circle leg", CircleLeg)
#: The integral of e_d; whether proximity was reached (laps count from then); the last angle about the centre.
class CircleMemory(HorizontalMemory):
    """The circle memory's fields."""

    INT_PATH = 1
    PROXIMITY_REACHED = 1
    PREVIOUS_ANGLE = 1


MEMORY = Layout.of("circle memory", CircleMemory)


@inline_kernel
def circle_references(nav, leg, leg_data, memory, current, dt, ctrl, external):
    """(u_ref, r_ref, psi_ref, d - r_c, phase) of a circle leg, and the laps flown since proximity.

    Laps are the signed angle about the centre, so that the jumps of an estimate back and forth cancel
    instead of adding up; the NED angle atan2(y, x) grows clockwise on a north-up map, so a ccw circle
    (direction +1) turns it down."""
    direction = leg[CircleLeg.DIRECTION]
    rate, psi_ref, radial, phase, integral = circle_guidance(
        nav[State.X], nav[State.Y], nav[State.PSI], leg[CircleLeg.CENTER_X], leg[CircleLeg.CENTER_Y],
        leg[CircleLeg.RADIUS], direction,
        leg[CircleLeg.SPEED], int(leg[CircleLeg.LAW]), current[0], current[1], memory[Memory.PHASE],
        memory[CircleMemory.INT_PATH], dt, ctrl)
    memory[Memory.PHASE], memory[CircleMemory.INT_PATH] = phase, integral
    angle = np.arctan2(nav[State.Y] - leg[CircleLeg.CENTER_Y], nav[State.X] - leg[CircleLeg.CENTER_X])
    if memory[CircleMemory.PROXIMITY_REACHED] == 1.0:
        memory[Memory.LAPS] -= direction * wrap_angle(angle - memory[CircleMemory.PREVIOUS_ANGLE]) / (2.0 * np.pi)
        memory[CircleMemory.PREVIOUS_ANGLE] = angle
    elif phase == PROXIMITY:
        memory[CircleMemory.PROXIMITY_REACHED], memory[CircleMemory.PREVIOUS_ANGLE] = 1.0, angle
    return leg[CircleLeg.SPEED], rate, psi_ref, radial, phase


def radial_error_of(x, y, geometry: dict):
    """Distance of positions (x, y) from the centre of ``geometry``, minus its radius."""
    return np.hypot(x - geometry["center"][0], y - geometry["center"][1]) - geometry["radius"]


def plan_of_circle(geometry: dict) -> PlanGeometry:
    """The circle in its direction, and its centre (Mode.plan)."""
    return PlanGeometry(circles=[PlanCircle(center=geometry["center"], radius=geometry["radius"],
                                            direction=geometry.get("direction", "ccw"))],
                        points=[Point(at=geometry["center"], kind="center")])


MODE = Mode(name="circle", record=HorizontalCircle, fields=FIELDS, memory=MEMORY, kernel=circle_references,
            guided=True, ends=("laps",), metrics=("circle",), gains_section="circle", ranges={"radius": RADIUS_RANGE},
            pack=lambda part: {"SPEED": part.u, "CENTER_X": part.center[0], "CENTER_Y": part.center[1],
                               "RADIUS": part.radius, "DIRECTION": CIRCLE_DIRECTIONS[part.direction],
                               "LAW": CIRCLE_LAWS.index(part.law)},
            geometry=lambda part: {"center": tuple(part.center), "radius": part.radius, "direction": part.direction},
            path_error=radial_error_of, plan=plan_of_circle)
