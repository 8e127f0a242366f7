"""Issue 14: the controllers across the envelope, flown on the true state.

- Station keeping (paper's station mission, go to (50, 30) and hold) in every current from 0 to 0.4 m/s
  and every direction: the weak-current hold law below ``goto_hold.weak_current``, the paper's eq. (63)-(64)
  above ``strong_current``.
- Backstepping (controller 1) depth steps of 5 m and 20 m, up and down, against the figure derived from
  eq. (31)-(32) on the nominal heave row (mares.gains.toml, [depth_backstepping]).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from maresim.control.gains import load_gains
from maresim.flight.mission_run import fly
from maresim.mission.loading import mission_from_dict
from maresim.model.vehicle import mass_matrix
from maresim.model.vehicle_file import load_vehicle

PAPER = Path(__file__).parents[1] / "src" / "maresim" / "missions" / "paper"
GAINS = Path(__file__).parents[1] / "src" / "maresim" / "model" / "data" / "mares.gains.toml"
#: Long enough to reach the target against 0.4 m/s of current (ground speed 0.1 m/s over 58 m).
STATION_TIME = 1000.0
#: Hold figures from this long after the first proximity tick (as maresim.report.experiments.HOLD_AFTER).
HOLD_AFTER = 60.0
#: The last seconds of a hold, where a converged hold no longer turns.
TAIL = 200.0
SPEEDS = (0.0, 0.002, 0.005, 0.01, 0.02, 0.03, 0.05, 0.07, 0.1, 0.12, 0.14, 0.15, 0.2, 0.3, 0.4)
DIRECTIONS = tuple(range(0, 360, 45))


def station(speed: float, direction_deg: float, gains: dict | None = None):
    data = tomllib.loads((PAPER / "station.toml").read_text())
    angle = math.radians(direction_deg)
    data["current"] = {"velocity": [speed * math.cos(angle), speed * math.sin(angle), 0.0]}
    data["max_time"] = STATION_TIME
    data["legs"][0]["until"] = {"time": STATION_TIME - 10.0}
    if gains is not None:
        data["gains"] = gains
    return data, fly(mission_from_dict(data, source=f"station {speed} m/s {direction_deg} deg", base_dir=PAPER))


def hold_figures(data: dict, result) -> tuple[float, float, float]:
    """(hold RMS, hold max, yaw travel in the last TAIL s in deg) of the true state against the mission's target."""
    log = result.log
    t, x, y, r = log.t, log["x"], log["y"], log["r"]
    target = data["legs"][0]["horizontal"]["target"]
    proximity = np.flatnonzero(log.labels("guidance_phase") == "proximity")
    assert proximity.size, "never reached proximity"
    distance = np.hypot(x - target[0], y - target[1])[t >= t[proximity[0]] + HOLD_AFTER]
    last = t >= t[-1] - TAIL
    yaw_travel = math.degrees(float(np.sum(np.abs(r[last][:-1]) * np.diff(t[last]))))
    return float(np.sqrt(np.mean(distance ** 2))), float(distance.max()), yaw_travel


@pytest.fixture(scope="module")
def station_grid():
    return {(speed, direction): hold_figures(*station(speed, direction))
            for speed in SPEEDS for direction in DIRECTIONS}


def test_station_holds_in_every_current(station_grid):
    """Hold RMS <= 0.1 m and max <= 0.5 m (the issue's goal), 15 speeds x 8 directions, true state.

    Planted: the paper's law everywhere (goto_hold.weak_current tiny): the 0.002-0.05 m/s currents orbit
    2.5-4.3 m off (hold RMS up to 2.9 m). The current's direction reversed in weak_current_hold (the water
    velocity -K_p (p - p_ref) + v_f): the hold settles 2 v_f / K_p down-current, 1.0 m at 0.05 m/s. The sign
    of its r_ref flipped (turning away from the wanted velocity): 0.9-4.0 m off at 0.005-0.05 m/s. Measured: worst RMS 0.033 m, worst max 0.27 m (0.4 m/s toward
    north-east, the paper's law); the weak-current law's worst 0.008 m (RMS), 0.057 m (max).
    """
    rms = {key: figures[0] for key, figures in station_grid.items()}
    largest = {key: figures[1] for key, figures in station_grid.items()}
    assert max(rms.values()) <= 0.1, max(rms, key=rms.get)
    assert max(largest.values()) <= 0.5, max(largest, key=largest.get)


