"""The sensors' parameters as a mission file gives them (its ``[positioning]`` and ``[sensors]`` tables,
and positioning outages): each sensor owns its record, and the mission schema composes them."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from ..validation import Flag, Positive, Real, Vector2
from ..validation import record as _record

NonNegative = Annotated[Real, Field(ge=0.0)]
Probability = Annotated[Real, Field(ge=0.0, lt=1.0)]


@_record
class Positioning:
    """Acoustic positioning: horizontal fixes at ``rate_hz`` with Gaussian error ``sigma`` per axis (m).

    A fix describes the position ``latency`` s before it arrives. ``dropout`` is the probability that
    a fix is lost; ``outages`` are [start, end] windows (s) with no fixes; a fix is wild with
    probability ``outlier_probability``, off by a distance drawn uniformly in ``outlier_size`` (m)
    in a random direction.
    """

    rate_hz: Positive = 0.5
    sigma: NonNegative = 1.5
    latency: NonNegative = 0.0
    dropout: Probability = 0.0
    outages: tuple[Vector2, ...] = ()
    outlier_probability: Probability = 0.0
    outlier_size: Vector2 = (50.0, 700.0)


@_record
class DepthSensor:
    """Depth gauge: exact by default; Gaussian noise ``sigma`` (m) and a constant ``bias`` (m)."""

    sigma: NonNegative = 0.0
    bias: Real = 0.0


@_record
class AttitudeSensor:
    """Roll, pitch and yaw: exact by default; noise and bias in degrees, the same on each angle."""

    sigma_deg: NonNegative = 0.0
    bias_deg: Real = 0.0


@_record
class RateSensor:
    """Angular rates p, q, r: exact by default; noise and bias in deg/s."""

    sigma_deg_s: NonNegative = 0.0
    bias_deg_s: Real = 0.0


@_record
class VelocitySensor:
    """A DVL-like velocity sensor (off by default): body-frame u, v relative to the water or the ground."""

    enabled: Flag = False
    reference: Literal["water", "ground"] = "water"
    rate_hz: Positive = 1.0
    sigma: NonNegative = 0.02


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


@_record
class OutageFault:
    """No positioning fixes from ``start`` to ``end`` (s)."""

    kind: Literal["positioning_outage"] = "positioning_outage"
    start: NonNegative
    end: Positive
