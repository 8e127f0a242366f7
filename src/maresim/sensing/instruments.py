"""What the vehicle's own instruments read each control period (the sensors of role READING: depth, attitude
and rates), the true state plus the error drawn before the run (maresim.sensing.table: one sample per tick,
none when exact)."""

from __future__ import annotations

from ..compiled import kernel
from ..model.state import State
from .registry import READINGS
from .table import Sample, SensorRow


@kernel
def measure(state, tick, sensors, samples, wave, nav):
    """nav's slots of each reading sensor (MEASURES, DIMENSION of them: depth, attitude and rates) as it reads
    them at ``tick``: the true state, plus the sample's error; a lost sample leaves the last reading. The depth
    gauge reads the pressure: the depth plus the waves' pressure head ``wave[3]`` (m; exactly 0 in calm water,
    where nothing is added)."""
    head = wave[3]
    for sensor in READINGS:
        slot, dimension = int(sensors[sensor, SensorRow.MEASURES]), int(sensors[sensor, SensorRow.DIMENSION])
        if sensors[sensor, SensorRow.COUNT] == 0.0:
            for i in range(dimension):
                nav[slot + i] = state[slot + i]
                if slot + i == State.Z and head != 0.0:
                    nav[slot + i] += head
            continue
        row = int(sensors[sensor, SensorRow.ADDRESS]) + tick
        if samples[row, Sample.LOST] == 1.0:
            continue
        for i in range(dimension):
            if slot + i == State.Z and head != 0.0:
                nav[slot + i] = (state[slot + i] + head) + samples[row, Sample.VALUES + i]
            else:
                nav[slot + i] = state[slot + i] + samples[row, Sample.VALUES + i]
