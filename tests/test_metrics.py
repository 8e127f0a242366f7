"""Per-leg summary metrics, checked against synthetic tick logs built with known errors."""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib

import numpy as np
import pytest

from maresim.sim.legs import GUIDANCE_PHASES, HORIZONTAL_MODES, VERTICAL_MODES, LegInfo
from maresim.report.metrics import (CONVERGENCE_DISTANCE, DEPTH_TOLERANCE, HOLD_SETTLING_TIME, SETTLING_TIME,
                                    leg_metrics, mission_summary)
from maresim.sim.log import TickLog
from synthetic import tick_log

MAX_FORCE = np.full(4, 21.5)
DT = 0.125  # exact in binary: tick times and thresholds compare without rounding surprises
APPROACH, PROXIMITY = 1.0, 2.0


def make_log(t, **values) -> TickLog:
    """A tick log in the loop's layout with ``values`` set; unset references NaN, the rest zero."""
    t = np.asarray(t, dtype=float)
    return tick_log(t.size, {"t": t, **values})


def make_leg(t, *, vertical="velocity", horizontal="velocity", geometry=None, index=0, name="leg") -> LegInfo:
    return LegInfo(index=index, name=name, vertical_mode=vertical, horizontal_mode=horizontal,
                   geometry=geometry or {}, until={"time": float(t[-1] - t[0])}, start_time=float(t[0]),
                   end_time=float(t[-1]), end_condition_met=True)


def ticks(duration: float, start: float = 0.0) -> np.ndarray:
    return start + DT * np.arange(int(round(duration / DT)) + 1)


# --- always --------------------------------------------------------------------------------------------

def test_every_leg_reports_its_identity_and_timing():
    t = ticks(20.0, start=30.0)
    leg = LegInfo(index=3, name="cruise", vertical_mode="velocity", horizontal_mode="heading", geometry={},
                  until={"time": 20.0}, start_time=30.0, end_time=50.0, end_condition_met=False)
    figures = leg_metrics(make_log(t, leg=3.0), leg, MAX_FORCE)
    assert {key: figures[key] for key in ("name", "index", "vertical_mode", "horizontal_mode", "start_time",
                                          "end_time", "duration", "end_condition_met", "ticks")} == {
        "name": "cruise", "index": 3, "vertical_mode": "velocity", "horizontal_mode": "heading",
        "start_time": 30.0, "end_time": 50.0, "duration": 20.0, "end_condition_met": False, "ticks": t.size}
    assert figures["saturated_fraction"] == 0.0
    assert not any(key.startswith(("depth", "pitch", "cross_track", "radial", "hold")) for key in figures)


def test_saturated_fraction_counts_ticks_with_any_command_beyond_its_limit():
    n = 200
    t = DT * np.arange(n)
    port = np.zeros(n)
    aft = np.zeros(n)
    port[0:60] = 25.0           # 60 ticks beyond the limit
    aft[50:80] = -22.0          # 30 ticks, 10 of them overlap the port ones: 80 ticks in all
    aft[100:120] = -21.5 - 1e-10  # within the tolerance: not saturated
    starboard = np.zeros(n)
    starboard[150:160] = 21.5 + 1e-6  # just beyond: saturated
    log = make_log(t, f_port_cmd=port, f_aft_cmd=aft, f_starboard_cmd=starboard)
    figures = leg_metrics(log, make_leg(t), MAX_FORCE)
    assert figures["saturated_fraction"] == pytest.approx(90 / 200, abs=1e-15)


def test_thrust_effort_is_the_rms_of_the_applied_thrusts_over_their_limits():
    """Port at its limit for half the leg, fore at -half its own (10 N) limit all the leg, the others idle:
    effort = sqrt((0.5 * 1^2 + 1 * 0.5^2) / 4) = sqrt(0.1875), by the closed form; the commanded thrusts
    (beyond the limit) do not count, nor a last row of NaN thrusts (as a run's final state logs). Planted bugs
    seen failing: the commands read instead of the applied thrusts; one max_force for all four; the mean of
    |f| / max instead of the RMS; NaN thrusts not left out."""
    n = 200
    t = DT * np.arange(n + 1)
    port, fore = np.zeros(n + 1), np.full(n + 1, -5.0)
    port[:100] = 21.5
    port[n] = fore[n] = np.nan
    log = make_log(t, f_port=port, f_fore=fore, f_starboard=np.r_[np.zeros(n), np.nan],
                   f_aft=np.r_[np.zeros(n), np.nan], f_port_cmd=3.0 * port, f_starboard_cmd=40.0)
    limits = np.array([21.5, 21.5, 10.0, 21.5])
    assert leg_metrics(log, make_leg(t), limits)["thrust_effort"] == pytest.approx(math.sqrt(0.1875), abs=1e-15)
    assert leg_metrics(make_log(t), make_leg(t), limits)["thrust_effort"] == 0.0


