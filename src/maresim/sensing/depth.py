"""The depth gauge: the depth read on every control tick."""

from __future__ import annotations

from ..model.state import State
from ..validation import Real
from ..validation import record as _record
from .contract import READING, NonNegative, SensorKind, Setup


@_record
class DepthSensor:
    """Depth gauge: exact by default; Gaussian noise ``sigma`` (m) and a constant ``bias`` (m)."""

    sigma: NonNegative = 0.0
    bias: Real = 0.0


def configure(mission, duration: float, period: float) -> Setup | None:
    """None when every instrument is exact (maresim.sensing.records.Sensors.instruments_exact)."""
    sensors = mission.sensors
    return None if sensors.instruments_exact else Setup(sigma=sensors.depth.sigma, bias=sensors.depth.bias)


SENSOR = SensorKind(name="depth", description="depth (m)", record=DepthSensor, units=("m",), measures=State.Z,
                    role=READING, biased=True, configure=configure)
