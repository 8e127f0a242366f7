"""Go to a point and hold it (section III.F, eq. 58-64).

- approach (eq. 58-59): head for the target at the leg's speed;
- proximity (eq. 60-64): with the position error in the body frame (e_xB, e_yB) = J^T (p - p_ref)
  and e_vf the current across the body (eq. 60, from the navigation state's current):
  u_ref = -K_px e_xB - K_ix int(e_xB), r_ref = -K_pv e_vf - K_py e_yB - K_iy int(e_yB).
  The current term dominates, so the nose turns into the current (psi ~ atan2(v_fy, v_fx) + pi).
Integrals are reset whenever the approach controller takes over, and bounded in their contribution.

An addition to the paper (gains section ``goto_hold``): in weak currents the current term no longer
dominates (|K_pv e_vf| <= K_pv |v_f| falls below K_py |e_yB| once |e_yB| > K_pv |v_f| / K_py, 0.3 m at
0.03 m/s), the nose is not locked into the current, and the body-frame integrals of eq. (63)-(64) wind up
as the body turns: K_ix int(e_xB) to max_hold_speed and K_iy int(e_yB) to max_r_ref, so that the vehicle
circles the target at the turning radius max_hold_speed / max_r_ref (3.2 m on MARES) inside the approach
distance, where nothing resets them. So the proximity phase holds with one of two laws, chosen by the
current's speed with hysteresis (weak_current < strong_current; on entering proximity, by their midpoint):
- above strong_current, the paper's eq. (63)-(64), unchanged;
- below weak_current, a hold law that does not depend on the current's direction: the water velocity
  v_w = -K_p (p - p_ref) - v_f gives the ground velocity -K_p (p - p_ref); the body axis is turned onto
  v_w, nose or tail whichever is nearer (with 20 deg of hysteresis), by r_ref = -K_psi min(1, |v_w| /
  turn_speed) e_axis, and u_ref = (v_w . x_B) cos^2(e_axis) (turn first, then go). Its bearing converges when K_p < K_psi and K_p < 2 max_r_ref
  (the line of sight turns at most at K_p sin(e) cos(e)); it has no integral, so nothing winds up.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..compiled import inline_kernel, kernel
from ..control.gains import Gain
from ..control.leg_blocks import HorizontalFields, HorizontalMemory, Memory
from ..control.mode import Mode
from ..control.plan_geometry import Circle, PlanGeometry, Point
from ..control.velocity import clip
from ..layout import Layout
from ..model.kinematics import wrap_angle
from ..model.state import State
from ..validation import TOLERANCE as TOLERANCE_RANGE  # GotoLeg.TOLERANCE is its slot
from ..validation import Positive, Real, Vector2
from ..validation import record as _record
from . import APPROACH, PROXIMITY
from .heading import heading_rate_reference
from .switching import bounded_integral, next_phase


#: The hold laws as kept in the leg memory, coded as next_phase's phases so that its hysteresis switches them:
#: the weak-current law once the current is below weak_current, the paper's again once it exceeds strong_current.
HOLD_LAW, PAPER_LAW = PROXIMITY, APPROACH
#: The body axis the weak-current law holds with, as kept in the leg memory.
NOSE, TAIL = 0.0, 1.0
#: Hysteresis of the nose-or-tail choice (rad): the other end is taken once the axis error exceeds 90 + 20 deg.
AXIS_HYSTERESIS = np.radians(20.0)


@inline_kernel
def next_law(law, current_speed, entering, ctrl):
    """The hold law of the next tick: by the midpoint of (weak_current, strong_current) until the tick before was
    in proximity (``entering``), else with next_phase's hysteresis between them."""
    if entering:
        return HOLD_LAW if current_speed < 0.5 * (ctrl[Gain.GH_WEAK] + ctrl[Gain.GH_STRONG]) else PAPER_LAW
    return next_phase(law, current_speed, ctrl[Gain.GH_WEAK], ctrl[Gain.GH_STRONG])


@inline_kernel
def weak_current_hold(psi, dx, dy, current_x, current_y, axis, ctrl):
    """(u_ref, r_ref, psi_ref, axis) of the weak-current hold law, (dx, dy) = p - p_ref; ``axis`` NOSE or TAIL."""
    gain = ctrl[Gain.GH_K_P]
    want_x = -gain * dx - current_x  # the water velocity that gives the ground velocity -K_p (p - p_ref)
    want_y = -gain * dy - current_y
    bearing = np.arctan2(want_y, want_x)
    error = wrap_angle(psi - bearing - (np.pi if axis == TAIL else 0.0))
    if abs(error) > 0.5 * np.pi + AXIS_HYSTERESIS:
        axis = NOSE if axis == TAIL else TAIL
        error = wrap_angle(error - np.pi)
    scale = min(1.0, np.hypot(want_x, want_y) / ctrl[Gain.GH_TURN_SPEED])
    # surge along the axis, weighted by cos^2(e_axis): the vehicle turns first and then goes, so that the sway a
    # turn at speed brings (m_u u r / Y_v) cannot carry the target round with the body
    alignment = np.cos(error)
    u_ref = clip((np.cos(psi) * want_x + np.sin(psi) * want_y) * alignment * alignment, ctrl[Gain.GOTO_MAX_HOLD_SPEED])
    r_ref = clip(-ctrl[Gain.GH_K_PSI] * scale * error, ctrl[Gain.MAX_R_REF])
    return u_ref, r_ref, wrap_angle(psi - error), axis


