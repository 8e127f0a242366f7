"""The one place where the compilation options of maresim's kernels are set.

``kernel`` is numba's ``njit`` with an on-disk cache (so a second process starts warm) and numpy's
floating-point error model (no Python-style checks on every division, which the kernels guard
themselves where it matters).
"""

from __future__ import annotations

from numba import njit

kernel = njit(cache=True, error_model="numpy", fastmath={"contract", "arcp", "nsz", "afn", "reassoc"})
