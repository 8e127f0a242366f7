"""Vertical mode ``yoyo``: climb and dive between ``depth_min`` and ``depth_max`` at the pitch magnitude
``pitch_deg``, an addition to the paper's vertical modes of section III.C.

The pitch reference is -pitch while diving and +pitch while climbing (theta positive nose up), held by the
pitch PI of eq. (35), (37) with the heave left free, as the ``pitch`` mode does: the vehicle moves along
its body axis, about u sin(pitch) vertically, plus the heave it has (a buoyant vehicle rises). Switching at
the bounds: the pitch reverses at the pitch loop's rate limit q_max (gains ``pitch_pi.max_q_ref``), during
which the vehicle still moves towards the bound; :func:`reversal_depth` predicts that depth from the
vehicle's present pitch, surge and heave and the lag of the pitch-rate loop, and the mode switches when
the bound is that close. What the prediction leaves out (the pitch PI's own lag, the heave changing over
the turn) carries the vehicle a little past the bound: the margin measured and asserted in tests/test_survey.py is
in docs/missions.md. The first direction is towards the farther bound (diving from at or above the middle,
climbing from below it).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from ..compiled import inline_kernel
from ..layout import Layout
from ..model.state import State
from ..validation import Range, Real
from ..validation import record as _record
from .gains import Gain
from .leg_blocks import Memory, VerticalFields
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


class YoyoLeg(VerticalFields):
    """The yo-yo leg's fields (rad: the magnitude, m, m)."""

    PITCH = 1
    DEPTH_MIN = 1
    DEPTH_MAX = 1


FIELDS = Layout.of("yoyo leg", YoyoLeg)


@inline_kernel
def reversal_depth(nav, pitch_now, direction, max_rate, k_e):
    """The depth the vehicle still travels towards the bound it heads for while its pitch reverses at q_max.

    Its vertical speed (through the water; NED kinematics of eq. 1) is -u sin(theta) + h, with h = v sin(phi)
    cos(theta) + w cos(phi) cos(theta) the heave the vehicle has (a buoyant one rises when w < 0), taken as
    constant over the turn. Towards the bound (direction +1 diving, -1 climbing, theta' = direction theta,
    h' = direction h), theta' runs up from its present value theta'_0 at q_max and the vertical motion stops at
    sin(theta'*) = h' / u; the depth travelled meanwhile is the integral of (-u sin(theta') + h') d(theta') / q_max:
    (u (cos(theta'*) - cos(theta'_0)) + h' (theta'* - theta'_0)) / q_max (u (1 - cos(pitch)) / q_max at h = 0).
    Before that, q reaches q_max with the time constant 1 / k_e of the vertical velocity loop (eq. 12-13: its
    error decays as exp(-k_e t)), a lag over which the vehicle goes on at its present vertical speed: that
    speed / k_e more."""
    u = abs(nav[State.U])
    cth = np.cos(nav[State.THETA])
    heave = direction * (nav[State.V] * np.sin(nav[State.PHI]) * cth + nav[State.W] * np.cos(nav[State.PHI]) * cth)
    start = direction * pitch_now
    lag = max(heave - u * np.sin(start), 0.0) / k_e
    stop = np.arcsin(min(max(heave / u, -1.0), 1.0)) if u > 0.0 else np.sign(heave) * 0.5 * np.pi
    if stop <= start:
        return lag
    return lag + (u * (np.cos(stop) - np.cos(start)) + heave * (stop - start)) / max_rate


@inline_kernel
def yoyo_thrust(nav, leg, memory, dt, vehicle, ctrl, cphi, sphi, cth, sth, work, out, external):
    z, shallow, deep = nav[State.Z], leg[YoyoLeg.DEPTH_MIN], leg[YoyoLeg.DEPTH_MAX]
    direction = memory[Memory.VERTICAL_DIRECTION]
    if direction == 0.0:
        direction = 1.0 if z <= 0.5 * (shallow + deep) else -1.0
    margin = reversal_depth(nav, nav[State.THETA], direction, ctrl[Gain.PT_MAX_Q], ctrl[Gain.VV_K_E])
    if direction > 0.0 and z >= deep - margin:
        direction = -1.0
    elif direction < 0.0 and z <= shallow + margin:
        direction = 1.0
    memory[Memory.VERTICAL_DIRECTION] = direction
    return pitch_only_thrust(-direction * leg[YoyoLeg.PITCH], nav, memory, dt, ctrl)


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