def test_saturation_uses_each_thrusters_own_limit():
    t = DT * np.arange(10)
    log = make_log(t, f_fore_cmd=15.0)
    assert leg_metrics(log, make_leg(t), np.array([21.5, 21.5, 10.0, 21.5]))["saturated_fraction"] == 1.0
    assert leg_metrics(log, make_leg(t), MAX_FORCE)["saturated_fraction"] == 0.0
    with pytest.raises(ValueError, match="max_force has 3 entries"):
        leg_metrics(log, make_leg(t), np.array([1.0, 2.0, 3.0]))


def test_only_the_legs_own_ticks_count():
    t = ticks(40.0)
    leg_column = np.where(t < 20.0, 0.0, 1.0)
    port = np.where(t < 20.0, 0.0, 30.0)  # the second leg saturates all along, the first never
    log = make_log(t, leg=leg_column, f_port_cmd=port)
    first = LegInfo(index=0, name="a", vertical_mode="velocity", horizontal_mode="velocity", geometry={},
                    until={}, start_time=0.0, end_time=19.875, end_condition_met=True)
    second = dataclasses.replace(first, index=1, name="b", start_time=20.0, end_time=40.0)
    summary = mission_summary(log, [first, second], MAX_FORCE)
    assert [leg["saturated_fraction"] for leg in summary["legs"]] == [0.0, 1.0]
    assert [leg["ticks"] for leg in summary["legs"]] == [160, 161]


# --- depth and pitch -----------------------------------------------------------------------------------

def descent_with_overshoot(tau: np.ndarray) -> np.ndarray:
    """z down at 1 m/s from 0 to 5.25, back up at 1 m/s to 5.0 at tau = 5.5, then 5.0; z_ref = 5."""
    z = np.where(tau <= 5.25, tau, np.maximum(5.0, 10.5 - tau))
    settled = tau >= SETTLING_TIME
    wobble = np.where(np.arange(tau.size) % 2 == 0, 0.03, -0.04)  # rms sqrt(0.00125), max 0.04
    return np.where(settled, 5.0 + wobble, z)


def test_depth_figures_of_a_descent_with_a_known_overshoot_and_a_known_residual():
    t = ticks(30.0, start=100.0)
    tau = t - 100.0
    z = descent_with_overshoot(tau)
    assert np.count_nonzero(tau >= SETTLING_TIME) % 2 == 1  # 161 settled ticks: the wobble's rms is exact below
    log = make_log(t, z=z, z_ref=5.0)
    figures = leg_metrics(log, make_leg(t, vertical="depth"), MAX_FORCE)
    wobble = np.where(np.arange(t.size) % 2 == 0, 0.03, -0.04)[tau >= SETTLING_TIME]
    assert figures["depth_rms"] == pytest.approx(math.sqrt(np.mean(wobble ** 2)), rel=1e-12)
    assert figures["depth_rms"] == pytest.approx(math.sqrt(0.00125), rel=0.01)
    assert figures["depth_max_abs"] == pytest.approx(0.04, rel=1e-12)
    assert figures["depth_overshoot"] == pytest.approx(0.25, rel=1e-12)
    assert figures["time_to_depth"] == 5.0            # first within 5 cm, relative to the leg's start
    assert figures["time_to_depth_settled"] == 5.5    # within 5 cm for good after the overshoot


def test_a_depth_leg_starting_at_its_depth_measures_the_overshoot_on_the_side_it_moves_to():
    """A dive ends on reaching 1.5 m, moving down; the depth leg begins 2 mm past its reference."""
    t = ticks(20.0)
    z = 1.502 + 0.198 * np.sin(np.pi * t / 4.0) * (t <= 4.0)  # down to 1.7 m and back to 1.502 m
    figures = leg_metrics(make_log(t, z=z, z_ref=1.5), make_leg(t, vertical="depth"), MAX_FORCE)
    assert figures["depth_overshoot"] == pytest.approx(0.2, abs=1e-9)
    assert figures["time_to_depth"] == 0.0


