"""The sensors' parameters as a mission file gives them (its ``[positioning]`` and ``[sensors]`` tables,
and positioning outages): each sensor declares its record in its own module (maresim.sensing.registry), and
``[sensors]`` composes the instruments'; the mission schema composes them all."""

from __future__ import annotations

from ..validation import record as _record
from .attitude import AttitudeSensor  # noqa: F401  (re-exported for the mission schema)
from .contract import READING, VELOCITY, NonNegative, Probability  # noqa: F401  (re-exported for the mission schema)
from .depth import DepthSensor  # noqa: F401
from .positioning import OutageFault, Positioning  # noqa: F401  (re-exported for the mission schema)
from .rates import RateSensor  # noqa: F401
from .registry import SENSORS
from .velocity import VelocitySensor  # noqa: F401


#: The sub-tables of ``[sensors]``, by name: the record of each sensor of the registry carried by the vehicle
#: (of role READING or VELOCITY; the positioning's are the mission's [positioning]), in registry order.
SECTIONS = {kind.name: kind.record for kind in SENSORS if kind.role in (READING, VELOCITY)}
#: Those of the instruments read on every control tick (role READING).
INSTRUMENT_SECTIONS = tuple(kind.name for kind in SENSORS if kind.role == READING)


def _instruments_exact(self) -> bool:
    """Whether the instruments read the true state: every READING sensor's sub-table at its defaults (no noise,
    no bias: the paper's case; a heading sensor not flown)."""
    return all(getattr(self, name) == SECTIONS[name]() for name in INSTRUMENT_SECTIONS)


# [sensors] composed from the registry: a sensor registered there with a record has its sub-table here.
Sensors = _record(type("Sensors", (), {
    "__module__": __name__, "__qualname__": "Sensors",
    "__doc__": "The vehicle's sensors: a sub-table per sensor of the registry (SECTIONS), each optional.",
    "__annotations__": dict(SECTIONS), **{name: record() for name, record in SECTIONS.items()},
    "instruments_exact": property(_instruments_exact),
}))
