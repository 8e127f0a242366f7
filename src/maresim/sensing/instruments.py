"""What the vehicle's own instruments read each control period (the sensors of role READING: depth, attitude,
rates and a heading sensor), the true state plus the error drawn before the run (maresim.sensing.table: one sample per tick,
none when exact)."""

from __future__ import annotations

from ..compiled import inline_kernel
from ..model.state import State
from .registry import FIRST_READINGS, OVER_READINGS, SENSOR_CODES
from .table import Sample, SensorRow


@inline_kernel
def _covered(sensors, slot):
    """Whether a sensor of OVER_READINGS that flies reads ``slot`` (the earlier sensor then leaves it alone)."""
    for over in OVER_READINGS:
        first = sensors[over, SensorRow.MEASURES]
        if sensors[over, SensorRow.COUNT] != 0.0 and first <= slot < first + sensors[over, SensorRow.DIMENSION]:
            return True
    return False


@inline_kernel
def _read(sensor, state, tick, sensors, samples, nav, shared):
    """nav's slots of the reading sensor ``sensor`` as it reads them at ``tick``: the true state when it has no
    samples (exact), else plus its sample's error; a lost sample leaves the last reading. With ``shared``, a slot
    a flying sensor of OVER_READINGS reads is left to it."""
    slot, dimension = int(sensors[sensor, SensorRow.MEASURES]), int(sensors[sensor, SensorRow.DIMENSION])
    if sensors[sensor, SensorRow.COUNT] == 0.0:
        for i in range(dimension):
            if not (shared and _covered(sensors, slot + i)):
                nav[slot + i] = state[slot + i]
        return
    row = int(sensors[sensor, SensorRow.ADDRESS]) + tick
    if samples[row, Sample.LOST] == 1.0:
        return
    for i in range(dimension):
        if not (shared and _covered(sensors, slot + i)):
            nav[slot + i] = state[slot + i] + samples[row, Sample.VALUES + i]


@inline_kernel
def measure(state, tick, sensors, samples, nav):
    """nav's slots of each reading sensor (MEASURES, DIMENSION of them: depth, attitude and rates) as it reads
    them at ``tick``: the true state, plus the sample's error; a lost sample leaves the last reading. A sensor of
    OVER_READINGS (the heading sensor) reads its slots instead of the earlier sensor when it flies (so that its
    lost sample too leaves its own last reading), and reads nothing when it does not."""
    for sensor in FIRST_READINGS:
        _read(sensor, state, tick, sensors, samples, nav, True)
    for sensor in OVER_READINGS:
        if sensors[sensor, SensorRow.COUNT] != 0.0:
            _read(sensor, state, tick, sensors, samples, nav, False)


#: The depth gauge's code (the sensor that reads the pressure).
DEPTH_GAUGE = SENSOR_CODES["depth"]


@inline_kernel
def add_pressure_head(tick, sensors, samples, head, nav):
    """The depth gauge reads the pressure: nav's depth plus the waves' pressure head ``head`` (m) at ``tick``, when
    it read this tick (a lost sample leaves the last reading, which had its own); nothing in calm water (0)."""
    if head == 0.0:
        return
    if (sensors[DEPTH_GAUGE, SensorRow.COUNT] == 0.0
            or samples[int(sensors[DEPTH_GAUGE, SensorRow.ADDRESS]) + tick, Sample.LOST] != 1.0):
        nav[State.Z] += head


@inline_kernel
def read_instruments(state, tick, sensors, samples, wave, nav):
    """What the instruments read at ``tick`` (:func:`measure`), the depth gauge the pressure depth (``wave[3]``, the
    waves' pressure head; maresim.sim.environment)."""
    measure(state, tick, sensors, samples, nav)
    add_pressure_head(tick, sensors, samples, wave[3], nav)
