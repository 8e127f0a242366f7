"""The closed loop's cold compile in two processes (maresim.sim.parallel_compile): the helper's kernels are compiled
with the types run_ticks gives them, so that this process loads them from the cache instead of compiling them, the
cache it leaves is the one a flight loads without compiling anything, and flies as the golden logs say; and a
helper that fails, hangs, cannot start or is not wanted never stops the compile, nor outlives it."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from maresim.compiled import PACKAGE
from maresim.errors import InputError
from maresim.sim import closed_loop as C
from maresim.sim import parallel_compile as P

from cold_compile import COMPILE

TESTS = Path(__file__).parent

FLY = """
import json, sys
sys.path[:0] = sys.argv[1:3]
from golden import GOLDEN_FILE, golden_entry, variant_mission
from maresim.flight.mission_run import fly
from maresim.missions import DEFAULT_MISSION
from maresim.sim import closed_loop as C
log = golden_entry(fly(variant_mission(DEFAULT_MISSION, "fixes_seed1")).log)["log"]
print(log == json.loads(GOLDEN_FILE.read_text())["default.toml:fixes_seed1"]["log"])
for kernel in (C.start_run, C.run_ticks):
    print(sum(kernel.stats.cache_hits.values()), sum(kernel.stats.cache_misses.values()))
"""


def test_two_processes_leave_a_cache_the_flight_loads_whole_and_flies_as_golden(tmp_path, warm_up_cold_compile):
    """On an empty cache, compile_closed_loop(processes=2) has its helper compile the controllers' block: this
    process loads that block's tick kernel from the cache (a hit, no miss) and compiles the estimation's (a miss);
    a second process then flies the default mission loading start_run and run_ticks (hits, no misses: nothing
    compiled again) and logs what golden_logs.json holds for it. Planted bugs it catches: the helper given other
    argument types (A-layout vectors: it fails, and the controllers' tick is compiled here, a miss); the
    controllers left in this process's part too (a miss: compiled twice); start_run compiled for the wrong types
    (the flight compiles it again: a miss); the helper importing another copy of maresim than this one (its cache
    entries are stale here, a miss: the copy run by sys.path, not PYTHONPATH, as here).

    On a fresh clone the session's warm-up has just done that compile into the cache it found cold (conftest's
    warm_up_cold_compile: cold_compile.COMPILE, run the same way): its counts are read, and the flight loads
    that cache; on a warm cache the compile is made here, into an empty cache of its own."""
    source = str(PACKAGE.parent)  # this copy of maresim, by sys.path alone (the helper must import the same)
    environment = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    compiled = warm_up_cold_compile
    if compiled is None:
        environment["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
        compiled = subprocess.run([sys.executable, "-c", COMPILE, source], capture_output=True, text=True,
                                  env=environment, check=True).stdout.split()
    assert compiled == ["1", "0", "0", "1", "True"], compiled
    flown = subprocess.run([sys.executable, "-c", FLY, source, str(TESTS)], capture_output=True, text=True,
                           env=environment, check=True).stdout.split()
    assert flown == ["True", "1", "0", "1", "0"], flown


class _Compiles:
    """What compile_closed_loop compiles, recorded instead of compiled (the cache of this session is warm)."""

    def __init__(self, monkeypatch, own=None):
        self.calls = []
        monkeypatch.setattr(P, "is_cached", lambda kernel: False)
        monkeypatch.setattr(P, "can_cache", lambda kernel: True)
        monkeypatch.setattr(P, "_cores", lambda: 2)
        monkeypatch.setattr(P, "compile_blocks", own or (lambda names, snapshot=False: self.calls.append(names)))
        kernels = {name: type("Kernel", (), {"compile": lambda _, types, name=name: self.calls.append(name)})()
                   for name in ("start_run", "run_ticks")}
        monkeypatch.setattr(C, "start_run", kernels["start_run"])
        monkeypatch.setattr(C, "run_ticks_of", lambda optional=(): self.loops.append(optional) or kernels["run_ticks"])
        self.loops = []


def _helper(monkeypatch, code: str) -> None:
    monkeypatch.setattr(P, "helper_command", lambda names: [sys.executable, "-c", code])


def test_a_failing_helper_leaves_its_part_to_run_ticks_and_says_why(monkeypatch, caplog):
    """A helper that exits with status 3: compile_closed_loop still compiles its own part, start_run and
    run_ticks (which then compiles what the helper did not), answers that no helper took part and logs a warning
    with the status and the helper's last words. Planted bugs it catches: the helper's exit status not looked
    at (answers True); run_ticks compiled only when the helper succeeded (run_ticks missing)."""
    compiles = _Compiles(monkeypatch)
    _helper(monkeypatch, "import sys; print('numba could not write', file=sys.stderr); sys.exit(3)")
    with caplog.at_level(logging.WARNING, logger=P.__name__):
        assert P.compile_closed_loop(processes=2) is False
    own = tuple(block.name for block in C.loop_blocks(()) if block.name not in P.HELPER_BLOCKS)
    assert compiles.calls == [own, "start_run", "run_ticks"]
    assert "exit status 3" in caplog.text and "numba could not write" in caplog.text


def test_the_loop_compiled_is_the_one_of_the_optional_blocks_asked(monkeypatch):
    """compile_closed_loop(optional=("ranging",)) types the ranging block in this process's part, next to the
    blocks of every loop (and no other optional block), and compiles the loop of run_ticks_of(("ranging",)): what
    an LBL mission's first run flies. Planted bugs it catches: the optional blocks not passed on to
    run_ticks_of (the tour's loop compiled for an LBL mission, which then compiles its own in one process);
    this process's part taken from every block (USBL's kernels typed for an LBL mission)."""
    compiles = _Compiles(monkeypatch)
    _helper(monkeypatch, "")
    P.compile_closed_loop(processes=2, optional=("ranging",))
    assert compiles.loops == [("ranging",)]
    own = compiles.calls[0]
    assert "ranging" in own and not {"usbl", "usbl_fixes"} & set(own)
    assert set(own) | set(P.HELPER_BLOCKS) == {block.name for block in C.loop_blocks(("ranging",))}


def test_a_helper_that_cannot_start_is_left_out(monkeypatch, tmp_path):
    """A helper whose interpreter does not exist: no error, everything compiled here. Planted bug it catches:
    Popen's OSError not caught (the first run fails)."""
    compiles = _Compiles(monkeypatch)
    monkeypatch.setattr(P, "helper_command", lambda names: [str(tmp_path / "no-such-python")])
    assert P.compile_closed_loop(processes=2) is False
    assert compiles.calls[-2:] == ["start_run", "run_ticks"]


