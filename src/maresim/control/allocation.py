"""Thrust allocation under saturation: each pair keeps its differential mode and gives up its common mode.

For a pair (a, b) the common mode c = (a + b) / 2 is surge (stern pair) or heave (vertical pair) and the
differential mode d = (a - b) / 2 is yaw or pitch. Clipping each thruster on its own loses the
differential exactly when the common mode saturates (docs/conventions.md); here d is kept (clipped to the
limit) and c gets what is left: |c| <= f_max - |d|.
"""

from __future__ import annotations

from ..compiled import inline_kernel


@inline_kernel
def allocate_pair(a, b, limit):
    """(a, b) brought within +-limit, keeping a - b where possible; returns the new (a, b)."""
    common = 0.5 * (a + b)
    differential = min(max(0.5 * (a - b), -limit), limit)
    room = limit - abs(differential)
    common = min(max(common, -room), room)
    return common + differential, common - differential
