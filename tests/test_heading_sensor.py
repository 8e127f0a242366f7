"""The heading sensor (maresim.sensing.heading), one module and one registry line, against the mission's own
settings and the true state: its yaw error has the mission's bias and sigma while roll and pitch keep the
attitude sensor's; absent, the yaw read is the attitude's; its dropout and outliers, which it writes nothing
for (they come from its row of the sensor table, maresim.sensing.table), hold the last reading and throw the
reading off by the mission's sizes at the mission's rates.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import maresim
from maresim.errors import InputError
from maresim.sensing.draws import STREAMS
from maresim.sensing.registry import SENSORS

DEGREE = math.pi / 180.0
ATTITUDE_SIGMA_DEG = 0.2
HEADING_SIGMA_DEG, HEADING_BIAS_DEG = 2.0, 1.5


def flight(max_time: float, **sensors):
    """MARES holding 5 m and heading north at 0.8 m/s, with these [sensors] sub-tables."""
    return maresim.fly({
        "name": "heading", "seed": 3, "max_time": max_time,
        "start": {"position": [0.0, 0.0, 5.0], "attitude_deg": [0.0, 0.0, 0.0]},
        "sensors": sensors,
        "legs": [{"name": "north", "vertical": {"mode": "depth", "depth": 5.0},
                  "horizontal": {"mode": "heading", "heading_deg": 0.0, "u": 0.8}}]}).log


def error_deg(log, name: str) -> np.ndarray:
    return (log[f"{name}_meas"] - log[name]).to_numpy() / DEGREE


def test_its_stream_comes_after_every_other():
    """Registered last, its random stream is spawned after every other sensor's (the golden logs' draws are
    unchanged: tests/test_golden_logs.py)."""
    assert SENSORS[-1].name == "heading" and STREAMS[-1] == "heading"


def test_the_yaw_read_has_the_missions_noise_and_bias_and_only_the_yaw():
    """Over 60 s (n = 6,001 ticks) psi_meas - psi has the mission's bias within 6 sigma / sqrt(n) and its sigma
    within 6 %, 6.6 times the spread of a sample sigma (measured 0.3 sigma / sqrt(n) and 0.3 %); roll and pitch keep the attitude sensor's sigma (planted:
    the heading measuring roll instead of yaw: the yaw's bias 0, 77 sigma / sqrt(n) off; its degrees taken for
    radians: 57 times the bias)."""
    log = flight(60.0, attitude={"sigma_deg": ATTITUDE_SIGMA_DEG},
                 heading={"sigma_deg": HEADING_SIGMA_DEG, "bias_deg": HEADING_BIAS_DEG})
    n, yaw = len(log), error_deg(log, "psi")
    assert abs(yaw.mean() - HEADING_BIAS_DEG) <= 6.0 * HEADING_SIGMA_DEG / math.sqrt(n)
    assert yaw.std() == pytest.approx(HEADING_SIGMA_DEG, rel=0.06)
    for name in ("phi", "theta"):
        assert error_deg(log, name).std() == pytest.approx(ATTITUDE_SIGMA_DEG, rel=0.06), name
        assert abs(error_deg(log, name).mean()) <= 6.0 * ATTITUDE_SIGMA_DEG / math.sqrt(n), name


def test_absent_the_yaw_read_is_the_attitude_sensors():
    """Without [sensors.heading] the yaw error is the attitude's own, of its sigma (planted: the heading sensor
    not flown reading the true yaw over the attitude's: a spread of 0); with neither, the log has no measured
    columns (the instruments exact: the paper's case)."""
    log = flight(20.0, attitude={"sigma_deg": ATTITUDE_SIGMA_DEG})
    assert error_deg(log, "psi").std() == pytest.approx(ATTITUDE_SIGMA_DEG, rel=0.1)
    assert "psi_meas" not in flight(2.0).columns


def test_dropout_and_outliers_come_from_the_sensor_table():
    """A lost reading holds the last one (psi_meas unchanged from the tick before: that fraction is the dropout,
    within 4 sigma of a binomial over n = 6,000 ticks: measured 0.05 sigma); a wild one is off by a size in the mission's
    outlier_size_deg (a reading of |error| > 15 deg, against a 1 deg noise, is one), at outlier_probability of
    the readings that were not lost, within 4 sigma (measured 0.85 sigma, sizes 20.005 to 39.73 deg; planted: the outlier sizes left in degrees and scaled as
    radians never land in [20, 40] deg; the attitude sensor still writing the yaw while the heading flies: a lost
    reading falls back to the attitude's yaw, and none repeats)."""
    dropout, wild, sizes = 0.3, 0.05, (20.0, 40.0)
    log = flight(60.0, heading={"sigma_deg": 1.0, "dropout": dropout, "outlier_probability": wild,
                                "outlier_size_deg": list(sizes)})
    psi_meas = log["psi_meas"].to_numpy()[:-1]  # the last row is the final state
    held = psi_meas[1:] == psi_meas[:-1]
    n = held.size
    assert abs(held.mean() - dropout) <= 4.0 * math.sqrt(dropout * (1 - dropout) / n)
    error = np.abs(error_deg(log, "psi")[1:-1][~held])
    outliers = error > 15.0
    assert abs(outliers.mean() - wild) <= 4.0 * math.sqrt(wild * (1 - wild) / error.size)
    assert np.all((error[outliers] >= sizes[0] - 1e-9) & (error[outliers] <= sizes[1] + 1e-9))


@pytest.mark.parametrize("heading, message", [
    ({"sigma_deg": -1.0}, "sensors.heading.sigma_deg = -1.0: must be >= 0"),
    ({"bias_deg": 270.0}, "sensors.heading.bias_deg = 270.0: must be <= 180"),
    ({"dropout": 1.0}, "sensors.heading.dropout = 1.0: must be < 1"),
    ({"outlier_size_deg": [50.0, 10.0]}, "outlier_size_deg = \\[50.0, 10.0\\]: the smallest size first"),
    ({"sigma": 1.0}, "sensors.heading.sigma: unknown key"),
])
def test_bad_settings_are_refused_naming_the_key(heading, message):
    """Each bad value is refused with its key, value and allowed range (none silently fixed)."""
    with pytest.raises(InputError, match=message):
        flight(1.0, heading=heading)
