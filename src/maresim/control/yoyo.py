"""Vertical mode ``yoyo``: climb and dive between ``depth_min`` and ``depth_max`` at the pitch magnitude
``pitch_deg``, an addition to the paper's vertical modes of section III.C.

The pitch reference is -pitch while diving and +pitch while climbing (theta positive nose up), held by the
pitch PI of eq. (35), (37) with the heave left free, as the ``pitch`` mode does: the vehicle moves along
its body axis, about u sin(pitch) vertically. Switching at the bounds: the pitch reverses at the pitch
loop's rate limit q_max (gains ``pitch_pi.max_q_ref``), during which the vehicle still moves towards the
bound by u (1 - cos(pitch)) / q_max (the integral of u sin(theta) while theta runs to 0 at q_max); the
mode switches when the bound is that close, so that the reversal ends at the bound. The first direction
is towards the farther bound (diving from at or above the middle, climbing from below it).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from ..compiled import inline_kernel
from ..layout import Layout, publish
from ..validation import Range, Real
from ..validation import record as _record
from .gains import PT_MAX_Q
from .leg_blocks import M_VERTICAL_DIRECTION, vertical_fields
from .mode import Mode
from .vertical_position import pitch_only_thrust

#: Plausible pitch magnitudes of a yo-yo (docs/limits.md).
YOYO_PITCH = Range(0.0, 60.0, "deg", "a steeper yo-yo leaves the pitch loop no margin to the 89 deg limit and "
                   "hardly moves forward", low_open=True)


@_record
class VerticalYoyo:
    """Climb and dive between ``depth_min`` and ``depth_max`` (m) at the pitch magnitude ``pitch_deg``."""

    mode: Literal["yoyo"] = "yoyo"
    depth_min: Real
    depth_max: Real
    pitch_deg: Real


FIELDS = Layout("yoyo leg", PITCH=1, DEPTH_MIN=1, DEPTH_MAX=1)  # rad (the magnitude), m, m
publish(globals(), vertical_fields(FIELDS))


@inline_kernel
def reversal_depth(speed, pitch, max_rate):
    """u (1 - cos(pitch)) / q_max: the depth travelled while the pitch runs from ``pitch`` to 0 at q_max."""
    return abs(speed) * (1.0 - np.cos(pitch)) / max_rate


@inline_kernel
def yoyo_thrust(nav, leg, memory, dt, vehicle, ctrl, cphi, sphi, cth, sth, work, out, external):
    z, shallow, deep = nav[2], leg[DEPTH_MIN], leg[DEPTH_MAX]
    direction = memory[M_VERTICAL_DIRECTION]
    if direction == 0.0:
        direction = 1.0 if z <= 0.5 * (shallow + deep) else -1.0
    margin = reversal_depth(nav[6], leg[PITCH], ctrl[PT_MAX_Q])
    if direction > 0.0 and z >= deep - margin:
        direction = -1.0
    elif direction < 0.0 and z <= shallow + margin:
        direction = 1.0
    memory[M_VERTICAL_DIRECTION] = direction
    return pitch_only_thrust(-direction * leg[PITCH], nav, memory, dt, ctrl)


def problems(key: str, part, vehicle, gains) -> list[str]:
    """A pitch magnitude within YOYO_PITCH, depth_min < depth_max, both within the rated depth."""
    found = [YOYO_PITCH.problem(f"{key}.pitch_deg", part.pitch_deg)]
    if part.depth_min >= part.depth_max:
        found.append(f"{key}.depth_max = {part.depth_max!r}: must be deeper than depth_min = {part.depth_min!r} m")
    if vehicle is not None:
        rated = vehicle.limits.rated_depth
        for name in ("depth_min", "depth_max"):
            value = getattr(part, name)
            if not 0.0 <= value <= rated:
                found.append(f"{key}.{name} = {value!r}: must be in [0, {rated:g}] m (from the surface to the rated "
                             f"depth of {vehicle.name})")
    return [problem for problem in found if problem]


MODE = Mode(name="yoyo", record=VerticalYoyo, fields=FIELDS, kernel=yoyo_thrust, metrics=("pitch",),
            gains_section="pitch_pi", problems=problems,
            pack=lambda part: {"PITCH": math.radians(part.pitch_deg), "DEPTH_MIN": part.depth_min,
                               "DEPTH_MAX": part.depth_max})
