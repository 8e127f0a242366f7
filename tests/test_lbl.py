"""LBL ranging in the loop ([positioning] kind = "lbl": maresim.sensing.lbl, maresim.sim.ranging): the ranges
against the physics of the true track, the mission file's configuration and closed forms; the ranges filter
(maresim.navigation.range_ekf) against the true state.

The independent sources: the log's true state (the plant's), which the ranges table's positions must equal; the
acoustic condition a reply satisfies in water of constant speed c, c (t_receive - t_emit - turnaround) =
|p(t_emit) - b| + |p(t_receive) - b|, with p the logged true track; the mission's keys (ping period, schedule,
dropout, multipath, sound speeds).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from maresim.errors import InputError
from maresim.flight.mission_run import fly
from maresim.mission.loading import mission_from_dict

BEACONS = [{"name": "A", "position": [0.0, 0.0, 30.0], "turnaround": 0.02},
           {"name": "B", "position": [300.0, 0.0, 30.0]},
           {"name": "C", "position": [150.0, 250.0, 30.0]}]
PERIOD = 0.01  # the shipped gains' control period (s)


def lbl_data(positioning: dict | None = None, max_time: float = 300.0, estimator: dict | None = None,
             seed: int = 7, current=(0.1, 0.15, 0.0), sensors: dict | None = None) -> dict:
    """A line at 5 m depth, 1 m/s, across the three beacons' area, on LBL ranges."""
    data = {
        "name": "lbl", "vehicle": "mares", "seed": seed, "max_time": max_time,
        "start": {"position": [20.0, 20.0, 5.0], "attitude_deg": [0.0, 0.0, 30.0], "velocity": [1.0, 0.0, 0.0]},
        "current": {"velocity": list(current)},
        "positioning": {"kind": "lbl", "beacons": BEACONS, "range_sigma": 0.3, **(positioning or {})},
        "legs": [{"name": "line", "vertical": {"mode": "depth", "depth": 5.0},
                  "horizontal": {"mode": "line", "start": [20.0, 20.0], "end": [260.0, 180.0], "u": 1.0}}],
    }
    if estimator is not None:
        data["estimator"] = estimator
    if sensors is not None:
        data["sensors"] = sensors
    return data


def fly_lbl(**keys):
    return fly(mission_from_dict(lbl_data(**keys), source="test", base_dir=Path.cwd()))


def _true_track(log, times: np.ndarray) -> np.ndarray:
    """The logged true position at ``times``, linear between ticks (the path the loop solves on)."""
    return np.column_stack([np.interp(times, log.t, log[axis]) for axis in ("x", "y", "z")])


@pytest.fixture(scope="module")
def noisy():
    """300 s with dropout and reflected replies."""
    return fly_lbl(positioning={"dropout": 0.1, "multipath": {"probability": 0.05, "extra_path": [2.0, 30.0]}})


@pytest.fixture(scope="module")
def exact():
    """The same mission with exact ranges (no error, nothing lost or reflected)."""
    return fly_lbl(positioning={"range_sigma": 0.0})


def test_positions_of_the_ranges_are_the_true_track(noisy):
    """The ranges table's positions at the interrogation and the reception are the log's true state there (at the
    interrogation's tick; linear between ticks at the reception). Planted: the estimate stored as the emission
    position (off by the navigation error, decimetres); the reception's position taken at the tick's end."""
    ranges, log = noisy.ranges, noisy.log
    np.testing.assert_allclose(ranges[["x_emit", "y_emit", "z_emit"]].to_numpy(),
                               _true_track(log, ranges.t_emit.to_numpy()), atol=1e-9)
    received = ranges[ranges.t_receive.notna()]
    np.testing.assert_allclose(received[["x_receive", "y_receive", "z_receive"]].to_numpy(),
                               _true_track(log, received.t_receive.to_numpy()), atol=1e-9)


