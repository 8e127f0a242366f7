"""Fixed-step integration of the plant with thrust held over control periods, and its stop conditions.

The plant advances in RK4 steps of ``step`` seconds; thrust commands change only every
``control_period`` seconds (an integer number of plant steps). A run stops with an error, keeping
everything logged so far, when a state turns non-finite or pitch enters the singular margin of the
Euler-angle kinematics.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from ..compiled import kernel

from ..errors import InputError, NonFiniteStateError, PitchSingularityError
from ..model.plant import STATE_DESCRIPTIONS, STATE_NAMES, rk4_step
from ..model.thrusters import saturate

#: Status codes returned by compiled loops.
RUNNING, FINISHED, NON_FINITE, PITCH_SINGULAR = -1, 0, 1, 2


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class PlantSettings:
    """Plant step (s), control period (s) and the pitch margin (deg) kept from +-90 deg."""

    step: float = 0.01
    control_period: float = 0.1
    pitch_margin_deg: float = 1.0

    def __post_init__(self) -> None:
        problems = []
        if not (math.isfinite(self.step) and self.step > 0):
            problems.append(f"step = {self.step!r}: must be > 0 s")
        if not (math.isfinite(self.control_period) and self.control_period > 0):
            problems.append(f"control_period = {self.control_period!r}: must be > 0 s")
        elif not problems and abs(self.control_period / self.step - round(self.control_period / self.step)) > 1e-9:
            problems.append(
                f"control_period = {self.control_period!r}: must be a whole number of plant steps "
                f"(step = {self.step!r} s)"
            )
        if not (0 < self.pitch_margin_deg < 90):
            problems.append(f"pitch_margin_deg = {self.pitch_margin_deg!r}: must be in (0, 90) deg")
        if problems:
            raise InputError(problems, source="plant settings")

    @property
    def steps_per_tick(self) -> int:
        return int(round(self.control_period / self.step))

    @property
    def pitch_limit(self) -> float:
        """Largest |theta| (rad) the kinematics accept."""
        return math.radians(90.0 - self.pitch_margin_deg)


@kernel
def advance_control_period(t, state, commands, efficiency, step, steps, current_times, current_velocities,
                           params, pitch_limit, saturated, work, next_state):
    """Advance ``state`` in place by ``steps`` RK4 steps with the command held.

    Returns (status, index, k): (RUNNING, -1, steps) on success; otherwise NON_FINITE with the first
    bad state index, or PITCH_SINGULAR with 4, and the number k of the failed step; ``state`` then
    holds the last acceptable state, at time ``t + k * step``.
    """
    saturate(commands, params, saturated)
    n = state.shape[0]
    for k in range(steps):
        rk4_step(t + k * step, step, state, saturated, efficiency, current_times, current_velocities, params,
                 work, next_state)
        for i in range(n):
            if not np.isfinite(next_state[i]):
                return NON_FINITE, i, k
        if abs(next_state[4]) > pitch_limit:
            return PITCH_SINGULAR, 4, k
        for i in range(n):
            state[i] = next_state[i]
    return RUNNING, -1, steps


def stop_error(status: int, index: int, time: float, last_state: np.ndarray, settings: PlantSettings,
               partial=None):
    """The error that tells why a compiled loop stopped (status and index from the loop)."""
    if status == NON_FINITE:
        name, what = STATE_NAMES[index], STATE_DESCRIPTIONS[index]
        return NonFiniteStateError(
            f"the simulation stopped at t = {time:.3f} s: {name} ({what}) became non-finite; "
            f"its last finite value was {last_state[index]:.6g}. The log up to t = {time:.3f} s is kept.",
            time=time,
            partial=partial,
        )
    return PitchSingularityError(
        f"the simulation stopped at t = {time:.3f} s: pitch left the range +-{90 - settings.pitch_margin_deg:g} deg "
        f"(last value {math.degrees(last_state[4]):.2f} deg), where the zyx Euler-angle rates become singular "
        f"(margin {settings.pitch_margin_deg:g} deg). The log up to t = {time:.3f} s is kept.",
        time=time,
        partial=partial,
    )