def test_a_hanging_helper_is_stopped_after_its_patience(monkeypatch, tmp_path):
    """A helper that never ends is waited for HELPER_PATIENCE times this process's own part (at least
    HELPER_WAIT_FLOOR, here 1 s), then killed: compile_closed_loop goes on within seconds, and the helper is gone.
    Planted bug it catches: waiting for the helper without a time limit (the call takes the helper's 30 s)."""
    compiles = _Compiles(monkeypatch)
    monkeypatch.setattr(P, "HELPER_WAIT_FLOOR", 1.0)
    pid_file = tmp_path / "pid"
    _helper(monkeypatch, f"import os, time; open({str(pid_file)!r}, 'w').write(str(os.getpid())); time.sleep(30)")
    started = time.monotonic()
    assert P.compile_closed_loop(processes=2) is False
    assert time.monotonic() - started < 15.0
    assert compiles.calls[-1] == "run_ticks"
    if pid_file.exists():
        with pytest.raises(ProcessLookupError):
            os.kill(int(pid_file.read_text()), 0)


def test_an_interrupted_compile_takes_its_helper_with_it(monkeypatch, tmp_path):
    """Ctrl-C in this process's part (KeyboardInterrupt) goes up to the caller, and the helper is killed and
    reaped, not left compiling on its own. Planted bug it catches: the helper stopped only on the normal path
    (it is still alive after the interrupt)."""
    pid_file = tmp_path / "pid"

    def interrupted(names, snapshot=False):
        deadline = time.monotonic() + 20.0
        while not pid_file.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        raise KeyboardInterrupt

    _Compiles(monkeypatch, own=interrupted)
    _helper(monkeypatch, f"import os, time; open({str(pid_file)!r}, 'w').write(str(os.getpid())); time.sleep(60)")
    with pytest.raises(KeyboardInterrupt):
        P.compile_closed_loop(processes=2)
    assert pid_file.exists()
    with pytest.raises(ProcessLookupError):
        os.kill(int(pid_file.read_text()), 0)


@pytest.mark.parametrize("setting", ["1", None])
def test_no_helper_with_one_process_or_a_warm_cache(monkeypatch, setting):
    """MARESIM_COMPILE_PROCESSES=1 compiles everything in this process without starting anything; and a warm
    cache (this session's) starts nothing and compiles nothing. Planted bugs it catches: the variable not read (a
    helper started); no check of the cache (a helper started on every first flight of a process)."""
    started = []
    monkeypatch.setattr(P, "helper_command", lambda names: started.append(names) or [sys.executable, "-c", ""])
    if setting is None:
        monkeypatch.delenv(P.PROCESSES_VARIABLE, raising=False)
        C.run_ticks.compile(P.loop_types())  # loaded from this session's cache
        C.start_run.compile(P.start_types())
        assert P.compile_closed_loop() is False and started == []
        return
    compiles = _Compiles(monkeypatch)
    monkeypatch.setenv(P.PROCESSES_VARIABLE, setting)
    assert P.compile_closed_loop() is False
    assert started == [] and compiles.calls[-2:] == ["start_run", "run_ticks"]


@pytest.mark.parametrize("value", ["two", "0", "-1", "1.5"])
def test_a_bad_number_of_processes_is_refused_by_name(monkeypatch, value):
    """MARESIM_COMPILE_PROCESSES that is not a whole number from 1: an InputError naming the variable and its
    value. Planted bug it catches: int() of the value (a ValueError without the variable's name, or 0 and -1
    taken as one process)."""
    monkeypatch.setenv(P.PROCESSES_VARIABLE, value)
    with pytest.raises(InputError, match=rf"MARESIM_COMPILE_PROCESSES='{value}'.*from 1"):
        P.requested_processes()
