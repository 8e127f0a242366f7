"""One Simulation stepped from two threads: refused with SimulationInUseError, never interleaved.

The compiled loop releases the GIL, so two threads inside ``step`` at once both advanced the one run vector: a
20 s mission silently ended at 11.75 s (time_limit). Now a call that finds another thread inside is refused.
"""

from __future__ import annotations

import threading
import time

import pytest

import maresim
from maresim.envs.mares_env import open_water
from maresim.errors import MaresimError
from maresim.flight.simulation import SimulationInUseError

#: How long a test waits for a thread before calling it stuck (s): a hang guard, not a speed limit.
PATIENCE = 120.0


@pytest.fixture(scope="module")
def mission():
    return open_water("references", max_time=20.0)


def test_a_call_while_another_thread_steps_is_refused_naming_the_simulation(mission, monkeypatch):
    """Thread A is held inside the compiled call; thread B's step, run, chunks and result are refused with a
    message naming the Simulation's mission and saying why. Planted: step without the lock (B entered the
    compiled call: no error)."""
    simulation = maresim.Simulation(mission)
    inside, release = threading.Event(), threading.Event()
    compiled = simulation._run_ticks

    def held(*args):
        if inside.is_set():
            raise AssertionError("a second thread entered the compiled call")
        inside.set()
        assert release.wait(PATIENCE)
        return compiled(*args)

    simulation._run_ticks = held
    first = threading.Thread(target=simulation.step, daemon=True)
    first.start()
    try:
        assert inside.wait(PATIENCE)
        for call in (simulation.step, simulation.run, lambda: next(simulation.chunks()), simulation.result):
            with pytest.raises(SimulationInUseError) as caught:
                call()
            message = str(caught.value)
            assert "'open-water'" in message and "in use from another thread" in message
    finally:
        release.set()
        first.join(PATIENCE)
    assert not first.is_alive()
    simulation._run_ticks = compiled
    simulation.step()  # free again once the other thread is out
    assert simulation.t == pytest.approx(2 * simulation.control_period)


def test_two_threads_stepping_one_simulation_fly_the_whole_mission_as_one_thread_does(mission):
    """Both threads step until the run ends, each skipping the steps refused to it: the flight is the one
    of a single thread, to max_time (20 s, from the mission), bit for bit, and steps were refused (each call
    lingers 1 ms inside step, after its compiled call, so that the other thread finds it there). Planted: no
    guard in step (no step refused; on a loaded machine, the run also ended early, at 14.83 s)."""
    alone = maresim.fly(mission)
    simulation = maresim.Simulation(mission)
    refused = [0, 0]
    compiled = simulation._run_ticks

    def lingering(*args):
        compiled(*args)
        time.sleep(0.001)

    simulation._run_ticks = lingering

    def fly(index: int) -> None:
        while not simulation.done:
            try:
                simulation.step(25)  # 25 ticks a call: long enough inside the compiled loop to overlap
            except SimulationInUseError:
                refused[index] += 1
            except MaresimError:  # ended by the other thread between done and step
                break

    threads = [threading.Thread(target=fly, args=(i,), daemon=True) for i in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(PATIENCE)
    assert not any(thread.is_alive() for thread in threads)
    result = simulation.result()
    assert result.status == "time_limit"
    assert result.log["t"].iloc[-1] == pytest.approx(mission["max_time"])
    assert result.log.equals(alone.log)
    assert sum(refused) > 0
