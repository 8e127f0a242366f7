"""maresim.linear, the python-control adapter: trim, linear model, nonlinear system, and the LQR example.

The figures asserted are those measured on the default MARES (about 3x margins): trim residual 7e-18,
A and B within 2.2e-8 and 9.7e-9 (relative to their largest entry) of an independent central difference,
the yaw pole at +1.22432 /s, control.input_output_response within 1.2e-9 of a maresim open-loop run over 5 s.
"""

from __future__ import annotations

import importlib.util
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

control = pytest.importorskip("control")

from maresim import linear  # noqa: E402
from maresim.errors import InputError  # noqa: E402
from maresim.model.current import CurrentProfile  # noqa: E402
from maresim.model.packed import pack_vehicle  # noqa: E402
from maresim.model.plant import STATE_NAMES as PLANT_STATES  # noqa: E402
from maresim.model.plant import state_derivative  # noqa: E402
from maresim.model.vehicle import mass_matrix, thrust_allocation_matrix  # noqa: E402
from maresim.model.vehicle_file import load_vehicle  # noqa: E402
from maresim.sim.openloop import piecewise_thrust, run_thrust_schedule  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MARES = tomllib.loads((ROOT / "src" / "maresim" / "model" / "data" / "mares.toml").read_text())
EXAMPLE = ROOT / "docs" / "examples" / "lqr_depth_heading.py"
THRUSTS = ("port", "starboard", "fore", "aft")
GROWTH_TOLERANCE = 3.7e-6  # 3x the 1.23e-6 /s measured


def compiled_rate(params: np.ndarray, state16: np.ndarray) -> np.ndarray:
    """The 16-state derivative straight from the compiled kernel, thrust state = delivered thrust."""
    out = np.zeros(16)
    state_derivative(0.0, np.array(state16, dtype=float), np.array(state16[12:], dtype=float), np.ones(4),
                     np.zeros(1), np.zeros((1, 3)), params, np.zeros((4, 16)), out)
    return out


@pytest.fixture(scope="module")
def level(mares):
    return linear.trim(mares, u=1.0, depth=10.0)


def test_trim_of_level_flight_is_the_closed_form_and_zeroes_eq_4(mares, level):
    """At u = 1 m/s and pitch 0: each stern thruster gives (|X_u|u| u^2 + |X_u| u) / 2 = 10.33 N, each
    vertical one half the net buoyancy (1.5 N), w = 0; the compiled derivative, called here on its own,
    is zero in its velocity part and in the depth rate to 1e-9 (measured 7e-18).

    Planted: the trim's thrusts returned in the order (fore, aft, port, starboard), and the depth rate
    left out of the Newton equations (w then drifts to the least-squares answer): both fail.
    """
    surge = (abs(MARES["damping"]["quadratic"]["X_uu"]) + abs(MARES["damping"]["linear"]["X_u"])) / 2.0
    lift = MARES["rigid_body"]["net_buoyancy"] / 2.0
    assert level.thrusts == pytest.approx((surge, surge, lift, lift), abs=1e-9)
    assert (level.u, level.w, level.theta, level.depth) == (1.0, pytest.approx(0.0, abs=1e-12), 0.0, 10.0)
    rate = compiled_rate(pack_vehicle(mares), np.concatenate([level.state_vector, level.thrust_vector]))
    assert np.abs(rate[6:12]).max() < 1e-9 and abs(rate[2]) < 1e-9
    assert rate[0] == pytest.approx(1.0, abs=1e-12) and np.abs(rate[3:6]).max() < 1e-12  # straight, constant heading
    assert level.residual < 1e-9
    assert dict(zip(PLANT_STATES, level.state))["u"] == 1.0


def test_trim_in_a_current_and_at_a_pitch(mares, level):
    """A horizontal current leaves the trim as in still water (the same relative motion); a sinking
    current of 0.05 m/s asks for w = -0.05 m/s; at pitch 0.1 rad level flight needs w = u tan(theta).

    Planted: the current added to the velocity through the water instead of the ground velocity, and
    the pitch ignored by the depth-rate equation: each breaks one closed form.
    """
    drifting = linear.trim(mares, u=1.0, depth=10.0, current=(0.2, 0.3, 0.0))
    assert drifting.thrusts == pytest.approx(level.thrusts, abs=1e-9) and drifting.w == pytest.approx(0.0, abs=1e-12)
    sinking = linear.trim(mares, u=1.0, depth=10.0, current=(0.0, 0.0, 0.05))
    assert sinking.w == pytest.approx(-0.05, abs=1e-12) and sinking.residual < 1e-9
    pitched = linear.trim(mares, u=1.0, depth=10.0, pitch=0.1)
    assert pitched.w == pytest.approx(math.tan(0.1), abs=1e-12) and pitched.residual < 1e-9
    assert linear.trim(mares, u=0.5, depth=10.0, heading=1.0).state[5] == 1.0