def test_every_reply_meets_the_acoustic_condition_on_the_true_track(exact):
    """c (t_receive - t_emit - turnaround) = |p(t_emit) - b| + |p(t_receive) - b| with p the logged true track and
    c = 1500 m/s, to 1e-9 m; so the measured range, with no error, is half of it. Planted: the reply solved at the
    vehicle's position at the interrogation (0.6 m off at 300 m and 1 m/s), the turnaround left out (15 m off
    for A), the one-way time doubled instead of the two paths summed."""
    ranges, log = exact.ranges, exact.log
    received = ranges[ranges.t_receive.notna()]
    assert len(received) > 400
    where = np.array([b["position"] for b in BEACONS])[received.beacon.map({"A": 0, "B": 1, "C": 2})]
    turnaround = received.beacon.map({"A": 0.02, "B": 0.0, "C": 0.0}).to_numpy()
    out = np.linalg.norm(_true_track(log, received.t_emit.to_numpy()) - where, axis=1)
    back = np.linalg.norm(_true_track(log, received.t_receive.to_numpy()) - where, axis=1)
    np.testing.assert_allclose(1500.0 * (received.t_receive - received.t_emit - turnaround), out + back, atol=1e-9)
    np.testing.assert_allclose(received.range, 0.5 * (out + back), atol=1e-9)
    # the vehicle moved during the ping: the two legs differ by up to a travel time's run (0.2 s x 1 m/s)
    assert np.max(np.abs(out - back)) > 0.15


def test_interrogations_follow_the_schedule():
    """Sequential: beacon j of 3 at n P + j P / 3 (rounded to a tick), n from 1; simultaneous: every beacon at n P.
    Planted: the cycle starting at t = 0; the sequential offsets left out."""
    for schedule in ("sequential", "simultaneous"):
        ranges = fly_lbl(positioning={"schedule": schedule, "ping_period": 3.0}, max_time=30.0).ranges
        cycles = np.arange(1, 11)
        offsets = {"A": 0.0, "B": 1.0, "C": 2.0} if schedule == "sequential" else {"A": 0.0, "B": 0.0, "C": 0.0}
        for name, offset in offsets.items():
            expected = np.round((cycles * 3.0 + offset) / PERIOD) * PERIOD
            times = ranges.t_emit[ranges.beacon == name].to_numpy()
            np.testing.assert_allclose(times, expected[expected <= 30.0 + 1e-9], atol=1e-9)


def test_range_errors_dropout_and_reflections_match_the_configuration(noisy):
    """From the mission's keys (range_sigma 0.3 m, dropout 0.1, multipath 0.05 with extra path in [2, 30] m),
    against the truth (range - true_range): lost replies within the binomial 99.9 % bounds; direct replies'
    errors with a variance within the chi-square 99.9 % bounds of 0.3^2; reflected ones (error > 1 m) at the
    binomial rate of 0.05 and half their extra path within [1, 15] m. Planted: the reflected path added whole
    (up to 30 m), the dropout drawn as 1 - dropout, the error drawn with sigma^2."""
    ranges = noisy.ranges
    made = len(ranges)
    lost = int((ranges.status == "lost").sum())
    low, high = stats.binom.ppf([0.0005, 0.9995], made, 0.1)
    assert low <= lost <= high, (lost, made)
    received = ranges[ranges.t_receive.notna()]
    error = (received.range - received.true_range).to_numpy()
    reflected = error > 1.0
    low, high = stats.binom.ppf([0.0005, 0.9995], len(error), 0.05)
    assert low <= reflected.sum() <= high, (int(reflected.sum()), len(error))
    assert np.all((error[reflected] > 1.0 - 1.5) & (error[reflected] < 15.0 + 1.5))
    direct = error[~reflected]
    dof = direct.size
    variance_low, variance_high = 0.09 * stats.chi2.ppf([0.0005, 0.9995], dof) / dof
    assert variance_low <= np.mean(direct ** 2) <= variance_high, np.mean(direct ** 2)


def test_a_sound_speed_error_biases_each_range_by_its_ratio():
    """Assumed 1,515 m/s in water of 1,500: range = 1515 / 1500 x true_range, a bias of c_err / c x the range
    (exact ranges otherwise). Planted: the water's speed used for the conversion (no bias)."""
    ranges = fly_lbl(positioning={"range_sigma": 0.0, "assumed_sound_speed": 1515.0}, max_time=60.0).ranges
    received = ranges[ranges.t_receive.notna()]
    np.testing.assert_allclose(received.range - received.true_range, 15.0 / 1500.0 * received.true_range,
                               rtol=1e-9, atol=1e-9)


