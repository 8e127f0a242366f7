"""maresim.link on the lockstep clock: the plant advances when the client says (Link.advance), and a lock-stepped
flight logs what the same commands given to a Simulation in process log, bit for bit; a deliberate latency and
jitter delay each command by whole ticks, deterministically from the mission's seed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from maresim.flight.simulation import Simulation
from maresim.link import Link
from maresim.link.delay import JITTER_STREAM
from test_simulation import external_mission

PERIOD = 0.01  # the mission's control period (s), from the gains file


def reference_mission(**sections):
    """Horizontal references from the client (u, r), depth held by maresim, on acoustic fixes (seeded noise)."""
    return external_mission({"mode": "external"}, max_time=6.0, positioning={"rate_hz": 0.5, "sigma": 1.5}, **sections)


def thrust_mission():
    return external_mission({"mode": "external", "control": "thrust"}, {"mode": "external", "control": "thrust"},
                            max_time=4.0)


def commands_of(tick: int) -> dict | None:
    """The client's command at ``tick``: none on every third tick, u alone on every fifth, else u and r."""
    if tick % 3 == 2:
        return None
    u = 0.4 + 0.3 * math.sin(0.01 * tick)
    return {"u": u} if tick % 5 == 0 else {"u": u, "r": 0.2 * math.cos(0.013 * tick)}


def in_process(loaded, command_at, thrust: bool = False):
    """The flight with command_at(tick) given to the Simulation itself before each step."""
    simulation = Simulation(loaded)
    tick = 0
    while not simulation.done:
        command = command_at(tick)
        if command is not None:
            simulation.set_thrust(command["thrust"]) if thrust else simulation.set_references(**command)
        simulation.step()
        tick += 1
    return simulation.result()


def lock_stepped(loaded, command_at, **options):
    link = Link(Simulation(loaded), clock="lockstep", **options)
    tick = 0
    while not link.done:
        command = command_at(tick)
        if command is not None:
            assert link.command(**command)
        link.advance()
        tick += 1
    return link


def test_a_lock_stepped_flight_logs_the_in_process_flight_bit_for_bit():
    """Commands (u and r, u alone, none) given through the link and advanced tick by tick log exactly what the same
    commands given to Simulation.set_references before each step log, on acoustic fixes.

    Planted bugs it caught: a command applied one tick late (take_due(t - period)); the references a command
    leaves out written as 0 instead of held (set_references(u=u, r=r or 0.0, ...))."""
    loaded = reference_mission()
    direct = in_process(loaded, commands_of)
    link = lock_stepped(loaded, commands_of)
    flown = link.result()
    assert flown.status == direct.status == "time_limit"
    assert flown.log.columns == direct.log.columns
    assert np.array_equal(flown.log.data, direct.log.data, equal_nan=True)
    assert link.counters.applied == sum(commands_of(k) is not None for k in range(len(link.log)))


def test_a_lock_stepped_thrust_flight_logs_the_in_process_flight_bit_for_bit():
    """The same with four thrusts a tick (control = "thrust" on both parts). Planted bug it caught: the thrusts
    applied in another order (port and starboard swapped in _fly)."""
    def thrusts(tick):
        return {"thrust": [2.0 + math.sin(0.02 * tick), 3.0, 8.0 * math.cos(0.01 * tick), -1.5]}

    loaded = thrust_mission()
    direct = in_process(loaded, thrusts, thrust=True)
    flown = lock_stepped(loaded, thrusts).result()
    assert np.array_equal(flown.log.data, direct.log.data, equal_nan=True)


def test_latency_delays_each_command_by_whole_ticks():
    """latency = 0.05 s in lockstep: the log is that of the in-process flight given each command 5 ticks later, and
    the link logs the age of the command flown, 0.05 s at each tick one arrives.

    Planted bug it caught: the latency left out of a command's due time (the log is then the undelayed one)."""
    loaded = reference_mission()
    link = lock_stepped(loaded, commands_of, latency=0.05)
    direct = in_process(loaded, lambda tick: commands_of(tick - 5) if tick >= 5 else None)
    assert np.array_equal(link.result().log.data, direct.log.data, equal_nan=True)
    age, applied = link.log["command_age"], link.log["applied"]
    assert np.allclose(age[applied > 0], 0.05, atol=1e-9)
    assert np.all(np.isnan(age[:5]))  # nothing has arrived yet


