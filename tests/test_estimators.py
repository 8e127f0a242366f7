"""The estimator contract (maresim.navigation.contract) and its second estimator, dead reckoning, against closed
forms and the true state; the Kalman filter behind the same contract is held by tests/test_golden_logs.py and
tests/test_positioning.py.

Dead reckoning integrates the process model's velocity through the water: in still water, where the velocity
through the water is the velocity over the ground, its estimate follows the true track from the start fix's
error, its sigma is sqrt(initial_sigma^2 + position_noise^2 t), and no fix moves it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from maresim.errors import InputError
from maresim.flight.mission_run import fly
from maresim.mission.loading import mission_from_dict
from maresim.navigation.registry import ESTIMATOR_NAMES

INITIAL_SIGMA, POSITION_NOISE = 2.0, 0.05


def still_water_line(estimator: dict | None = None, positioning: dict | None = None, current=None):
    """A line at 2 m depth, 0.8 m/s, 300 s, on acoustic fixes (paper's 0.5 Hz, 1.5 m unless given)."""
    data = {
        "name": "dead-reckoning", "vehicle": "mares", "seed": 4, "max_time": 300.0,
        "start": {"position": [0.0, 0.0, 2.0], "attitude_deg": [0.0, 0.0, 30.0]},
        "positioning": {"rate_hz": 0.5, "sigma": 1.5, **(positioning or {})},
        "estimator": {"kind": "dead_reckoning", "initial_sigma": INITIAL_SIGMA, "position_noise": POSITION_NOISE,
                      **(estimator or {})},
        "legs": [{"name": "line", "vertical": {"mode": "depth", "depth": 2.0},
                  "horizontal": {"mode": "line", "start": [0.0, 20.0], "end": [400.0, 120.0], "u": 0.8}}],
    }
    if current is not None:
        data["current"] = {"velocity": current}
    return fly(mission_from_dict(data, source="test", base_dir=Path.cwd()))


@pytest.fixture(scope="module")
def reckoned():
    return still_water_line()


def test_dead_reckoning_follows_the_true_track_in_still_water(reckoned):
    """Its error stays the start fix's error: the estimate moves as the vehicle does (planted: the prediction
    without the east velocity, or with the velocity's sign flipped, drifts tens of metres)."""
    log = reckoned.log
    assert reckoned.status == "time_limit"
    error_x, error_y = log["x_est"] - log["x"], log["y_est"] - log["y"]
    start = np.hypot(error_x[0], error_y[0])
    assert start > 0.1  # the start fix's error, drawn with initial_sigma (2.7 m here)
    drift = np.hypot(error_x - error_x[0], error_y - error_y[0])[:-1]  # the last row is the final state
    assert np.hypot(log["x"][-2] - log["x"][0], log["y"][-2] - log["y"][0]) > 200.0  # it did travel
    assert drift.max() < 0.01  # measured 0.0035 m over 225 m


def test_dead_reckoning_sigma_grows_by_the_process_noise(reckoned):
    """sigma(t) = sqrt(initial_sigma^2 + position_noise^2 t) from the mission's values (planted: the growth by
    q dt^2, or not at all, or a fix that shrinks it)."""
    log = reckoned.log
    rows = slice(0, -1)
    expected = np.sqrt(INITIAL_SIGMA ** 2 + POSITION_NOISE ** 2 * log.t[rows])
    np.testing.assert_allclose(log["sigma_x"][rows], expected, rtol=1e-9)
    np.testing.assert_allclose(log["sigma_y"][rows], expected, rtol=1e-9)


def test_dead_reckoning_takes_no_fix():
    """Wild, lost or exact fixes leave every column but the fixes' own as they were (planted: a correct that
    updates the position); every fix that arrived is logged as unused."""
    exact = still_water_line(positioning={"sigma": 0.0})
    wild = still_water_line(positioning={"sigma": 5.0, "outlier_probability": 0.5, "dropout": 0.3})
    for column in ("x", "y", "psi", "x_est", "y_est", "sigma_x", "vx_est", "current_x_est"):
        np.testing.assert_array_equal(exact.log[column], wild.log[column], err_msg=column)
    labels = wild.log.categories["fix_status"]
    statuses = {labels[int(code)] for code in wild.log["fix_status"]}
    assert statuses == {"none", "unused", "lost"}
    assert np.all(np.isfinite(wild.log["fix_x"][wild.log["fix_status"] == labels.index("unused")]))


def test_dead_reckoning_in_a_current_drifts_with_it():
    """It holds no current: in a 0.2 m/s current its error grows by the current times the time (the closed
    form of still-water reckoning in moving water), where the Kalman filter's stays within metres (planted:
    a dead reckoning that reads the true current)."""
    current = (0.2, 0.0, 0.0)
    reckoned = still_water_line(current=current)
    log = reckoned.log
    drift = (log["x_est"] - log["x"]) - (log["x_est"][0] - log["x"][0])
    expected = -current[0] * log.t
    assert abs(drift[-2] - expected[-2]) < 1.2e-4 * abs(expected[-2])  # measured 4.0e-5 of 60 m
    kalman = still_water_line(estimator={"kind": "kalman"}, current=current)
    assert np.abs(kalman.log["x_est"] - kalman.log["x"]).max() < 5.0  # measured 1.7 m


def test_an_unknown_estimator_is_refused_naming_the_known_ones():
    """A misspelt kind is an InputError naming the key, the value and every registered estimator (planted: a
    Literal of the first name alone, or a kind silently defaulted)."""
    with pytest.raises(InputError) as caught:
        still_water_line(estimator={"kind": "kalmann"})
    message = str(caught.value)
    assert "estimator.kind" in message and "kalmann" in message
    for name in ESTIMATOR_NAMES:
        assert name in message



def test_the_documentation_names_every_estimator():
    """docs/missions.md lists every registered estimator as a value of ``kind`` (planted: a registry line for an
    estimator the page does not name)."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "missions.md").read_text()
    section = text[text.index("### `[estimator]`"):]
    row = next(line for line in section.splitlines() if line.startswith("| `kind`"))
    assert [name for name in ESTIMATOR_NAMES if f'`"{name}"`' not in row] == []
