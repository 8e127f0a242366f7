"""USBL positioning in the loop ([positioning] kind = "usbl": maresim.sensing.usbl, maresim.sim.usbl): the
interrogations against the physics of the true track and of the transceiver's line, the fixes against closed
forms and the mission file's configuration, the estimator's use of them against a Kalman filter written here.

The independent sources: the log's true state (the plant's), linear between ticks; the transceiver's position
from the mission file (position + t velocity); the acoustic condition of water of constant speed c, a signal
leaving point a at t_a reaches b at t_b when c (t_b - t_a) = |a - b|; the mission's keys (sigmas, dropout,
multipath, delay); an independent Kalman filter (numpy) fed the table's fixes and the log's velocities.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from maresim.errors import InputError
from maresim.flight.mission_run import fly
from maresim.mission.loading import mission_from_dict
from maresim.sensing.travel_time import usbl_point
from maresim.sensing.usbl import fix_covariance
from kalman_replay import kalman_replay

PERIOD = 0.01  # the shipped gains' control period (s)
SOUND = 1500.0
TRANSCEIVER = {"position": [0.0, 0.0, 0.5], "velocity": [0.5, 0.3]}
TURNAROUND = 0.05


def usbl_data(positioning: dict | None = None, max_time: float = 300.0, seed: int = 7, estimator=None) -> dict:
    """A line at 5 m depth, 1 m/s, away from a transceiver moving on its own line, on USBL fixes."""
    data = {
        "name": "usbl", "vehicle": "mares", "seed": seed, "max_time": max_time,
        "start": {"position": [20.0, 20.0, 5.0], "attitude_deg": [0.0, 0.0, 30.0], "velocity": [1.0, 0.0, 0.0]},
        "current": {"velocity": [0.1, 0.15, 0.0]},
        "positioning": {"kind": "usbl", "transceiver": TRANSCEIVER, "turnaround": TURNAROUND, "delay": 0.8,
                        **(positioning or {})},
        "legs": [{"name": "line", "vertical": {"mode": "depth", "depth": 5.0},
                  "horizontal": {"mode": "line", "start": [20.0, 20.0], "end": [260.0, 180.0], "u": 1.0}}],
    }
    if estimator is not None:
        data["estimator"] = estimator
    return data


def fly_usbl(**keys):
    return fly(mission_from_dict(usbl_data(**keys), source="test", base_dir=Path.cwd()))


NOISY = {"range_sigma": 0.2, "bearing_sigma_deg": 1.0, "elevation_sigma_deg": 1.0, "dropout": 0.1,
         "multipath": {"probability": 0.05, "extra_path": [2.0, 20.0]}}


#: The noisy run's delay: a fix's arrival falls on the next fix's tick of validity while the reply takes 1 - 0.93 s
#: (105 m, passed at about 60 s), so that the replay must keep the estimate of that tick again (test_the_filter_...).
NOISY_DELAY = 0.93


@pytest.fixture(scope="module")
def noisy():
    """300 s with the issue's errors, dropout and reflected replies."""
    return fly_usbl(positioning={**NOISY, "delay": NOISY_DELAY})


@pytest.fixture(scope="module")
def exact():
    """The same mission with exact measurements (nothing lost or reflected)."""
    return fly_usbl(positioning={"range_sigma": 0.0, "bearing_sigma_deg": 0.0, "elevation_sigma_deg": 0.0})


def _track(log, times: np.ndarray) -> np.ndarray:
    """The logged true position at ``times``, linear between ticks (the path the loop solves on)."""
    return np.column_stack([np.interp(times, log.t, log[axis]) for axis in ("x", "y", "z")])


def _transceiver(times: np.ndarray) -> np.ndarray:
    """The transceiver at ``times``, from the mission's keys."""
    position, velocity = np.array(TRANSCEIVER["position"]), np.array([*TRANSCEIVER["velocity"], 0.0])
    return position + times[:, None] * velocity


def _solved(fixes):
    return fixes[fixes["status"].isin(["accepted", "rejected", "reset", "unused"])]


def test_each_fix_describes_the_true_track_at_the_reply(noisy):
    """The position a fix describes is the logged true track at the reply's departure. Planted: the position at
    the end of the tick (not interpolated) taken."""
    fixes = _solved(noisy.usbl_fixes)
    assert len(fixes) >= 200
    np.testing.assert_allclose(fixes[["x_true", "y_true", "z_true"]].to_numpy(),
                               _track(noisy.log, fixes["t_reply"].to_numpy()), atol=1e-9)


