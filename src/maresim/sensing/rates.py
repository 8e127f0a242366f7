"""The rate gyros: the angular rates p, q, r read on every control tick."""

from __future__ import annotations

import math

from ..model.state import State
from ..validation import Real
from ..validation import record as _record
from .contract import READING, NonNegative, SensorKind, Setup, instrument_setup


@_record
class RateSensor:
    """Angular rates p, q, r: exact by default; noise and bias in deg/s."""

    sigma_deg_s: NonNegative = 0.0
    bias_deg_s: Real = 0.0


def configure(mission, duration: float, period: float) -> Setup | None:
    """The error in deg/s, turned into rad/s (the scale)."""
    rates = mission.sensors.rates
    return instrument_setup(mission, rates.sigma_deg_s, rates.bias_deg_s, math.pi / 180.0)


SENSOR = SensorKind(name="rates", description="angular rates p, q, r (rad/s)", record=RateSensor,
                    units=("rad/s", "rad/s", "rad/s"), measures=State.P, role=READING, biased=True,
                    configure=configure)
