"""Approach/proximity switching with hysteresis (fig. 8), shared by line, circle and go-to."""

from __future__ import annotations

from ..compiled import inline_kernel
from . import APPROACH, PROXIMITY


@inline_kernel
def next_phase(phase, distance, proximity_distance, approach_distance):
    """Proximity once |distance| < proximity_distance; approach again once it exceeds approach_distance."""
    if phase == PROXIMITY:
        return APPROACH if abs(distance) > approach_distance else PROXIMITY
    return PROXIMITY if abs(distance) < proximity_distance else APPROACH


@inline_kernel
def bounded_integral(integral, error, dt, gain, bound):
    """integral + error dt, limited so that |gain * integral| <= bound."""
    integral += error * dt
    if gain > 0.0:
        limit = bound / gain
        integral = min(max(integral, -limit), limit)
    return integral
