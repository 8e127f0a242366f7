"""The closed loop's cold compile as tests/test_cold_compile.py checks it, in a fresh interpreter. The warm-up of
tests/conftest.py runs it when it finds the numba cache cold (a fresh clone: the compile it has to do anyway), so
that the test reads what it printed instead of compiling the whole loop a second time (~40 s of CPU)."""

#: Compile the closed loop in two processes (compile_closed_loop(processes=2)) from the copy of maresim that
#: sys.argv[1] names (found by sys.path alone, as the helper must find it), and print the cache hits and misses
#: of the controllers' block's tick and of the estimation's tick, then whether a helper took part.
COMPILE = """
import sys
sys.path.insert(0, sys.argv[1])
from maresim.sim import controllers, estimation, parallel_compile
helped = parallel_compile.compile_closed_loop(processes=2)
for kernel in (controllers.BLOCK.tick, estimation.ESTIMATION.tick):
    print(sum(kernel.stats.cache_hits.values()), sum(kernel.stats.cache_misses.values()))
print(helped)
"""

#: The warm-up's closed loop (sys.argv: the copy of maresim, the record's file): COMPILE, its words written into
#: the record, when none of the kernels whose counts it prints or that a flight loads is cached yet; then the
#: built-in tour flown (which compiles, or loads, whatever else a flight uses).
WARM_UP = f"""
import contextlib, sys
sys.path.insert(0, sys.argv[1])
from maresim.compiled import is_cached
from maresim.sim import closed_loop, controllers, estimation
kernels = (controllers.BLOCK.tick, estimation.ESTIMATION.tick, closed_loop.start_run, closed_loop.run_ticks)
if not any(is_cached(kernel) for kernel in kernels):
    with open(sys.argv[2] + ".part", "w") as record, contextlib.redirect_stdout(record):
        exec({COMPILE!r})
    import os
    os.replace(sys.argv[2] + ".part", sys.argv[2])
from maresim.flight.mission_run import fly
from maresim.mission.loading import load_mission
from maresim.missions import DEFAULT_MISSION
fly(load_mission(DEFAULT_MISSION))
"""
