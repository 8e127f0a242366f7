"""The sensors of a run, one line each; a sensor's code is its position here, and its row in the sensor table
(maresim.sensing.table: one row per registered sensor, with no samples when the mission does not fly it).

Every entry is a :class:`~maresim.sensing.contract.SensorKind` declared in its own module. To add one, write its
module and add it below: its random stream, its row of the sensor table, its samples and the loop's path of its
role follow (a stream's position is fixed once given: a new sensor's stream comes after every other,
maresim.sensing.draws.STREAMS).
"""

from __future__ import annotations

from . import attitude, depth, heading, lbl, positioning, rates, usbl, velocity
from .contract import ACOUSTIC_FIX, POSITION_FIX, RANGE, READING, VELOCITY

SENSORS = (
    positioning.SENSOR,
    depth.SENSOR,
    attitude.SENSOR,
    rates.SENSOR,
    velocity.SENSOR,
    lbl.SENSOR,
    usbl.SENSOR,
    heading.SENSOR,
)

#: {name: code}, unique names checked.
SENSOR_CODES = {sensor.name: code for code, sensor in enumerate(SENSORS)}
if len(SENSOR_CODES) != len(SENSORS):
    raise ValueError(f"a sensor name is registered twice: {[sensor.name for sensor in SENSORS]}")
#: The widest sample's values (the samples table's value columns).
MAX_DIMENSION = max(sensor.dimension for sensor in SENSORS)
#: The codes of the sensors of each role, as the loop's paths loop over them (compiled in as constants).
READINGS = tuple(code for code, sensor in enumerate(SENSORS) if sensor.role == READING)


def _slots(code: int) -> set[int]:
    return set(range(SENSORS[code].measures, SENSORS[code].measures + SENSORS[code].dimension))


#: The reading sensors whose slots a reading sensor registered before them measures too (the heading sensor's
#: yaw, within the attitude's): read after the others when they fly, and reading nothing when they do not (the
#: earlier sensor's reading stands); FIRST_READINGS are the others, each slot of the instruments in one of them.
OVER_READINGS = tuple(code for code in READINGS if any(_slots(code) & _slots(other) for other in READINGS
                                                       if other < code))
FIRST_READINGS = tuple(code for code in READINGS if code not in OVER_READINGS)
_FIXES = tuple(code for code, sensor in enumerate(SENSORS) if sensor.role == POSITION_FIX)
_VELOCITIES = tuple(code for code, sensor in enumerate(SENSORS) if sensor.role == VELOCITY)
_RANGES = tuple(code for code, sensor in enumerate(SENSORS) if sensor.role == RANGE)
_ACOUSTIC_FIXES = tuple(code for code, sensor in enumerate(SENSORS) if sensor.role == ACOUSTIC_FIX)
# The loop keeps one cursor for the fixes and one for the velocity samples (Run.NEXT_FIX, Run.NEXT_VALID,
# Run.NEXT_VELOCITY): one sensor of each of those roles until it keeps one per sensor.
if len(_FIXES) != 1 or len(_VELOCITIES) != 1 or len(_RANGES) != 1 or len(_ACOUSTIC_FIXES) != 1:
    raise ValueError(f"the loop takes one position-fix sensor, one velocity sensor, one ranging sensor and one "
                     f"USBL sensor; registered: {_FIXES}, {_VELOCITIES}, {_RANGES} and {_ACOUSTIC_FIXES}")
(FIX_SENSOR,), (VELOCITY_SENSOR,), (RANGE_SENSOR,), (USBL_SENSOR,) = _FIXES, _VELOCITIES, _RANGES, _ACOUSTIC_FIXES
