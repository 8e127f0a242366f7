"""The attitude sensor: roll, pitch and yaw read on every control tick."""

from __future__ import annotations

import math

from ..model.state import State
from ..validation import Real
from ..validation import record as _record
from .contract import READING, NonNegative, SensorKind, Setup


@_record
class AttitudeSensor:
    """Roll, pitch and yaw: exact by default; noise and bias in degrees, the same on each angle."""

    sigma_deg: NonNegative = 0.0
    bias_deg: Real = 0.0


def configure(mission, duration: float, period: float) -> Setup | None:
    """None when every instrument is exact; the error in degrees, turned into radians (the scale)."""
    sensors = mission.sensors
    if sensors.instruments_exact:
        return None
    return Setup(sigma=sensors.attitude.sigma_deg, bias=sensors.attitude.bias_deg, scale=math.pi / 180.0)


SENSOR = SensorKind(name="attitude", description="roll, pitch and yaw (rad)", record=AttitudeSensor,
                    units=("rad", "rad", "rad"), measures=State.PHI, role=READING, biased=True, configure=configure)
