"""The heading sensor: a compass (magnetic, or a gyrocompass) read on every control tick, apart from the attitude.

An AUV's attitude and heading reference reads roll and pitch from gravity to a fraction of a degree, while its
heading comes from a magnetometer, off by a degree or more, by a deviation (the vehicle's own magnetic field: a
bias) and by disturbances near steel or a thruster (wild readings). ``[sensors.heading]`` of the mission file
configures it; when the section is absent (or all its keys at their defaults) it does not fly, and the yaw
read is the attitude sensor's (``[sensors.attitude]``). When it flies, its reading replaces the attitude's yaw
(a reading sensor registered after another that measures the same slots: maresim.sensing.registry.OVER_READINGS).

Its samples come from its row of the sensor table (maresim.sensing.table) like every sensor's: Gaussian noise
and a bias (degrees), a dropout (a lost reading leaves the last one, as a compass that did not update), and
outliers (a magnetic disturbance: the reading off by a size uniform in ``outlier_size_deg``, either sign),
drawn from its own random stream, "heading", after every other (maresim.sensing.draws.STREAMS).
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field

from ..model.state import State
from ..validation import Real
from ..validation import record as _record
from .contract import READING, Probability, SensorKind, Setup

#: A heading off by more than half a turn is no reading.
HeadingSigma = Annotated[Real, Field(ge=0.0, le=180.0)]
HeadingBias = Annotated[Real, Field(ge=-180.0, le=180.0)]


@_record
class HeadingSensor:
    """A compass (off by default): Gaussian noise ``sigma_deg`` and a deviation ``bias_deg`` (deg), a reading lost
    with probability ``dropout``, wild with probability ``outlier_probability`` (off by ``outlier_size_deg``)."""

    sigma_deg: HeadingSigma = 0.0
    bias_deg: HeadingBias = 0.0
    dropout: Probability = 0.0
    outlier_probability: Probability = 0.0
    outlier_size_deg: tuple[HeadingSigma, HeadingSigma] = (10.0, 45.0)

    def __post_init__(self) -> None:
        low, high = self.outlier_size_deg
        if low > high:
            raise ValueError(f"outlier_size_deg = [{low!r}, {high!r}]: the smallest size first (deg, each in "
                             f"[0, 180])")


def configure(mission, duration: float, period: float) -> Setup | None:
    """``[sensors.heading]`` when it is given, its errors in degrees turned into radians (the outliers' sizes
    too: they replace the scaled error)."""
    heading = mission.sensors.heading
    if heading == HeadingSensor():
        return None
    low, high = heading.outlier_size_deg
    return Setup(sigma=heading.sigma_deg, bias=heading.bias_deg, scale=math.pi / 180.0, dropout=heading.dropout,
                 outlier_probability=heading.outlier_probability,
                 outlier_size=(math.radians(low), math.radians(high)))


SENSOR = SensorKind(name="heading", description="the heading, yaw (rad), of a compass", record=HeadingSensor,
                    units=("rad",), measures=State.PSI, role=READING, biased=True, configure=configure)