def test_both_legs_meet_the_acoustic_condition_on_the_moving_transceiver(exact):
    """Outward: from the transceiver at the interrogation to the vehicle where it hears it (a turnaround before
    its reply); back: from the vehicle at its reply to the transceiver where it then is, c dt = distance each,
    to a micrometre. Planted: the reply's reception solved with the transceiver held where it was when the reply
    left (its motion ignored)."""
    fixes = _solved(exact.usbl_fixes)
    emit, reply, receive = (fixes[name].to_numpy() for name in ("t_emit", "t_reply", "t_receive"))
    heard = reply - TURNAROUND
    outward = np.linalg.norm(_track(exact.log, heard) - _transceiver(emit), axis=1)
    back = np.linalg.norm(_track(exact.log, reply) - _transceiver(receive), axis=1)
    np.testing.assert_allclose(SOUND * (heard - emit), outward, atol=1e-6)
    np.testing.assert_allclose(SOUND * (receive - reply), back, atol=1e-6)
    np.testing.assert_allclose(fixes[["x_transceiver", "y_transceiver", "z_transceiver"]].to_numpy(),
                               _transceiver(receive), atol=1e-9)


def test_an_exact_fix_is_the_mean_range_along_the_true_direction(exact):
    """Without error, the transceiver's fix is the point at half the round trip's path in the direction the reply
    came from: its error is (outward - back) / 2 along that direction (the vehicle moved during the round trip),
    to a micrometre. Planted: the range computed without the turnaround subtracted; the fix computed from where the
    transceiver was when the reply left, not where it heard it."""
    fixes = _solved(exact.usbl_fixes)
    emit, reply, receive = (fixes[name].to_numpy() for name in ("t_emit", "t_reply", "t_receive"))
    head, where = _transceiver(receive), _track(exact.log, reply)
    outward = np.linalg.norm(_track(exact.log, reply - TURNAROUND) - _transceiver(emit), axis=1)
    back = np.linalg.norm(where - head, axis=1)
    expected = head + (0.5 * (outward + back) / back)[:, None] * (where - head)
    np.testing.assert_allclose(fixes[["fix_x", "fix_y", "fix_z"]].to_numpy(), expected, atol=1e-6)
    error = np.linalg.norm(fixes[["fix_x", "fix_y", "fix_z"]].to_numpy() - where, axis=1)
    assert 0.001 < error.max() < 0.2  # measured 0.04 m: 1 m/s over a 0.1 s round trip, halved


def _measured_errors(run):
    """Each solved fix's errors of range, bearing and elevation against the closed form of its true geometry."""
    fixes = _solved(run.usbl_fixes)
    emit, reply, receive = (fixes[name].to_numpy() for name in ("t_emit", "t_reply", "t_receive"))
    head, where = _transceiver(receive), _track(run.log, reply)
    outward = np.linalg.norm(_track(run.log, reply - TURNAROUND) - _transceiver(emit), axis=1)
    offset = where - head
    back = np.linalg.norm(offset, axis=1)
    bearing = np.arctan2(offset[:, 1], offset[:, 0])
    elevation = np.arctan2(offset[:, 2], np.hypot(offset[:, 0], offset[:, 1]))
    range_error = fixes["range"].to_numpy() - 0.5 * (outward + back)
    bearing_error = np.angle(np.exp(1j * (np.radians(fixes["bearing_deg"].to_numpy()) - bearing)))
    elevation_error = np.radians(fixes["elevation_deg"].to_numpy()) - elevation
    return fixes, range_error, bearing_error, elevation_error


