"""Everything random about the sensors, drawn before the run: each sensor has its own stream.

The streams come from ``numpy.random.SeedSequence(seed).spawn`` in a fixed order (positioning, depth,
attitude, rates, velocity, navigation, current), so a sensor's draws do not change when another sensor is reconfigured,
and the same seed gives the same log. The compiled loop reads the tables built here.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .records import OutageFault, Positioning, Sensors

STREAMS = ("positioning", "depth", "attitude", "rates", "velocity", "navigation", "current")

# Fix status codes, as logged.
FIX_NONE, FIX_ACCEPTED, FIX_REJECTED, FIX_LOST, FIX_RESET, FIX_UNUSED = 0, 1, 2, 3, 4, 5
#: "reset": the fix re-initialised the estimator after too many rejections in a row; "unused": it arrived, and
#: the estimator takes no fixes (dead reckoning).
FIX_STATUS_NAMES = ("none", "accepted", "rejected", "lost", "reset", "unused")

# Columns of the fix table.
FIX_ARRIVAL_TICK, FIX_VALID_TICK, FIX_NOISE_X, FIX_NOISE_Y, FIX_LOST_FLAG, FIX_OUTLIER_FLAG = range(6)
FIX_WIDTH = 6

# Columns of the instrument noise table (one row per tick): depth, roll, pitch, yaw, p, q, r.
INSTRUMENT_WIDTH = 7
# Columns of the velocity sensor's table: tick, noise on u, noise on v.
VELOCITY_WIDTH = 3


@dataclasses.dataclass(frozen=True, slots=True)
class SensorDraws:
    """The tables the loop reads. Empty tables mean: no such sensor, or an exact one."""

    fixes: np.ndarray  # (n, FIX_WIDTH)
    latency_ticks: int
    instruments: np.ndarray  # (ticks, 7) or (0, 7) when every instrument is exact
    velocity: np.ndarray  # (n, VELOCITY_WIDTH): tick, noise on u, noise on v; none when off
    initial_error: tuple[float, float]  # error of the estimator's initial position (the start fix), m


def sensor_streams(seed: int) -> dict[str, np.random.Generator]:
    return {name: np.random.default_rng(child) for name, child in zip(STREAMS, np.random.SeedSequence(seed).spawn(len(STREAMS)))}


def _in_windows(times: np.ndarray, windows) -> np.ndarray:
    inside = np.zeros(times.shape, dtype=bool)
    for start, end in windows:
        inside |= (times >= start) & (times < end)
    return inside


def tick_count(duration: float, period: float) -> int:
    """Control ticks of a run of ``duration`` s, the one at t = 0 and the last included."""
    return int(math.floor(duration / period + 1e-9)) + 1


def sample_count(duration: float, rate_hz: float) -> int:
    """Samples of a sensor at ``rate_hz`` in ``duration`` s (the first one period after the start)."""
    return int(math.floor(duration * rate_hz))


def latency_ticks(positioning: Positioning, duration: float, period: float) -> int:
    """The latency in ticks, at most the run's ticks: a later fix never arrives, and the estimator's
    history (one row per tick of latency) need not reach further back than the run."""
    return min(int(round(positioning.latency / period)), tick_count(duration, period))


def draw_fixes(positioning: Positioning, outages, duration: float, period: float,
               rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """The fix table: fix k is taken at k / rate_hz and arrives ``latency`` later (both on ticks).

    Its error is Gaussian (sigma per axis), or an outlier's offset; it is lost with probability
    ``dropout`` or inside an outage window (``outages`` of the section and the mission's faults).
    """
    count = sample_count(duration, positioning.rate_hz)
    taken = np.arange(1, count + 1) / positioning.rate_hz
    latency = latency_ticks(positioning, duration, period)
    noise = rng.standard_normal((count, 2)) * positioning.sigma
    lost = rng.random(count) < positioning.dropout
    outlier = rng.random(count) < positioning.outlier_probability
    size = rng.uniform(positioning.outlier_size[0], positioning.outlier_size[1], count)
    bearing = rng.uniform(0.0, 2.0 * np.pi, count)
    noise[outlier, 0] = size[outlier] * np.cos(bearing[outlier])
    noise[outlier, 1] = size[outlier] * np.sin(bearing[outlier])
    lost |= _in_windows(taken, outages)
    table = np.zeros((count, FIX_WIDTH))
    table[:, FIX_VALID_TICK] = np.round(taken / period)
    table[:, FIX_ARRIVAL_TICK] = table[:, FIX_VALID_TICK] + latency
    table[:, FIX_NOISE_X], table[:, FIX_NOISE_Y] = noise[:, 0], noise[:, 1]
    table[:, FIX_LOST_FLAG] = lost
    table[:, FIX_OUTLIER_FLAG] = outlier
    return table, latency


def draw_instruments(sensors: Sensors, ticks: int, streams: dict[str, np.random.Generator]) -> np.ndarray:
    """Per-tick errors (noise + bias) of depth, attitude and rates; (0, 7) when all are exact."""
    if sensors.instruments_exact:
        return np.zeros((0, INSTRUMENT_WIDTH))
    depth, attitude, rates = sensors.depth, sensors.attitude, sensors.rates
    table = np.zeros((ticks, INSTRUMENT_WIDTH))
    table[:, 0] = depth.bias + depth.sigma * streams["depth"].standard_normal(ticks)
    table[:, 1:4] = np.radians(attitude.bias_deg + attitude.sigma_deg * streams["attitude"].standard_normal((ticks, 3)))
    table[:, 4:7] = np.radians(rates.bias_deg_s + rates.sigma_deg_s * streams["rates"].standard_normal((ticks, 3)))
    return table


def draw_velocity(sensors: Sensors, duration: float, period: float, rng: np.random.Generator) -> np.ndarray:
    """Samples of the velocity sensor: (tick, noise on u, noise on v); none when it is off."""
    sensor = sensors.velocity
    if not sensor.enabled:
        return np.zeros((0, VELOCITY_WIDTH))
    count = sample_count(duration, sensor.rate_hz)
    table = np.zeros((count, VELOCITY_WIDTH))
    table[:, 0] = np.round(np.arange(1, count + 1) / sensor.rate_hz / period)
    table[:, 1:] = sensor.sigma * rng.standard_normal((count, 2))
    return table


def draw_sensors(mission, duration: float, period: float) -> SensorDraws:
    """All sensor tables of a mission (``mission`` is a validated :class:`~maresim.mission.schema.Mission`)."""
    streams = sensor_streams(mission.seed)
    initial_error = (0.0, 0.0)
    ticks = tick_count(duration, period)
    if mission.positioning is None:
        fixes, latency = np.zeros((0, FIX_WIDTH)), 0
    else:
        outages = list(mission.positioning.outages) + [
            (fault.start, fault.end) for fault in mission.faults if isinstance(fault, OutageFault)
        ]
        fixes, latency = draw_fixes(mission.positioning, outages, duration, period, streams["positioning"])
        first_x, first_y = streams["navigation"].standard_normal(2) * mission.estimator.initial_sigma
        initial_error = (float(first_x), float(first_y))
    return SensorDraws(
        fixes=fixes,
        latency_ticks=latency,
        instruments=draw_instruments(mission.sensors, ticks, streams),
        velocity=draw_velocity(mission.sensors, duration, period, streams["velocity"]),
        initial_error=initial_error,
    )
