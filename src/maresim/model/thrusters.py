"""Thruster behaviour: saturation at each thruster's max force, an optional first-order lag, efficiency.

The commanded thrust is kept as commanded (for the log); the plant applies
f_applied = efficiency * f, where f follows the saturated command instantly (time constant 0, the
paper's assumption) or through tau f_dot = sat(f_cmd) - f. Efficiency in [0, 1] models a degraded or
dead thruster. The allocation matrix P itself is built in :mod:`maresim.model.vehicle`.
"""

from __future__ import annotations

from ..compiled import inline_kernel
from .packed import VehicleParams


@inline_kernel
def saturate(commands, params, out):
    """out = commands clipped to [-max_force, max_force], thruster by thruster."""
    for i in range(4):
        limit = params[VehicleParams.MAX_FORCE + i]
        out[i] = min(max(commands[i], -limit), limit)


@inline_kernel
def thrust_response(thrust_state, saturated, params, rate_out, force_out):
    """Rate of the thrust state and the force it gives (before efficiency), thruster by thruster."""
    for i in range(4):
        time_constant = params[VehicleParams.TIME_CONSTANT + i]
        if time_constant > 0.0:
            rate_out[i] = (saturated[i] - thrust_state[i]) / time_constant
            force_out[i] = thrust_state[i]
        else:
            rate_out[i] = 0.0
            force_out[i] = saturated[i]