def test_jitter_is_drawn_from_the_mission_seed_and_commands_never_overtake():
    """jitter = 0.1 s on latency 0.02 s, a distinct u each tick: each command reaches the plant at the first tick
    at or after stamp + 0.02 + 0.1 * U (U the JITTER_STREAM's uniform draws under the mission's seed) or after the
    command before it, whichever is later; the same seed flies the same log, another seed another.

    Planted bugs it caught: jitter drawn from an unseeded generator (two flights differ); commands allowed to
    overtake (the queue kept in order of due time rather than of arrival: u_ref goes back in time)."""
    def rising(tick):
        return {"u": 0.001 * tick} if tick < 400 else None

    loaded = reference_mission()
    link = lock_stepped(loaded, rising, latency=0.02, jitter=0.1)
    log = link.result().log
    draws = np.random.default_rng(np.random.SeedSequence(loaded.mission.seed, spawn_key=(JITTER_STREAM,))).random(400)
    due = np.maximum.accumulate(np.arange(400) * PERIOD + 0.02 + 0.1 * draws)
    ticks = np.arange(len(log.data) - 1)
    # the command in effect at each tick: the newest one due by its time
    expected = np.array([0.001 * (np.searchsorted(due, k * PERIOD + 1e-9, side="right") - 1) for k in ticks])
    flown = log["u_ref"][:-1]
    has_one = expected >= 0.0
    assert np.allclose(flown[has_one], expected[has_one], rtol=0, atol=1e-12)
    assert np.all(flown[~has_one] == 0.0)
    assert np.all(np.diff(flown) >= 0.0)
    again = lock_stepped(loaded, rising, latency=0.02, jitter=0.1).result().log
    assert np.array_equal(again.data, log.data, equal_nan=True)
    other = lock_stepped(reference_mission(seed=2), rising, latency=0.02, jitter=0.1).result().log
    assert not np.array_equal(other["u_ref"], log["u_ref"])


def test_advance_flies_the_ticks_asked_and_a_lockstep_link_has_no_deadman_by_default():
    """advance(250) flies 250 control periods with the command held; no command for 2.5 s trips nothing in
    lockstep (its plant waits for the client). Planted bug: the paced default deadman (1 s) in lockstep (the run
    aborts at t = 1.01 s)."""
    link = Link(Simulation(reference_mission()))
    link.command(u=0.5)
    link.advance(250)
    assert link.simulation.t == pytest.approx(2.5)
    link.advance(1000)  # fewer: the run ends at max_time
    result = link.result()
    assert result.status == "time_limit" and set(result.log.labels("supervisor")) == {"normal"}
    assert np.all(result.log["u_ref"][:-1] == 0.5)


@pytest.mark.parametrize("options, needle", [
    ({"clock": "fast"}, "clock = 'fast'"), ({"clock": "realtime", "rate": 2.0}, "only the scaled clock"),
    ({"clock": "scaled", "rate": 0.0}, "rate = 0.0"), ({"latency": -0.1}, "latency = -0.1"),
    ({"jitter": math.nan}, "jitter = nan"), ({"deadman": 0.0}, "deadman = 0.0"), ({"queue": 0}, "queue = 0"),
])
def test_bad_options_are_refused_by_name(options, needle):
    from maresim.errors import InputError

    with pytest.raises(InputError, match=needle.replace("(", "\\(").replace(".", "\\.")):
        Link(Simulation(reference_mission()), **options)


def test_a_mission_without_external_legs_and_an_ended_run_are_refused():
    from maresim.errors import InputError, MaresimError

    with pytest.raises(InputError, match="no leg has an external part"):
        Link(Simulation(external_mission({"mode": "heading", "heading_deg": 0.0, "u": 0.5}, max_time=0.1)))
    link = Link(Simulation(external_mission({"mode": "external"}, max_time=0.05)))
    link.advance(100)
    assert link.done and not link.command(u=0.1) and link.counters.after_end == 1
    with pytest.raises(MaresimError, match="has ended"):
        link.advance()
    with pytest.raises(MaresimError, match="trigger of a lock-stepped link"):
        Link(Simulation(reference_mission()), clock="realtime").advance()


def test_the_example_of_docs_sil_md_runs():
    """docs/sil.md's python blocks fly as written: the client's heading law holds its heading, one command a tick, all
    applied (planted bug it caught: the docs calling link.step(), which the link does not have); the vehicle mode's
    commander flies its plan to the station (within its 3 m radius, 5 m with the drift of the hold after it)."""
    from pathlib import Path
    import re

    text = (Path(__file__).resolve().parents[1] / "docs" / "sil.md").read_text()
    namespace: dict = {}
    for block in re.findall(r"```python\n(.*?)```", text, re.S):
        exec(compile(block, "docs/sil.md", "exec"), namespace)
    link, result = namespace["link"], namespace["result"]
    assert result.status == "time_limit" and link.counters.applied == link.counters.received == len(link.log)
    assert abs(np.asarray(result.log["psi"])[-1]) < 0.01
    vehicle = namespace["vehicle"]  # section 3's VehicleCommander: its plan flown to its end
    assert vehicle.plan.outcome == "success" and math.hypot(vehicle.simulation.state.x - 40.0,
                                                            vehicle.simulation.state.y + 15.0) < 5.0
