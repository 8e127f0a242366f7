"""The sensors' parameters as a mission file gives them (its ``[positioning]`` and ``[sensors]`` tables,
and positioning outages): each sensor declares its record in its own module (maresim.sensing.registry), and
``[sensors]`` composes the instruments'; the mission schema composes them all."""

from __future__ import annotations

from ..validation import record as _record
from .attitude import AttitudeSensor
from .contract import NonNegative, Probability  # noqa: F401  (re-exported for the mission schema)
from .depth import DepthSensor
from .positioning import OutageFault, Positioning  # noqa: F401  (re-exported for the mission schema)
from .rates import RateSensor
from .velocity import VelocitySensor


@_record
class Sensors:
    depth: DepthSensor = DepthSensor()
    attitude: AttitudeSensor = AttitudeSensor()
    rates: RateSensor = RateSensor()
    velocity: VelocitySensor = VelocitySensor()

    @property
    def instruments_exact(self) -> bool:
        """Whether depth, attitude and rates read the true state (no noise, no bias: the paper's case)."""
        depth, attitude, rates = self.depth, self.attitude, self.rates
        return not any((depth.sigma, depth.bias, attitude.sigma_deg, attitude.bias_deg, rates.sigma_deg_s,
                        rates.bias_deg_s))
