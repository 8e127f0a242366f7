"""The closed loop's cold compile shared by two processes (the CLI's first run, ``maresim bench --cold``).

numba compiles one kernel at a time in a process (its compiler lock), and the closed loop's cold compile is
some 30 to 45 s of one core's time. :func:`compile_closed_loop` gives about half of it to a second, short-lived
process: a fresh interpreter (``python -m maresim.sim.parallel_compile``, never a fork) types a loop of the
blocks of HELPER_BLOCKS alone, with the run's snapshot (:func:`maresim.sim.closed_loop.partial_loop`), which
compiles their kernels, with the types run_ticks gives them, into the on-disk cache, while this process does the
same for the other blocks and compiles start_run. This process then waits for the helper and compiles the run's
loop (run_ticks, or the loop of run_ticks_of with the optional blocks the mission needs: an LBL or USBL block only
for a mission that has one, closed_loop.needed_blocks): numba looks for each
kernel run_ticks calls in the cache before it compiles it, so it loads the helper's kernels from there (with
their LLVM code as the helper compiled it, which is what this process would have compiled: the machine code of
run_ticks, and every flight, is the same).

A helper that cannot start, fails, or is not done within HELPER_PATIENCE times what this process took for its
own part is stopped and left out: run_ticks then compiles whatever the cache lacks in this process, as a
one-process compile would. The library never starts the helper on its own (``fly`` on a cold cache compiles in
the caller's process): the CLI calls compile_closed_loop before a first flight. ``MARESIM_COMPILE_PROCESSES=1``
keeps it to one process, as does a machine with one core or a cache nothing can be written to.
"""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from numba import typeof

from ..errors import InputError
from ..compiled import PACKAGE, can_cache, is_cached, type_only
from . import closed_loop as C

logger = logging.getLogger(__name__)

#: The blocks whose kernels the helper compiles, with the run's snapshot (which reads the instruments as they
#: do): the controllers' modes, about half of a cold compile, and the instruments, which share few kernels with
#: the others (each shared kernel is compiled by both). This process compiles the other blocks' (the plant's,
#: the estimator's and its prediction, which share the plant's model and the filters, and those of the optional
#: blocks a mission needs) and start_run, then the run's loop. Measured on 2 quiet cores for the tour's loop: 18 s
#: of CPU here before the wait (16.6 s of wall), 17.7 s in the helper (its start-up included), 3.7 s for the loop
#: after it; with the instruments and the snapshot here, 20.9 s here and the helper waited for by nobody.
HELPER_BLOCKS = ("environment", "instruments", "measured", "supervisor", "leg_sequence", "controllers", "thrusters")
#: The environment variable that sets how many processes compile the closed loop (1: no helper).
PROCESSES_VARIABLE = "MARESIM_COMPILE_PROCESSES"
#: How long this process waits for the helper, as a multiple of the time its own part took (the two parts are
#: about equal), and at least HELPER_WAIT_FLOOR (s; the helper's start-up): past it the helper is stopped.
HELPER_PATIENCE = 3.0
HELPER_WAIT_FLOOR = 30.0


def loop_types() -> tuple:
    """run_ticks's argument types as a Simulation calls it: two Python ints, the inputs and the run vector."""
    vector = typeof(np.zeros(1))
    return typeof(C.FROM_WHERE_IT_IS), typeof(C.FROM_WHERE_IT_IS), vector, vector


def start_types() -> tuple:
    """start_run's argument types as a Simulation calls it: the views new_run returns and a settings vector."""
    settings = np.zeros(C.SETTINGS_SIZE)
    run, state, history, leg_times, *_ = C.new_run(settings, 1, 1)
    return tuple(typeof(value) for value in (state, settings, run, history, leg_times))


def compile_blocks(names: tuple[str, ...], snapshot: bool = False) -> None:
    """Compile, into the cache, the kernels of the loop's blocks ``names`` (and of the run's snapshot if
    ``snapshot``) with the types run_ticks gives them."""
    type_only(C.partial_loop(tuple(names), snapshot), loop_types())