def test_a_rising_depth_leg_overshoots_upwards_and_no_overshoot_is_zero():
    t = ticks(30.0)
    rising = np.maximum(8.0 - t, 4.9 + 0.0 * t)  # from 8 m up to 4.9 m, 0.1 m above the reference
    figures = leg_metrics(make_log(t, z=rising, z_ref=5.0), make_leg(t, vertical="depth"), MAX_FORCE)
    assert figures["depth_overshoot"] == pytest.approx(0.1, abs=1e-12)
    assert figures["time_to_depth"] == 3.0  # first within 5 cm on the way through (8 - t <= 5.05)
    assert figures["time_to_depth_settled"] is None  # it ends 0.1 m off
    assert figures["depth_rms"] == pytest.approx(0.1, abs=1e-12)
    monotone = np.maximum(8.0 - t, 5.0)
    figures = leg_metrics(make_log(t, z=monotone, z_ref=5.0), make_leg(t, vertical="depth"), MAX_FORCE)
    assert figures["depth_overshoot"] == 0.0
    assert figures["time_to_depth"] == math.ceil((3.0 - DEPTH_TOLERANCE) / DT) * DT == 3.0
    assert figures["time_to_depth_settled"] == 3.0
    assert figures["depth_rms"] == 0.0


@pytest.mark.parametrize("mode", ["depth", "heave", "pitch"])
def test_pitch_error_is_measured_after_the_settling_window_in_radians_and_degrees(mode):
    t = ticks(40.0, start=7.0)
    theta_ref = 0.1
    theta = np.where(t - 7.0 < SETTLING_TIME, 0.6, theta_ref + 0.01)  # 0.5 rad off before, 0.01 after
    figures = leg_metrics(make_log(t, theta=theta, theta_ref=theta_ref, z=1.0, z_ref=1.0),
                          make_leg(t, vertical=mode), MAX_FORCE)
    assert figures["pitch_rms"] == pytest.approx(0.01, rel=1e-9)
    assert figures["pitch_max_abs"] == pytest.approx(0.01, rel=1e-9)
    assert figures["pitch_rms_deg"] == pytest.approx(math.degrees(0.01), rel=1e-9)
    assert figures["pitch_max_abs_deg"] == pytest.approx(0.5729578, rel=1e-6)
    assert ("depth_rms" in figures) == (mode == "depth")


def test_pitch_error_is_wrapped():
    t = ticks(20.0)
    figures = leg_metrics(make_log(t, theta=-np.pi + 0.004, theta_ref=np.pi - 0.006),
                          make_leg(t, vertical="pitch"), MAX_FORCE)
    assert figures["pitch_max_abs"] == pytest.approx(0.01, abs=1e-12)


def test_a_vertical_velocity_leg_has_no_pitch_or_depth_figures():
    t = ticks(20.0)
    figures = leg_metrics(make_log(t, theta=0.3, theta_ref=0.0, z_ref=1.0), make_leg(t), MAX_FORCE)
    assert "pitch_rms" not in figures and "depth_rms" not in figures


# --- line ----------------------------------------------------------------------------------------------

def line_log(t: np.ndarray, final: np.ndarray | float | None = None):
    tau = t - t[0]
    cross_track = np.select(
        [tau < 20.0, tau < 30.0],
        [20.0 - tau, 1.5],  # comes within 1 m at tau = 19 but leaves again, to 1.5 m, until tau = 30
        default=np.where(np.arange(t.size) % 2 == 0, 0.06, -0.08),
    )
    if final is not None:
        cross_track = np.where(tau >= 30.0, final, cross_track)
    phase = np.where(tau < 25.0, APPROACH, PROXIMITY)
    return make_log(t, cross_track=cross_track, guidance_phase=phase)


def test_line_cross_track_from_the_first_convergence_counts_a_later_excursion():
    """The figures run from the first tick within 1 m (tau = 19) to the end: the 1.5 m excursion of tau 20-30
    is the max. Closed form: 8 ticks 1.0, 0.875, ... 0.125 (sum of squares 204 / 64), 80 ticks of 1.5, 240
    alternating 0.06 / 0.08. Planted: the old definition (from the tick after which |e| stays within 1 m):
    time_to_converge 30, max 0.08 < 1 m."""
    t = ticks(60.0 - DT, start=10.0)  # 480 ticks: 240 from tau = 30, so the alternation is even
    assert t.size == 480
    geometry = {"start": (0.0, 50.0), "end": (200.0, 50.0)}
    figures = leg_metrics(line_log(t), make_leg(t, horizontal="line", geometry=geometry), MAX_FORCE)
    assert figures["time_to_converge"] == 19.0
    squares = 204.0 / 64.0 + 80 * 1.5 ** 2 + 120 * (0.06 ** 2 + 0.08 ** 2)
    assert figures["cross_track_rms"] == pytest.approx(math.sqrt(squares / 328), rel=1e-12)
    assert figures["cross_track_max"] == 1.5
    assert figures["time_to_proximity"] == 25.0
    assert figures["proximity_fraction"] == pytest.approx(280 / 480, rel=1e-12)


