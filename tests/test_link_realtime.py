"""maresim.link on the paced clocks (realtime, scaled): the ticks' deadlines, the commands' stamps from the wall
clock, the zero-order hold and each tick's command age and lateness, tested on a fake time source (no timed
assertion on a loaded machine), and one short flight on the machine's own clock with generous bounds."""

from __future__ import annotations

import time

import numpy as np
import pytest

from maresim.flight.simulation import Simulation
from maresim.link import Link
from test_simulation import external_mission

PERIOD = 0.01


class FakeTime:
    """A wall clock that moves only when slept on (each sleep ``oversleep`` s longer than asked) or set."""

    def __init__(self, oversleep: float = 0.0) -> None:
        self.wall, self.oversleep, self.sleeps = 1000.0, oversleep, []

    def now(self) -> float:
        return self.wall

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.wall += seconds + self.oversleep


def paced(clock="realtime", rate=1.0, max_time=2.0, **options):
    fake = FakeTime(options.pop("oversleep", 0.0))
    link = Link(Simulation(external_mission({"mode": "external"}, max_time=max_time)), clock=clock, rate=rate,
                time_source=fake, deadman=options.pop("deadman", 100.0), **options)
    return link, fake


@pytest.mark.parametrize("clock, rate", [("realtime", 1.0), ("scaled", 4.0), ("scaled", 0.5)])
def test_ticks_fly_at_their_deadlines_on_the_wall_clock_times_the_rate(clock, rate):
    """100 ticks of a paced link take 99 control periods / rate of wall time (the first flies at start), one sleep
    of period / rate before each of the others; a sleep that overshoots by 30 % of a period makes each later tick that
    late and does not move the deadlines (the 100th still flies 99.3 periods / rate after the first).

    Planted bugs it caught: the rate left out of the deadlines (scaled flies in real time); each deadline counted
    from the end of the tick before (the overshoots add up); the lateness read before the sleep."""
    link, fake = paced(clock, rate)
    start = fake.wall
    for _ in range(100):
        link.tick()
    assert fake.wall - start == pytest.approx(99 * PERIOD / rate, abs=1e-9)
    assert np.allclose(fake.sleeps, PERIOD / rate, rtol=0, atol=1e-9) and len(fake.sleeps) == 99
    assert np.all(link.log["lateness"] == 0.0) and link.simulation.t == pytest.approx(100 * PERIOD)
    over = 0.3 * PERIOD / rate
    late, fake = paced(clock, rate, oversleep=over)
    start = fake.wall
    for _ in range(100):
        late.tick()
    assert fake.wall - start == pytest.approx(99 * PERIOD / rate + over, abs=1e-9)
    assert late.log["lateness"][0] == 0.0 and np.allclose(late.log["lateness"][1:], over, rtol=0, atol=1e-9)


@pytest.mark.parametrize("clock, rate", [("realtime", 1.0), ("scaled", 2.0)])
def test_a_command_applies_at_the_next_tick_and_is_held_with_its_age_logged(clock, rate):
    """A command arriving at mission time 0.155 s (wall 0.155 / rate s after start, between the ticks of 0.15 and
    0.16 s) flies from the tick of 0.16 s on and is held: u_ref is 0.3 from there, and the link logs its age,
    t - 0.155 s, at every later tick; a second one at 0.505 s replaces it.

    Planted bugs it caught: commands stamped with the next tick's time instead of the wall clock's (age 0.16 -
    0.16 = 0); the rate left out of the stamp (a scaled link's command would seem to arrive at 0.0775 s)."""
    link, fake = paced(clock, rate)
    link.start()
    origin = fake.wall
    arrivals = {16: (0.155, 0.3), 51: (0.505, 0.45)}  # the tick after which each arrives: (mission time, u)
    for tick in range(80):
        if tick in arrivals:
            at, u = arrivals[tick]
            fake.wall = origin + at / rate
            assert link.command(u=u)
        link.tick()
    log, age = link.result().log, link.log["command_age"]
    t = link.log["t"]
    assert np.all(log["u_ref"][:16] == 0.0) and np.all(log["u_ref"][16:51] == 0.3) and np.all(log["u_ref"][51:80] == 0.45)
    assert np.all(np.isnan(age[:16]))
    assert np.allclose(age[16:51], t[16:51] - 0.155, rtol=0, atol=1e-9)
    assert np.allclose(age[51:], t[51:] - 0.505, rtol=0, atol=1e-9)


def test_a_codec_waits_on_seconds_to_next_tick():
    """seconds_to_next_tick is the wall time to the next deadline (0 when late, and always in lockstep): what a
    codec's select() waits. Planted bug it caught: the deadline of the tick just flown (always 0)."""
    link, fake = paced("scaled", 2.0)
    assert link.seconds_to_next_tick() == 0.0  # starts the clock: the first tick is due at once
    link.tick()
    assert link.seconds_to_next_tick() == pytest.approx(PERIOD / 2.0, abs=1e-12)
    fake.wall += 0.02
    assert link.seconds_to_next_tick() == 0.0
    assert Link(Simulation(external_mission({"mode": "external"}, max_time=1.0))).seconds_to_next_tick() == 0.0


def test_run_flies_to_a_mission_time_and_stop_ends_it():
    """run(until=0.5) flies the ticks before 0.5 s; stop() from the loop's thread makes run() return after the
    tick under way. Planted bug it caught: until compared with the time of the tick just flown (one tick more)."""
    link, _ = paced(max_time=5.0)
    link.run(until=0.5)
    assert len(link.log) == 50 and link.simulation.t == pytest.approx(0.5)
    calls = []
    original = link._fly

    def fly_then_stop(lateness):
        original(lateness)
        calls.append(1)
        if len(calls) == 3:
            link.stop()

    link._fly = fly_then_stop
    link.run()
    assert len(link.log) == 53 and not link.done


def test_a_real_time_flight_keeps_to_the_wall_clock():
    """The one test on the machine's clock: 0.3 s of mission in real time take at least 0.29 s of wall time (the
    first tick flies at start) and, on a loaded machine, well under 3 s; every tick's lateness is logged (>= 0).
    Planted bug it caught: the default time source never sleeping (the flight takes a few ms)."""
    link = Link(Simulation(external_mission({"mode": "external"}, max_time=0.3)), clock="realtime", deadman=10.0)
    start = time.monotonic()
    link.run()
    elapsed = time.monotonic() - start
    assert 0.29 <= elapsed < 3.0
    lateness = link.log["lateness"]
    assert len(lateness) == 31 and np.all(lateness >= 0.0)
