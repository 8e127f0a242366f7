"""What the vehicle's own instruments read each control period: depth, attitude and rates, the true state
plus the noise and bias drawn before the run (maresim.sensing.draws: one row per tick, none when exact)."""

from __future__ import annotations

from ..compiled import kernel


@kernel
def measure(state, tick, instruments, nav):
    """nav[2:6] and nav[9:12]: depth, attitude and rates as the instruments read them at ``tick``."""
    nav[2] = state[2]
    for i in range(3):
        nav[3 + i] = state[3 + i]
        nav[9 + i] = state[9 + i]
    if instruments.shape[0] > 0:
        nav[2] += instruments[tick, 0]
        for i in range(3):
            nav[3 + i] += instruments[tick, 1 + i]
            nav[9 + i] += instruments[tick, 4 + i]