def test_a_line_that_ends_off_track_still_counts_from_its_first_convergence():
    """Planted: the old definition (None when the leg ends beyond 1 m)."""
    t = ticks(60.0)
    figures = leg_metrics(line_log(t, final=CONVERGENCE_DISTANCE + 0.5),
                          make_leg(t, horizontal="line", geometry={"start": (0, 0), "end": (1, 0)}), MAX_FORCE)
    assert figures["time_to_converge"] == 19.0
    assert figures["cross_track_max"] == 1.5


def test_a_line_never_within_the_convergence_distance_has_no_cross_track_figures():
    t = ticks(30.0)
    figures = leg_metrics(make_log(t, cross_track=CONVERGENCE_DISTANCE + 0.01), make_leg(t, horizontal="line"),
                          MAX_FORCE)
    assert figures["time_to_converge"] is None
    assert figures["cross_track_rms"] is None and figures["cross_track_max"] is None


def test_cross_track_exactly_at_the_convergence_distance_counts_as_converged():
    t = ticks(10.0)
    figures = leg_metrics(make_log(t, cross_track=-CONVERGENCE_DISTANCE), make_leg(t, horizontal="line"),
                          MAX_FORCE)
    assert figures["time_to_converge"] == 0.0
    assert figures["cross_track_max"] == CONVERGENCE_DISTANCE
    assert figures["proximity_fraction"] == 0.0 and figures["time_to_proximity"] is None


# --- waypoints and rows ----------------------------------------------------------------------------------

#: A right-angle turn to starboard: north along y = 0 to (100, 0), then east along x = 100.
L_PATH = {"points": [[0.0, 0.0], [100.0, 0.0], [100.0, 100.0]], "law": "paper"}


def l_path_track():
    """(x, y) tick by tick around L_PATH: the second segment's part at y = 5, 6, ... (1 m a tick)."""
    first = [(np.arange(0.0, 40.0), np.full(40, 3.0)),    # along the first segment 3 m off (e = +3): not converged
             (np.arange(40.0, 100.0), np.full(60, 0.3))]  # x = 40 ... 99 at e = +0.3
    second = [(98.0, 20),    # past the bisector x + y >= 100: inside the turn, e = +2 to the second segment
              (100.8, 5),    # converged to the second segment (|e| 0.8), beyond its line by 0.8: the swing
              (101.2, 5),    # ... to 1.2 m beyond (the overshoot)
              (99.5, 10),    # back inside: the swing ends
              (101.4, 10),   # a later excursion 1.4 m beyond: not the turn's, but the second segment's max
              (100.1, 20)]
    x = np.concatenate([part[0] for part in first] + [np.full(count, value) for value, count in second])
    y = np.concatenate([part[1] for part in first] + [5.0 + np.arange(sum(count for _, count in second))])
    return x, y


def test_a_waypoints_leg_is_measured_segment_by_segment_with_the_turn_apart():
    """Known figures of a right-angle turn (l_path_track), the logged cross_track left at 0 (they come from
    the true x, y and the points). Planted, one at a time, each caught: the overshoot taken on the inside of
    the turn (sign flipped); the swing not ended when the vehicle is back inside (1.4 m); the old line
    definition on the logged cross_track (max 0); the ticks split at the corner's normal to the first
    segment instead of its bisector (the second segment converged later); the turn started a tick early."""
    x, y = l_path_track()
    t = DT * np.arange(x.size)
    assert x[99] + y[99] < 100.0 <= x[100] + y[100]  # the bisector is passed at tick 100
    log = make_log(t, x=x, y=y, cross_track=0.0, guidance_phase=PROXIMITY)
    figures = leg_metrics(log, make_leg(t, horizontal="waypoints", geometry=L_PATH), MAX_FORCE)
    first = np.full(60, 0.3)
    second = np.concatenate([np.full(5, 0.8), np.full(5, 1.2), np.full(10, 0.5), np.full(10, 1.4), np.full(20, 0.1)])
    assert figures["segment_time_to_converge"] == [40 * DT, 120 * DT]
    assert figures["segment_cross_track_rms"] == pytest.approx([0.3, math.sqrt(np.mean(second ** 2))], rel=1e-12)
    assert figures["segment_cross_track_max"] == pytest.approx([0.3, 1.4], rel=1e-12)
    assert figures["turn_time"] == [20 * DT]
    assert figures["turn_overshoot"] == pytest.approx([1.2], rel=1e-12)
    assert figures["turn_overshoot_max"] == pytest.approx(1.2, rel=1e-12)
    assert figures["time_to_converge"] == 40 * DT
    both = np.concatenate([first, second])
    assert figures["cross_track_rms"] == pytest.approx(math.sqrt(np.mean(both ** 2)), rel=1e-12)
    assert figures["cross_track_max"] == pytest.approx(1.4, rel=1e-12)


