"""The sensors as rows of one table and their samples as rows of another (maresim.sensing.table): the one
generic draw, checked against the numbers of the mission file (rates, latency, dropout, outages, outlier
probability and sizes, sigma and bias) and against closed forms (a binomial fraction's spread, a sample's
mean and deviation), never against what the draw says of itself."""

from __future__ import annotations

import math

import numpy as np
import pytest

from maresim.mission.loading import mission_from_dict
from maresim.sensing.draws import draw_sensors
from maresim.sensing.registry import SENSOR_CODES, SENSORS
from maresim.sensing.table import SAMPLE_WIDTH, SENSOR_ROW, Sample, SensorRow, draw_samples

PERIOD = 0.01
MAX_TIME = 2000.0
#: Fixes at 5 Hz for 2000 s (10,000 of them), late, lost, wild and out in an outage; a DVL; noisy instruments.
POSITIONING = {"rate_hz": 5.0, "sigma": 1.5, "latency": 1.37, "dropout": 0.2, "outlier_probability": 0.1,
               "outlier_size": [30.0, 90.0], "outages": [[500.0, 620.0]]}
SENSORS_SECTION = {"depth": {"sigma": 0.05, "bias": 0.02}, "attitude": {"sigma_deg": 0.3, "bias_deg": -0.2},
                   "rates": {"sigma_deg_s": 0.4, "bias_deg_s": 0.1},
                   "velocity": {"enabled": True, "rate_hz": 2.0, "sigma": 0.03}}


def mission(seed: int = 5, **sections):
    data = {"name": "sensor table", "seed": seed, "max_time": MAX_TIME,
            "start": {"position": [0.0, 0.0, 5.0], "attitude_deg": [0.0, 0.0, 0.0]},
            "legs": [{"name": "north", "vertical": {"mode": "depth", "depth": 5.0},
                      "horizontal": {"mode": "heading", "heading_deg": 0.0, "u": 0.8}}], **sections}
    return mission_from_dict(data, source="test", base_dir=None).mission


@pytest.fixture(scope="module")
def drawn():
    return draw_sensors(mission(positioning=POSITIONING, sensors=SENSORS_SECTION), MAX_TIME, PERIOD)


def test_each_sensor_has_its_rows_where_its_row_says_and_as_many_as_its_rate_gives(drawn):
    """Every registered sensor has its row at its code; the sensors' samples tile the samples table in code
    order; each has the count of its rate over max_time (5 Hz: 10,000 fixes; 2 Hz: 4,000 DVL samples; each
    instrument one per tick, 200,001) and is valid on the ticks of k / rate (k from 1; from tick 0 per tick).

    Planted and caught: the addresses counted from 1 (the samples overlap); the fixes taken from k = 0."""
    table = drawn.sensors
    assert table.shape[0] == len(SENSORS) and list(table[:, SensorRow.TYPE]) == list(range(len(SENSORS)))
    expected = {"positioning": 10_000, "depth": 200_001, "attitude": 200_001, "rates": 200_001, "velocity": 4_000}
    address = 0
    for name, count in expected.items():
        row = table[SENSOR_CODES[name]]
        assert (row[SensorRow.ADDRESS], row[SensorRow.COUNT]) == (address, count), name
        address += count
    assert drawn.samples.shape == (address, SAMPLE_WIDTH)
    for name, rate in (("positioning", 5.0), ("velocity", 2.0)):
        k = np.arange(1, expected[name] + 1)
        assert np.array_equal(drawn.of(name)[:, Sample.VALID], np.round(k / rate / PERIOD)), name
    assert np.array_equal(drawn.of("depth")[:, Sample.VALID], np.arange(200_001))


def test_latency_is_the_missions_on_every_fix_and_nothing_else_is_late(drawn):
    """arrival - valid = round(1.37 s / 0.01 s) = 137 ticks for every fix (lost ones too), 0 for the other sensors.

    Planted and caught: the arrival tick set to the valid tick (no latency); the latency in seconds, not ticks."""
    fixes = drawn.of("positioning")
    assert np.all(fixes[:, Sample.ARRIVAL] - fixes[:, Sample.VALID] == round(1.37 / PERIOD))
    for name in ("depth", "attitude", "rates", "velocity"):
        samples = drawn.of(name)
        assert np.array_equal(samples[:, Sample.ARRIVAL], samples[:, Sample.VALID]), name


