"""The rate gyros: the angular rates p, q, r read on every control tick."""

from __future__ import annotations

import math

from ..model.state import State
from ..validation import Real
from ..validation import record as _record
from .contract import READING, NonNegative, SensorKind, Setup


@_record
class RateSensor:
    """Angular rates p, q, r: exact by default; noise and bias in deg/s."""

    sigma_deg_s: NonNegative = 0.0
    bias_deg_s: Real = 0.0


def configure(mission, duration: float, period: float) -> Setup | None:
    """None when every instrument is exact; the error in deg/s, turned into rad/s (the scale)."""
    sensors = mission.sensors
    if sensors.instruments_exact:
        return None
    return Setup(sigma=sensors.rates.sigma_deg_s, bias=sensors.rates.bias_deg_s, scale=math.pi / 180.0)


SENSOR = SensorKind(name="rates", description="angular rates p, q, r (rad/s)", record=RateSensor,
                    units=("rad/s", "rad/s", "rad/s"), measures=State.P, role=READING, biased=True,
                    configure=configure)
