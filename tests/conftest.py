"""Shared fixtures: the shipped vehicles and the idealised variants the invariance tests need; and the numba
cache warmed once, as the first tests start, by one process (the closed loop, then the open loop)."""

from __future__ import annotations

import contextlib
import fcntl
import os
import subprocess
import sys
import tempfile
import threading

import pytest

from maresim.compiled import PACKAGE
from maresim.model.vehicle_file import load_vehicle

import cold_compile

DAMPING_KEYS = {
    "linear": ("X_u", "Y_v", "Z_w", "K_p", "M_q", "N_r"),
    "quadratic": ("X_uu", "Y_vv", "Z_ww", "K_pp", "M_qq", "N_rr"),
    "lift": ("Y_uv", "Z_uw"),
}

#: W = B: no net heave force.
NEUTRAL = {"rigid_body.net_buoyancy": 0.0}
#: W = B and the CG at the CB: g(eta) = 0.
NO_RESTORING = {**NEUTRAL, "rigid_body.center_of_gravity": [0.0, 0.0, 0.0]}
#: D = 0.
NO_DAMPING = {f"damping.{group}.{key}": 0.0 for group, keys in DAMPING_KEYS.items() for key in keys}


@pytest.fixture(scope="session")
def mares():
    return load_vehicle("mares")


@pytest.fixture(scope="session")
def neutral_mares():
    """MARES with W = B (CG still 0.02 m below the CB)."""
    return load_vehicle("mares", overrides=NEUTRAL)


@pytest.fixture(scope="session")
def symmetric_mares():
    """MARES with W = B and the CG at the CB: pure surge stays pure surge (the real one pitches away)."""
    return load_vehicle("mares", overrides=NO_RESTORING)


@pytest.fixture(scope="session")
def conservative_mares():
    """MARES with D = 0 and g = 0: only inertia and Coriolis remain, so kinetic energy is conserved."""
    return load_vehicle("mares", overrides={**NO_RESTORING, **NO_DAMPING})


def once_a_session(tmp_path_factory, name: str, make):
    """``make(folder)`` run once for the whole session into a new folder ``name``, by the first xdist worker that
    asks (under a lock), the others reading its folder: returns what ``make`` returned (pickled for the others).
    The folder is shared: the tests read it, never write into it (a test that changes it copies it first)."""
    import pickle

    if os.environ.get("PYTEST_XDIST_WORKER") is None:  # no xdist workers: nobody to share with
        return make(tmp_path_factory.mktemp(name))
    shared = tmp_path_factory.getbasetemp().parent  # this session's folder, common to its workers
    with open(shared / f"{name}.lock", "a+b") as lock:
        fcntl.flock(lock.fileno(), fcntl.LOCK_EX)
        record = shared / f"{name}.pickle"
        if record.exists():
            return pickle.loads(record.read_bytes())
        made = make(shared / name)
        record.write_bytes(pickle.dumps(made))
        return made


@pytest.fixture(scope="session")
def station_sweep(tmp_path_factory):
    """The sweep of 20 runs (seed 11) of the paper's station mission on 2 jobs, which test_sweep.py and
    test_sweep_hostile.py both compare sweeps against: swept once for the whole session (once_a_session).
    Returns (its SweepOutcome, its runs table); the folder is the outcome's out_dir (read it, never write into it)."""
    import pyarrow.parquet as pq

    from maresim.campaign.sweep import SweepPlan, run_sweep
    from maresim.missions import PAPER_MISSIONS

    def sweep(out):
        return run_sweep(SweepPlan(mission_path=PAPER_MISSIONS / "station.toml", runs=20, seed=11), out, jobs=2)

    outcome = once_a_session(tmp_path_factory, "station-sweep", sweep)
    return outcome, pq.read_table(outcome.table_path)


@pytest.fixture(scope="session")
def saved_line(tmp_path_factory):
    """The paper's line mission (missions/paper/line.toml, its own seed) flown by ``maresim.fly`` and written by
    ``FlightResult.save`` once for the whole session (once_a_session): what test_api.py and test_notebook.py
    compare their own flight of that file and the command's folder against (the flight is deterministic: the
    same file flies the same log in every process). Returns (the folder, the paths save returned); read the
    folder, never write into it."""
    import maresim
    from maresim.missions import PAPER_MISSIONS

    def save(folder):
        return folder, maresim.fly(maresim.load_mission(PAPER_MISSIONS / "line.toml")).save(folder)

    return once_a_session(tmp_path_factory, "saved-line", save)