def requested_processes() -> int:
    """The processes PROCESSES_VARIABLE asks for (2 where it is not set)."""
    value = os.environ.get(PROCESSES_VARIABLE, "").strip()
    if not value:
        return 2
    if not value.isdigit() or int(value) < 1:
        raise InputError([f"{PROCESSES_VARIABLE}={value!r}: the processes that compile the closed loop, a whole "
                          f"number from 1 (no helper process)"], source="the environment")
    return int(value)


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def helper_command(names: tuple[str, ...]) -> list[str]:
    """The helper's command line: this interpreter on this copy of maresim, compiling the blocks ``names``."""
    return [sys.executable, "-m", "maresim.sim.parallel_compile", "--parent", str(os.getpid()), *names]


def _start_helper(names: tuple[str, ...], log) -> subprocess.Popen | None:
    environment = dict(os.environ)
    environment["PYTHONPATH"] = os.pathsep.join(
        part for part in (str(PACKAGE.parent), environment.get("PYTHONPATH", "")) if part)
    try:
        return subprocess.Popen(helper_command(names), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=log, env=environment, close_fds=True)
    except OSError as exc:
        logger.warning("the closed loop's compile helper did not start (%s): compiling in this process", exc)
        return None


def _wait_for(helper: subprocess.Popen, timeout: float, log) -> bool:
    """Wait for ``helper`` at most ``timeout`` s (then stop it); whether it finished its part."""
    try:
        code = helper.wait(timeout)
    except subprocess.TimeoutExpired:
        helper.kill()
        helper.wait()
        logger.warning("the closed loop's compile helper took over %.0f s: stopped, compiling its part here",
                       timeout)
        return False
    if code != 0:
        log.seek(0)
        said = log.read().decode(errors="replace").strip().splitlines()[-3:]
        logger.warning("the closed loop's compile helper failed (exit status %s: %s): compiling its part here",
                       code, " / ".join(said))
        return False
    return True


def compile_closed_loop(processes: int | None = None, optional: tuple[str, ...] = ()) -> bool:
    """Compile the loop of a run needing the optional blocks ``optional`` (closed_loop.run_ticks_of; none:
    run_ticks) and start_run into the cache (nothing if they are cached), with a helper process for
    HELPER_BLOCKS's kernels when ``processes`` (default: PROCESSES_VARIABLE's, 2) is 2 or more and the machine
    has two cores. Whether a helper compiled its part (False: everything was compiled, or loaded, here)."""
    run_ticks = C.run_ticks_of(optional)
    if is_cached(run_ticks) and is_cached(C.start_run):
        return False
    processes = requested_processes() if processes is None else processes
    own = tuple(block.name for block in C.loop_blocks(optional) if block.name not in HELPER_BLOCKS)
    helped = False
    with tempfile.TemporaryFile() as log:
        helper = _start_helper(HELPER_BLOCKS, log) \
            if processes >= 2 and _cores() >= 2 and can_cache(run_ticks) else None
        try:
            started = time.perf_counter()
            try:
                compile_blocks(own)
            except Exception as exc:  # noqa: BLE001 (numba's typing alone: run_ticks compiles these blocks anyway)
                logger.warning("typing the closed loop's blocks failed (%s): run_ticks compiles them", exc)
            C.start_run.compile(start_types())
            if helper is not None:
                helped = _wait_for(helper, max(HELPER_WAIT_FLOOR, HELPER_PATIENCE * (time.perf_counter() - started)),
                                   log)
        finally:
            if helper is not None and helper.poll() is None:  # this process was interrupted: the helper goes too
                helper.kill()
                helper.wait()
    run_ticks.compile(loop_types())
    return helped


def main(argv: list[str]) -> int:
    """The helper: ``--parent PID`` (it dies with that process) and the blocks to compile."""
    from ..processes import worker_start

    if len(argv) < 2 or argv[0] != "--parent":
        raise SystemExit("usage: python -m maresim.sim.parallel_compile --parent PID BLOCK ...")
    worker_start(int(argv[1]))
    compile_blocks(tuple(argv[2:]), snapshot=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
