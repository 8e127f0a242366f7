"""Thrusters (saturation, efficiency, lag) and the sanity figures of MARES_MODEL.md."""

from __future__ import annotations

import numpy as np
import pytest

from maresim.model.plant import initial_state
from maresim.model.vehicle_file import load_vehicle
from maresim.sim.integrator import PlantSettings
from maresim.sim.openloop import ThrusterEvent, efficiency_schedule, piecewise_thrust, run_thrust_schedule


#: Deep enough that the surface plays no part.
DEEP = initial_state(position=(0.0, 0.0, 10.0))


def test_steady_surge_at_full_thrust(symmetric_mares):
    """19 u^2 + 1.66 u = 43 N gives 1.46 m/s (with the CG at the CB: the real MARES pitches away open loop).

    60 s: steady after about 20 s, and short of the time in which the yaw instability (Munk moment)
    grows round-off asymmetries of the two stern thrusters into a turn.
    """
    log = run_thrust_schedule(symmetric_mares, piecewise_thrust([(0.0, [21.5, 21.5, 0.0, 0.0])], 60.0, 0.1), start=DEEP)
    assert log["u"][-1] == pytest.approx(1.46, abs=0.05)
    assert abs(log["u"][-1] - log["u"][-101]) < 1e-6  # steady over the last 10 s
    assert np.abs(log["r"]).max() < 1e-6  # still pure surge


def test_terminal_heave_at_full_vertical_thrust(neutral_mares):
    log = run_thrust_schedule(neutral_mares, piecewise_thrust([(0.0, [0.0, 0.0, 21.5, 21.5])], 120.0, 0.1), start=DEEP)
    assert log["w"][-1] == pytest.approx(0.56, abs=0.03)
    assert np.abs(log["theta"]).max() < 1e-12  # equal fore and aft thrust: no pitch


def test_command_beyond_the_limit_is_applied_clamped_and_logged_as_commanded(neutral_mares):
    log = run_thrust_schedule(neutral_mares, piecewise_thrust([(0.0, [30.0, -50.0, 21.0, -22.0])], 5.0, 0.1), start=DEEP)
    assert np.all(log["f_port_cmd"] == 30.0) and np.all(log["f_port"] == 21.5)
    assert np.all(log["f_starboard_cmd"] == -50.0) and np.all(log["f_starboard"] == -21.5)
    assert np.all(log["f_fore"] == 21.0) and np.all(log["f_aft"] == -21.5)


def test_dead_thruster_gives_no_force(neutral_mares):
    ticks = 300
    efficiency = efficiency_schedule([ThrusterEvent(time=0.0, thruster="fore", efficiency=0.0),
                                      ThrusterEvent(time=0.0, thruster="aft", efficiency=0.0)], ticks, 0.1)
    commands = piecewise_thrust([(0.0, [0.0, 0.0, 21.5, 21.5])], 30.0, 0.1)
    log = run_thrust_schedule(neutral_mares, commands, efficiency=efficiency, start=DEEP)
    assert np.all(log["f_fore"] == 0.0) and np.all(log["f_fore_cmd"] == 21.5)
    assert np.abs(log["z"] - 10.0).max() == 0.0 and np.abs(log["w"]).max() == 0.0


def test_thruster_failure_takes_effect_at_its_time(neutral_mares):
    efficiency = efficiency_schedule([ThrusterEvent(time=10.0, thruster="port", efficiency=0.5)], 200, 0.1)
    log = run_thrust_schedule(neutral_mares, piecewise_thrust([(0.0, [10.0, 10.0, 0.0, 0.0])], 20.0, 0.1),
                              efficiency=efficiency, start=DEEP)
    before, after = log.t < 10.0 - 1e-9, log.t >= 10.0 - 1e-9
    assert np.all(log["f_port"][before] == 10.0) and np.all(log["f_port"][after] == 5.0)
    assert log["r"][after][-1] < -1e-3  # the weaker port thruster turns the vehicle to port (r < 0)


@pytest.mark.parametrize("time_constant", [0.1, 0.5, 2.0])
def test_lag_reaches_63_percent_of_a_step_in_one_time_constant(time_constant):
    vehicle = load_vehicle("mares", overrides={f"thrusters[{i}].time_constant": time_constant for i in range(4)})
    settings = PlantSettings(step=0.01, control_period=0.01)
    log = run_thrust_schedule(vehicle, piecewise_thrust([(0.0, [10.0, 10.0, 0.0, 0.0])], 3 * time_constant, 0.01),
                              settings=settings, start=DEEP)
    at_tau = int(round(time_constant / 0.01))
    assert log["f_port"][at_tau] / 10.0 == pytest.approx(1.0 - np.exp(-1.0), abs=0.02)
    assert log["f_port"][at_tau] / 10.0 == pytest.approx(0.632, abs=0.02)


def test_efficiency_outside_zero_to_one_is_refused():
    with pytest.raises(ValueError, match=r"thruster event 0: efficiency = 1.5: must be in \[0, 1\]"):
        efficiency_schedule([ThrusterEvent(time=1.0, thruster="aft", efficiency=1.5)], 10, 0.1)


def test_position_and_heading_start_where_asked(mares):
    start = initial_state(position=(5.0, 6.0, 7.0), attitude=(0.0, 0.0, 1.0))
    log = run_thrust_schedule(mares, np.zeros((1, 4)), start=start)
    assert (log["x"][0], log["y"][0], log["z"][0], log["psi"][0]) == (5.0, 6.0, 7.0, 1.0)
