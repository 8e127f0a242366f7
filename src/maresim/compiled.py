"""The one place where the compilation options of maresim's kernels are set.

``kernel`` is numba's ``njit`` with an on-disk cache (so a second process starts warm), numpy's
floating-point error model (no Python-style checks on every division, which the kernels guard
themselves where it matters), and no fast-math: arithmetic follows the source exactly, so results are
bit-for-bit the same from one process to the next (a reassociated loop may be vectorised differently
with the alignment of its arrays) and symmetric manoeuvres stay symmetric (a fused multiply-add turns
0.1 * f - 0.1 * f into a round-off residue that the open-loop yaw instability then grows).

``inline_kernel`` is the same, inlined into its callers at numba's level. The small kernels that
receive array views (a row of a workspace, a slice of the state) use it: a view passed into a call
that stays a call costs a reference count on every tick, which was most of the time of a plant step.
"""

from __future__ import annotations

from numba import njit

_OPTIONS = dict(cache=True, error_model="numpy")

kernel = njit(**_OPTIONS)
inline_kernel = njit(**_OPTIONS, inline="always")