def test_a_beacon_beyond_max_range_never_replies():
    """A beacon 2 km away with max_range 1 km: every interrogation of it is beyond_range, the others reply.
    Planted: the range checked at the reception only; max_range ignored."""
    far = [*BEACONS, {"name": "far", "position": [2000.0, 0.0, 30.0]}]
    ranges = fly_lbl(positioning={"beacons": far, "max_range": 1000.0}, max_time=40.0).ranges
    assert set(ranges.status[ranges.beacon == "far"]) == {"beyond_range"}
    assert ranges.t_receive[ranges.beacon == "far"].isna().all()
    assert set(ranges.status[ranges.beacon != "far"]) <= {"accepted", "rejected", "travelling"}


def test_no_reply_inside_an_outage():
    """Interrogations made inside [positioning] outages are lost; none outside is. Planted: outages ignored."""
    ranges = fly_lbl(positioning={"outages": [[10.0, 20.0]]}, max_time=40.0).ranges
    inside = (ranges.t_emit >= 10.0) & (ranges.t_emit < 20.0)
    assert inside.sum() == 15 and set(ranges.status[inside]) == {"lost"}
    assert "lost" not in set(ranges.status[~inside])


def _navigation_rms(result, after: float = 30.0) -> float:
    log = result.log
    keep = (log.t > after) & (log.t < log.t[-1])
    return float(np.sqrt(np.mean((log["x_est"][keep] - log["x"][keep]) ** 2
                                 + (log["y_est"][keep] - log["y"][keep]) ** 2)))


def test_the_filter_tracks_the_true_position_on_ranges(noisy):
    """The estimate from ranges alone (no fixes) stays within a metre of the truth, from a start 2 m off, with
    10 % lost and 5 % reflected replies: measured RMS 0.2-0.3 m. Planted: the range's Jacobian's sign flipped
    (the estimate diverges), the ranges not applied (dead reckoning: metres of drift in the current)."""
    assert _navigation_rms(noisy) < 1.0
    assert set(noisy.ranges.status) >= {"accepted", "rejected", "lost"}


@pytest.mark.parametrize("seed", [8, 10])
def test_the_gate_keeps_reflected_replies_out(seed):
    """With 5 % reflected replies the gated filter's navigation error is within 1.2 x that of the same flight with
    none (the issue's figure; measured 0.95-1.12 x over seeds 7-14), while the same filter with the gate wide open
    is not (measured 5-9 x). Seeds 8 and 10 are those that once failed: a reflected reply let in by a 1 m gate
    floor during convergence (seed 8: the filter then held the mirror image of two beacons, 439 m off), and the
    rejections counted across beacons (seed 10: one beacon along the track kept being accepted, so the other two
    were refused for good while the misled current carried the estimate away, 107 m off). Planted: the gate
    never rejecting; a floor of 1 m; the rejections in a row counted over every beacon; reopen leaving the
    current's covariance."""
    reflections = {"multipath": {"probability": 0.05, "extra_path": [2.0, 30.0]}}
    clean = _navigation_rms(fly_lbl(max_time=400.0, seed=seed))
    gated = _navigation_rms(fly_lbl(positioning=reflections, max_time=400.0, seed=seed))
    open_gate = _navigation_rms(fly_lbl(positioning=reflections, max_time=400.0, seed=seed,
                                        estimator={"range_gate": 1e6}))
    assert gated < 1.2 * clean, (gated, clean)
    assert open_gate > 2.0 * clean, (open_gate, clean)