@pytest.mark.parametrize("arguments, message", [
    ({"u": 1.5}, r"u = 1\.5: must be in \[0, 1\.46\] m/s"),
    ({"u": -0.1}, r"u = -0\.1: must be in \[0, 1\.46\] m/s"),
    ({"depth": 0.1}, r"depth = 0\.1: must be in \[0\.2, 100\] m \(fully submerged"),
    ({"pitch": 1.2}, r"pitch = 1\.2: must be in \[-1\.0472, 1\.0472\] rad"),
    ({"heading": 7.0}, r"heading = 7\.0: must be in \[-6\.28319, 6\.28319\] rad \(one turn"),
    ({"current": (0.1, 0.2)}, r"current = \(0\.1, 0\.2\): must be 3 finite numbers"),
])
def test_bad_trim_requests_are_refused(mares, arguments, message):
    with pytest.raises(InputError, match=message):
        linear.trim(mares, **{"u": 1.0, "depth": 10.0, **arguments})


def test_trims_that_cannot_be_flown_are_refused():
    """Too buoyant to hold with 2 x 21.5 N of vertical thrust; a CG off to starboard (no wings-level trim:
    the roll moment it makes has no thruster to balance it, so Newton cannot zero p_dot)."""
    buoyant = load_vehicle("mares", overrides={"rigid_body.net_buoyancy": 50.0})
    with pytest.raises(InputError, match=r"needs more thrust than the thrusters have \(fore thrust 25 N: beyond "
                                         r"max_force 21\.5 N; aft thrust 25 N"):
        linear.trim(buoyant, u=1.0, depth=10.0)
    lopsided = load_vehicle("mares", overrides={"rigid_body.center_of_gravity": [0.0, 0.02, 0.02]})
    with pytest.raises(InputError, match=r"did not converge \(residual .* allowed <= 1e-09\)"):
        linear.trim(lopsided, u=1.0, depth=10.0)


def test_linear_model_matches_an_independent_difference_of_the_compiled_plant(mares, level):
    """A and B, read by their state and input names, agree with a plain central difference of the
    compiled 16-state derivative (step 1e-7, thrust states as inputs) to 6.5e-8 and 3e-8 of their
    largest entry (measured 2.2e-8, and 2.4e-9 to 9.7e-9 as the trim moves in its last bit: the
    reference's own error, its roundoff in B); the velocity rows of B are M^-1 P exactly (vehicle.py's matrices); the
    kinematic rows are those of eq. (2)-(3); the yaw Munk entry is (Y_vdot - X_udot) u / (I_zz - N_rdot).

    Planted: the sign of B's aft column flipped; theta and psi swapped in the state names; a plain
    central difference of step 1e-5 in linearize (off by 2.1e-6 of A's largest entry at the |v| v terms,
    2x under the former bound of 1e-6, 30x over this one); linearize's step 1e-3 instead of 1e-5 (passed
    the former bound of 1e-6): all fail.
    """
    model = linear.linearize(mares, level)
    assert model.state_labels == list(PLANT_STATES[:12]) == model.output_labels
    assert model.input_labels == [f"f_{name}" for name in THRUSTS]
    assert np.array_equal(model.C, np.eye(12)) and not model.D.any()
    rows = [model.state_labels.index(name) for name in PLANT_STATES[:12]]
    columns = [model.input_labels.index(f"f_{name}") for name in THRUSTS]
    a, b = model.A[np.ix_(rows, rows)], model.B[np.ix_(rows, columns)]
    params, x0, h = pack_vehicle(mares), np.concatenate([level.state_vector, level.thrust_vector]), 1e-7
    jacobian = np.column_stack([(compiled_rate(params, x0 + e) - compiled_rate(params, x0 - e)) / (2 * h)
                                for e in np.eye(16) * h])
    assert np.abs(a - jacobian[:12, :12]).max() < 6.5e-8 * np.abs(a).max()
    assert np.abs(b - jacobian[:12, 12:]).max() < 3e-8 * np.abs(b).max()
    exact = np.linalg.solve(mass_matrix(mares), thrust_allocation_matrix(mares.thrusters_in_order()))
    assert np.abs(b[6:] - exact).max() < 1e-9 * np.abs(exact).max() and not b[:6].any()
    names = PLANT_STATES[:12]
    i = names.index
    assert a[i("x"), i("u")] == pytest.approx(1.0) and a[i("y"), i("psi")] == pytest.approx(1.0)
    assert a[i("z"), i("theta")] == pytest.approx(-1.0) and a[i("psi"), i("r")] == pytest.approx(1.0)
    added = MARES["added_mass"]
    munk = (added["Y_vdot"] - added["X_udot"]) / (MARES["rigid_body"]["inertia"][2][2] - added["N_rdot"])
    assert a[i("r"), i("v")] == pytest.approx(munk, rel=1e-7)


