"""Go to a point and hold it (section III.F, eq. 58-64).

- approach (eq. 58-59): head for the target at the leg's speed;
- proximity (eq. 60-64): with the position error in the body frame (e_xB, e_yB) = J^T (p - p_ref)
  and e_vf the current across the body (eq. 60, from the navigation state's current):
  u_ref = -K_px e_xB - K_ix int(e_xB), r_ref = -K_pv e_vf - K_py e_yB - K_iy int(e_yB).
  The current term dominates, so the nose turns into the current (psi ~ atan2(v_fy, v_fx) + pi).
Integrals are reset whenever the approach controller takes over, and bounded in their contribution.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..compiled import inline_kernel, kernel
from ..control.gains import (
    GOTO_APPROACH, GOTO_K_IX, GOTO_K_IY, GOTO_K_PSI, GOTO_K_PV, GOTO_K_PX, GOTO_K_PY, GOTO_MAX_HOLD_SPEED,
    GOTO_PROXIMITY, MAX_R_REF,
)
from ..control.leg_blocks import M_ARRIVED, M_PHASE, horizontal_fields, horizontal_memory
from ..control.mode import Mode
from ..control.velocity import clip
from ..layout import Layout
from ..validation import Positive, Real, Vector2
from ..validation import record as _record
from . import APPROACH
from .heading import heading_rate_reference
from .switching import bounded_integral, next_phase


@kernel
def goto_guidance(x, y, psi, xt, yt, speed, current_x, current_y, phase, integral_x, integral_y, dt, ctrl):
    """One tick of go-to-and-hold; returns (u_ref, r_ref, psi_ref, distance, phase, integral_x, integral_y)."""
    distance = np.hypot(xt - x, yt - y)
    new_phase = next_phase(phase, distance, ctrl[GOTO_PROXIMITY], ctrl[GOTO_APPROACH])
    if new_phase == APPROACH:
        psi_ref = np.arctan2(yt - y, xt - x)
        rate = heading_rate_reference(psi, psi_ref, ctrl[GOTO_K_PSI], ctrl)
        return speed, rate, psi_ref, distance, new_phase, 0.0, 0.0
    c, s = np.cos(psi), np.sin(psi)
    dx, dy = x - xt, y - yt
    error_x = c * dx + s * dy
    error_y = -s * dx + c * dy
    current_across = -s * current_x + c * current_y
    max_speed = ctrl[GOTO_MAX_HOLD_SPEED]
    integral_x = bounded_integral(integral_x, error_x, dt, ctrl[GOTO_K_IX], max_speed)
    integral_y = bounded_integral(integral_y, error_y, dt, ctrl[GOTO_K_IY], ctrl[MAX_R_REF])
    u_ref = clip(-ctrl[GOTO_K_PX] * error_x - ctrl[GOTO_K_IX] * integral_x, max_speed)
    r_ref = clip(-ctrl[GOTO_K_PV] * current_across - ctrl[GOTO_K_PY] * error_y - ctrl[GOTO_K_IY] * integral_y,
                 ctrl[MAX_R_REF])
    psi_ref = np.arctan2(current_y, current_x) + np.pi
    return u_ref, r_ref, psi_ref, distance, new_phase, integral_x, integral_y


#: Tolerance of a goto target when the mission gives none (m).
DEFAULT_TOLERANCE = 2.0


@_record
class HorizontalGoto:
    """Go to ``target`` (x, y; m) at surge speed u, then hold it; arrived within ``tolerance`` (m)."""

    mode: Literal["goto"] = "goto"
    target: Vector2
    u: Real
    tolerance: Positive = DEFAULT_TOLERANCE


FIELDS = Layout("goto leg", SPEED=1, TARGET_X=1, TARGET_Y=1, TOLERANCE=1)  # m/s, m
MEMORY = Layout("goto memory", INT_X=1, INT_Y=1)  # integrals of the body-frame position errors (m s)
globals().update(horizontal_fields(FIELDS))
globals().update(horizontal_memory(MEMORY))


@inline_kernel
def goto_references(nav, leg, memory, current, dt, ctrl, external):
    """(u_ref, r_ref, psi_ref, distance, phase) of a go-to leg; arrived within its tolerance."""
    u_ref, rate, psi_ref, distance, phase, integral_x, integral_y = goto_guidance(
        nav[0], nav[1], nav[5], leg[TARGET_X], leg[TARGET_Y], leg[SPEED], current[0], current[1], memory[M_PHASE],
        memory[INT_X], memory[INT_Y], dt, ctrl)
    memory[M_PHASE], memory[INT_X], memory[INT_Y] = phase, integral_x, integral_y
    if distance <= leg[TOLERANCE]:
        memory[M_ARRIVED] = 1.0
    return u_ref, rate, psi_ref, distance, phase


def distance_of(x, y, geometry: dict):
    """Distance of positions (x, y) from the target of ``geometry``."""
    return np.hypot(x - geometry["target"][0], y - geometry["target"][1])


def draw_target(axis, geometry: dict, color, line_color) -> None:
    """The target as a cross in the leg's colour inside its tolerance circle (dotted)."""
    from matplotlib.patches import Circle

    tx, ty = geometry["target"]
    tolerance = float(geometry.get("tolerance", DEFAULT_TOLERANCE))
    axis.plot([ty], [tx], marker="X", markersize=10, color=color, markeredgecolor=line_color,
              linestyle="none", zorder=4)
    axis.add_patch(Circle((ty, tx), tolerance, fill=False, linestyle=":", edgecolor=line_color, linewidth=1.2,
                          zorder=2.5))


MODE = Mode(name="goto", record=HorizontalGoto, fields=FIELDS, memory=MEMORY, kernel=goto_references, guided=True,
            ends=("arrived",), metrics=("hold",), gains_section="goto",
            pack=lambda part: {"SPEED": part.u, "TARGET_X": part.target[0], "TARGET_Y": part.target[1],
                               "TOLERANCE": part.tolerance},
            geometry=lambda part: {"target": tuple(part.target), "tolerance": part.tolerance},
            path_error=distance_of, draw=draw_target)
