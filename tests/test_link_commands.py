"""What a link does with what a client sends: commands beyond the vehicle's bounds, not finite or malformed are
refused whole and counted (never a crash, never a value reaching the plant); a burst beyond the queue's capacity
drops the oldest, counted; the bounds are the vehicle file's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from maresim.flight.simulation import Simulation
from maresim.link import Link
from maresim.link.commands import MALFORMED, NOT_FINITE, OUT_OF_RANGE
from test_simulation import external_mission


def thrust_mission(max_time=0.5):
    return external_mission({"mode": "external", "control": "thrust"}, {"mode": "external", "control": "thrust"},
                            max_time=max_time)


def test_bad_commands_are_refused_counted_and_never_reach_the_plant():
    """Each bad command (NaN, inf, a thrust past its thruster's max_force from the vehicle file, a speed past the
    vehicle's top speed, a turn rate past 1 rad/s, a string, a bool, an int past a float's range, three thrusts,
    a command of nothing) is refused with its reason, and the flight logs what it logs with the good commands
    alone; a thrust of exactly max_force is taken.

    Planted bugs it caught: the thrust bound left out (f_port_cmd 99 N); a NaN thrust let through (a crash in
    set_thrust, or NaN commands in the log)."""
    loaded = thrust_mission()
    limits = [thruster.max_force for thruster in loaded.vehicle.thrusters_in_order()]
    speed = loaded.vehicle.limits.top_speed
    bad = [({"thrust": [math.nan, 0.0, 0.0, 0.0]}, NOT_FINITE), ({"thrust": [0.0, math.inf, 0.0, 0.0]}, NOT_FINITE),
           ({"thrust": [limits[0] + 0.01, 0.0, 0.0, 0.0]}, OUT_OF_RANGE),
           ({"thrust": [0.0, 0.0, 0.0, -limits[3] - 0.01]}, OUT_OF_RANGE), ({"thrust": [99.0, 0, 0, 0]}, OUT_OF_RANGE),
           ({"u": speed * 1.01}, OUT_OF_RANGE), ({"r": -1.01}, OUT_OF_RANGE), ({"q": math.nan}, NOT_FINITE),
           ({"u": "0.5"}, MALFORMED), ({"w": True}, MALFORMED), ({"u": 10 ** 400}, NOT_FINITE),
           ({"thrust": [1.0, 2.0, 3.0]}, MALFORMED), ({"thrust": "abcd"}, MALFORMED), ({"thrust": 5.0}, MALFORMED),
           ({}, MALFORMED)]
    good = [limits[0], -limits[1], 1.5, 2.5]
    link = Link(Simulation(loaded))
    direct = Simulation(loaded)
    for tick in range(len(bad)):
        command, reason = bad[tick]
        before = dict(link.counters.refused)
        assert link.command(**command) is False
        assert link.counters.refused[reason] == before[reason] + 1, command
        if tick == 5:
            assert link.command(thrust=good)
            direct.set_thrust(good)
        link.advance()
        direct.step()
    link.advance(100)
    direct.run()
    assert np.array_equal(link.result().log.data, direct.result().log.data, equal_nan=True)
    assert link.counters.garbage == len(bad) and link.counters.accepted == link.counters.applied == 1
    assert [event.kind for event in link.log.events] == [reason for _, reason in bad]
    assert "max_force" in link.log.events[2].message and f"{limits[0]:g}" in link.log.events[2].message


def test_a_burst_beyond_the_queue_drops_the_oldest_and_the_newest_flies():
    """10,000 commands between two ticks into a queue of 1,024: 8,976 dropped (counted), 1,024 reach the plant at
    the next tick and the newest is the one held. Planted bug it caught: the newest dropped instead (u_ref is then
    the 1,024th command's)."""
    link = Link(Simulation(external_mission({"mode": "external"}, max_time=0.1)), queue=1024)
    link.advance()
    values = np.linspace(0.1, 0.9, 10_000)
    assert all(link.command(u=float(u)) for u in values)
    link.advance()
    counters = link.counters
    assert (counters.received, counters.accepted, counters.dropped, counters.applied) == (10_000, 10_000, 8_976, 1_024)
    assert link.log["applied"][1] == 1024
    link.advance(100)
    assert np.all(link.result().log["u_ref"][1:-1] == values[-1])
    assert sum(event.kind == "dropped" for event in link.log.events) == 1000  # the last MAX_EVENTS kept


@pytest.mark.parametrize("value", [np.float32(0.25), np.int64(0), 0, np.float64(0.25)])
def test_numpy_and_int_values_are_taken_as_numbers(value):
    """A codec may hand numpy scalars or ints: each is a number (planted bug it caught: numpy ints refused)."""
    link = Link(Simulation(external_mission({"mode": "external"}, max_time=0.1)))
    assert link.command(u=value) and link.counters.garbage == 0