def test_station_hold_has_no_limit_cycle(station_grid):
    """A converged hold stops turning: yaw travel over the last 200 s of every hold <= 1.0 deg.

    Planted: goto_hold.K_p = 0.2 (above 1 / kappa, the sway of a turn at speed): the vehicle spins 0.05 m off
    the target for ever at 0.002 m/s (1917 deg in the last 200 s); without the cos^2 weighting of
    the surge as well, 0.12 m off.
    Measured: at most 0.45 deg (0.002 m/s toward east, still decaying).
    """
    travel = {key: figures[2] for key, figures in station_grid.items()}
    assert max(travel.values()) <= 1.0, max(travel, key=travel.get)


@pytest.mark.parametrize("speed, direction", [(0.2, 45), (0.36, 56.3), (0.4, 135)])
def test_strong_current_flies_the_papers_law(speed, direction):
    """Above goto_hold.strong_current the hold is the paper's eq. (63)-(64) bit for bit: the same true
    trajectory as a flight whose switch speeds are so low that the weak-current law never engages.

    Planted: the weak-current law engaged whatever the current (next_law returning HOLD_LAW): the true
    trajectories differ from the first proximity tick on.
    """
    never_weak = {"goto_hold": {"weak_current": 1e-4, "strong_current": 2e-4}}
    _, result = station(speed, direction)
    _, paper = station(speed, direction, gains=never_weak)
    np.testing.assert_array_equal(result.log["x"], paper.log["x"])
    np.testing.assert_array_equal(result.log["y"], paper.log["y"])


@pytest.mark.parametrize("speed, law", [(0.12, "weak"), (0.13, "paper")])
def test_between_the_switch_speeds_the_midpoint_chooses(speed, law):
    """Between goto_hold.weak_current (0.10) and strong_current (0.15) a leg entering proximity takes the law
    of their midpoint, 0.125 m/s: at 0.12 m/s the weak-current law bit for bit (the flight whose switch
    speeds are so high that it always holds with it), at 0.13 m/s the paper's.

    Planted: next_law choosing on entry by weak_current: 0.12 flies the paper's law and fails (by strong_current
    0.13 would fly the weak-current law, the mirror case, not planted); the hold figures see neither, both
    laws hold well there.
    """
    switches = {"weak": {"weak_current": 1.0, "strong_current": 2.0},
                "paper": {"weak_current": 1e-4, "strong_current": 2e-4}}
    _, result = station(speed, 30.0)
    _, expected = station(speed, 30.0, gains={"goto_hold": switches[law]})
    _, other = station(speed, 30.0, gains={"goto_hold": switches["paper" if law == "weak" else "weak"]})
    assert not np.array_equal(expected.log["x"], other.log["x"])  # the two laws fly apart here
    np.testing.assert_array_equal(result.log["x"], expected.log["x"])
    np.testing.assert_array_equal(result.log["y"], expected.log["y"])


