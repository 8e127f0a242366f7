"""When an acoustic signal reaches a moving receiver, and the geometry of a USBL fix.

A sound leaves a fixed point (a beacon's transducer, or the vehicle's where it was at the emission) and spreads
at the speed of :mod:`maresim.sensing.sound_speed` along straight rays; the receiver moves, linearly over each
control tick. :func:`reception_time` finds, tick by tick, the instant the wavefront meets it: solved, not
approximated. An LBL range is two of these: the interrogation leaves the vehicle at t_e and reaches the beacon
at t_e + T (a fixed receiver: :func:`~maresim.sensing.sound_speed.travel_time`), the reply leaves it a
turnaround later (:func:`reply_leave_time`) and reaches the vehicle where it then is (:func:`reception_time`);
the vehicle turns the round trip into a range with the speed it assumes (:func:`two_way_range`).

NED coordinates (x north, y east, z down), metres, seconds.
"""

from __future__ import annotations

import numpy as np

from ..compiled import inline_kernel
from .sound_speed import mean_slowness, travel_time

#: The reception time's iteration on the slowness stops when the time changes by less than this (s)...
TIME_TOLERANCE = 1e-12
#: ...or after this many solves (through a profile the time settles in 2 or 3: the slowness changes with the
#: receiver's depth, which changes little within one tick).
MAX_SOLVES = 16


@inline_kernel
def _wavefront_root(slowness, wx, wy, wz, dx, dy, dz, tau0, dt):
    """The fraction s of the tick at which a wavefront of constant ``slowness`` (s/m), emitted tau0 s before the
    tick's start from the point at -w of the receiver's start, meets the receiver moving by d over dt s:

        slowness |w + s d| = tau0 + s dt,   squared:   A s^2 + 2 B s + C = 0,
        A = m^2 |d|^2 - dt^2,  B = m^2 w.d - tau0 dt,  C = (m |w| - tau0)(m |w| + tau0).

    A < 0 for a receiver slower than sound; the wavefront's root is the larger one (the other is where the
    receiver meets the cone of the past, tau <= 0), taken without cancellation: (-B - sqrt(D)) / A for B >= 0,
    C / (-B + sqrt(D)) otherwise (the same root by Vieta's product), with D = B^2 - A C."""
    m2 = slowness * slowness
    distance = np.sqrt(wx * wx + wy * wy + wz * wz)
    a = m2 * (dx * dx + dy * dy + dz * dz) - dt * dt
    b = m2 * (wx * dx + wy * dy + wz * dz) - tau0 * dt
    c = (slowness * distance - tau0) * (slowness * distance + tau0)
    root = np.sqrt(max(b * b - a * c, 0.0))
    if b >= 0.0:
        return (-b - root) / a
    return c / (root - b)


@inline_kernel
def reception_time(source, leave_time, profile, p0, t0, p1, t1):
    """The time in (t0, t1] at which a sound that left the fixed point ``source`` at ``leave_time`` reaches a
    receiver moving linearly from ``p0`` (at ``t0``) to ``p1`` (at ``t1`` > t0); NaN if it does not in that
    interval (it reaches p1 after t1, or had passed p0 by t0: it arrived in an earlier interval).

    The arrival is where tau(s) = t0 + s (t1 - t0) - leave_time equals the travel time from ``source`` to the
    receiver's point p(s) (:func:`~maresim.sensing.sound_speed.travel_time`: a straight ray through
    ``profile``). A receiver slower than sound makes tau - T increase with s, so the arrival is unique, and in
    the interval exactly when tau - T < 0 at p0 and >= 0 at p1. For a constant speed it is the root of a
    quadratic in s (:func:`_wavefront_root`); through a profile the slowness depends on the receiver's depth at
    the solution: the quadratic is solved with the mean slowness to the depth of the last estimate (first: the
    linear interpolation of tau - T between the ends) until the time changes by less than TIME_TOLERANCE, at
    most MAX_SOLVES times; at the fixed point tau = T exactly.
    """
    dt = t1 - t0
    wx, wy, wz = p0[0] - source[0], p0[1] - source[1], p0[2] - source[2]
    dx, dy, dz = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    tau0 = t0 - leave_time
    ahead_start = tau0 - travel_time(source, p0, profile)  # < 0: the wavefront has not reached p0 by t0
    ahead_end = t1 - leave_time - travel_time(source, p1, profile)
    if not (ahead_start < 0.0 <= ahead_end):
        return np.nan
    if profile.shape[0] == 1:
        fraction = _wavefront_root(1.0 / profile[0, 1], wx, wy, wz, dx, dy, dz, tau0, dt)
    else:
        fraction = -ahead_start / (ahead_end - ahead_start)
        time = t0 + fraction * dt
        for _ in range(MAX_SOLVES):
            slowness = mean_slowness(profile, source[2], p0[2] + min(max(fraction, 0.0), 1.0) * dz)
            fraction = _wavefront_root(slowness, wx, wy, wz, dx, dy, dz, tau0, dt)
            previous, time = time, t0 + fraction * dt
            if abs(time - previous) < TIME_TOLERANCE:
                break
    time = t0 + min(max(fraction, 0.0), 1.0) * dt
    if time <= t0:  # the arrival is after t0 (ahead_start < 0): only round-off puts it at t0
        time = np.nextafter(t0, np.inf)
    return time


@inline_kernel
def reply_leave_time(emission_position, emission_time, beacon, turnaround, profile):
    """When a beacon at ``beacon`` replies to an interrogation sent from ``emission_position`` at
    ``emission_time``: the interrogation's travel time (the beacon is fixed) and the ``turnaround`` (s) later."""
    return emission_time + travel_time(emission_position, beacon, profile) + turnaround


@inline_kernel
def two_way_range(emission_time, reply_reception_time, turnaround, assumed_speed):
    """The range (m) a vehicle computes from its interrogation's emission and the reply's reception (s), the
    beacon's ``turnaround`` (s) and the sound speed it assumes (m/s): half the round trip's sound path."""
    return 0.5 * assumed_speed * (reply_reception_time - emission_time - turnaround)


@inline_kernel
def usbl_direction(origin, target):
    """(bearing, elevation) (rad) of ``target`` seen from ``origin`` (3-vectors, NED): the bearing from north
    toward east, atan2(dy, dx); the elevation below the horizontal, positive when the target is deeper."""
    dx, dy, dz = target[0] - origin[0], target[1] - origin[1], target[2] - origin[2]
    return np.arctan2(dy, dx), np.arctan2(dz, np.sqrt(dx * dx + dy * dy))


@inline_kernel
def usbl_point(origin, slant_range, bearing, elevation):
    """(x, y, z) (m) of the point at ``slant_range`` (m) from ``origin`` in the direction (``bearing``,
    ``elevation``) of :func:`usbl_direction` (its inverse)."""
    horizontal = slant_range * np.cos(elevation)
    return (origin[0] + horizontal * np.cos(bearing), origin[1] + horizontal * np.sin(bearing),
            origin[2] + slant_range * np.sin(elevation))