def test_errors_losses_and_reflections_match_the_configuration(noisy):
    """Range, bearing and elevation errors (direct replies) have the configured sigmas (chi-square, 99.9 %) and no
    bias (3.3 standard errors); a reflected reply's range is long by half its extra path ([1, 10] m); dropout and
    reflection rates within binomial 99.9 % bounds. Planted: the bearing's error drawn in degrees as radians; a
    reflected reply's extra path added to the range whole."""
    fixes, range_error, bearing_error, elevation_error = _measured_errors(noisy)
    direct = ~fixes["reflected"].to_numpy()
    for error, sigma in ((range_error, 0.2), (bearing_error, math.radians(1.0)),
                         (elevation_error, math.radians(1.0))):
        sample = error[direct]
        n = sample.size
        low, high = stats.chi2.ppf([0.0005, 0.9995], n) / n
        assert low <= np.mean(sample ** 2) / sigma ** 2 <= high, (np.mean(sample ** 2) / sigma ** 2, low, high)
        assert abs(sample.mean()) <= 3.3 * sigma / math.sqrt(n)
    long = range_error[~direct]
    assert long.size >= 3 and np.all((long > 1.0 - 0.8) & (long < 10.0 + 0.8))  # +- 4 range sigmas
    table = noisy.usbl_fixes
    made = len(table) - np.count_nonzero(table["status"] == "travelling")
    for rate, count in ((0.1, np.count_nonzero(table["status"] == "lost")),
                        (0.05 * 0.9, np.count_nonzero(table["reflected"] & (table["status"] != "lost")))):
        low, high = stats.binom.ppf([0.0005, 0.9995], made, rate)
        assert low <= count <= high, (rate, count, low, high)


def test_a_fix_reaches_the_vehicle_its_delay_after_the_reply_reaches_the_transceiver(noisy):
    """The fix arrives at the first control tick at or after reception + delay, and the log's fix on that tick is
    the table's. Planted: the delay counted from the interrogation."""
    fixes = _solved(noisy.usbl_fixes)
    wait = fixes["t_arrival"].to_numpy() - fixes["t_receive"].to_numpy()
    assert np.all((wait >= NOISY_DELAY - 1e-9) & (wait < NOISY_DELAY + PERIOD + 1e-9)), (wait.min(), wait.max())
    log = noisy.log
    rows = np.rint(fixes["t_arrival"].to_numpy() / PERIOD).astype(int)
    np.testing.assert_allclose(log["fix_x"][rows], fixes["fix_x"], rtol=0, atol=0)


def test_the_horizontal_covariance_is_the_geometry_of_the_angle_and_range_errors():
    """fix_covariance against the covariance of usbl_point's horizontal position under the three errors, by a
    central-difference Jacobian: J diag(sr^2, sb^2, se^2) J^T. Planted: the bearing's and elevation's sigmas
    swapped."""
    origin = np.array([3.0, -2.0, 0.5])
    for slant, bearing, elevation in ((400.0, 0.7, 0.3), (50.0, -2.5, 1.2), (800.0, 2.9, 0.05)):
        sigmas = (0.2, math.radians(1.0), math.radians(2.0))
        jacobian = np.empty((2, 3))
        for k, step in enumerate((1e-4, 1e-7, 1e-7)):
            delta = np.zeros(3)
            delta[k] = step
            plus = usbl_point(origin, *(np.array([slant, bearing, elevation]) + delta))
            minus = usbl_point(origin, *(np.array([slant, bearing, elevation]) - delta))
            jacobian[:, k] = (np.array(plus[:2]) - np.array(minus[:2])) / (2.0 * step)
        expected = jacobian @ np.diag(np.square(sigmas)) @ jacobian.T
        vx, cxy, vy = fix_covariance(slant, bearing, elevation, *sigmas)
        np.testing.assert_allclose([[vx, cxy], [cxy, vy]], expected, rtol=1e-5, atol=1e-9)


def _replayed_kalman(run):
    """kalman_replay of the run's USBL fixes: each valid at the tick its reply left in (its ceiling), arriving at
    its t_arrival, with its own covariance."""
    fixes = _solved(run.usbl_fixes)
    valid = np.ceil(fixes["t_reply"].to_numpy() / PERIOD - 1e-9).astype(int)
    arrival = np.rint(fixes["t_arrival"].to_numpy() / PERIOD).astype(int)
    return kalman_replay(run.log, run.mission.mission.estimator, PERIOD, valid, arrival,
                         fixes[["fix_x", "fix_y"]].to_numpy(), fixes[["var_x", "cov_xy", "var_y"]].to_numpy())


def test_the_filter_takes_each_fix_at_its_time_of_validity_as_a_kalman_filter_written_apart(noisy):
    """The loop's estimate equals, at every tick, a Kalman filter written here that applies each USBL fix, once
    arrived, at the tick its reply left (rewinding and replaying), with the fix's own covariance; and each fix's
    status is that filter's. Planted: the fix applied at its arrival; the estimate of a fix's valid tick not kept
    again after another fix's replay (the fix of the tick the later one rewinds to lost); the covariance taken as
    isotropic."""
    fixes = _solved(noisy.usbl_fixes)
    valid = np.ceil(fixes["t_reply"].to_numpy() / PERIOD - 1e-9).astype(int)
    arrival = np.rint(fixes["t_arrival"].to_numpy() / PERIOD).astype(int)
    assert len(np.intersect1d(valid, arrival)) >= 5  # the replay keeps a tick's estimate again (NOISY_DELAY)
    estimates, statuses = _replayed_kalman(noisy)
    np.testing.assert_allclose(estimates, np.column_stack([noisy.log["x_est"], noisy.log["y_est"]]), atol=1e-6)
    assert statuses == list(_solved(noisy.usbl_fixes)["status"])


