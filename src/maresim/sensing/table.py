"""The sensors as rows of one table, and their samples as rows of another (in the manner of MuJoCo's mjModel
sensor arrays): what the compiled loop reads of every sensor.

The sensor table has a row per registered sensor (its code: maresim.sensing.registry), its columns
:class:`SensorRow`: the sensor's type, dimension, where its samples start in the samples table (ADDRESS) and how
many it has (COUNT: none when the mission does not fly it), the first slot of the measured state it writes
(MEASURES), its error (sigma, bias, unit scale), its delay (ticks from a sample's validity to its arrival), its
rate (EVERY_TICK: on each control tick), its dropout and outliers. The samples table has a row per sample,
sensor by sensor in code order, its columns :class:`Sample`: the tick the sample is valid at, the tick it
arrives at (valid + delay), whether it is lost, whether it is an outlier, and its values (the error to add to
the true state's slots), ``MAX_DIMENSION`` of them. :func:`draw_samples` draws them for every sensor from its
row: latency, dropout and outliers are written here once; :func:`arrived` is the loop's one "next sample of
sensor s that has arrived by this tick".
"""

from __future__ import annotations

import math

import numpy as np

from ..compiled import inline_kernel
from ..layout import Fields, Layout
from .contract import EVERY_TICK, Setup, tick_count
from .registry import MAX_DIMENSION, SENSORS


class SensorRow(Fields):
    """The columns of the sensor table (one row per registered sensor)."""

    TYPE = 1  # its code in maresim.sensing.registry
    DIMENSION = 1  # values per sample
    ADDRESS = 1  # its first row in the samples table
    COUNT = 1  # its samples (0: not flown, or read exactly)
    MEASURES = 1  # the first slot of the measured state (maresim.model.state.State) it writes
    SIGMA = 1  # the error: SCALE * (BIAS + SIGMA * N(0, 1))
    BIAS = 1
    SCALE = 1
    DELAY = 1  # ticks from a sample's validity to its arrival
    RATE = 1  # samples per second (Hz), or EVERY_TICK
    DROPOUT = 1  # probability that a sample is lost
    OUTLIER_PROBABILITY = 1
    OUTLIER_SIZE = 2  # an outlier's error: a size uniform in [min, max], in a random direction


class Sample(Fields):
    """The columns of the samples table (one row per sample)."""

    VALID = 1  # the tick it describes
    ARRIVAL = 1  # the tick it reaches the vehicle: VALID + the sensor's DELAY
    LOST = 1  # 1: it never arrives (dropout or outage)
    OUTLIER = 1  # 1: its error is an outlier's
    VALUES = MAX_DIMENSION  # the error of each value (the first DIMENSION)


SENSOR_ROW, SAMPLE = Layout.of("sensor table", SensorRow), Layout.of("samples table", Sample)
SENSOR_WIDTH, SAMPLE_WIDTH = SENSOR_ROW.size, SAMPLE.size


def sample_count(setup: Setup, duration: float, period: float) -> int:
    """Samples of a sensor in ``duration`` s: one per tick (EVERY_TICK), else at its rate, the first one period
    after the start; a kind with its own schedule gives its count."""
    if setup.count is not None:
        return setup.count
    if setup.rate_hz == EVERY_TICK:
        return tick_count(duration, period)
    return int(math.floor(duration * setup.rate_hz))


def sensor_table(mission, duration: float, period: float) -> tuple[np.ndarray, tuple[tuple, ...]]:
    """The sensor table of ``mission`` (a validated Mission) and each sensor's outage windows (s), by code."""
    table = np.zeros((len(SENSORS), SENSOR_WIDTH))
    outages, address = [], 0
    for code, kind in enumerate(SENSORS):
        setup = kind.configure(mission, duration, period)
        count = 0 if setup is None else sample_count(setup, duration, period)
        setup = setup or Setup(sigma=0.0)
        table[code] = SENSOR_ROW.pack(
            TYPE=code, DIMENSION=kind.dimension, ADDRESS=address, COUNT=count, MEASURES=kind.measures,
            SIGMA=setup.sigma, BIAS=setup.bias, SCALE=setup.scale, DELAY=setup.delay_ticks, RATE=setup.rate_hz,
            DROPOUT=setup.dropout, OUTLIER_PROBABILITY=setup.outlier_probability, OUTLIER_SIZE=setup.outlier_size)
        outages.append(setup.outages)
        address += count
    return table, tuple(outages)


