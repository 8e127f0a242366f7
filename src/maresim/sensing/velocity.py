"""A DVL-like velocity sensor: body-frame u, v relative to the water (the estimator's model uses it) or to the
ground (a measurement of the current)."""

from __future__ import annotations

from typing import Literal

from ..model.state import State
from ..validation import Flag, Positive
from ..validation import record as _record
from .contract import VELOCITY, NonNegative, SensorKind, Setup


@_record
class VelocitySensor:
    """A DVL-like velocity sensor (off by default): body-frame u, v relative to the water or the ground."""

    enabled: Flag = False
    reference: Literal["water", "ground"] = "water"
    rate_hz: Positive = 1.0
    sigma: NonNegative = 0.02


def configure(mission, duration: float, period: float) -> Setup | None:
    """``[sensors.velocity]`` when it is enabled (its reference is a setting of the loop's: VELOCITY_GROUND)."""
    sensor = mission.sensors.velocity
    return Setup(sigma=sensor.sigma, rate_hz=sensor.rate_hz) if sensor.enabled else None


SENSOR = SensorKind(name="velocity", description="body velocity u, v (m/s)", record=VelocitySensor,
                    units=("m/s", "m/s"), measures=State.U, role=VELOCITY, biased=False, configure=configure)
