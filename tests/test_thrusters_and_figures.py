"""Thrusters (saturation, efficiency, lag) and the sanity figures of MARES_MODEL.md."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from maresim.model.plant import initial_state
from maresim.model.vehicle_file import load_vehicle
from maresim.sim.integrator import PlantSettings
from maresim.sim.openloop import ThrusterEvent, efficiency_schedule, piecewise_thrust, run_thrust_schedule


MARES_FILE = Path(__file__).parents[1] / "src" / "maresim" / "model" / "data" / "mares.toml"
#: Deep enough that the surface plays no part.
DEEP = initial_state(position=(0.0, 0.0, 10.0))


def _quadratic_speed(linear: float, quadratic: float, force: float) -> float:
    """The speed v > 0 at which |quadratic| v^2 + |linear| v = force: the steady state of eq. (4) in one axis."""
    a, b = abs(quadratic), abs(linear)
    return (-b + math.sqrt(b * b + 4.0 * a * force)) / (2.0 * a)


def test_steady_surge_at_full_thrust(symmetric_mares):
    """Steady surge at full thrust is the root of |X_u|u| u^2 + |X_u| u = 2 max_force (1.4613 m/s), to 1e-9.

    The closed form takes its numbers from the vehicle file's text; catches a lost or mis-signed damping
    term (X_u = 0 gives 1.504 m/s), a wrong thrust, or thrust applied on the wrong axis.
    (With the CG at the CB: the real MARES pitches away open loop.) 60 s: steady after about 20 s, and
    short of the time in which the yaw instability grows round-off asymmetries into a turn.
    """
    data = tomllib.loads(MARES_FILE.read_text())
    thrust = sum(t["max_force"] for t in data["thrusters"] if t["name"] in ("port", "starboard"))
    expected = _quadratic_speed(data["damping"]["linear"]["X_u"], data["damping"]["quadratic"]["X_uu"], thrust)
    log = run_thrust_schedule(symmetric_mares, piecewise_thrust([(0.0, [21.5, 21.5, 0.0, 0.0])], 60.0, 0.1), start=DEEP)
    assert log["u"][-1] == pytest.approx(expected, rel=1e-9)
    assert np.abs(log["r"]).max() < 1e-6  # still pure surge


def test_terminal_heave_at_full_vertical_thrust(neutral_mares):
    """Terminal heave with W = B is the root of |Z_w|w| w^2 + |Z_w| w = 2 max_force (0.5570 m/s), to 1e-9.

    Catches a lost heave damping term (Z_w = 0 gives 0.569 m/s) or a wrong vertical thrust.
    """
    data = tomllib.loads(MARES_FILE.read_text())
    thrust = sum(t["max_force"] for t in data["thrusters"] if t["name"] in ("fore", "aft"))
    expected = _quadratic_speed(data["damping"]["linear"]["Z_w"], data["damping"]["quadratic"]["Z_ww"], thrust)
    log = run_thrust_schedule(neutral_mares, piecewise_thrust([(0.0, [0.0, 0.0, 21.5, 21.5])], 120.0, 0.1), start=DEEP)
    assert log["w"][-1] == pytest.approx(expected, rel=1e-9)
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
def test_lag_follows_the_first_order_step_response(time_constant):
    """A 10 N step through a lag of time constant tau: RK4 of df/dt = (10 - f) / tau with step h is
    exactly f_k = 10 (1 - R^k), R = 1 + z + z^2/2 + z^3/6 + z^4/24 with z = -h / tau, to 1e-9; and
    within 1e-5 N of the continuous 10 (1 - exp(-t / tau)) (measured 3.3e-6 N at tau = 0.1 s, 2e-11 N at 2 s).

    Catches a lag of the wrong time constant, a lag applied twice or not at all, or a step that is
    not integrated with the plant (63.2 % at one tau is the classic figure).
    """
    vehicle = load_vehicle("mares", overrides={f"thrusters[{i}].time_constant": time_constant for i in range(4)})
    settings = PlantSettings(step=0.01, control_period=0.01)
    log = run_thrust_schedule(vehicle, piecewise_thrust([(0.0, [10.0, 10.0, 0.0, 0.0])], 3 * time_constant, 0.01),
                              settings=settings, start=DEEP)
    z = -settings.step / time_constant
    growth = 1.0 + z + z * z / 2.0 + z ** 3 / 6.0 + z ** 4 / 24.0
    steps = np.arange(len(log))
    assert log["f_port"][1:] == pytest.approx(10.0 * (1.0 - growth ** steps[1:]), rel=1e-9)
    assert log["f_port"] == pytest.approx(10.0 * (1.0 - np.exp(-log.t / time_constant)), abs=1e-5)


def test_efficiency_outside_zero_to_one_is_refused():
    with pytest.raises(ValueError, match=r"thruster event 0: efficiency = 1.5: must be in \[0, 1\]"):
        efficiency_schedule([ThrusterEvent(time=1.0, thruster="aft", efficiency=1.5)], 10, 0.1)


def test_position_and_heading_start_where_asked(mares):
    start = initial_state(position=(5.0, 6.0, 7.0), attitude=(0.0, 0.0, 1.0))
    log = run_thrust_schedule(mares, np.zeros((1, 4)), start=start)
    assert (log["x"][0], log["y"][0], log["z"][0], log["psi"][0]) == (5.0, 6.0, 7.0, 1.0)
