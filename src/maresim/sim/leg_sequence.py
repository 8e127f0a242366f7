"""The leg sequence block: the active leg's end conditions checked on the navigation state, the next leg
started (its memory cleared: maresim.control.leg_blocks.Memory), the legs' start and end times, and the run's
end: every leg done (COMPLETED), or the supervisor's safe action over (ABORTED). Each tick's row is logged
with its leg and that leg's modes."""

from __future__ import annotations

import numpy as np

from ..compiled import inline_kernel, kernel
from ..control.leg_blocks import MEMORY_SIZE, LegRow, Memory
from ..guidance import APPROACH, NO_PHASE
from ..layout import Fields
from ..model.state import State
from .block import Block, Loop
from .run_status import ABORTED, COMPLETED, RUN_GOING
from .supervisor import SAFE, SupervisorState
from .tables import Column


class LegSequenceState(Fields):
    LEG = 1  # the active leg


@kernel
def start_leg(t, state, memory):
    for i in range(MEMORY_SIZE):
        memory[i] = 0.0
    memory[Memory.PHASE] = APPROACH
    memory[Memory.LEG_START] = t
    memory[Memory.START_DEPTH] = state[State.Z]


@inline_kernel
def leg_is_over(t, state, leg, memory):
    """Whether any of the leg's end conditions holds (the first met ends the leg)."""
    limit = leg[LegRow.UNTIL_TIME]
    if not np.isnan(limit) and t - memory[Memory.LEG_START] >= limit - 1e-9:
        return True
    depth = leg[LegRow.UNTIL_DEPTH]
    if not np.isnan(depth):
        if memory[Memory.START_DEPTH] <= depth and state[State.Z] >= depth:
            return True
        if memory[Memory.START_DEPTH] > depth and state[State.Z] <= depth:
            return True
    if leg[LegRow.UNTIL_ARRIVED] == 1.0 and memory[Memory.ARRIVED] == 1.0:
        return True
    laps = leg[LegRow.UNTIL_LAPS]
    return not np.isnan(laps) and memory[Memory.LAPS] >= laps


@kernel
def log_final_state(row, t, leg_index, leg, state):
    """The last row of a run that ends at ``t`` before its controllers fly: the leg, its modes and the true state
    (the references, thrusts and current NaN)."""
    for i in range(Column.ESTIMATE):
        row[i] = np.nan
    row[Column.T], row[Column.LEG] = t, leg_index
    row[Column.HORIZONTAL_MODE], row[Column.VERTICAL_MODE] = leg[LegRow.HORIZONTAL_MODE], leg[LegRow.VERTICAL_MODE]
    row[Column.GUIDANCE_PHASE] = NO_PHASE
    for i in range(12):
        row[Column.STATE + i] = state[i]


@inline_kernel
def start(state, memory, leg_times):
    start_leg(0.0, state, memory)
    leg_times[0, 0] = 0.0


@inline_kernel
def tick(t, row, state, nav, legs, memory, run, leg_times_at, supervisor, leg_sequence, loop):
    """The tick's leg (logged), after the end conditions met at ``t``; COMPLETED after the last leg, ABORTED when
    the safe action is over, else RUN_GOING. The legs' times go into ``run`` at ``leg_times_at`` (legs x 3:
    start, end, 1 if its end condition was met), written into ``run`` itself (see run_ticks)."""
    leg_index = int(leg_sequence[LegSequenceState.LEG])
    if supervisor[SupervisorState.VERDICT] != SAFE:
        if supervisor[SupervisorState.SAFE_ACTION_OVER] == 1.0:
            log_final_state(row, t, leg_index, legs[leg_index], state)
            loop[Loop.STOP_TIME] = t
            return ABORTED
        if supervisor[SupervisorState.ABORTED_NOW] == 1.0:  # the leg ends, unmet; the safe action starts
            run[leg_times_at + 3 * leg_index + 1], run[leg_times_at + 3 * leg_index + 2] = t, 0.0
            memory[Memory.INT_THETA] = 0.0
    else:
        while leg_is_over(t, nav, legs[leg_index], memory):
            run[leg_times_at + 3 * leg_index + 1], run[leg_times_at + 3 * leg_index + 2] = t, 1.0
            if leg_index + 1 == legs.shape[0]:
                log_final_state(row, t, leg_index, legs[leg_index], state)
                row[Column.SUPERVISOR] = SAFE
                leg_sequence[LegSequenceState.LEG], loop[Loop.STOP_TIME] = leg_index, t
                return COMPLETED
            leg_index += 1
            start_leg(t, nav, memory)
            run[leg_times_at + 3 * leg_index] = t
        leg_sequence[LegSequenceState.LEG] = leg_index
    leg = legs[leg_index]
    row[Column.T], row[Column.LEG] = t, leg_index
    row[Column.HORIZONTAL_MODE], row[Column.VERTICAL_MODE] = leg[LegRow.HORIZONTAL_MODE], leg[LegRow.VERTICAL_MODE]
    return RUN_GOING


BLOCK = Block(name="leg_sequence", description="the legs' end conditions and the next leg; the run's end",
              tick=tick, start=start, state=LegSequenceState,
              columns=(Column.T, Column.LEG, Column.HORIZONTAL_MODE, Column.VERTICAL_MODE), ends_run=True)
