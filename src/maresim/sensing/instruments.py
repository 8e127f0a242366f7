"""What the vehicle's own instruments read each control period: depth, attitude and rates, the true state
plus the noise and bias drawn before the run (maresim.sensing.draws: one row per tick, none when exact)."""

from __future__ import annotations

from ..compiled import kernel
from ..model.state import State


@kernel
def measure(state, tick, instruments, nav):
    """nav[2:6] and nav[9:12]: depth, attitude and rates as the instruments read them at ``tick``."""
    nav[State.Z] = state[State.Z]
    for i in range(3):
        nav[State.PHI + i] = state[State.PHI + i]
        nav[State.P + i] = state[State.P + i]
    if instruments.shape[0] > 0:
        nav[State.Z] += instruments[tick, 0]
        for i in range(3):
            nav[State.PHI + i] += instruments[tick, 1 + i]
            nav[State.P + i] += instruments[tick, 4 + i]