def test_the_munk_moment_makes_yaw_and_pitch_unstable_at_speed(mares, level):
    """At u = 1 m/s the linear model has a real pole at +1.2243 /s (yaw: its eigenvector is mostly r and
    psi) and a pair at +0.485 +- 0.062j /s (pitch: mostly z and theta). The nonlinear plant, flown open
    loop for 3 s from the trim nudged by 1e-7 along the yaw mode, grows at that rate (measured within
    1.2e-6 /s of the pole). With the Munk moment removed (Y_vdot = Z_wdot = X_udot, so no
    (X_udot - Z_wdot) u w), every pole has a real part <= 0; at rest too.

    Planted: the sign of C_A's yaw row (eq. 4's added-mass Coriolis) flipped in model/dynamics.py (the yaw
    pole leaves, the largest is then pitch's 0.485), and A taken with the state left at the trim (A = 0):
    both fail.
    """
    poles, vectors = np.linalg.eig(linear.linearize(mares, level).A)
    fastest, mode = poles[np.argmax(poles.real)], vectors[:, np.argmax(poles.real)].real
    assert fastest.real == pytest.approx(1.22432, abs=1e-4) and fastest.imag == 0.0  # measured 1.224316
    pitch = poles[(poles.real > 0.1) & (poles.imag > 0)]
    assert len(pitch) == 1 and pitch[0] == pytest.approx(0.48511 + 0.06246j, abs=1e-4)  # 0.485114 + 0.062464j
    start = np.concatenate([level.state_vector, level.thrust_vector])
    start[:12] += 1e-7 * mode / mode[11]
    log = run_thrust_schedule(mares, piecewise_thrust([(0.0, list(level.thrusts))], 3.0, 0.1), start=start)
    t, r = np.asarray(log.t), np.asarray(log["r"])
    growth = math.log(r[-1] / r[0]) / t[-1]
    assert growth == pytest.approx(fastest.real, abs=GROWTH_TOLERANCE)
    same = mares.added_mass.X_udot
    no_munk = load_vehicle("mares", overrides={"added_mass.Y_vdot": same, "added_mass.Z_wdot": same})
    calm = np.linalg.eigvals(linear.linearize(no_munk, linear.trim(no_munk, u=1.0, depth=10.0)).A)
    assert calm.real.max() < 1e-9
    assert np.linalg.eigvals(linear.linearize(mares, linear.trim(mares, u=0.0, depth=10.0)).A).real.max() < 1e-9


def test_nonlinear_system_flies_like_maresim(mares, level):
    """control.input_output_response on plant_system, from the trim with a step of +15 N (port; clipped to
    21.5 N), -1, +0.5 and -0.5 N, stays within 5e-9 (state units) of maresim's RK4 open-loop run over 5 s
    (measured 1.2e-9 in p; the motion is large: psi turns 1.5 rad).

    Planted: no clipping of the commands, the fore and aft inputs swapped, the current ignored: all fail.
    """
    command = np.array(level.thrusts) + [15.0, -1.0, 0.5, -0.5]
    current = (0.2, -0.1, 0.0)
    start = np.concatenate([level.state_vector, level.thrust_vector])
    log = run_thrust_schedule(mares, piecewise_thrust([(0.0, list(command))], 5.0, 0.1), start=start,
                              current=CurrentProfile.constant(current))
    t = np.asarray(log.t)
    response = control.input_output_response(linear.plant_system(mares, current), t,
                                             np.tile(command[:, None], (1, len(t))), level.state_vector,
                                             solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})
    flown = np.column_stack([log[name] for name in PLANT_STATES[:12]])
    assert np.abs(response.states.T - flown).max() < 5e-9
    assert abs(flown[-1, 5]) > 1.0 and np.all(log["f_port"] == 21.5)


