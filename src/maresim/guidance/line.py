"""Line following (section III.D, eq. 39-45) with the readings of docs/conventions.md.

e_d = -(x - x1) sin(psi_l) + (y - y1) cos(psi_l) is the signed cross-track distance (positive to the
right of the line, looking from point 1 to point 2); psi_l = atan2(y2 - y1, x2 - x1).
- approach (eq. 40-42): head for the line at right angles, psi_p = psi_l - sign(e_d) pi/2;
- proximity (eq. 44-45): r_ref = -K_psi e_psi - K_pd e_d - K_id int(e_d) dt, the integral active
  throughout proximity, reset on every switch to approach, and bounded in its contribution.
Gains are scaled with the speed by eq. (50): K_psi and K_pd by u / u_1, K_id by (u / u_1)^2.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..compiled import inline_kernel, kernel
from ..control.gains import Gain, PathGain
from ..control.leg_blocks import HorizontalFields, HorizontalMemory, Memory
from ..control.mode import Mode
from ..control.plan_geometry import PlanGeometry, Point, Polyline
from ..control.velocity import clip
from ..layout import Layout
from ..model.kinematics import wrap_angle
from ..model.state import State
from ..validation import Real, Vector2
from ..validation import record as _record
from . import APPROACH
from .heading import heading_rate_reference
from .switching import bounded_integral, next_phase


@kernel
def line_errors(x, y, x1, y1, x2, y2):
    """(e_d, along-track distance from point 1, line length, psi_l)."""
    psi_line = np.arctan2(y2 - y1, x2 - x1)
    c, s = np.cos(psi_line), np.sin(psi_line)
    dx, dy = x - x1, y - y1
    return -dx * s + dy * c, dx * c + dy * s, np.hypot(x2 - x1, y2 - y1), psi_line


@kernel
def path_following_rate(psi, psi_path, cross_track, speed, integral, dt, ctrl, block):
    """The proximity law of eq. (45)/(57) with eq. (50) scaling; returns (r_ref, new integral).

    ``block`` is the offset of the gains block (line or circle).
    """
    ratio = speed / ctrl[block + PathGain.SPEED]
    k_psi = ratio * ctrl[block + PathGain.K_PSI]
    k_pd = ratio * ctrl[block + PathGain.K_PD]
    k_id = ratio * ratio * ctrl[block + PathGain.K_ID]
    integral = bounded_integral(integral, cross_track, dt, k_id, ratio * ctrl[block + PathGain.MAX_INTEGRAL])
    rate = -k_psi * wrap_angle(psi - psi_path) - k_pd * cross_track - k_id * integral
    return clip(rate, ctrl[Gain.MAX_R_REF]), integral


@kernel
def line_guidance(x, y, psi, x1, y1, x2, y2, speed, phase, integral, dt, ctrl):
    """One tick of line following; returns (r_ref, psi_ref, e_d, along, length, phase, integral)."""
    cross_track, along, length, psi_line = line_errors(x, y, x1, y1, x2, y2)
    new_phase = next_phase(phase, cross_track, ctrl[Gain.LINE + PathGain.PROXIMITY],
                           ctrl[Gain.LINE + PathGain.APPROACH])
    ratio = speed / ctrl[Gain.LINE + PathGain.SPEED]
    if new_phase == APPROACH:
        integral = 0.0
        psi_ref = psi_line - np.sign(cross_track) * 0.5 * np.pi
        from_heading = heading_rate_reference(psi, psi_ref, ratio * ctrl[Gain.LINE + PathGain.K_PSI], ctrl)
        return from_heading, psi_ref, cross_track, along, length, new_phase, integral
    rate, integral = path_following_rate(psi, psi_line, cross_track, speed, integral, dt, ctrl, Gain.LINE)
    return rate, psi_line, cross_track, along, length, new_phase, integral


@_record
class HorizontalLine:
    """Follow the straight line from ``start`` to ``end`` (x north, y east; m) at surge speed u (m/s)."""

    mode: Literal["line"] = "line"
    start: Vector2
    end: Vector2
    u: Real


class LineLeg(HorizontalFields):
    """The line leg's fields (m/s, m)."""

    SPEED = 1
    START_X = 1
    START_Y = 1
    END_X = 1
    END_Y = 1


FIELDS = Layout.of("line leg", LineLeg)


class LineMemory(HorizontalMemory):
    """The line memory's fields (the integral of e_d (m s))."""

    INT_PATH = 1


MEMORY = Layout.of("line memory", LineMemory)


@inline_kernel
def line_references(nav, leg, leg_data, memory, current, dt, ctrl, external):
    """(u_ref, r_ref, psi_ref, e_d, phase) of a line leg; arrived once past the end's normal."""
    rate, psi_ref, cross, along, length, phase, integral = line_guidance(
        nav[State.X], nav[State.Y], nav[State.PSI], leg[LineLeg.START_X], leg[LineLeg.START_Y], leg[LineLeg.END_X],
        leg[LineLeg.END_Y],
        leg[LineLeg.SPEED], memory[Memory.PHASE], memory[LineMemory.INT_PATH], dt, ctrl)
    memory[Memory.PHASE], memory[LineMemory.INT_PATH] = phase, integral
    if along >= length:
        memory[Memory.ARRIVED] = 1.0
    return leg[LineLeg.SPEED], rate, psi_ref, cross, phase


def cross_track_of(x, y, geometry: dict):
    """The signed cross-track distance e_d of positions (x, y) from the line of ``geometry``."""
    (x1, y1), (x2, y2) = geometry["start"], geometry["end"]
    heading = np.arctan2(y2 - y1, x2 - x1)
    return -(x - x1) * np.sin(heading) + (y - y1) * np.cos(heading)


def plan_of_line(geometry: dict) -> PlanGeometry:
    """The line from its start to its end, its direction arrow halfway, its start marked (Mode.plan)."""
    return PlanGeometry(polylines=[Polyline(points=(geometry["start"], geometry["end"]), arrow=True)],
                        points=[Point(at=geometry["start"], kind="start")])


MODE = Mode(name="line", record=HorizontalLine, fields=FIELDS, memory=MEMORY, kernel=line_references, guided=True,
            ends=("arrived",), metrics=("path",), gains_section="line",
            pack=lambda part: {"SPEED": part.u, "START_X": part.start[0], "START_Y": part.start[1],
                               "END_X": part.end[0], "END_Y": part.end[1]},
            geometry=lambda part: {"start": tuple(part.start), "end": tuple(part.end)},
            path_error=cross_track_of, plan=plan_of_line)