def test_a_turn_never_finished_has_no_overshoot_and_a_path_without_turns_none():
    x, y = l_path_track()
    t = DT * np.arange(90)
    log = make_log(t, x=x[:90], y=y[:90], guidance_phase=PROXIMITY)
    figures = leg_metrics(log, make_leg(t, horizontal="waypoints", geometry=L_PATH), MAX_FORCE)
    assert figures["turn_time"] == [None] and figures["turn_overshoot"] == [None]
    assert figures["turn_overshoot_max"] is None
    assert figures["segment_time_to_converge"] == [40 * DT, None]
    assert figures["segment_cross_track_rms"][1] is None
    straight = dict(L_PATH, points=L_PATH["points"][:2])
    figures = leg_metrics(log, make_leg(t, horizontal="waypoints", geometry=straight), MAX_FORCE)
    assert figures["turn_time"] == [] and figures["turn_overshoot_max"] is None


# --- circle --------------------------------------------------------------------------------------------

def circle_log(t: np.ndarray, *, laps: float, center=(25.0, 0.0), radius=5.0, sense=1.0):
    """Approach for 10 s, then round the circle: laps turns (counter-clockwise on the map for sense 1)."""
    tau = t - t[0]
    on_circle = tau >= 10.0
    k = np.cumsum(on_circle) - 1  # 0 at the first proximity tick
    angle = 0.3 + sense * 2.0 * np.pi * laps * k / (np.count_nonzero(on_circle) - 1)  # from east towards north
    error = np.where(k % 2 == 0, 0.3, -0.4)
    distance = np.where(on_circle, radius + error, 30.0)
    x = center[0] + distance * np.sin(angle)
    y = center[1] + distance * np.cos(angle)
    phase = np.where(on_circle, PROXIMITY, APPROACH)
    post = np.flatnonzero(on_circle)
    phase[post[post.size // 2: post.size // 2 + post.size // 10]] = APPROACH  # a tenth of it out of proximity
    return make_log(t, x=x, y=y, cross_track=distance - radius, guidance_phase=phase), post.size


def test_circle_radial_error_proximity_and_laps():
    t = ticks(130.0, start=5.0)
    log, after = circle_log(t, laps=2.5)
    assert after == 961  # odd: the alternating error has one more 0.3 than -0.4
    geometry = {"center": (25.0, 0.0), "radius": 5.0, "direction": "ccw"}
    figures = leg_metrics(log, make_leg(t, horizontal="circle", geometry=geometry), MAX_FORCE)
    assert figures["time_to_proximity"] == 10.0
    assert figures["radial_rms"] == pytest.approx(math.sqrt((481 * 0.09 + 480 * 0.16) / 961), rel=1e-9)
    assert figures["radial_max"] == pytest.approx(0.4, rel=1e-9)
    assert figures["proximity_fraction"] == pytest.approx((961 - 96) / 961, rel=1e-12)
    assert figures["laps"] == pytest.approx(2.5, abs=1e-9)


@pytest.mark.parametrize(("sense", "direction", "expected"), [(1.0, "cw", -1.25), (-1.0, "cw", 1.25),
                                                               (-1.0, "ccw", -1.25)])
def test_laps_are_counted_in_the_legs_direction(sense, direction, expected):
    t = ticks(60.0)
    log, _ = circle_log(t, laps=1.25, sense=sense, center=(-3.0, 7.0))
    geometry = {"center": (-3.0, 7.0), "radius": 5.0, "direction": direction}
    figures = leg_metrics(log, make_leg(t, horizontal="circle", geometry=geometry), MAX_FORCE)
    assert figures["laps"] == pytest.approx(expected, abs=1e-9)


def test_a_circle_never_reached_has_no_figures():
    t = ticks(30.0)
    log = make_log(t, cross_track=12.0, guidance_phase=APPROACH, x=40.0)
    figures = leg_metrics(log, make_leg(t, horizontal="circle",
                                        geometry={"center": (25.0, 0.0), "radius": 5.0, "direction": "cw"}),
                          MAX_FORCE)
    assert [figures[key] for key in ("time_to_proximity", "radial_rms", "radial_max", "proximity_fraction",
                                     "laps")] == [None] * 5


# --- goto ----------------------------------------------------------------------------------------------

def test_goto_holding_distance_from_a_minute_after_proximity():
    t = ticks(112.5)  # 40 s approach, 60 s settling, then 101 ticks of holding
    target = (50.0, 30.0)
    phase = np.where(t < 40.0, APPROACH, PROXIMITY)
    hold = t >= 40.0 + HOLD_SETTLING_TIME
    assert np.count_nonzero(hold) == 101
    distance = np.where(hold, 0.0, 3.0)
    distance[hold] = np.random.default_rng(5).permutation(np.arange(101) * 0.01)  # 0, 0.01, ... 1.0
    bearing = 0.7 * np.arange(t.size)
    log = make_log(t, x=target[0] + distance * np.cos(bearing), y=target[1] + distance * np.sin(bearing),
                   guidance_phase=phase)  # cross_track left NaN: the distance comes from the geometry
    leg = make_leg(t, horizontal="goto", vertical="pitch", geometry={"target": target, "tolerance": 2.0})
    figures = leg_metrics(log, leg, MAX_FORCE)
    assert figures["time_to_proximity"] == 40.0
    assert figures["hold_rms"] == pytest.approx(math.sqrt(0.335), rel=1e-9)
    assert figures["hold_p95"] == pytest.approx(0.95, rel=1e-9)
    assert figures["hold_max"] == pytest.approx(1.0, rel=1e-9)
    assert "heading" not in " ".join(figures)


def test_goto_without_enough_holding_time_has_no_holding_figures():
    t = ticks(80.0)
    log = make_log(t, guidance_phase=np.where(t < 40.0, APPROACH, PROXIMITY), x=50.0, y=30.0)
    leg = make_leg(t, horizontal="goto", geometry={"target": (50.0, 30.0), "tolerance": 2.0})
    figures = leg_metrics(log, leg, MAX_FORCE)
    assert figures["time_to_proximity"] == 40.0
    assert figures["hold_rms"] is None and figures["hold_p95"] is None and figures["hold_max"] is None


# --- NaN, empty legs, the summary ----------------------------------------------------------------------

def test_a_leg_with_no_ticks_has_only_undefined_figures():
    t = ticks(10.0)
    log = make_log(t, leg=0.0)
    leg = LegInfo(index=4, name="never flown", vertical_mode="depth", horizontal_mode="circle",
                  geometry={"center": (0.0, 0.0), "radius": 5.0, "direction": "ccw"}, until={"laps": 3},
                  start_time=10.0, end_time=10.0, end_condition_met=False)
    figures = leg_metrics(log, leg, MAX_FORCE)
    assert figures["ticks"] == 0 and figures["duration"] == 0.0
    undefined = {key for key, value in figures.items() if value is None}
    assert undefined == {"saturated_fraction", "thrust_effort", "depth_rms", "depth_max_abs", "depth_overshoot", "time_to_depth",
                         "time_to_depth_settled", "pitch_rms", "pitch_max_abs", "pitch_rms_deg",
                         "pitch_max_abs_deg", "time_to_proximity", "radial_rms", "radial_max",
                         "proximity_fraction", "laps"}


def test_nan_references_give_none_and_the_summary_is_strict_json():
    t = ticks(30.0)
    log = make_log(t, z=2.0, theta=0.1, guidance_phase=PROXIMITY)  # z_ref, theta_ref, cross_track all NaN
    legs = [make_leg(t, vertical="depth", horizontal="line", geometry={"start": (0, 0), "end": (10, 0)})]
    summary = mission_summary(log, legs, MAX_FORCE, extra={"mission": "nan", "seed": np.int64(3),
                                                           "wall_time": np.float64(np.nan),
                                                           "current": np.array([0.2, 0.3, 0.0])})
    text = json.dumps(summary, allow_nan=False)
    figures = json.loads(text)["legs"][0]
    for key in ("depth_rms", "depth_max_abs", "depth_overshoot", "time_to_depth", "pitch_rms", "pitch_rms_deg",
                "time_to_converge", "cross_track_rms", "cross_track_max"):
        assert figures[key] is None, key
    assert figures["proximity_fraction"] == 1.0 and figures["time_to_proximity"] == 0.0
    assert summary["mission"] == "nan" and summary["seed"] == 3 and type(summary["seed"]) is int
    assert summary["wall_time"] is None and summary["current"] == [0.2, 0.3, 0.0]
    assert list(summary) == ["legs", "geometry", "mission", "seed", "wall_time", "current"]
    assert summary["geometry"] == [{"start": [0, 0], "end": [10, 0]}]


def test_nan_samples_inside_a_leg_are_left_out():
    t = ticks(30.0)
    z = np.full(t.size, 5.02)
    z[t.size // 2] = np.nan
    figures = leg_metrics(make_log(t, z=z, z_ref=5.0), make_leg(t, vertical="depth"), MAX_FORCE)
    assert figures["depth_rms"] == pytest.approx(0.02, rel=1e-9)
    assert figures["depth_max_abs"] == pytest.approx(0.02, rel=1e-9)


def test_every_summary_value_is_a_plain_python_value():
    t = ticks(130.0)
    log, _ = circle_log(t, laps=1.0)
    log = make_log(t, **{name: log[name] for name in ("x", "y", "cross_track", "guidance_phase")},
                   z=25.01, z_ref=25.0, theta_ref=0.0, f_port_cmd=np.where(t < 13.0, 30.0, 0.0))
    legs = [make_leg(t, vertical="depth", horizontal="circle",
                     geometry={"center": (25.0, 0.0), "radius": 5.0, "direction": "ccw"})]
    figures = mission_summary(log, legs, MAX_FORCE)["legs"][0]
    assert all(value is None or type(value) in (str, int, float, bool) for value in figures.values())
    assert figures["saturated_fraction"] == pytest.approx(104 / t.size)
    assert figures["depth_rms"] == pytest.approx(0.01, rel=1e-6)


def test_extra_may_not_replace_the_legs():
    t = ticks(1.0)
    with pytest.raises(ValueError, match="must not have the key 'legs'"):
        mission_summary(make_log(t), [make_leg(t)], MAX_FORCE, extra={"legs": []})


def test_a_leg_with_an_unknown_mode_is_refused():
    with pytest.raises(ValueError, match=r"horizontal_mode = 'spiral': must be one of velocity, heading"):
        LegInfo(index=0, name="x", vertical_mode="depth", horizontal_mode="spiral", geometry={}, until={},
                start_time=0.0, end_time=1.0, end_condition_met=True)


def test_a_straight_begins_at_its_start_point():
    """The approach along the first segment's line before p0 (0.9 m off) is not the straight's: it converges
    at p0, and its max is that of the path itself. Planted: the start point's normal left out (converged at
    0 s, max 0.9 m)."""
    x = np.concatenate([np.arange(-20.0, 0.0), np.arange(0.0, 50.0)])
    y = np.where(x < 0.0, 0.9, 0.2)
    t = DT * np.arange(x.size)
    geometry = {"points": [[0.0, 0.0], [100.0, 0.0]], "law": "los"}
    figures = leg_metrics(make_log(t, x=x, y=y), make_leg(t, horizontal="waypoints", geometry=geometry), MAX_FORCE)
    assert figures["segment_time_to_converge"] == [20 * DT] and figures["time_to_converge"] == 20 * DT
    assert figures["cross_track_max"] == pytest.approx(0.2, rel=1e-12)


# --- flown missions, against the true track and the mission file --------------------------------------

@pytest.fixture(scope="module")
def flown():
    from maresim.flight.mission_run import fly
    from maresim.mission.loading import load_mission
    from maresim.missions import DEFAULT_MISSION, PAPER_MISSIONS

    paths = {"line": PAPER_MISSIONS / "line.toml", "survey": DEFAULT_MISSION.parent / "survey.toml"}
    return {name: (tomllib.loads(path.read_text()), fly(load_mission(path))) for name, path in paths.items()}


def _leg_track(result, index):
    rows = result.log["leg"] == index
    return result.log.t[rows], result.log["x"][rows], result.log["y"][rows]


def test_the_paper_line_reports_its_excursion_after_first_reaching_the_line(flown):
    """The paper's line mission: e recomputed from the true x, y and the mission file's start and end; from the
    first tick within 1 m (102.1 s) the vehicle overshoots to 1.44 m, and cross_track_max says so (and the
    RMS, 0.21 m, is over the same ticks; the log's last row, the state after the last tick, has no path error
    and is left out, as the figures leave it). Planted: the old definition (from the tick after which |e| stays
    within 1 m): 0.9995 m at 120.4 s."""
    data, result = flown["line"]
    line = data["legs"][0]["horizontal"]
    (x1, y1), (x2, y2) = line["start"], line["end"]
    t, x, y = _leg_track(result, 0)
    flown = np.isfinite(result.log["cross_track"][result.log["leg"] == 0])  # not the final state's row
    assert np.count_nonzero(~flown) == 1 and not flown[-1]
    t, x, y = t[flown], x[flown], y[flown]
    heading = math.atan2(y2 - y1, x2 - x1)
    distance = np.abs((y - y1) * math.cos(heading) - (x - x1) * math.sin(heading))
    first = int(np.argmax(distance <= 1.0))
    figures = mission_summary(result.log, result.legs, result.max_force)["legs"][0]
    assert figures["time_to_converge"] == pytest.approx(t[first] - t[0], abs=1e-9)
    assert figures["cross_track_max"] == pytest.approx(np.max(distance[first:]), rel=1e-9)
    assert figures["cross_track_rms"] == pytest.approx(math.sqrt(np.mean(distance[first:] ** 2)), rel=1e-9)
    assert figures["cross_track_max"] > 1.3  # measured 1.442 m: an excursion beyond 1 m after converging


def test_the_survey_rows_and_turns_from_the_true_track_and_the_mission_keys(flown):
    """missions/survey.toml, rows north from the origin stepping east: row k is y = k spacing, x from 0 to
    length, flown north for even k. Recomputed here from x, y: each row's ticks between its start's and its
    end's normals within spacing / 2 of it, from the first within 1 m; each turn's overshoot as the first
    swing east of the next row from the end of the row before to the end of the next. Measured: rows' max
    0.17, 0.52, 0.51, 0.51 m (the three after a turn: that turn's overshoot), turns 35.6-37.0 s. The RMS
    differs by up to 4e-5 relative (the few ticks between a row's end normal and the corner's bisector);
    bound 1.5e-4. Planted, each caught: the turn's outside flipped; the approach before the first point
    counted in row 0 (converged at 0 s, max 1.04 m)."""
    data, result = flown["survey"]
    rows = data["legs"][0]["horizontal"]
    assert rows["heading_deg"] == 0.0 and rows["first_turn"] == "starboard" and rows["origin"] == [0.0, 0.0]
    spacing, length, count = rows["spacing"], rows["length"], rows["count"]
    t, x, y = _leg_track(result, 0)
    figures = mission_summary(result.log, result.legs, result.max_force)["legs"][0]

    def along(k):
        return x if k % 2 == 0 else length - x

    pooled = []
    for k in range(count):
        mine = np.flatnonzero((np.abs(y - k * spacing) < spacing / 2) & (along(k) >= 0.0) & (along(k) <= length))
        distance = np.abs(y[mine] - k * spacing)
        first = int(np.argmax(distance <= 1.0))
        pooled.append(distance[first:])
        assert figures["row_time_to_converge"][k] == pytest.approx(t[mine[first]] - t[0], abs=1e-9), k
        assert figures["row_cross_track_max"][k] == pytest.approx(np.max(distance[first:]), rel=1e-12), k
        assert figures["row_cross_track_rms"][k] == pytest.approx(math.sqrt(np.mean(distance[first:] ** 2)),
                                                                  rel=1.5e-4), k
    swings = []
    for k in range(count - 1):
        left = np.flatnonzero((np.abs(y - k * spacing) < spacing / 2) & (along(k) > length))[0]
        ended = np.flatnonzero((np.abs(y - (k + 1) * spacing) < spacing / 2) & (along(k + 1) > length))
        beyond = y[left:ended[0] if ended.size else t.size] - (k + 1) * spacing  # east of the next row: outside
        swing = beyond[int(np.argmax(beyond > 0.0)):]
        back = np.flatnonzero(swing <= 0.0)
        swings.append(float(np.max(swing[:back[0]] if back.size else swing)))
        assert figures["turn_overshoot"][k] == pytest.approx(swings[-1], rel=1e-12), k
        assert 20.0 < figures["turn_time"][k] < 60.0  # a half circle of 10 m radius at 0.8 m/s: 39 s
    assert figures["turn_overshoot_max"] == pytest.approx(max(swings), rel=1e-12)
    everything = np.concatenate(pooled)
    assert figures["cross_track_max"] == pytest.approx(np.max(everything), rel=1e-12)
    assert figures["cross_track_rms"] == pytest.approx(math.sqrt(np.mean(everything ** 2)), rel=1.5e-4)