@kernel
def goto_guidance(x, y, psi, xt, yt, speed, current_x, current_y, phase, integral_x, integral_y, law, axis, dt, ctrl):
    """One tick of go-to-and-hold; returns (u_ref, r_ref, psi_ref, distance, phase, integral_x, integral_y, law,
    axis)."""
    distance = np.hypot(xt - x, yt - y)
    new_phase = next_phase(phase, distance, ctrl[Gain.GOTO_PROXIMITY], ctrl[Gain.GOTO_APPROACH])
    law = next_law(law, np.hypot(current_x, current_y), phase != PROXIMITY, ctrl)
    if new_phase == APPROACH:
        psi_ref = np.arctan2(yt - y, xt - x)
        rate = heading_rate_reference(psi, psi_ref, ctrl[Gain.GOTO_K_PSI], ctrl)
        return speed, rate, psi_ref, distance, new_phase, 0.0, 0.0, law, NOSE
    dx, dy = x - xt, y - yt
    if law == HOLD_LAW:
        u_ref, r_ref, psi_ref, axis = weak_current_hold(psi, dx, dy, current_x, current_y, axis, ctrl)
        return u_ref, r_ref, psi_ref, distance, new_phase, 0.0, 0.0, law, axis
    c, s = np.cos(psi), np.sin(psi)
    error_x = c * dx + s * dy
    error_y = -s * dx + c * dy
    current_across = -s * current_x + c * current_y
    max_speed = ctrl[Gain.GOTO_MAX_HOLD_SPEED]
    integral_x = bounded_integral(integral_x, error_x, dt, ctrl[Gain.GOTO_K_IX], max_speed)
    integral_y = bounded_integral(integral_y, error_y, dt, ctrl[Gain.GOTO_K_IY], ctrl[Gain.MAX_R_REF])
    u_ref = clip(-ctrl[Gain.GOTO_K_PX] * error_x - ctrl[Gain.GOTO_K_IX] * integral_x, max_speed)
    r_ref = clip(-ctrl[Gain.GOTO_K_PV] * current_across - ctrl[Gain.GOTO_K_PY] * error_y
                 - ctrl[Gain.GOTO_K_IY] * integral_y, ctrl[Gain.MAX_R_REF])
    psi_ref = np.arctan2(current_y, current_x) + np.pi
    return u_ref, r_ref, psi_ref, distance, new_phase, integral_x, integral_y, law, axis


#: Tolerance of a goto target when the mission gives none (m).
DEFAULT_TOLERANCE = 2.0


@_record
class HorizontalGoto:
    """Go to ``target`` (x, y; m) at surge speed u, then hold it; arrived within ``tolerance`` (m)."""

    mode: Literal["goto"] = "goto"
    target: Vector2
    u: Real
    tolerance: Positive = DEFAULT_TOLERANCE


class GotoLeg(HorizontalFields):
    """The goto leg's fields (m/s, m)."""

    SPEED = 1
    TARGET_X = 1
    TARGET_Y = 1
    TOLERANCE = 1


FIELDS = Layout.of("goto leg", GotoLeg)
#: Integrals of the body-frame position errors (m s); the hold law (PAPER_LAW or HOLD_LAW) and the body axis
#: the weak-current law holds with (NOSE or TAIL).
class GotoMemory(HorizontalMemory):
    """The goto memory's fields."""

    INT_X = 1
    INT_Y = 1
    LAW = 1
    AXIS = 1


MEMORY = Layout.of("goto memory", GotoMemory)


@inline_kernel
def goto_references(nav, leg, leg_data, memory, current, dt, ctrl, external):
    """(u_ref, r_ref, psi_ref, distance, phase) of a go-to leg; arrived within its tolerance."""
    u_ref, rate, psi_ref, distance, phase, integral_x, integral_y, law, axis = goto_guidance(
        nav[State.X], nav[State.Y], nav[State.PSI], leg[GotoLeg.TARGET_X], leg[GotoLeg.TARGET_Y], leg[GotoLeg.SPEED],
        current[0],
        current[1], memory[Memory.PHASE], memory[GotoMemory.INT_X], memory[GotoMemory.INT_Y], memory[GotoMemory.LAW],
        memory[GotoMemory.AXIS], dt, ctrl)
    memory[Memory.PHASE], memory[GotoMemory.INT_X], memory[GotoMemory.INT_Y] = phase, integral_x, integral_y
    memory[GotoMemory.LAW], memory[GotoMemory.AXIS] = law, axis
    if distance <= leg[GotoLeg.TOLERANCE]:
        memory[Memory.ARRIVED] = 1.0
    return u_ref, rate, psi_ref, distance, phase


def distance_of(x, y, geometry: dict):
    """Distance of positions (x, y) from the target of ``geometry``."""
    return np.hypot(x - geometry["target"][0], y - geometry["target"][1])


def plan_of_target(geometry: dict) -> PlanGeometry:
    """The target, and the circle of its tolerance (Mode.plan)."""
    return PlanGeometry(circles=[Circle(center=geometry["target"],
                                        radius=geometry.get("tolerance", DEFAULT_TOLERANCE))],
                        points=[Point(at=geometry["target"], kind="target")])


MODE = Mode(name="goto", record=HorizontalGoto, fields=FIELDS, memory=MEMORY, kernel=goto_references, guided=True,
            ends=("arrived",), metrics=("hold",), gains_section="goto", ranges={"tolerance": TOLERANCE_RANGE},
            pack=lambda part: {"SPEED": part.u, "TARGET_X": part.target[0], "TARGET_Y": part.target[1],
                               "TOLERANCE": part.tolerance},
            geometry=lambda part: {"target": tuple(part.target), "tolerance": part.tolerance},
            path_error=distance_of, plan=plan_of_target)
