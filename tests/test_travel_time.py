"""The acoustic physics of LBL and USBL (issue 22): sound speed profiles, straight-ray travel times, the reception
of a reply by a moving vehicle, and the USBL direction.

References independent of the code under test: the closed form of a straight-line, constant-velocity vehicle's
two-way travel time (derived in :func:`closed_form_two_way`), scipy's quadrature of 1 / c(z) with numpy's
interpolation for c, and hand-placed targets for the USBL signs. Each test names the bug planted in a copy of
src/ and seen to make it fail; measured values are in the comments, margins about 3x them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from maresim.sensing.sound_speed import mean_slowness, sound_profile, sound_speed_at, travel_time
from maresim.sensing.travel_time import (
    reception_time,
    reply_leave_time,
    two_way_range,
    usbl_direction,
    usbl_point,
)

PERIOD = 0.01  # s: the control tick the loop calls reception_time with
SPEED = 1500.0  # m/s
CONSTANT = sound_profile(SPEED)
BEACON = np.array([0.0, 0.0, 30.0])
TURNAROUND = 0.02  # s
# A profile with a decreasing piece, a constant piece (zero gradient) and an increasing one, starting below the
# surface (so that depths above its first row are held at its first speed).
PROFILE_ROWS = [[10.0, 1540.0], [30.0, 1510.0], [60.0, 1510.0], [200.0, 1500.0]]
PROFILE = sound_profile(PROFILE_ROWS)


def line(position_at_emission, velocity, emission_time):
    """The vehicle's true position p(t) on a straight line at constant velocity, at ``position_at_emission`` at
    ``emission_time``."""
    start, velocity = np.asarray(position_at_emission, float), np.asarray(velocity, float)
    return lambda t: start + velocity * (t - emission_time)


def closed_form_two_way(position_at, velocity, emission_time, beacon, turnaround, speed):
    """The reception time of the reply, by hand. The interrogation leaves p_e = p(t_e) and reaches the fixed
    beacon b after |p_e - b| / c; the reply leaves at t_l = t_e + |p_e - b| / c + turnaround. With
    p(t) = p(t_l) + v (t - t_l) and w = p(t_l) - b, the reply meets the vehicle tau = t_r - t_l later, where
    |w + v tau| = c tau, i.e. (c^2 - |v|^2) tau^2 - 2 (v.w) tau - |w|^2 = 0: a quadratic in the reception time
    whose product of roots is negative, so exactly one root is positive (the reply cannot arrive before it leaves):

        tau = (v.w + sqrt((v.w)^2 + (c^2 - |v|^2) |w|^2)) / (c^2 - |v|^2).
    """
    v = np.asarray(velocity, float)
    leave = emission_time + float(np.linalg.norm(position_at(emission_time) - beacon)) / speed + turnaround
    w = position_at(leave) - beacon
    along, w2, v2 = float(v @ w), float(w @ w), float(v @ v)
    tau = (along + math.sqrt(along * along + (speed * speed - v2) * w2)) / (speed * speed - v2)
    return leave + tau


def tick_by_tick(source, leave_time, profile, position_at, first_tick):
    """The reception time as the loop finds it: reception_time called for each tick (k PERIOD, (k + 1) PERIOD]
    from ``first_tick`` with the true positions at its ends, until one returns a time; the ticks before must
    return NaN, and so must the next one (one tick, and only one, claims the arrival)."""
    for tick in range(first_tick, first_tick + 100_000):
        t0, t1 = tick * PERIOD, (tick + 1) * PERIOD
        received = reception_time(source, leave_time, profile, position_at(t0), t0, position_at(t1), t1)
        if not math.isnan(received):
            t2 = (tick + 2) * PERIOD
            again = reception_time(source, leave_time, profile, position_at(t1), t1, position_at(t2), t2)
            assert math.isnan(again), (received, again)
            assert t0 < received <= t1
            return received
    raise AssertionError("never received")


# (position at the emission, velocity): beacon at [0, 0, 30].
GEOMETRIES = {
    "approaching": ([-500.0, 0.0, 30.0], [1.0, 0.0, 0.0]),
    "receding": ([500.0, 0.0, 30.0], [1.0, 0.0, 0.0]),
    "abeam": ([0.0, 500.0, 30.0], [1.0, 0.0, 0.0]),
    "depth difference, diving, oblique": ([300.0, -200.0, 5.0], [1.2, 0.7, 0.15]),
    "fast, close, rising": ([20.0, 15.0, 80.0], [-2.5, 1.0, -0.3]),
}


@pytest.mark.parametrize("name", GEOMETRIES)
def test_two_way_travel_time_of_a_vehicle_on_a_line_matches_the_closed_form(name):
    """Interrogation at a tick, the reply after the turnaround, received tick by tick by the moving vehicle: the
    reception time equals the closed form (closed_form_two_way) to 1e-12 s (measured: equal, 0.0 s, in all five
    geometries, at times near 13 s). Planted: the quadratic's other root taken ((-B + sqrt(D)) / A in
    _wavefront_root: clamped to the tick's start, 2 to 7 ms early); the receiver held at p0 within the tick
    (d = 0 in the solve: 6e-9 to 4.7e-6 s off); the turnaround left out of reply_leave_time (0.02 s early)."""
    start, velocity = GEOMETRIES[name]
    emission_tick = 1234
    emission_time = emission_tick * PERIOD
    position_at = line(start, velocity, emission_time)
    leave = reply_leave_time(position_at(emission_time), emission_time, BEACON, TURNAROUND, CONSTANT)
    received = tick_by_tick(BEACON, leave, CONSTANT, position_at, emission_tick)
    expected = closed_form_two_way(position_at, velocity, emission_time, BEACON, TURNAROUND, SPEED)
    assert abs(received - expected) < 1e-12, (received, expected, received - expected)


def test_the_moving_vehicle_effect_is_half_the_motion_during_the_ping_along_the_line_of_sight():
    """The vehicle's range (two_way_range, the water's speed assumed) minus the static range from where it was at
    the emission, at 500 m and 1 m/s: to first order, v_radial (R / c + turnaround / 2) (half the round trip's
    change of range), measured 0.34333 m receding, -0.34333 m approaching (0.33 m of it the ping's sound path,
    0.01 m the turnaround): measured 0.34356 and -0.34310 m, 2.3e-4 m from that figure (second order: the range's
    own change over c); abeam only 2.36e-4 m (the change of range is second order in the motion). The vehicle
    moves 0.6867 m between emission and reception (v (2 R / c + turnaround), measured within 4.6e-4 m): the
    issue's 0.67 m (v 2 R / c) is that displacement, for any geometry; the range error it makes is half of it,
    and only along the line of sight. Planted: the receiver held at p0 within each tick (d = 0 in the solve:
    0.3400 m for 0.3436); two_way_range not taking the turnaround off (15 m long)."""
    emission_time = 1000 * PERIOD
    measured = {}
    for name in ("receding", "approaching", "abeam"):
        start, velocity = GEOMETRIES[name]
        position_at = line(start, velocity, emission_time)
        leave = reply_leave_time(position_at(emission_time), emission_time, BEACON, TURNAROUND, CONSTANT)
        received = tick_by_tick(BEACON, leave, CONSTANT, position_at, 1000)
        static = float(np.linalg.norm(position_at(emission_time) - BEACON))
        measured[name] = two_way_range(emission_time, received, TURNAROUND, SPEED) - static
        moved = float(np.linalg.norm(position_at(received) - position_at(emission_time)))
        assert abs(moved - 1.0 * (2 * 500.0 / SPEED + TURNAROUND)) < 1.5e-3, moved
    first_order = 1.0 * (500.0 / SPEED + TURNAROUND / 2)  # 0.34333 m
    assert abs(measured["receding"] - first_order) < 7e-4, measured
    assert abs(measured["approaching"] + first_order) < 7e-4, measured
    assert 0.0 < measured["abeam"] < 7e-4, measured


def test_reception_through_a_profile_meets_the_wavefront_exactly():
    """Through the profile (the vehicle crossing its pieces in depth), tick by tick: at the returned time the reply
    has travelled exactly the straight-ray time to where the vehicle then is (leave + travel_time = t_r, measured
    equal, 0.0 s; margin 1e-12 s, the iteration's tolerance). Planted: the slowness taken at p0's depth and not
    iterated (2.7e-7 s off); a single solve starting from p1's depth (1.1e-9 s off). A single solve from the
    linear interpolation's start (MAX_SOLVES = 1) passes: that start is already right to round-off here."""
    emission_tick = 500
    emission_time = emission_tick * PERIOD
    for start, velocity in (([-400.0, 100.0, 2.0], [1.5, 0.0, 0.4]), ([300.0, 250.0, 150.0], [-1.0, 1.0, -0.5])):
        position_at = line(start, velocity, emission_time)
        leave = reply_leave_time(position_at(emission_time), emission_time, BEACON, TURNAROUND, PROFILE)
        received = tick_by_tick(BEACON, leave, PROFILE, position_at, emission_tick)
        residual = leave + travel_time(BEACON, position_at(received), PROFILE) - received
        assert abs(residual) < 1e-12, residual


def test_reception_in_the_degenerate_cases():
    """A receiver at rest receives at leave + T (to 1e-12 s; measured equal); a sound that leaves within the tick
    is received in it when the receiver is close enough (measured exact); one that passed the receiver before
    t0, or reaches it after t1, or has not left, gives NaN; an arrival on a tick's boundary is claimed by the
    tick it ends, not by the next. Planted: the check on the start's side removed (a time returned for a past
    arrival); ``ahead_start <= 0`` for ``< 0`` (the boundary's arrival claimed by two ticks)."""
    at_rest = np.array([100.0, 0.0, 30.0])
    t = reception_time(BEACON, 0.0, CONSTANT, at_rest, 0.06, at_rest, 0.07)
    assert abs(t - 100.0 / SPEED) < 1e-12, t
    close = np.array([3.0, 4.0, 30.0])  # 5 m: 3.33 ms
    t = reception_time(BEACON, 0.002, CONSTANT, close, 0.0, close + [0.01, 0.0, 0.0], PERIOD)
    assert abs(t - (0.002 + float(np.linalg.norm(close + [t, 0.0, 0.0] - BEACON)) / SPEED)) < 1e-12, t
    assert math.isnan(reception_time(BEACON, 0.0, CONSTANT, at_rest, 0.07, at_rest, 0.08))  # passed at 0.0667 s
    assert math.isnan(reception_time(BEACON, 0.0, CONSTANT, at_rest, 0.05, at_rest, 0.06))  # not yet at 0.06 s
    assert math.isnan(reception_time(BEACON, 1.0, CONSTANT, at_rest, 0.05, at_rest, 0.06))  # not yet emitted
    on_a_tick = np.array([9.0, 12.0, 30.0])  # 15 m: received at 0.01 s, the end of tick 0 and the start of tick 1
    assert tick_by_tick(BEACON, 0.0, CONSTANT, lambda t: on_a_tick, 0) == PERIOD


def quadrature_mean(rows, z_a, z_b):
    """The mean of 1 / c(z) between z_a and z_b, c by numpy's linear interpolation (held beyond the ends), by
    scipy's adaptive quadrature told the profile's kinks."""
    depths, speeds = np.array(rows, float).T
    low, high = min(z_a, z_b), max(z_a, z_b)
    inside = [depth for depth in depths if low < depth < high]
    value, _ = quad(lambda z: 1.0 / np.interp(z, depths, speeds), low, high, points=inside or None,
                    epsabs=0.0, epsrel=2e-14, limit=200)
    return value / (high - low)


@pytest.mark.parametrize("z_a, z_b", [
    (15.0, 25.0),  # within one decreasing piece
    (35.0, 55.0),  # within the constant piece
    (5.0, 150.0),  # from above the first row across three pieces
    (150.0, 5.0),  # the same, upward
    (0.0, 8.0),  # entirely above the first row
    (180.0, 400.0),  # from the last piece to beyond the last row
    (400.0, 180.0),
    (250.0, 600.0),  # entirely below the last row
    (20.0, 20.0 + 1e-6),  # a tiny depth difference, still integrated
])
def test_mean_slowness_matches_the_quadrature_of_the_profile(z_a, z_b):
    """mean_slowness against scipy's quad of 1 / c(z) to 1e-13 relative (measured: at most 3.3e-16, the tiny
    depth difference included; quad is asked for 2e-14). Planted: ln(c_u / c_v) for ln(c_v / c_u) (negative
    or 18 % short); the depths above the first row left out of the integral (3.4 % short from 5 m, zero above
    it); the gradient-zero piece's time left out (21 % short across it, zero within); the speed held below the
    last row taken from the first row (2.4-2.6 % off)."""
    expected = quadrature_mean(PROFILE_ROWS, z_a, z_b)
    got = mean_slowness(PROFILE, z_a, z_b)
    assert abs(got - expected) < 1e-13 * expected, (got, expected, got / expected - 1.0)


def test_mean_slowness_of_a_level_path_and_of_a_constant_speed():
    """A level path (|dz| < 1e-9 m: 0 and 5e-10 m) has the slowness of its depth's speed (numpy's interpolation
    of the rows; measured equal to the last bit, margin 1e-15 relative); a constant profile has 1 / c between
    any depths. Planted: the level case integrated (0 / 0: NaN); sound_speed_at's speed below the last row
    taken from the first row."""
    for depth in (0.0, 10.0, 22.0, 45.0, 130.0, 200.0, 500.0):
        expected = 1.0 / float(np.interp(depth, *np.array(PROFILE_ROWS).T))
        for z_b in (depth, depth + 5e-10):
            assert abs(mean_slowness(PROFILE, depth, z_b) - expected) < 1e-15 * expected, (depth, z_b)
        assert sound_speed_at(PROFILE, depth) == pytest.approx(1.0 / expected, rel=1e-15)
    for z_a, z_b in ((0.0, 0.0), (0.0, 100.0), (300.0, 30.0)):
        assert mean_slowness(CONSTANT, z_a, z_b) == 1.0 / SPEED
        assert mean_slowness(sound_profile([[50.0, 1480.0]]), z_a, z_b) == 1.0 / 1480.0
    a, b = np.array([0.0, 0.0, 30.0]), np.array([300.0, 400.0, 30.0])
    assert travel_time(a, b, CONSTANT) == 500.0 / SPEED


def test_sound_profile_builds_the_array():
    """A number is a constant speed at depth 0; pairs are kept as they are. Planted: the array's columns
    swapped."""
    assert np.array_equal(sound_profile(1500.0), [[0.0, 1500.0]]) and sound_profile(1500).shape == (1, 2)
    assert np.array_equal(sound_profile(PROFILE_ROWS), PROFILE_ROWS) and PROFILE.dtype == np.float64
    assert np.array_equal(sound_profile([(5, 1490)]), [[5.0, 1490.0]])


@pytest.mark.parametrize("spec, named", [
    ([], ["empty"]),
    (0.0, ["0.0 m/s", "> 0"]),
    (-1500.0, ["-1500.0 m/s", "> 0"]),
    (math.inf, ["inf m/s", "finite"]),
    (True, ["True"]),
    ("fast", ["'fast'", "[depth, speed]"]),
    ([[0.0, 1500.0], [10.0, -5.0]], ["pair 2 of 2", "[10.0, -5.0]", "-5.0 m/s", "> 0"]),
    ([[0.0, 1500.0], [10.0, 0.0]], ["pair 2 of 2", "0.0 m/s"]),
    ([[0.0, math.nan]], ["pair 1 of 1", "nan m/s", "finite"]),
    ([[math.inf, 1500.0]], ["pair 1 of 1", "inf m", "finite"]),
    ([[0.0, 1500.0], [20.0, 1490.0], [20.0, 1480.0]], ["pair 3 of 3", "20.0 m", "strictly increase"]),
    ([[0.0, 1500.0], [20.0, 1490.0], [15.0, 1480.0]], ["pair 3 of 3", "15.0 m", "previous pair's 20.0 m"]),
    ([[0.0, 1500.0, 3.0]], ["pair 1 of 1", "two numbers"]),
    ([[0.0, "1500"]], ["pair 1 of 1", "two numbers"]),
    ([1500.0], ["pair 1 of 1", "1500.0", "two numbers"]),
])
def test_sound_profile_refuses_bad_input_naming_the_pair_and_value(spec, named):
    """Each bad input is refused with a ValueError naming the pair and the value, and what is allowed. Planted:
    the strictly-increasing check as ``depth < previous`` (equal depths accepted); the speed check as
    ``speed < 0`` (0 m/s accepted)."""
    with pytest.raises(ValueError) as refused:
        sound_profile(spec)
    for part in named:
        assert part in str(refused.value), (part, str(refused.value))


def test_usbl_direction_signs():
    """Bearing from north toward east, elevation positive below: a target north-east and deeper has a bearing in
    (0, pi/2) and a positive elevation; due east pi/2, due south pi, shallower a negative elevation; the values by
    hand. Planted: atan2(dx, dy) for atan2(dy, dx) (east at 0); the elevation of origin minus target (deeper
    negative)."""
    origin = np.array([10.0, -5.0, 1.0])
    bearing, elevation = usbl_direction(origin, origin + [30.0, 10.0, 20.0])
    assert 0.0 < bearing < math.pi / 2 and elevation > 0.0
    assert bearing == pytest.approx(math.atan(10.0 / 30.0), abs=1e-15)
    assert elevation == pytest.approx(math.atan(20.0 / math.sqrt(1000.0)), abs=1e-15)
    assert usbl_direction(origin, origin + [0.0, 5.0, 0.0]) == pytest.approx((math.pi / 2, 0.0), abs=1e-15)
    assert usbl_direction(origin, origin + [-5.0, 0.0, 0.0])[0] == pytest.approx(math.pi, abs=1e-15)
    assert usbl_direction(origin, origin + [1.0, 1.0, -3.0])[1] < 0.0
    assert usbl_point(origin, 10.0, 0.0, math.pi / 2) == pytest.approx((10.0, -5.0, 11.0), abs=1e-14)


def test_usbl_point_and_direction_are_inverse():
    """For random targets, usbl_point(origin, |target - origin|, *usbl_direction(origin, target)) is the target
    (measured within 2.3e-13 m at up to 850 m; margin 7e-13 m), and the direction of usbl_point(bearing,
    elevation) is (bearing, elevation) (measured within 1.3e-15 rad; margin 4e-15). Planted: usbl_point with sin and
    cos of the bearing swapped; the elevation's horizontal part as the range times sin."""
    rng = np.random.default_rng(22)
    origin = np.array([40.0, -20.0, 0.5])
    worst_point = worst_angle = 0.0
    for _ in range(500):
        target = origin + rng.uniform(-600.0, 600.0, 3) * [1.0, 1.0, 0.3]
        slant = float(np.linalg.norm(target - origin))
        point = np.array(usbl_point(origin, slant, *usbl_direction(origin, target)))
        worst_point = max(worst_point, float(np.max(np.abs(point - target))))
        bearing, elevation = rng.uniform(-math.pi, math.pi), rng.uniform(-1.5, 1.5)
        again = usbl_direction(origin, np.array(usbl_point(origin, rng.uniform(1.0, 1000.0), bearing, elevation)))
        worst_angle = max(worst_angle, abs(again[0] - bearing), abs(again[1] - elevation))
    assert worst_point < 7e-13 and worst_angle < 4e-15, (worst_point, worst_angle)
