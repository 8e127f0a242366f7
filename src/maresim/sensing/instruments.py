"""What the vehicle's own instruments read each control period (the sensors of role READING: depth, attitude
and rates), the true state plus the error drawn before the run (maresim.sensing.table: one sample per tick,
none when exact)."""

from __future__ import annotations

from ..compiled import inline_kernel
from ..model.state import State
from .registry import READINGS, SENSOR_CODES
from .table import Sample, SensorRow


@inline_kernel
def measure(state, tick, sensors, samples, nav):
    """nav's slots of each reading sensor (MEASURES, DIMENSION of them: depth, attitude and rates) as it reads
    them at ``tick``: the true state, plus the sample's error; a lost sample leaves the last reading."""
    for sensor in READINGS:
        slot, dimension = int(sensors[sensor, SensorRow.MEASURES]), int(sensors[sensor, SensorRow.DIMENSION])
        if sensors[sensor, SensorRow.COUNT] == 0.0:
            for i in range(dimension):
                nav[slot + i] = state[slot + i]
            continue
        row = int(sensors[sensor, SensorRow.ADDRESS]) + tick
        if samples[row, Sample.LOST] == 1.0:
            continue
        for i in range(dimension):
            nav[slot + i] = state[slot + i] + samples[row, Sample.VALUES + i]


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