def test_dropout_outages_and_outliers_follow_the_missions_numbers(drawn):
    """Outside the outage, the fraction of lost fixes is the dropout 0.2 within 4 binomial sigmas (measured
    within 0.93 on seeds 1-5); every fix taken inside [500, 620) s is lost; the fraction of outliers is 0.1 within
    4 sigmas (measured 1.3); every outlier is off by a distance inside [30, 90] m, their mean 60 m within 4 sigmas
    of the uniform's (measured 1.2), their mean offset under 10 m on each axis (measured 2.6 m), and the other
    fixes' errors have the mission's sigma 1.5 m within 2.5 % (measured 0.73 %). The
    instruments and the DVL, which have no dropout, lose nothing.

    Planted and caught: lost drawn with ``>`` instead of ``<`` (80 % lost); outages ignored; the outlier's
    offset a unit vector (size not applied); the outliers' bearing only in [0, pi) (their mean east error 38 m)."""
    fixes = drawn.of("positioning")
    taken = np.arange(1, len(fixes) + 1) / 5.0
    inside = (taken >= 500.0) & (taken < 620.0)
    lost, outlier = fixes[:, Sample.LOST] == 1.0, fixes[:, Sample.OUTLIER] == 1.0
    assert lost[inside].all()
    n = int((~inside).sum())
    assert abs(lost[~inside].mean() - 0.2) < 4 * math.sqrt(0.2 * 0.8 / n)
    assert abs(outlier.mean() - 0.1) < 4 * math.sqrt(0.1 * 0.9 / len(fixes))
    distance = np.hypot(fixes[:, Sample.VALUES], fixes[:, Sample.VALUES + 1])
    assert np.all((distance[outlier] >= 30.0) & (distance[outlier] <= 90.0))
    assert abs(distance[outlier].mean() - 60.0) < 4 * (60.0 / math.sqrt(12)) / math.sqrt(outlier.sum())
    assert np.all(np.abs(fixes[outlier, Sample.VALUES:Sample.VALUES + 2].mean(axis=0)) < 10.0)  # any direction
    good = fixes[~outlier, Sample.VALUES:Sample.VALUES + 2]
    assert abs(good.std() / 1.5 - 1.0) < 0.025
    for name in ("depth", "attitude", "rates", "velocity"):
        assert not drawn.of(name)[:, Sample.LOST].any() and not drawn.of(name)[:, Sample.OUTLIER].any(), name


def test_the_instruments_error_has_the_missions_bias_and_sigma_in_si_units(drawn):
    """Depth in m; attitude and rates given in degrees in the file, drawn in radians: on each value, the mean is
    the bias within 7 sigma / sqrt(n) (measured at most 2.3 on seeds 1-5) and the deviation the sigma within
    5 / sqrt(2 n) of it (measured at most 2.3); the DVL's the sigma 0.03 m/s and no bias.

    Planted and caught: the scale not applied (errors in degrees); the bias added to the DVL's error."""
    degree = math.pi / 180.0
    for name, sigma, bias, values in (("depth", 0.05, 0.02, 1), ("attitude", 0.3 * degree, -0.2 * degree, 3),
                                      ("rates", 0.4 * degree, 0.1 * degree, 3), ("velocity", 0.03, 0.0, 2)):
        error = drawn.of(name)[:, Sample.VALUES:Sample.VALUES + values]
        n = error.shape[0]
        assert np.all(np.abs(error.mean(axis=0) - bias) < 7 * sigma / math.sqrt(n)), name
        assert np.all(np.abs(error.std(axis=0) / sigma - 1.0) < 5 / math.sqrt(2 * n)), name
    assert not drawn.of("velocity")[:, Sample.VALUES + 2].any()  # a 2-value sample leaves the third slot 0


def test_a_sensor_not_flown_has_no_samples_and_exact_instruments_have_none():
    """Without [positioning] and [sensors], every sensor's COUNT is 0 and the samples table is empty (the loop
    then reads the true state). Planted and caught: the instruments drawn when every one is exact."""
    drawn = draw_sensors(mission(), MAX_TIME, PERIOD)
    assert not drawn.sensors[:, SensorRow.COUNT].any() and drawn.samples.shape == (0, SAMPLE_WIDTH)
    assert drawn.latency_ticks == 0


@pytest.mark.parametrize("dimension", [1, 2, 3])
def test_an_outlier_is_off_by_its_size_in_any_dimension(dimension):
    """A hand-written row of the sensor table (every sample an outlier of size uniform in [2, 3]): each sample's
    error has a length inside [2, 3], and its mean direction is near zero (uniform directions: |mean| < 0.1 of
    the size over 20,000 samples).

    Planted and caught: the 3-value direction not normalised (lengths up to 3 sqrt(2))."""
    row = SENSOR_ROW.pack(TYPE=SENSOR_CODES["positioning"], DIMENSION=dimension, ADDRESS=0, COUNT=20_000, MEASURES=0,
                          SIGMA=1.0, BIAS=0.0, SCALE=1.0, DELAY=0, RATE=100.0, DROPOUT=0.0,
                          OUTLIER_PROBABILITY=0.999999, OUTLIER_SIZE=(2.0, 3.0))
    samples = draw_samples(row, (), PERIOD, np.random.default_rng(3))
    wild = samples[samples[:, Sample.OUTLIER] == 1.0, Sample.VALUES:Sample.VALUES + dimension]
    length = np.linalg.norm(wild, axis=1)
    assert len(wild) > 19_900 and np.all((length >= 2.0 - 1e-12) & (length <= 3.0 + 1e-12))
    assert np.all(np.abs(wild.mean(axis=0)) < 0.1 * 2.5)