@pytest.mark.parametrize("overrides, message", [
    ({"weak_current": 0.15}, "gains.goto_hold.strong_current = 0.15: must exceed goto_hold.weak_current = 0.15"),
    ({"K_p": 0.3, "K_psi": 0.3}, "gains.goto_hold.K_p = 0.3: must be below goto_hold.K_psi = 0.3"),
    ({"K_p": 0.5, "K_psi": 0.9}, "gains.goto_hold.K_p = 0.5: must be below 2 heading.max_r_ref = 0.5 1/s"),
])
def test_hold_gains_that_would_circle_are_refused(overrides, message):
    """goto_hold's rules (gains._hold_problems), each refused with its key, its value and the bound, at the bound
    itself (MARES: max_r_ref = 0.25). Planted: a rule's < for <= (the bound accepted)."""
    from maresim.control.gains import override_gains
    from maresim.errors import InputError

    with pytest.raises(InputError) as caught:
        override_gains(load_gains(GAINS), {"goto_hold": overrides})
    assert len(caught.value.problems) == 1 and caught.value.problems[0].startswith(message), caught.value.problems


# --- backstepping depth steps ------------------------------------------------------------------------

def derived_step(step: float, dt: float = 0.01) -> tuple[float, float]:
    """(time to within 0.2 m, steady speed while the error is clipped) of a depth step on the nominal heave row:
    M_w (w_dot + k_e e_c_dot) = -e_c - k_alpha2 (w + k_e e_c), e_c the clipped error, e_c_dot = 0 while clipped."""
    gains = load_gains(GAINS).depth_backstepping
    mass = mass_matrix(load_vehicle("mares"))[2, 2]
    k_e, k_alpha, e_max = gains.k_e, gains.k_alpha2, gains.max_error_z
    error, w, t = step, 0.0, 0.0
    while abs(error) > 0.2:
        clipped = max(-e_max, min(e_max, error))
        rate = w if abs(error) < e_max else 0.0
        w += dt * ((-clipped - k_alpha * (w + k_e * clipped)) / mass - k_e * rate)
        error += dt * w
        t += dt
    return t, (k_e + 1.0 / k_alpha) * e_max


def depth_step(start: float, depth: float):
    data = dict(name="step", vehicle="mares", seed=1, max_time=40.0 + 5.0 * abs(depth - start),
                start=dict(position=[0.0, 0.0, start], attitude_deg=[0.0, 0.0, 0.0]),
                legs=[dict(name="step", horizontal=dict(mode="velocity", u=0.0, r=0.0),
                           vertical=dict(mode="depth", depth=depth, pitch_deg=0.0, controller="backstepping"))])
    return fly(mission_from_dict(data, source="step", base_dir=None))


@pytest.mark.parametrize("start, depth", [(60.0, 55.0), (55.0, 60.0), (60.0, 40.0), (40.0, 60.0)])
def test_backstepping_depth_steps(start, depth):
    """Steps of 5 m and 20 m up and down take the derived time to come within 0.2 m (22.6 s, 72.6 s), at the
    derived speed (k_e + 1/k_alpha2) e_max = 0.30 m/s in the clip, without overshoot beyond 0.1 m.

    Planted: the rate of the unclipped error in eq. (32) while clipped (the law before issue 14): 0.073 m/s,
    68.5 s for 5 m. Measured: 22.51 s and 72.66 s (derived 22.49 s, 72.65 s), 0.300 m/s over the steady
    part of the 20 m steps (derived 0.30), overshoot 0.031 m and 0.038 m; the settle time within 0.05 s of the
    derived one (measured 0.01-0.02 s off).
    """
    result = depth_step(start, depth)
    t, z = result.log.t, result.log["z"]
    step = abs(depth - start)
    derived_time, derived_speed = derived_step(step)
    outside = np.flatnonzero(np.abs(z - depth) > 0.2)
    assert outside[-1] + 1 < len(t), "never came within 0.2 m"
    settle = t[outside[-1] + 1]
    assert abs(settle - derived_time) <= 0.05, (settle, derived_time)
    steady = (np.abs(z - depth) < step - 10.0) & (np.abs(z - depth) > 1.0)  # 5 time constants M_w / k_alpha2 in
    if step > 10.0:
        speed = np.abs(np.gradient(z, t))[steady]
        assert np.all(np.abs(speed - derived_speed) <= 0.01 * derived_speed)
    overshoot = np.max((z - depth) * np.sign(depth - start))
    assert overshoot <= 0.1