@pytest.mark.parametrize("change, words", [
    ({"beacons": [BEACONS[0], {**BEACONS[1], "name": "A"}]}, ["positioning.beacons[1].name", "'A'"]),
    ({"beacons": [{**BEACONS[0], "turnaround": 3.0}, BEACONS[1]]}, ["positioning.beacons[0].turnaround", "3.0",
                                                                     "ping_period"]),
    ({"sound_speed": 340.0}, ["positioning.sound_speed", "340", "1,300"]),
    ({"sound_speed": [[0.0, 1500.0], [0.0, 1490.0]]}, ["positioning.sound_speed", "[0.0, 1490.0]", "increase"]),
    ({"assumed_sound_speed": 2000.0}, ["positioning.assumed_sound_speed", "2000", "1,800"]),
    ({"multipath": {"probability": 0.1, "extra_path": [30.0, 2.0]}}, ["positioning.multipath.extra_path", "min <= max"]),
    ({"beacons": []}, ["positioning.beacons = []", "at least 1 entry"]),
    ({"kind": "sonar"}, ["positioning.kind = 'sonar'", "'fix', 'lbl', 'usbl'"]),
    ({"ping_period": 0.02}, ["positioning.ping_period", "0.02", "0.03"]),
    ({"schedule": "round_robin"}, ["positioning.schedule", "round_robin"]),
])
def test_bad_lbl_keys_are_refused_by_name(change, words):
    """Each bad key is refused naming itself and its value (and what is allowed). Planted: a check left out."""
    with pytest.raises(InputError) as caught:
        mission_from_dict(lbl_data(positioning=change), source="test.toml", base_dir=Path.cwd())
    message = str(caught.value)
    for word in words:
        assert word in message, (word, message)


def test_an_estimator_that_takes_no_ranges_is_refused_with_lbl():
    """[estimator] kind = "kalman" takes fixes only: with LBL it is refused, naming the estimators that take
    ranges; dead reckoning (takes nothing) is accepted. Planted: the check left out (the filter would fly on
    dead reckoning, every range "unused")."""
    with pytest.raises(InputError) as caught:
        mission_from_dict(lbl_data(estimator={"kind": "kalman"}), source="test.toml", base_dir=Path.cwd())
    assert "estimator.kind = 'kalman'" in str(caught.value) and "range_ekf" in str(caught.value)
    mission_from_dict(lbl_data(estimator={"kind": "dead_reckoning"}), source="test.toml", base_dir=Path.cwd())


def test_the_range_filter_is_consistent_over_monte_carlo_runs():
    """20 runs of 300 s on ranges (seeds 100-119; the estimator told the truth's current is constant,
    current_noise 1e-5): at each 10 s from 40 s the run-averaged normalised estimation error squared (x and y each
    over its own sigma, whose sum has mean 2 whatever their correlation) lies inside its 95 % chi-square band
    (2N degrees of freedom) at 96 % of the times (asserted >= 80 %); the normalised innovations squared of every
    range average inside their 95 % band (measured 1.022); 95 % of ticks lie inside the filter's own 95 %
    region. Planted: the range's variance left out of S (NIS 3x); the Joseph update's measurement term dropped
    (the filter overconfident, NEES 10x); the displacement since the interrogation ignored."""
    runs, times = 20, np.arange(40.0, 300.0, 10.0)
    nees, nis, inside = [], [], []
    for seed in range(100, 100 + runs):
        result = fly_lbl(max_time=300.0, seed=seed, estimator={"current_noise": 1e-5})
        log = result.log
        rows = np.searchsorted(log.t, times)
        nees.append(((log["x_est"] - log["x"]) / log["sigma_x"])[rows] ** 2
                    + ((log["y_est"] - log["y"]) / log["sigma_y"])[rows] ** 2)
        keep = (log.t > 40.0) & (log.t < log.t[-1])
        squared = (((log["x_est"] - log["x"]) / log["sigma_x"]) ** 2 + ((log["y_est"] - log["y"]) / log["sigma_y"]) ** 2)
        inside.append(np.mean(squared[keep] <= stats.chi2.ppf(0.95, 2)))
        ranges = result.ranges
        offered = ranges[ranges.status.isin(["accepted", "rejected"]) & (ranges.t_emit > 40.0)]
        nis.append(offered.innovation.to_numpy() ** 2)
    averaged = np.mean(nees, axis=0)
    low, high = stats.chi2.ppf([0.025, 0.975], 2 * runs) / runs
    assert np.mean((averaged >= low) & (averaged <= high)) >= 0.8, averaged
    every = np.concatenate(nis)
    low, high = stats.chi2.ppf([0.025, 0.975], every.size) / every.size
    assert low <= every.mean() <= high, every.mean()
    assert 0.9 <= np.mean(inside) <= 0.99, np.mean(inside)


