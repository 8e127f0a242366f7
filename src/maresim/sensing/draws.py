"""Everything random about the sensors, drawn before the run: each sensor has its own stream.

The streams come from ``numpy.random.SeedSequence(seed).spawn`` in a fixed order (positioning, depth,
attitude, rates, velocity, navigation, current, then any sensor registered since, in registry order), so a
sensor's draws do not change when another sensor is reconfigured, and the same seed gives the same log. The
compiled loop reads the tables built here (maresim.sensing.table).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .contract import tick_count  # noqa: F401  (re-exported: the run's ticks)
from .registry import FIX_SENSOR, SENSOR_CODES, SENSORS, USBL_SENSOR
from .table import SAMPLE_WIDTH, Sample, SensorRow, draw_samples, sensor_table

#: The streams spawned before the sensor registry existed, in their spawn order (never reordered: a seed's draws
#: would change); a sensor registered since gets its stream after them.
FIRST_STREAMS = ("positioning", "depth", "attitude", "rates", "velocity", "navigation", "current")
STREAMS = FIRST_STREAMS + tuple(sensor.name for sensor in SENSORS if sensor.name not in FIRST_STREAMS)

# Fix status codes, as logged.
FIX_NONE, FIX_ACCEPTED, FIX_REJECTED, FIX_LOST, FIX_RESET, FIX_UNUSED, FIX_BEYOND_RANGE = 0, 1, 2, 3, 4, 5, 6
#: "reset": the fix re-initialised the estimator after too many rejections in a row (for a range: it was accepted
#: once the position's uncertainty was reopened); "unused": it arrived, and the estimator takes none (dead
#: reckoning); "beyond_range": an LBL beacon beyond max_range at the interrogation never replied. The LBL ranges
#: (maresim.sim.ranging) take the same codes, "none" for a reply still travelling.
FIX_STATUS_NAMES = ("none", "accepted", "rejected", "lost", "reset", "unused", "beyond_range")


@dataclasses.dataclass(frozen=True, slots=True)
class SensorDraws:
    """The tables the loop reads: the sensor table (a row per registered sensor, SensorRow) and the samples
    table (a row per sample, Sample: each sensor's at its row's ADDRESS)."""

    sensors: np.ndarray  # (len(SENSORS), SENSOR_WIDTH)
    samples: np.ndarray  # (samples, SAMPLE_WIDTH)
    latency_ticks: int  # the longest delay of a fix (position fixes or USBL's): the estimator's history rows less 2
    initial_error: tuple[float, float]  # error of the estimator's initial position (the start fix), m

    def of(self, name: str) -> np.ndarray:
        """The samples of the sensor ``name`` (a view of the samples table)."""
        row = self.sensors[SENSOR_CODES[name]]
        start = int(row[SensorRow.ADDRESS])
        return self.samples[start:start + int(row[SensorRow.COUNT])]


def sensor_streams(seed: int) -> dict[str, np.random.Generator]:
    """A generator per stream of STREAMS, spawned from ``seed`` in that order."""
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    return {name: np.random.default_rng(child) for name, child in zip(STREAMS, children)}


def draw_sensors(mission, duration: float, period: float) -> SensorDraws:
    """All sensor tables of a mission (``mission`` is a validated :class:`~maresim.mission.schema.Mission`)."""
    streams = sensor_streams(mission.seed)
    sensors, outages = sensor_table(mission, duration, period)
    samples = np.zeros((int(sensors[:, SensorRow.COUNT].sum()), SAMPLE_WIDTH))
    for code, sensor in enumerate(SENSORS):
        start = int(sensors[code, SensorRow.ADDRESS])
        own = samples[start:start + int(sensors[code, SensorRow.COUNT])]
        if sensor.draw is not None:
            for column, values in sensor.draw(mission, len(own), outages[code], period, streams[sensor.name]).items():
                start = Sample[column]
                own[:, start:start + (values.shape[1] if values.ndim == 2 else 1)] = values.reshape(len(own), -1)
        else:
            draw_samples(sensors[code], outages[code], period, streams[sensor.name], own)
    initial_error = (0.0, 0.0)
    if mission.positioning is not None:
        first_x, first_y = streams["navigation"].standard_normal(2) * mission.estimator.initial_sigma
        initial_error = (float(first_x), float(first_y))
    latency_ticks = int(max(sensors[FIX_SENSOR, SensorRow.DELAY], sensors[USBL_SENSOR, SensorRow.DELAY]))
    return SensorDraws(sensors=sensors, samples=samples, latency_ticks=latency_ticks,
                       initial_error=initial_error)
