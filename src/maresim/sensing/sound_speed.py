"""The speed of sound in the water: a profile c(z) and the time a straight ray takes through it.

A profile is an (n, 2) float array of [depth (m, down), speed (m/s)] rows at strictly increasing depths
(:func:`sound_profile` builds and checks it from a mission's value). Between two rows c(z) is linear, above the
first row and below the last it is held at that row's speed; one row is a constant speed.

Rays are straight: no refraction (Snell's law would bend a ray toward the slower water). Along a straight
segment from depth z_a to depth z_b the time is its length times the mean slowness over depth,

    T = L * (1 / (z_b - z_a)) * integral_{z_a}^{z_b} dz / c(z),

since the depth is linear in the distance along the segment; on a linear piece c = c_u + g (z - z_u) the
integral is exact: ln(c_v / c_u) / g (written log1p(g (z_v - z_u) / c_u) / g, accurate for small gradients),
and (z_v - z_u) / c_u where the gradient is zero.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..compiled import inline_kernel

#: Below this depth difference (m) a segment counts as horizontal: its slowness is that of its depth.
LEVEL_DEPTH = 1e-9


def _is_number(value) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def sound_profile(spec) -> np.ndarray:
    """The profile array of a mission's ``sound_speed``: a number (a constant speed, m/s) gives [[0.0, c]]; a
    sequence of [depth, speed] pairs (m, m/s) gives them as an (n, 2) float array.

    Raises ValueError naming the pair (1-based, of how many), its value and what is allowed, for: an empty
    list, a pair that is not two numbers, a depth or speed that is not finite, a speed <= 0, depths that do
    not strictly increase.
    """
    allowed_speed = "a sound speed must be a finite number > 0 (m/s)"
    if _is_number(spec):
        speed = float(spec)
        if not math.isfinite(speed) or speed <= 0.0:
            raise ValueError(f"sound speed {speed!r} m/s is not allowed: {allowed_speed}")
        return np.array([[0.0, speed]])
    if isinstance(spec, (str, bytes)) or not isinstance(spec, (Sequence, np.ndarray)):
        raise ValueError(f"sound speed {spec!r} is not allowed: give a speed (m/s) or a list of [depth, speed] "
                         f"pairs (m, m/s) at strictly increasing depths")
    pairs = list(spec)
    if not pairs:
        raise ValueError("the sound speed profile is empty: give at least one [depth, speed] pair (m, m/s)")
    rows = []
    for index, pair in enumerate(pairs):
        where = f"pair {index + 1} of {len(pairs)}"
        shown = list(pair) if isinstance(pair, (Sequence, np.ndarray)) and not isinstance(pair, (str, bytes)) \
            else pair
        if not isinstance(shown, list) or len(shown) != 2 or not all(map(_is_number, shown)):
            raise ValueError(f"sound speed profile {where}, {shown!r}: a pair is two numbers, [depth (m), "
                             f"speed (m/s)]")
        depth, speed = float(shown[0]), float(shown[1])
        if not math.isfinite(depth):
            raise ValueError(f"sound speed profile {where}, {shown!r}: depth {depth!r} m is not allowed: a depth "
                             f"must be finite")
        if not math.isfinite(speed) or speed <= 0.0:
            raise ValueError(f"sound speed profile {where}, {shown!r}: speed {speed!r} m/s is not allowed: "
                             f"{allowed_speed}")
        if rows and depth <= rows[-1][0]:
            raise ValueError(f"sound speed profile {where}, {shown!r}: depth {depth!r} m is not below the "
                             f"previous pair's {rows[-1][0]!r} m: depths must strictly increase")
        rows.append((depth, speed))
    return np.array(rows, dtype=float)


@inline_kernel
def sound_speed_at(profile, z):
    """c(z) (m/s) of ``profile`` at depth ``z`` (m): linear between rows, held beyond the first and last."""
    last = profile.shape[0] - 1
    if z <= profile[0, 0]:
        return profile[0, 1]
    if z >= profile[last, 0]:
        return profile[last, 1]
    row = 0
    while profile[row + 1, 0] < z:
        row += 1
    z_u, c_u = profile[row, 0], profile[row, 1]
    gradient = (profile[row + 1, 1] - c_u) / (profile[row + 1, 0] - z_u)
    return c_u + gradient * (z - z_u)


@inline_kernel
def _slowness_integral(profile, low, high):
    """The integral of 1 / c(z) dz (s) from depth ``low`` to ``high`` >= low, exact on each piece."""
    last = profile.shape[0] - 1
    total = 0.0
    first_depth, last_depth = profile[0, 0], profile[last, 0]
    if low < first_depth:  # above the first row: its speed held
        total += (min(high, first_depth) - low) / profile[0, 1]
    if high > last_depth:  # below the last row: its speed held
        total += (high - max(low, last_depth)) / profile[last, 1]
    for row in range(last):
        z_u, z_v = profile[row, 0], profile[row + 1, 0]
        u, v = max(low, z_u), min(high, z_v)
        if v <= u:
            continue
        gradient = (profile[row + 1, 1] - profile[row, 1]) / (z_v - z_u)
        c_u = profile[row, 1] + gradient * (u - z_u)
        if gradient == 0.0:
            total += (v - u) / c_u
        else:
            total += np.log1p(gradient * (v - u) / c_u) / gradient
    return total


@inline_kernel
def mean_slowness(profile, z_a, z_b):
    """The mean of 1 / c(z) (s/m) over the depths between ``z_a`` and ``z_b`` (either order), exact for the
    piecewise-linear profile (the module's docstring); 1 / c(z_a) when |z_b - z_a| < LEVEL_DEPTH. A straight
    ray (no refraction) between two points at these depths takes their distance times this."""
    if profile.shape[0] == 1:
        return 1.0 / profile[0, 1]
    low, high = min(z_a, z_b), max(z_a, z_b)
    if high - low < LEVEL_DEPTH:
        return 1.0 / sound_speed_at(profile, z_a)
    return _slowness_integral(profile, low, high) / (high - low)


@inline_kernel
def travel_time(a, b, profile):
    """The one-way time (s) of sound from the point ``a`` to the point ``b`` (3-vectors, NED, m) along the
    straight segment between them (no refraction), through ``profile``."""
    dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    return np.sqrt(dx * dx + dy * dy + dz * dz) * mean_slowness(profile, a[2], b[2])
