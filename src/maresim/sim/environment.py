"""The environment block: the water's current at the tick's time (maresim.model.current), the waves at the vehicle
(maresim.model.waves: their velocity, logged, and their pressure head, which the depth gauge reads) and the
thruster faults that fall due (the mission's [[faults]] table: time, thruster, efficiency)."""

from __future__ import annotations

from ..compiled import inline_kernel, kernel
from ..layout import Fields
from ..model.current import current_at
from ..model.state import State
from ..model.waves import refresh_sea, sea_velocity
from .block import Block
from .tables import Column


class EnvironmentState(Fields):
    NEXT_FAULT = 1  # the first fault of the table not applied yet
    FAULT_NOW = 1  # 1 when a fault was applied this tick (the supervisor's abort on a fault)


@kernel
def _apply_faults(t, faults, next_fault, efficiency):
    """Apply the thruster faults (time, thruster, efficiency) due by t; returns (next index, any applied)."""
    applied = False
    while next_fault < faults.shape[0] and faults[next_fault, 0] <= t + 1e-9:
        efficiency[int(faults[next_fault, 1])] = faults[next_fault, 2]
        next_fault += 1
        applied = True
    return next_fault, applied


@kernel
def _waves_at(t, state, waves, sea, wave, work, row):
    """``wave`` = the wave velocity at the vehicle (NED) and the pressure head at t (the sea sampled again when
    old), the velocity logged."""
    refresh_sea(t, state[State.X], state[State.Y], state[State.Z], waves, sea)
    wave[3] = sea_velocity(t, state[State.X], state[State.Y], state[State.Z], sea, wave[0:3], work[1][9:12],
                           work[2][6:15])
    for i in range(3):
        row[Column.WAVE + i] = wave[i]


@inline_kernel
def start(fault_efficiency, efficiency, unit_efficiency):
    for k in range(4):
        fault_efficiency[k], efficiency[k], unit_efficiency[k] = 1.0, 1.0, 1.0


@inline_kernel
def tick(t, current_times, current_velocities, current, faults, fault_efficiency, environment, state, waves, sea, wave,
         work, row):
    current_at(t, current_times, current_velocities, current)
    if waves.shape[0] > 0:  # a call, not inlined: calm water's tick stays as it was
        _waves_at(t, state, waves, sea, wave, work, row)
    next_fault, applied = _apply_faults(t, faults, int(environment[EnvironmentState.NEXT_FAULT]), fault_efficiency)
    environment[EnvironmentState.NEXT_FAULT] = next_fault
    environment[EnvironmentState.FAULT_NOW] = 1.0 if applied else 0.0


BLOCK = Block(name="environment", description="the current and the waves at t; the thruster faults due by t",
              tick=tick, start=start, state=EnvironmentState, columns=(Column.WAVE,))