def _in_windows(times: np.ndarray, windows) -> np.ndarray:
    inside = np.zeros(times.shape, dtype=bool)
    for start, end in windows:
        inside |= (times >= start) & (times < end)
    return inside


def _directions(dimension: int, bearing: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Unit vectors of ``dimension`` in random directions: (cos, sin) of the bearing in the plane; for one value,
    the sign of its cosine; in space, a polar cosine drawn after the bearings (uniform on the sphere)."""
    if dimension == 1:
        return np.where(np.cos(bearing) >= 0.0, 1.0, -1.0)[:, None]
    if dimension == 2:
        return np.column_stack([np.cos(bearing), np.sin(bearing)])
    polar = rng.uniform(-1.0, 1.0, bearing.size)
    across = np.sqrt(1.0 - polar * polar)
    return np.column_stack([across * np.cos(bearing), across * np.sin(bearing), polar])


def draw_samples(row: np.ndarray, outages, period: float, rng: np.random.Generator,
                 samples: np.ndarray | None = None) -> np.ndarray:
    """The samples of the sensor of ``row`` (a row of the sensor table), from its own stream ``rng``, written into
    ``samples`` (its COUNT rows of the samples table, zeros) or a new table.

    Drawn in this order: the Gaussian errors (COUNT x DIMENSION); then, only if it can drop out or be wild,
    whether each is lost (dropout), whether each is an outlier, the outliers' sizes and bearings (and for three
    values their polar cosines). Sample k is valid at tick k (EVERY_TICK) or at k / RATE s rounded to a tick
    (k from 1), and arrives DELAY ticks later; lost too when taken inside an outage window.
    """
    count, dimension = int(row[SensorRow.COUNT]), int(row[SensorRow.DIMENSION])
    if samples is None:
        samples = np.zeros((count, SAMPLE_WIDTH))
    if count == 0:
        return samples
    if row[SensorRow.RATE] == EVERY_TICK:
        taken_ticks = np.arange(count, dtype=float)
        taken = taken_ticks * period
    else:
        taken = np.arange(1, count + 1) / row[SensorRow.RATE]
        taken_ticks = np.round(taken / period)
    error = samples[:, Sample.VALUES:Sample.VALUES + dimension]  # written in place (the exact same operations)
    np.multiply(row[SensorRow.SIGMA], rng.standard_normal((count, dimension)), out=error)
    if SENSORS[int(row[SensorRow.TYPE])].biased:
        np.add(row[SensorRow.BIAS], error, out=error)
    if row[SensorRow.SCALE] != 1.0:  # 1.0 * x is x, bit for bit
        np.multiply(row[SensorRow.SCALE], error, out=error)
    dropout, wild = row[SensorRow.DROPOUT], row[SensorRow.OUTLIER_PROBABILITY]
    if dropout > 0.0 or wild > 0.0:  # else none is lost or wild, and nothing else is drawn from the stream
        lost = rng.random(count) < dropout
        outlier = rng.random(count) < wild
        size = rng.uniform(row[SensorRow.OUTLIER_SIZE], row[SensorRow.OUTLIER_SIZE + 1], count)
        bearing = rng.uniform(0.0, 2.0 * np.pi, count)
        offset = size[:, None] * _directions(dimension, bearing, rng)
        error[outlier] = offset[outlier]
        samples[:, Sample.LOST], samples[:, Sample.OUTLIER] = lost, outlier
    if outages:
        samples[_in_windows(taken, outages), Sample.LOST] = 1.0
    samples[:, Sample.VALID] = taken_ticks
    np.add(taken_ticks, row[SensorRow.DELAY], out=samples[:, Sample.ARRIVAL])
    return samples


@inline_kernel
def arrived(sensors, samples, sensor, cursor, tick):
    """The row of the samples table of sensor ``sensor``'s sample number ``cursor`` when it has arrived by
    ``tick``; -1 when it has not, or the sensor has no more samples."""
    if cursor < sensors[sensor, SensorRow.COUNT]:
        row = int(sensors[sensor, SensorRow.ADDRESS]) + cursor
        if samples[row, Sample.ARRIVAL] <= tick:
            return row
    return -1
