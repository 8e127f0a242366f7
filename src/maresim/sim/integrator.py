"""Fixed-step integration of the plant with thrust held over control periods, and its stop conditions.

The plant advances in RK4 steps of ``step`` seconds; thrust commands change only every
``control_period`` seconds (an integer number of plant steps). A run stops with an error, keeping
everything logged so far, when a state turns non-finite, when it diverges (a jump no motion explains),
or when pitch enters the singular margin of the Euler-angle kinematics.
"""

from __future__ import annotations

import math

import numpy as np
from ..compiled import inline_kernel

from ..errors import DivergedStateError, InputError, NonFiniteStateError, PitchSingularityError, SimulationError
from ..model.plant import STATE_DESCRIPTIONS, STATE_NAMES, STATE_SIZE, rk4_step
from ..model.state import State
from ..model.thrusters import saturate
from .plant_settings import PITCH_MARGIN_DEG, PLANT_STEP, PlantSettings  # noqa: F401  (re-exported)

#: Status codes returned by compiled loops.
RUNNING, FINISHED, NON_FINITE, PITCH_SINGULAR, DIVERGED = -1, 0, 1, 2, 3
#: The state (pose 0-5, velocities 6-11, thrusts 12-15) in the order of cause and effect: thrust drives
#: the velocities, which drive the pose, so the first non-finite entry in this order is the one that
#: diverged, not one it dragged along.
CAUSAL_ORDER = np.r_[12:STATE_SIZE, 6:12, 0:6]




@inline_kernel
def advance_control_period(t, state, commands, efficiency, step, steps, current_times, current_velocities, waves,
                           sea, params, pitch_limit, saturated, work, next_state, memo):
    """Advance ``state`` in place by ``steps`` RK4 steps with the command held, in the sea of ``waves`` (the wave
    table, maresim.model.waves; NO_WAVES for calm water) sampled in ``sea``; ``memo`` the attitude memo of
    rk4_step.

    Returns (status, index, k): (RUNNING, -1, steps) on success; otherwise, with the number k of the
    failed step, NON_FINITE with the first non-finite state index in CAUSAL_ORDER; DIVERGED with the
    velocity that changed most, when the pitch left its range in a jump that the rates at the start of
    the step cannot explain (more than twice |q| + |r| times the step, plus the margin); or
    PITCH_SINGULAR with 4. ``state`` then holds the last acceptable state, at time ``t + k * step``.
    Inlined into its callers (the plant block, the open-loop runs): a call would take a reference count on each of
    its arrays every control period, the waves' two among them.
    """
    saturate(commands, params, saturated)
    n = state.shape[0]
    margin = 0.5 * np.pi - pitch_limit
    for k in range(steps):
        rk4_step(t + k * step, step, state, saturated, efficiency, current_times, current_velocities, waves, sea,
                 params, work, next_state, memo)
        for i in CAUSAL_ORDER:
            if not np.isfinite(next_state[i]):
                return NON_FINITE, i, k
        if abs(next_state[State.THETA]) > pitch_limit:
            explained = 2.0 * (abs(state[State.Q]) + abs(state[State.R])) * step + margin
            if abs(next_state[State.THETA] - state[State.THETA]) > explained:
                fastest, change = 6, -1.0
                for i in range(6, 12):
                    if abs(next_state[i] - state[i]) > change:
                        fastest, change = i, abs(next_state[i] - state[i])
                return DIVERGED, fastest, k
            return PITCH_SINGULAR, 4, k
        for i in range(n):
            state[i] = next_state[i]
    return RUNNING, -1, steps


def stop_error(status: int, index: int, time: float, last_state: np.ndarray, settings: PlantSettings,
               partial=None) -> SimulationError:
    """The error that tells why a compiled loop stopped (status and index from the loop), naming the
    quantity that failed: the one that became non-finite or diverged, or the pitch."""
    kept = f"The log up to t = {time:.3f} s is kept."
    head = f"the simulation stopped at t = {time:.3f} s"
    limit = 90 - settings.pitch_margin_deg
    if status == NON_FINITE:
        name, what = STATE_NAMES[index], STATE_DESCRIPTIONS[index]
        return NonFiniteStateError(
            f"{head}: {name} ({what}) became non-finite; its last finite value was {last_state[index]:.6g}. {kept}",
            time=time, partial=partial,
        )
    if status == DIVERGED:
        name, what = STATE_NAMES[index], STATE_DESCRIPTIONS[index]
        return DivergedStateError(
            f"{head}: the state diverged: {name} ({what}) jumped from {last_state[index]:.6g} within one plant "
            f"step of {settings.step:g} s and threw the pitch from {math.degrees(last_state[State.THETA]):.2f} deg past "
            f"+-{limit:g} deg (a vehicle whose mass or inertia is far too small for its forces does this). {kept}",
            time=time, partial=partial,
        )
    if status == PITCH_SINGULAR:
        return PitchSingularityError(
            f"{head}: pitch left the range +-{limit:g} deg (last value {math.degrees(last_state[State.THETA]):.2f} deg), "
            f"where the zyx Euler-angle rates become singular (margin {settings.pitch_margin_deg:g} deg). {kept}",
            time=time, partial=partial,
        )
    return SimulationError(f"{head} with status {status}, which the integrator does not define. {kept}", time=time,
                           partial=partial)
