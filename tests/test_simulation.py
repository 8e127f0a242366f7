"""Simulation: a mission flown a control period at a time, and legs whose references come from the caller."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from maresim.errors import InputError, MaresimError
from maresim.mission.loading import load_mission, mission_from_dict
from maresim.missions import DEFAULT_MISSION, PAPER_MISSIONS
from maresim.flight.mission_run import fly
from maresim.flight.simulation import Simulation


def external_mission(horizontal: dict, vertical: dict | None = None, max_time: float = 60.0, **sections):
    data = {"name": "external", "seed": 1, "max_time": max_time,
            "start": {"position": [0.0, 0.0, 5.0], "attitude_deg": [0.0, 0.0, 0.0]},
            "legs": [{"name": "mine", "vertical": vertical or {"mode": "depth", "depth": 5.0},
                      "horizontal": horizontal}], **sections}
    return mission_from_dict(data, source="external", base_dir=None)


@pytest.mark.parametrize("chunk", [1, 7, 1000])
def test_stepping_gives_the_log_of_fly_bit_for_bit(chunk):
    """The tour on acoustic fixes stepped 1, 7 or 1000 ticks at a time logs exactly what fly() logs.

    Catches state that is not carried from one call to the next (a filter, a counter, the leg memory,
    the estimator's model), which would change the log after the first chunk.
    """
    loaded = load_mission(DEFAULT_MISSION)
    whole = fly(loaded)
    simulation = Simulation(loaded)
    while not simulation.done:
        simulation.step(chunk)
    stepped = simulation.result()
    assert stepped.status == whole.status == "completed"
    assert np.array_equal(stepped.log.data, whole.log.data, equal_nan=True)
    assert [(leg.start_time, leg.end_time) for leg in stepped.legs] == [(leg.start_time, leg.end_time)
                                                                        for leg in whole.legs]


def test_the_state_is_the_true_state_and_the_estimate_of_the_next_tick():
    """sim.state after a step is the state the log's next row starts from (t, x ... r, x_est, y_est).

    Catches a state read before the plant advanced, or the estimate and the truth swapped.
    """
    loaded = load_mission(PAPER_MISSIONS / "line.toml", overrides={"seed": 2})
    data = tomllib.loads((PAPER_MISSIONS / "line.toml").read_text())
    data["positioning"] = {"rate_hz": 0.5, "sigma": 1.5}
    simulation = Simulation(mission_from_dict(data, source="line", base_dir=PAPER_MISSIONS))
    simulation.step(1234)
    state = simulation.state
    simulation.step(1)
    log = simulation.result().log
    row = log.data[1234]
    assert state.t == pytest.approx(row[log.columns.index("t")], abs=1e-12)
    for name in ("x", "y", "z", "psi", "u", "r"):
        assert getattr(state, name) == row[log.columns.index(name)]
    assert state.x_est == row[log.columns.index("x_est")] and state.sigma_y == row[log.columns.index("sigma_y")]
    assert abs(state.x_est - state.x) > 1e-6  # an estimate, not the truth
    assert loaded.mission.positioning is None
    with pytest.raises(AttributeError, match="no \\[positioning\\]"):
        Simulation(loaded).state.x_est


def test_external_references_are_tracked_by_the_velocity_controllers():
    """A leg with horizontal mode "external": the caller's heading-hold law (u = 0.6, r = -0.5 psi_error)
    turns the vehicle to east and holds 0.6 m/s; the log carries the references as set.

    Catches references that do not reach the controllers (u would stay 0), or reach them with the wrong
    sign (the heading would run away from 90 deg).
    """
    simulation = Simulation(external_mission({"mode": "external"}))
    target = math.radians(90.0)
    while not simulation.done:
        state = simulation.state
        error = math.atan2(math.sin(state.psi - target), math.cos(state.psi - target))
        simulation.set_references(u=0.6, r=-0.5 * error)
        simulation.step()
    result = simulation.result()
    log = result.log
    assert result.status == "time_limit"
    assert np.degrees(log["psi"][-1]) == pytest.approx(90.0, abs=1.0)  # measured 0.0x deg off
    assert log["u"][-1] == pytest.approx(0.6, abs=0.01)
    assert np.all(log["u_ref"][:-1] == 0.6)
    assert log["y"][-1] > 20.0 and abs(log["z"][-1] - 5.0) < 0.1  # went east, at its depth


def test_external_thrust_reaches_the_thrusters():
    """control = "thrust" on both parts: the caller's four thrusts are the commands, and thrust on the
    vertical pair (8 and 6 N) drive the vehicle down; none at all lets it float up (it is positively buoyant).

    Catches thrusts that are dropped, swapped between the pairs or within one, or applied with the wrong sign.
    """
    loaded = external_mission({"mode": "external", "control": "thrust"}, {"mode": "external", "control": "thrust"},
                              max_time=20.0)
    down = Simulation(loaded)
    down.set_thrust([2.0, 3.0, 8.0, 6.0])
    down.run()
    log = down.result().log
    commanded = np.column_stack([log[f"f_{name}_cmd"][:-1] for name in ("port", "starboard", "fore", "aft")])
    assert np.all(commanded == [2.0, 3.0, 8.0, 6.0])
    assert log["z"][-1] > 5.5  # deeper
    assert np.mean(log["r"][log.t < 5.0]) < 0.0  # the weaker port thruster turns it to port, as in open loop
    still = Simulation(loaded)
    still.run()
    assert still.result().log["z"][-1] < 5.0


@pytest.mark.parametrize("given", [[2.0, 3.0, 8.0, 6.0], (2, 3, 8, 6), np.array([2.0, 3.0, 8.0, 6.0]),
                                   np.array([2.0, 3.0, 8.0, 6.0], dtype=np.float32), [np.float64(2.0), 3.0, 8.0, 6.0]])
def test_set_thrust_takes_any_four_numbers_alike(given):
    """Lists, tuples, ints and arrays of any float type give the same commands (the fast path for four floats
    and numpy's path agree). Planted bug it catches: the fast path writing the thrusts in another order."""
    loaded = external_mission({"mode": "external", "control": "thrust"}, {"mode": "external", "control": "thrust"},
                              max_time=0.05)
    simulation = Simulation(loaded)
    simulation.set_thrust(given)
    simulation.run()
    log = simulation.result().log
    commanded = np.column_stack([log[f"f_{name}_cmd"][:-1] for name in ("port", "starboard", "fore", "aft")])
    assert np.all(commanded == [2.0, 3.0, 8.0, 6.0])


@pytest.mark.parametrize("bad", [[1.0, float("nan"), 0.0, 0.0], [1.0, 2.0, 3.0, float("inf")], "abcd",
                                 np.zeros((2, 2)), None, [1.0, 2.0, 3.0, 4.0, 5.0]])
def test_bad_thrusts_are_refused_and_change_nothing(bad):
    """A refused set_thrust leaves the thrusts set before it as they were (no partial write)."""
    simulation = Simulation(external_mission({"mode": "external", "control": "thrust"},
                                             {"mode": "external", "control": "thrust"}, max_time=0.05))
    simulation.set_thrust([2.0, 3.0, 8.0, 6.0])
    with pytest.raises(InputError, match="must be 4 finite numbers"):
        simulation.set_thrust(bad)
    simulation.run()
    log = simulation.result().log
    assert log["f_port_cmd"][0] == 2.0 and log["f_aft_cmd"][0] == 6.0


def test_bad_references_and_steps_after_the_end_are_refused():
    simulation = Simulation(external_mission({"mode": "external"}, max_time=0.05))
    with pytest.raises(InputError, match="u = nan: must be a finite number"):
        simulation.set_references(u=float("nan"))
    with pytest.raises(InputError, match="must be 4 finite numbers"):
        simulation.set_thrust([1.0, 2.0])
    simulation.run()
    assert simulation.done
    with pytest.raises(MaresimError, match="has ended"):
        simulation.step()


def test_a_result_before_the_end_is_the_run_so_far():
    simulation = Simulation(load_mission(PAPER_MISSIONS / "vertical.toml"))
    simulation.step(500)
    partial = simulation.result()
    assert partial.status == "running" and len(partial.log) == 500
    assert partial.log.t[-1] == pytest.approx(4.99)


def test_every_leg_flown_has_its_start_and_end_times_from_the_mission():
    """The legs' times against the mission file: a leg ended by its ``until.time`` ends that long after it
    starts, and the leg max_time cuts short ends at max_time (not NaN). Planted bug it catches (it happened):
    the store of the last leg's end at max_time dropped by the compiler (a borrowed view never read again)."""
    import maresim

    data = {"name": "times", "seed": 1, "max_time": 20.0,
            "start": {"position": [0.0, 0.0, 2.0], "attitude_deg": [0.0, 0.0, 0.0]},
            "legs": [{"name": "first", "horizontal": {"mode": "velocity", "u": 0.5}, "until": {"time": 5.0}},
                     {"name": "cut short", "horizontal": {"mode": "line", "start": [0.0, 0.0], "end": [300.0, 0.0],
                                                          "u": 0.5}}]}
    for result in (maresim.fly(data), maresim.Simulation(data).run().result()):
        assert result.status == "time_limit"
        (first, cut) = result.legs
        assert (first.start_time, first.end_time, first.end_condition_met) == (0.0, 5.0, True)
        assert (cut.start_time, cut.end_time, cut.end_condition_met) == (5.0, data["max_time"], False)
        assert result.summary["legs"][1]["duration"] == data["max_time"] - 5.0