#: The open-loop plant (the benchmark's kernels), flown after the closed loop in the warm-up's process.
OPEN_LOOP = ("import numpy as np\n"
             "from maresim.model.current import CurrentProfile\n"
             "from maresim.model.packed import pack_vehicle\n"
             "from maresim.model.plant import initial_state\n"
             "from maresim.model.vehicle_file import load_vehicle\n"
             "from maresim.sim.integrator import PlantSettings\n"
             "from maresim.sim.openloop import bare_plant_steps, piecewise_thrust, run_thrust_schedule\n"
             "params, settings, current = pack_vehicle(load_vehicle('mares')), PlantSettings(), CurrentProfile.constant()\n"
             "run_thrust_schedule(params, piecewise_thrust([(0.0, (3.0, 3.0, 1.0, 1.0))], 1.0, settings.control_period),"
             " settings=settings)\n"
             "bare_plant_steps(1, settings.step, initial_state(), np.ones(4), params, current.times, current.velocities)\n")
#: What compiles maresim's kernels, in one process: the closed loop (cold_compile.WARM_UP: on a cold cache the
#: compile test_cold_compile.py checks, in two processes, then the tour), then the open-loop plant (OPEN_LOOP),
#: which then finds in memory the kernels the two share (rk4_step, advance_control_period). Measured on an empty
#: cache, 2 idle cores: 50-54 s of CPU and 32-34 s of wall, against 59 s and 34-35 s with the open loop in a
#: process of its own beside the closed loop (which compiled those kernels a second time).
WARM_UP = cold_compile.WARM_UP + OPEN_LOOP


#: The file the controller holds locked while the cache warms (the environment carries it to xdist's workers).
WARM_LOCK = "MARESIM_TEST_WARM_LOCK"
#: The file where the closed loop's warm-up writes what its cold compile printed, when it found the cache cold.
COLD_RECORD = "MARESIM_TEST_COLD_COMPILE"
_warming: dict = {}


def _warm_up_arguments() -> tuple[list[str], dict]:
    """The command-line arguments and the environment of the warm-up: it runs this copy of maresim by sys.path
    alone (cold_compile.COMPILE, as test_cold_compile.py runs it: no PYTHONPATH), and writes its record."""
    environment = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    return [str(PACKAGE.parent), os.environ[COLD_RECORD]], environment


@pytest.fixture(scope="session")
def warm_up_cold_compile():
    """What the warm-up's cold compile printed (cold_compile.COMPILE, split in words), waited for, when the
    warm-up found the cache cold and compiled the closed loop from nothing, as test_cold_compile.py would into
    a cache of its own; None when the cache was warm (or nothing was warmed, as under --collect-only)."""
    record = os.environ.get(COLD_RECORD)
    if record is None:
        return None
    if "finish" in _warming:  # the tests run in this process, the warm-up's controller
        _warming["finish"]()
    else:  # an xdist worker: its controller unlocks once the warm-up ended
        _wait_for_lock(os.environ[WARM_LOCK])
    return open(record).read().split() if os.path.exists(record) else None


#: The test processes' first-generation threshold of the garbage collector (Python's default: 700 allocations).
#: The tests make millions of short-lived objects (decoded MCAP messages, DataFrames, matplotlib artists) in a
#: process holding numba, pandas and matplotlib: measured with gc.callbacks on test_mcap_export.py and
#: test_api.py, 4.2 s of their 57 s of CPU was collecting, 1.8 s with this threshold (5 full collections
#: instead of 18). Memory only waits longer for a collection; no test measures a test process's own memory.
GC_THRESHOLD = 50_000


#: The test files that load no compiled kernel in their own process (measured: no first call of a kernel in any of
#: their tests), heaviest first: they are handed out first, to run while the warm-up compiles (pytest_sessionstart),
#: when a file that flies would only wait for it. Measured on a fresh clone (2 cores): the warm-up takes 32-34 s of
#: wall for 50-54 s of CPU on idle cores (~78 s of CPU among the tests); test_mission_figures.py ~15 s of CPU,
#: test_figure_log.py ~12 s.
BESIDE_THE_WARM_UP = ("test_mission_figures.py", "test_figure_log.py", "test_dispersion.py", "test_import_cycles.py")
#: The files of more than ~15 s each on a fresh clone (2 cores, --durations), heaviest first: handed out next, so
#: that the last files handed out are short ones and neither worker is left running a long file alone at the end.
#: test_compiled.py leads them: its first tests only start processes of their own (compiling into caches of their own).
#: test_cold_compile.py follows it: on a fresh clone it only reads the warm-up's compile (and waits for it), but on a
#: warm cache it compiles the closed loop into a cache of its own (~70 s of CPU in two processes, measured under load),
#: the longest file there: handed out among the last (by its 11 tests), it ran alone at the end.
#: test_tune.py (~20 s of CPU) and test_reproduce.py (~15 s) were handed out in the last third too.
HEAVY_FIRST = ("test_compiled.py", "test_cold_compile.py", "test_api.py", "test_cli.py", "test_mcap_export.py",
               "test_identify.py", "test_metrics_stream.py", "test_tune.py", "test_sweep_hostile.py", "test_sweep.py",
               "test_golden_logs.py", "test_range_ekf.py", "test_streamed_run.py", "test_envelope_control.py",
               "test_reproduce.py")