def test_lqr_example_holds_depth_and_heading_of_the_nonlinear_plant():
    """docs/examples/lqr_depth_heading.py: an LQR on the linear model flies the nonlinear MARES through
    maresim.Simulation from 5 m heading north at 1 m/s to 8 m depth and heading 45 deg, for 300 s. After
    100 s the true depth, heading and surge are within 1e-12 (m, deg, m/s) of the request (measured 7e-14 m,
    2.5e-13 deg and 1.1e-15 m/s: the trim is an exact equilibrium of the plant, and nothing disturbs it;
    roundoff, where 3x of the figure would be a few ulps); every
    command within +-21.5 N (the starboard thruster saturates for 5 s of the 45 deg turn).

    Planted: B's sign flipped in linearize (the loop diverges), and the trim thrust left out of the
    command (a steady depth offset of several cm): both fail.
    """
    spec = importlib.util.spec_from_file_location("lqr_depth_heading", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    result = example.fly(depth=8.0, heading_deg=45.0, u=1.0, start_depth=5.0, duration=300.0)
    log = result.log
    assert result.status == "time_limit" and log.t.iloc[-1] == pytest.approx(300.0)
    settled = log[log.t >= 100.0]
    depth_error = np.abs(settled.z - 8.0).max()
    wrapped = np.remainder(settled.psi - math.radians(45.0) + math.pi, 2 * math.pi) - math.pi
    heading_error = np.degrees(np.abs(wrapped)).max()
    assert depth_error < 1e-12 and heading_error < 1e-12  # no model error to leave an offset: roundoff only
    assert np.abs(settled.u - 1.0).max() < 1e-12
    assert np.abs(log.z.iloc[0] - 5.0) < 1e-12 and np.abs(log.psi.iloc[0]) < 1e-12  # it did have to move
    commands = np.column_stack([log[f"f_{name}_cmd"] for name in THRUSTS])[:-1]
    assert np.abs(commands).max() <= 21.5


#: How long the NaN-thrust test waits for input_output_response (s): a hang guard, not a speed limit (it
#: returns in well under a second; before, it never returned).
PATIENCE = 120.0


@pytest.mark.parametrize("inputs", ["nan", "inf", "nan at the start"])
def test_a_non_finite_thrust_input_is_refused_instead_of_hanging_the_solver(mares, inputs):
    """control.input_output_response of plant_system with NaN (or inf, which the input interpolation turns into
    NaN) thrusts never returned: the ODE solver shrank its step forever on the NaN derivative. Now the first
    evaluation raises InputError naming the time and the thrusts. Planted: the finiteness check of update
    removed (the call hangs; the test fails on PATIENCE)."""
    import threading

    t = np.linspace(0.0, 2.0, 21)
    thrusts = np.zeros((4, t.size))
    if inputs == "nan":
        thrusts[:] = np.nan
    elif inputs == "inf":
        thrusts[:] = np.inf
    else:
        thrusts[:, 0] = np.nan
    x0 = np.zeros(12)
    x0[2] = 10.0
    outcome: list = []

    def respond() -> None:
        try:
            outcome.append(control.input_output_response(linear.plant_system(mares), t, thrusts, x0))
        except BaseException as exc:  # noqa: BLE001 - handed to the test's thread
            outcome.append(exc)

    worker = threading.Thread(target=respond, daemon=True)
    worker.start()
    worker.join(PATIENCE)
    assert outcome, f"input_output_response did not return in {PATIENCE:.0f} s"
    assert isinstance(outcome[0], InputError), outcome[0]
    assert "the thrust input at t = 0.0 s is [nan, nan, nan, nan]: must be 4 finite numbers" in str(outcome[0])
