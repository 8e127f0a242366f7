"""The deadman of a link (no command for ``deadman`` s on an external leg: the mission's safe action, the
supervisor's abort with verdict "deadman"), and the hook under it, Simulation.abort."""

from __future__ import annotations

import numpy as np
import pytest

from maresim.errors import InputError
from maresim.flight.simulation import Simulation
from maresim.link import Link
from test_link_realtime import FakeTime
from test_simulation import external_mission

PERIOD = 0.01


def test_simulation_abort_starts_the_safe_action_at_the_next_tick():
    """abort("deadman") after 150 ticks: the row of t = 1.5 s is the first with the verdict "deadman", the leg
    ends there unmet, the references are no more the leg's (NaN: the safe action flies), the vehicle floats up
    (safety.action "float"; it is positively buoyant) and the run ends "aborted" with the reason in its message;
    a second abort, and one after the end, change nothing.

    Planted bug it caught: request_abort writing a time into ABORT_TIME rather than NaN (the supervisor's tick then
    never raises ABORTED_NOW: the leg is not ended at the abort)."""
    simulation = Simulation(external_mission({"mode": "external"}, max_time=60.0))
    simulation.set_references(u=0.5)
    simulation.step(150)
    assert simulation.abort("deadman") is True
    assert simulation.abort("deadman") is False  # one under way
    simulation.run()
    result = simulation.result()
    log = result.log
    supervisor = log.labels("supervisor")
    first = int(np.argmax(supervisor != "normal"))
    assert first == 150 and log.t[first] == pytest.approx(1.5) and set(supervisor[first:]) == {"deadman"}
    assert result.status == "aborted" and "deadman" in result.message
    assert result.legs[0].end_time == pytest.approx(1.5) and not result.legs[0].end_condition_met
    assert np.all(log["u_ref"][:150] == 0.5) and np.all(np.isnan(log["u_ref"][150:]))
    assert log["z"][-1] < 0.5  # floated up from 5 m
    assert simulation.abort("deadman") is False
    with pytest.raises(InputError, match="reason = 'operator'"):
        Simulation(external_mission({"mode": "external"}, max_time=1.0)).abort("operator")


def silent_after(link, fake, last_command_tick: int, ticks: int) -> None:
    """The client commands u = 0.5 before each tick up to ``last_command_tick``, then goes silent."""
    for tick in range(ticks):
        if link.done:
            break
        if tick <= last_command_tick:
            assert link.command(u=0.5)
        link.tick()


@pytest.mark.parametrize("latency", [0.0, 0.5])
def test_the_deadman_trips_one_deadman_after_the_last_command_reached_the_plant(latency):
    """Commands every tick to t = 1.99 s, then silence; deadman 1 s on a realtime link (fake clock): the first row
    with the verdict "deadman" (and the link's deadman mark) is a second after the last command reached the plant
    (at 1.99 s, or 2.48 s with latency 0.5 s: stamped 1.98 s), and the run ends "aborted"; with latency 0.5 s, commands that
    keep arriving every tick never trip it before.

    Planted bugs it caught: silence counted from the command's stamp rather than its arrival at the plant (trips
    at 2.98 s with latency 0.5 s); `>` for `>=` with a period's margin (a tick late)."""
    loaded = external_mission({"mode": "external"}, max_time=10.0)
    fake = FakeTime()
    link = Link(Simulation(loaded), clock="realtime", deadman=1.0, latency=latency, time_source=fake)
    silent_after(link, fake, 199, 2000)
    result = link.result()
    supervisor = result.log.labels("supervisor")
    first = int(np.argmax(supervisor != "normal"))
    # the command given before the tick of 1.99 s arrives while the wall clock stands at the tick of 1.98 s: it
    # reaches the plant at the first tick at or after 1.98 s + latency
    expected = max(1.99, 1.98 + latency) + 1.0
    assert supervisor[first] == "deadman" and result.log.t[first] == pytest.approx(expected, abs=1e-9)
    marks = np.flatnonzero(link.log["deadman"])
    assert len(marks) == 1 and link.log["t"][marks[0]] == pytest.approx(expected, abs=1e-9)
    assert result.status == "aborted"
    events = [event for event in link.log.events if event.kind == "deadman"]
    assert len(events) == 1 and events[0].t == pytest.approx(expected) and "float" in events[0].message


def test_the_deadman_watches_only_the_legs_a_client_commands():
    """An external leg to t = 3 s, then a heading leg maresim flies itself for 4 s; the client stops at 2.5 s:
    nothing trips (3.49 s would be a second of silence, but the leg takes no commands), the mission completes.

    Planted bug it caught: the deadman watching every leg (trips at 3.49 s in the heading leg)."""
    data_legs = [{"name": "client", "vertical": {"mode": "depth", "depth": 5.0}, "horizontal": {"mode": "external"},
                  "until": {"time": 3.0}},
                 {"name": "own", "vertical": {"mode": "depth", "depth": 5.0},
                  "horizontal": {"mode": "heading", "heading_deg": 0.0, "u": 0.5}, "until": {"time": 4.0}}]
    from maresim.mission.loading import mission_from_dict

    loaded = mission_from_dict({"name": "handover", "seed": 1, "max_time": 20.0,
                                "start": {"position": [0.0, 0.0, 5.0], "attitude_deg": [0.0, 0.0, 0.0]},
                                "legs": data_legs}, source="handover", base_dir=None)
    fake = FakeTime()
    link = Link(Simulation(loaded), clock="realtime", time_source=fake)  # the default deadman, 1 s
    silent_after(link, fake, 249, 5000)
    result = link.result()
    assert result.status == "completed" and set(result.log.labels("supervisor")) == {"normal"}
    assert not np.any(link.log["deadman"])


def test_the_deadman_is_armed_by_the_first_command():
    """A client that never sends a command trips nothing (the deadman counts from the first command that reaches
    the plant, so a client still starting up is not aborted). Planted bug it caught: silence counted from the
    link's start (NaN compared as 0: trips at 1 s)."""
    fake = FakeTime()
    link = Link(Simulation(external_mission({"mode": "external"}, max_time=3.0)), clock="realtime", time_source=fake)
    link.run()
    assert link.result().status == "time_limit" and not np.any(link.log["deadman"])