def pytest_configure(config):
    """Collect garbage less often in the test processes (GC_THRESHOLD); a process a test starts keeps Python's.
    pytest-xdist hands the files out in the order of pytest_collection_modifyitems (not by their numbers of tests)."""
    import gc

    gc.set_threshold(GC_THRESHOLD, *gc.get_threshold()[1:])
    if hasattr(config.option, "loadscopereorder"):
        config.option.loadscopereorder = False


def schedule_rank(file: str, tests: int) -> tuple:
    """Where the test file named ``file`` (of ``tests`` tests) comes in the run: BESIDE_THE_WARM_UP, then
    HEAVY_FIRST, each in its order, then the others by their numbers of tests, most first (xdist's own order)."""
    for tier, names in enumerate((BESIDE_THE_WARM_UP, HEAVY_FIRST)):
        if file in names:
            return tier, names.index(file)
    return 2, -tests


def pytest_collection_modifyitems(session, config, items):
    """The tests ordered by file as schedule_rank says, each file's in its own order (every xdist worker collects
    the same order: the controller checks that they agree). A file named there that is gone is an error."""
    import collections
    from pathlib import Path

    gone = [name for name in BESIDE_THE_WARM_UP + HEAVY_FIRST if not (Path(__file__).parent / name).is_file()]
    if gone:
        raise pytest.UsageError(f"tests/conftest.py: BESIDE_THE_WARM_UP or HEAVY_FIRST names {', '.join(gone)}: "
                                "no such test file in tests/")

    by_file: dict[str, list] = collections.defaultdict(list)
    for item in items:
        by_file[item.nodeid.split("::")[0]].append(item)
    ranked = sorted(by_file, key=lambda path: schedule_rank(path.rpartition("/")[2], len(by_file[path])))
    items[:] = [item for path in ranked for item in by_file[path]]


def pytest_sessionstart(session):
    """Warm the numba cache while the first tests run: on a fresh clone (CI) compiling takes about a minute of CPU.
    One process (the controller's, started before xdist starts its workers) compiles the closed loop, with a helper
    of its own, then the open loop (WARM_UP); the tests start at once, and the first call of a kernel that is not
    compiled yet, in any test process, waits for the warm-up and then loads from the cache: no test compiles what
    the warm-up compiles, so the two workers do not each spend the minute compiling the same kernels, and the tests
    that fly nothing never wait. (Compiling at once would be safe: maresim.compiled saves numba's cache under a
    lock; this only saves the CPU.) On a warm cache this costs one interpreter's start and its loads from the cache
    (~2 s of CPU)."""
    if hasattr(session.config, "workerinput"):  # an xdist worker: its controller is warming the cache
        _wait_before_compiling(lambda: _wait_for_lock(os.environ[WARM_LOCK]))
        return
    if session.config.option.collectonly:
        return
    lock = tempfile.NamedTemporaryFile(prefix="maresim-warm-", suffix=".lock")
    fcntl.flock(lock.fileno(), fcntl.LOCK_EX)
    os.environ[WARM_LOCK] = lock.name
    os.environ[COLD_RECORD] = lock.name + ".cold-compile"
    arguments, environment = _warm_up_arguments()
    process = subprocess.Popen([sys.executable, "-c", WARM_UP, *arguments], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, env=environment)
    finished = threading.Lock()

    def finish():
        with finished:
            if "output" not in _warming:
                _warming["output"] = process.communicate()[0], process.returncode
                fcntl.flock(lock.fileno(), fcntl.LOCK_UN)

    _warming.update(lock=lock, finish=finish)
    if session.config.pluginmanager.has_plugin("dsession"):  # the xdist controller: it runs no test, so a thread
        threading.Thread(target=finish, name="numba-warm-up", daemon=True).start()  # unlocks as soon as it is done
    else:  # the tests run in this process: no thread of ours among theirs (the CLI counts threads to pick a fork)
        _wait_before_compiling(finish)


def _wait_for_lock(path: str) -> None:
    with open(path) as lock:
        fcntl.flock(lock.fileno(), fcntl.LOCK_SH)


def _wait_before_compiling(wait) -> None:
    """Make numba's first compile of a call (Dispatcher._compile_for_args) in this process ``wait()`` first."""
    from numba.core.dispatcher import Dispatcher

    compile_for_args = Dispatcher._compile_for_args
    waited = threading.Event()

    def waiting(self, *args, **kwargs):
        if not waited.is_set():
            wait()
            waited.set()
        return compile_for_args(self, *args, **kwargs)

    Dispatcher._compile_for_args = waiting


def pytest_sessionfinish(session):
    """A warm-up that failed is said (the tests then compiled for themselves)."""
    finish = _warming.get("finish")
    if finish is None:
        return
    finish()
    output, code = _warming["output"]
    if code != 0:
        session.config.get_terminal_writer().line(f"tests/conftest.py: warming the numba cache failed (exit {code}):"
                                                  f"\n{output}", red=True)
    _warming["lock"].close()
    with contextlib.suppress(FileNotFoundError):
        os.remove(os.environ[COLD_RECORD])
