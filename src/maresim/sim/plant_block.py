"""The plant block: the tick's true state and current logged, the run's time limit, and the plant advanced one
control period with the thrust held (maresim.sim.integrator: RK4 steps of the model of eq. (4))."""

from __future__ import annotations

from ..compiled import inline_kernel
from ..model.kinematics import clear_attitude_memo
from .block import Block, Loop
from .integrator import RUNNING, advance_control_period
from .leg_sequence import LegSequenceState
from .run_status import ABORTED, RUN_GOING, TIME_LIMIT
from .settings import Settings
from .supervisor import SAFE, SupervisorState
from .tables import Column


@inline_kernel
def tick(t, tick, ticks, row, state, current, applied, efficiency, step, steps, period, current_times,
         current_velocities, waves, sea, plant, settings, saturated, work, next_state, attitude_memo, run, leg_times_at,
         supervisor, leg_sequence, loop):
    """TIME_LIMIT (or ABORTED, during the safe action) at the last tick; an integrator code if the plant fails;
    else RUN_GOING, with the state advanced to the next tick."""
    for i in range(12):
        row[Column.STATE + i] = state[i]
    row[Column.CURRENT_X], row[Column.CURRENT_X + 1] = current[0], current[1]
    if tick == ticks:
        if supervisor[SupervisorState.VERDICT] != SAFE:  # max_time came during the safe action: still an abort
            loop[Loop.STOP_TIME] = ticks * period
            return ABORTED
        run[leg_times_at + 3 * int(leg_sequence[LegSequenceState.LEG]) + 1] = ticks * period
        loop[Loop.STOP_TIME] = ticks * period
        return TIME_LIMIT
    integrator, index, k = advance_control_period(t, state, applied, efficiency, step, steps, current_times,
                                                  current_velocities, waves, sea, plant,
                                                  settings[Settings.PITCH_LIMIT], saturated, work, next_state,
                                                  attitude_memo)
    if integrator != RUNNING:
        loop[Loop.BAD_INDEX], loop[Loop.STOP_TIME] = index, t + k * step
        return integrator
    return RUN_GOING


@inline_kernel
def start(attitude_memo):
    """The attitude memo the estimate, the controllers and the plant share (maresim.model.kinematics.cos_sin),
    knowing no angle yet."""
    clear_attitude_memo(attitude_memo)


BLOCK = Block(name="plant", description="the true state logged; the time limit; the plant one control period on",
              tick=tick, start=start, columns=(Column.STATE, Column.CURRENT_X, Column.CURRENT_Y), ends_run=True)
