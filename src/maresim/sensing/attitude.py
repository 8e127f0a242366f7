"""The attitude sensor: roll, pitch and yaw read on every control tick."""

from __future__ import annotations

import math

from ..model.state import State
from ..validation import Real
from ..validation import record as _record
from .contract import READING, NonNegative, SensorKind, Setup, instrument_setup


@_record
class AttitudeSensor:
    """Roll, pitch and yaw: exact by default; noise and bias in degrees, the same on each angle."""

    sigma_deg: NonNegative = 0.0
    bias_deg: Real = 0.0


def configure(mission, duration: float, period: float) -> Setup | None:
    """The error in degrees, turned into radians (the scale)."""
    attitude = mission.sensors.attitude
    return instrument_setup(mission, attitude.sigma_deg, attitude.bias_deg, math.pi / 180.0)


SENSOR = SensorKind(name="attitude", description="roll, pitch and yaw (rad)", record=AttitudeSensor,
                    units=("rad", "rad", "rad"), measures=State.PHI, role=READING, biased=True, configure=configure)
