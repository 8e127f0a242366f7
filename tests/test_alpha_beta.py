"""The alpha-beta tracker (maresim.navigation.alpha_beta) against closed forms and the true state.

Its gains against the alpha-beta filter's own relations and the explicit expressions of Bar-Shalom, Li and
Kirubarajan (2001, section 6.5); its error against the noise reduction ratio of a fixed-gain alpha-beta filter
driven by white fix noise alone (no current, a model that is right: the vehicle flies the nominal model),
sigma^2 (2 alpha^2 + 2 beta - 3 alpha beta) / (alpha (4 - 2 alpha - beta)); the variance it reports against the
steady state of its own gains under the Kalman filter's model, solved here in numpy; a ramp (a constant current
it must find, no lag behind it); and the mission file's choice and errors, which the registry gives it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from maresim.errors import InputError
from maresim.flight.mission_run import fly
from maresim.mission.loading import mission_from_dict
from maresim.navigation.alpha_beta import tracking_gains

SIGMA, FIX_PERIOD, CONTROL_PERIOD, POSITION_NOISE = 1.5, 4.0, 0.01, 1e-6


def current_noise_for(index: float) -> float:
    """The current_noise q whose tracking index is ``index``: lambda = q T^(3/2) / sigma."""
    return index * SIGMA / FIX_PERIOD ** 1.5


def textbook_gains(index: float) -> tuple[float, float]:
    """Bar-Shalom et al.'s explicit expressions of alpha and beta for the tracking index (section 6.5)."""
    root = np.sqrt(index * index + 8.0 * index)
    return (-(index * index + 8.0 * index - (index + 4.0) * root) / 8.0,
            (index * index + 4.0 * index - index * root) / 4.0)


def line(kind: str, index: float, max_time: float, current=None, seed: int = 5):
    """A straight line at 2 m, 0.8 m/s, fixes of SIGMA every FIX_PERIOD s, the estimator's index ``index``."""
    data = {
        "name": "alpha-beta", "vehicle": "mares", "seed": seed, "max_time": max_time,
        "start": {"position": [0.0, 0.0, 2.0], "attitude_deg": [0.0, 0.0, 30.0]},
        "positioning": {"rate_hz": 1.0 / FIX_PERIOD, "sigma": SIGMA},
        "estimator": {"kind": kind, "current_noise": current_noise_for(index), "position_noise": POSITION_NOISE},
        "legs": [{"name": "line", "vertical": {"mode": "depth", "depth": 2.0},
                  "horizontal": {"mode": "line", "start": [0.0, 20.0], "end": [4000.0, 1220.0], "u": 0.8}}],
    }
    if current is not None:
        data["current"] = {"velocity": [*current, 0.0]}
    return fly(mission_from_dict(data, source="test", base_dir=Path.cwd()))


def after_fixes(log, settled: float):
    """The rows of the ticks a fix was accepted at, after ``settled`` s."""
    accepted = log["fix_status"] == log.categories["fix_status"].index("accepted")
    return accepted & (log.t > settled)


@pytest.fixture(scope="module")
def still():
    """λ = 1 in still water over 4000 s (1,000 fixes)."""
    return line("alpha_beta", 1.0, 4000.0)


@pytest.mark.parametrize("index", [1e-3, 0.1, 1.0, 10.0, 300.0])
def test_gains_are_the_textbooks(index):
    """alpha, beta of the tracking index equal the textbook's explicit expressions and satisfy its relations
    lambda^2 = beta^2 / (1 - alpha) and beta = 2 (2 - alpha) - 4 sqrt(1 - alpha) (planted: u the larger root of
    the quadratic, which gives alpha < 0)."""
    alpha, beta = tracking_gains.py_func(index)
    expected_alpha, expected_beta = textbook_gains(index)
    assert alpha == pytest.approx(expected_alpha, rel=1e-7, abs=1e-12)
    assert beta == pytest.approx(expected_beta, rel=1e-6, abs=1e-12)
    assert index * index == pytest.approx(beta * beta / (1.0 - alpha), rel=1e-6)
    assert beta == pytest.approx(2.0 * (2.0 - alpha) - 4.0 * np.sqrt(1.0 - alpha), rel=1e-6, abs=1e-12)


def test_error_variance_is_the_noise_reduction_ratio(still):
    """The estimate's error against the truth right after each fix has the variance of a fixed-gain alpha-beta
    filter driven by white fix noise (the closed form of the module's docstring), pooled over both axes
    (measured 0.97 times it; planted: the velocity gain beta without the division by T gives 2.34 times it)."""
    log = still.log
    rows = after_fixes(log, 200.0)
    assert rows.sum() > 900
    errors = np.concatenate([(log["x_est"] - log["x"])[rows], (log["y_est"] - log["y"])[rows]])
    alpha, beta = textbook_gains(1.0)
    ratio = (2.0 * alpha ** 2 + 2.0 * beta - 3.0 * alpha * beta) / (alpha * (4.0 - 2.0 * alpha - beta))
    assert np.mean(errors ** 2) / (ratio * SIGMA ** 2) == pytest.approx(1.0, abs=0.15)