def test_the_estimate_figure_counts_the_ranges_of_a_run_on_lbl(noisy):
    """estimate.png of a run on LBL counts its ranges by status in its title (the ranges table's counts), not
    "fixes: none". Planted: the range counts not passed to the figure (its title said "fixes: none")."""
    from maresim.flight.mission_run import figure_inputs
    from maresim.report.mission_figures import mission_figure

    figure = mission_figure("estimate.png", **figure_inputs(noisy))
    title = figure.axes[0].get_title()
    counts = noisy.ranges.status.value_counts()
    assert "fixes" not in title and "ranges: " in title
    for status in ("accepted", "rejected", "lost"):
        assert f"{int(counts[status]):,} {status}" in title, title


def test_a_reopened_run_has_its_ranges(noisy, tmp_path):
    """maresim.open_run of a run on LBL gives its ranges (read from ranges.csv) equal to the flown ones, to the
    bit, and its estimate figure counts them. Planted: open_run leaving the ranges out (None; the figure said
    "fixes: none"); ranges.csv written with rounded floats."""
    import pandas as pd

    from maresim import open_run
    from maresim.flight.mission_run import write_outputs

    write_outputs(noisy, tmp_path / "run", plots=False)
    reopened = open_run(tmp_path / "run")
    pd.testing.assert_frame_equal(reopened.ranges, noisy.ranges, check_exact=True)
    title = reopened.plot("estimate").axes[0].get_title()
    assert f"{int((noisy.ranges.status == 'accepted').sum()):,} accepted" in title, title


def test_the_assumed_speed_of_a_profile_times_its_depths_right():
    """Without assumed_sound_speed, the vehicle converts with the profile's own mean in travel time: depth span
    over the integral of 1/c(z) (scipy's quadrature of the linear profile), 1,495.0 m/s here, not the mean of its
    points (1,498.3). Planted: the points' plain mean (the docstring once said weighted and the code was not)."""
    from scipy import integrate

    from maresim.sensing.lbl import LblPositioning

    profile = [[0.0, 1510.0], [50.0, 1495.0], [200.0, 1490.0]]
    positioning = LblPositioning(beacons=({"name": "A", "position": [0.0, 0.0, 30.0]},), sound_speed=profile)
    speed = lambda z: np.interp(z, [p[0] for p in profile], [p[1] for p in profile])  # noqa: E731
    travel, _ = integrate.quad(lambda z: 1.0 / speed(z), 0.0, 200.0, points=[50.0])
    assert positioning.assumed_speed == pytest.approx(200.0 / travel, rel=1e-12)


def test_the_range_filter_predicts_with_the_measured_depth_of_a_biased_gauge():
    """With a depth gauge 3 m off, each range is predicted from the filter's own estimate before it (the last
    tick's estimate predicted one period on), its own displacement since the interrogation, and the depths the
    gauge read at the interrogation and at the reception: recomputed from the log and the mission's beacons, to a
    nanometre. Planted: the true depth at the interrogation read instead of the measured one."""
    result = fly_lbl(max_time=120.0, sensors={"depth": {"sigma": 0.0, "bias": 3.0}})
    log, ranges = result.log, result.ranges
    taken = ranges[ranges["status"].isin(["accepted", "rejected"])]
    rows = np.ceil(taken["t_receive"].to_numpy() / PERIOD - 1e-9).astype(int)  # the tick it is offered at
    assert len(np.unique(rows)) == len(rows) >= 100  # one range a tick: the estimate before it is the last tick's
    emitted = np.rint(taken["t_emit"].to_numpy() / PERIOD).astype(int)
    before = rows - 1
    velocity = np.column_stack([log["vx_est"][before], log["vy_est"][before]])
    x = log["x_est"][before] + PERIOD * velocity[:, 0]
    y = log["y_est"][before] + PERIOD * velocity[:, 1]
    moved = (rows * PERIOD - taken["t_emit"].to_numpy())[:, None] * velocity
    beacons = np.array([b["position"] for b in BEACONS])[[["A", "B", "C"].index(name) for name in taken["beacon"]]]
    out = np.linalg.norm(np.column_stack([x - moved[:, 0], y - moved[:, 1], log["z_meas"][emitted]]) - beacons, axis=1)
    back = np.linalg.norm(np.column_stack([x, y, log["z_meas"][rows]]) - beacons, axis=1)
    assert np.allclose(log["z_meas"][rows] - log["z"][rows], 3.0)
    np.testing.assert_allclose(taken["predicted"], 0.5 * (out + back), rtol=0, atol=1e-9)
