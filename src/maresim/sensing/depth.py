"""The depth gauge: the depth read on every control tick."""

from __future__ import annotations

from ..model.state import State
from ..validation import Real
from ..validation import record as _record
from .contract import READING, NonNegative, SensorKind, Setup, instrument_setup


@_record
class DepthSensor:
    """Depth gauge: exact by default; Gaussian noise ``sigma`` (m) and a constant ``bias`` (m)."""

    sigma: NonNegative = 0.0
    bias: Real = 0.0


def configure(mission, duration: float, period: float) -> Setup | None:
    """The error in metres."""
    return instrument_setup(mission, mission.sensors.depth.sigma, mission.sensors.depth.bias)


SENSOR = SensorKind(name="depth", description="depth (m)", record=DepthSensor, units=("m",), measures=State.Z,
                    role=READING, biased=True, configure=configure)