def steady_state_after_fix(index: float) -> np.ndarray:
    """The 2 x 2 covariance (position, current) of one axis right after a fix, in the steady state of the fixed
    gains: the Kalman filter's prediction tick by tick (F = [[1, dt], [0, 1]], Q = diag(q_x^2, q_c^2) dt), then
    the Joseph form with K = [alpha, beta / T], iterated to its fixed point."""
    alpha, beta = textbook_gains(index)
    gain, h = np.array([[alpha], [beta / FIX_PERIOD]]), np.array([[1.0, 0.0]])
    step = np.array([[1.0, CONTROL_PERIOD], [0.0, 1.0]])
    noise = np.diag([POSITION_NOISE ** 2, current_noise_for(index) ** 2]) * CONTROL_PERIOD
    ticks = int(round(FIX_PERIOD / CONTROL_PERIOD))
    covariance = np.eye(2)
    for _ in range(200):
        for _ in range(ticks):
            covariance = step @ covariance @ step.T + noise
        keep = np.eye(2) - gain @ h
        covariance = keep @ covariance @ keep.T + gain @ gain.T * SIGMA ** 2
    return covariance


def test_reported_sigma_is_its_gains_steady_state(still):
    """sigma_x and sigma_y logged right after a fix are the steady state of its fixed gains under the Kalman
    filter's model (solved above), and never below the Kalman filter's on the same mission (planted: the
    update P <- (1 - alpha) P, the Kalman form that holds only for the optimal gain, is 2.0 % off; the index
    with T^2 instead of T^(3/2), 3.3 % off; measured within 2e-8 of it, and 1.3050 m against the Kalman
    filter's 1.3049 m)."""
    log = still.log
    rows = after_fixes(log, 3000.0)
    expected = np.sqrt(steady_state_after_fix(1.0)[0, 0])
    np.testing.assert_allclose(log["sigma_x"][rows], expected, rtol=1e-6)
    np.testing.assert_allclose(log["sigma_y"][rows], expected, rtol=1e-6)
    kalman = line("kalman", 1.0, 400.0).log
    assert np.all(kalman["sigma_x"][after_fixes(kalman, 300.0)] <= expected)


def test_a_constant_current_is_found_without_lag():
    """With a current of (0.2, -0.1) m/s (the mission's), the current estimate settles on it and the position
    error has no lag (a ramp, which an alpha-beta filter follows with no steady-state error); measured within
    0.001 m/s and 0.17 m (planted: no current correction, beta = 0: the current estimate stays 0 and the position
    lags by metres; the innovation's sign flipped on the current: it diverges)."""
    log = line("alpha_beta", 0.1, 2000.0, current=(0.2, -0.1)).log
    settled = (log.t > 600.0) & (log.t < log.t[-1])
    assert np.mean(log["current_x_est"][settled]) == pytest.approx(0.2, abs=0.02)
    assert np.mean(log["current_y_est"][settled]) == pytest.approx(-0.1, abs=0.02)
    assert abs(np.mean((log["x_est"] - log["x"])[settled])) < 0.5
    assert abs(np.mean((log["y_est"] - log["y"])[settled])) < 0.5


def _mission(**changes) -> dict:
    data = {
        "name": "alpha-beta", "vehicle": "mares", "seed": 1, "max_time": 10.0,
        "start": {"position": [0.0, 0.0, 2.0], "attitude_deg": [0.0, 0.0, 0.0]},
        "positioning": {"rate_hz": 0.5, "sigma": 1.5},
        "estimator": {"kind": "alpha_beta"},
        "legs": [{"name": "line", "vertical": {"mode": "depth", "depth": 2.0},
                  "horizontal": {"mode": "heading", "heading_deg": 0.0, "u": 0.8}}],
    }
    data.update(changes)
    return data


def test_the_mission_file_chooses_it_and_its_errors_name_the_key():
    """``[estimator] kind = "alpha_beta"`` validates; a misspelt kind is refused naming alpha_beta among the
    known ones; a current_noise of 0 (an index of 0: gains of 0) is refused naming the key; with LBL ranges it
    is refused naming the estimators that take them (all derived from the registry line)."""
    assert mission_from_dict(_mission(), source="t.toml", base_dir=Path.cwd()).mission.estimator_kind == "alpha_beta"
    with pytest.raises(InputError, match="alpha_beta"):
        mission_from_dict(_mission(estimator={"kind": "alpha-beta"}), source="t.toml", base_dir=Path.cwd())
    with pytest.raises(InputError, match="estimator.current_noise"):
        mission_from_dict(_mission(estimator={"kind": "alpha_beta", "current_noise": 0.0}), source="t.toml",
                          base_dir=Path.cwd())
    lbl = {"kind": "lbl", "beacons": [{"name": name, "position": position} for name, position in
                                      (("A", [0.0, 0.0, 20.0]), ("B", [100.0, 0.0, 20.0]), ("C", [0.0, 100.0, 20.0]))]}
    with pytest.raises(InputError, match="alpha_beta.*range_ekf"):
        mission_from_dict(_mission(positioning=lbl), source="t.toml", base_dir=Path.cwd())