def test_the_estimate_is_consistent_and_a_late_fix_costs_no_accuracy():
    """Over 4 seeds after 30 s, pooled: each axis's error within the filter's own 2 sigma on about 95 % of ticks
    (in [0.90, 0.999]; measured 0.96 in y, 0.99 in x) and its mean square over the filter's variance about 1 (in
    [0.4, 1.8]; measured 0.74 in x, 0.97 in y; a single run's errors are correlated over minutes, so the seeds are
    pooled); and a delay of 3 s (the vehicle 3 m on) leaves the error RMS within 1.5 times the 0.8 s one
    (measured 0.31 m both). Planted: the fix
    applied at its arrival; the bearing's sigma given to the filter in degrees."""
    pooled = {}
    for delay in (0.8, 3.0):
        errors, sigmas = [], []
        for seed in (1, 2, 3, 4):
            log = fly_usbl(positioning={**NOISY, "delay": delay}, seed=seed).log
            after = log.t >= 30.0
            errors.append(np.column_stack([(log["x_est"] - log["x"])[after], (log["y_est"] - log["y"])[after]]))
            sigmas.append(np.column_stack([log["sigma_x"][after], log["sigma_y"][after]]))
        error, sigma = np.concatenate(errors), np.concatenate(sigmas)
        inside = np.mean(np.abs(error) <= 2.0 * sigma, axis=0)
        normalised = np.mean((error / sigma) ** 2, axis=0)
        assert np.all((inside >= 0.90) & (inside <= 0.999)), (delay, inside)
        assert np.all((normalised >= 0.4) & (normalised <= 1.8)), (delay, normalised)
        pooled[delay] = math.sqrt(np.mean(np.sum(error ** 2, axis=1)))
    assert pooled[0.8] < 1.0 and pooled[3.0] <= 1.5 * pooled[0.8], pooled


@pytest.mark.parametrize("change, words", [
    ({"ping_period": 0.5}, ["positioning.ping_period = 0.5", "round trip", "0.7"]),
    ({"transceiver": {"position": [0.0, 0.0, 0.5], "velocity": [12.0, 0.0]}}, ["positioning.transceiver.velocity",
                                                                              "12", "10"]),
    ({"transceiver": {"position": [0.0, 0.0, 20000.0]}}, ["positioning.transceiver.position[2]", "20000"]),
    ({"bearing_sigma_deg": 45.0}, ["positioning.bearing_sigma_deg = 45.0", "30"]),
    ({"delay": 400.0}, ["positioning.delay = 400.0", "max_time"]),
    ({"transceiver": None}, ["positioning.transceiver"]),
    ({"beacons": []}, ["positioning.beacons", "unknown key"]),
])
def test_bad_usbl_keys_are_refused_by_name(change, words):
    """Each bad key is refused naming itself and its value (and what is allowed). Planted: a check left out."""
    data = usbl_data(positioning=change)
    data["positioning"] = {key: value for key, value in data["positioning"].items() if value is not None}
    with pytest.raises(InputError) as caught:
        mission_from_dict(data, source="test.toml", base_dir=Path.cwd())
    message = str(caught.value)
    for word in words:
        assert word in message, (word, message)


def test_a_reopened_run_has_its_usbl_fixes(tmp_path):
    """The fixes written to usbl_fixes.csv and read back by open_run equal the flown ones. Planted: the table left
    out of the folder."""
    from maresim import api

    flown = api.run(usbl_data(positioning=NOISY, max_time=30.0), out=tmp_path / "run", plots=False)
    reopened = api.open_run(tmp_path / "run")
    assert reopened.usbl_fixes is not None and len(reopened.usbl_fixes) == len(flown.usbl_fixes) >= 25
    np.testing.assert_allclose(reopened.usbl_fixes["fix_x"], flown.usbl_fixes["fix_x"], rtol=1e-15)
    assert list(reopened.usbl_fixes["status"]) == list(flown.usbl_fixes["status"])
