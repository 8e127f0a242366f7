"""Invariants of the plant: energy, equilibrium, Galilean and heading invariance, convergence order."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from maresim.model.current import CurrentProfile
from maresim.model.kinematics import rotation_matrix
from maresim.model.packed import pack_vehicle
from maresim.model.plant import STATE_SIZE, WORKSPACE_ROWS, initial_state, state_derivative
from maresim.model.vehicle import mass_matrix
from maresim.sim.integrator import PlantSettings
from maresim.sim.openloop import piecewise_thrust, run_thrust_schedule

#: A gentle manoeuvre that moves every degree of freedom without pitching away.
MANOEUVRE = [(0.0, [6.0, 3.0, 2.0, -1.0]), (10.0, [3.0, 5.0, -1.5, 1.0])]


def kinetic_energy(vehicle, log):
    nu = np.column_stack([log[name] for name in ("u", "v", "w", "p", "q", "r")])
    return 0.5 * np.einsum("ti,ij,tj->t", nu, mass_matrix(vehicle), nu)


def test_kinetic_energy_is_conserved_without_damping_and_restoring(conservative_mares):
    start = initial_state(position=(0.0, 0.0, 50.0), velocity=(0.1, 0.1, 0.1), angular_rate=(0.1, 0.1, 0.1))
    log = run_thrust_schedule(conservative_mares, np.zeros((1000, 4)), start=start)  # 100 s at 0.01 s
    energy = kinetic_energy(conservative_mares, log)
    assert log.t[-1] == pytest.approx(100.0)
    assert np.abs(energy / energy[0] - 1.0).max() <= 1e-6


def test_neutral_vehicle_with_cg_below_cb_stays_at_rest(neutral_mares):
    start = initial_state(position=(3.0, -2.0, 10.0))
    log = run_thrust_schedule(neutral_mares, np.zeros((10000, 4)), start=start)  # 1000 s
    drift = np.hypot(np.hypot(log["x"] - 3.0, log["y"] + 2.0), log["z"] - 10.0)
    assert log.t[-1] == pytest.approx(1000.0)
    assert drift.max() <= 1e-9


def _run(vehicle, duration, start, current=(0.0, 0.0, 0.0), segments=MANOEUVRE, settings=None):
    settings = settings or PlantSettings()
    commands = piecewise_thrust(segments, duration, settings.control_period)
    return run_thrust_schedule(vehicle, commands, start=start, current=CurrentProfile.constant(current),
                               settings=settings)


def test_galilean_invariance_in_a_constant_current(mares):
    current = np.array([0.2, 0.3, 0.0])
    start = initial_state(position=(0.0, 0.0, 5.0), velocity=(0.3, 0.0, 0.0))
    still = _run(mares, 100.0, start)
    moving = _run(mares, 100.0, start, current=current)
    for axis, name in enumerate(("x", "y", "z")):
        assert np.abs(moving[name] - (still[name] + current[axis] * still.t)).max() <= 1e-8
    for name in ("phi", "theta", "psi", "u", "v", "w", "p", "q", "r"):
        assert np.abs(moving[name] - still[name]).max() <= 1e-10


def test_without_thrust_the_vehicle_ends_up_drifting_with_the_current(neutral_mares):
    current = np.array([0.2, 0.3, 0.0])
    start = initial_state(position=(0.0, 0.0, 5.0), velocity=tuple(-current))  # at rest over ground, heading north
    log = _run(neutral_mares, 400.0, start, current=current, segments=[(0.0, [0.0, 0.0, 0.0, 0.0])])
    last = slice(-11, None)  # the last second
    ground_velocity = [np.diff(log[name][last]).mean() / 0.1 for name in ("x", "y", "z")]
    assert np.allclose(ground_velocity, current, atol=1e-4)
    assert np.abs([log[name][-1] for name in ("u", "v", "w")]).max() <= 1e-4


def test_heading_invariance(mares):
    turn = np.radians(73.0)
    rotate = rotation_matrix(0.0, 0.0, turn)
    current = np.array([0.15, -0.1, 0.0])
    base = _run(mares, 60.0, initial_state(position=(0.0, 0.0, 5.0), velocity=(0.3, 0.0, 0.0)), current=current)
    turned = _run(mares, 60.0, initial_state(position=(0.0, 0.0, 5.0), attitude=(0.0, 0.0, turn),
                                             velocity=(0.3, 0.0, 0.0)), current=rotate @ current)
    positions = np.column_stack([base["x"], base["y"], base["z"]]) @ rotate.T
    assert np.abs(np.column_stack([turned["x"], turned["y"], turned["z"]]) - positions).max() <= 1e-9
    assert np.abs(np.unwrap(turned["psi"]) - np.unwrap(base["psi"]) - turn).max() <= 1e-9


def _reference_solution(vehicle, start, forces, duration):
    params = pack_vehicle(vehicle)
    current = CurrentProfile.constant()
    work = np.zeros((WORKSPACE_ROWS, STATE_SIZE))
    saturated, efficiency = np.asarray(forces, dtype=float), np.ones(4)

    def rhs(t, x):
        out = np.empty(STATE_SIZE)
        state_derivative(t, x, saturated, efficiency, current.times, current.velocities, params, work, out)
        return out

    solution = solve_ivp(rhs, (0.0, duration), start, method="DOP853", rtol=1e-13, atol=1e-13)
    return solution.y[:, -1]


def test_rk4_converges_at_fourth_order(symmetric_mares):
    """Observed order of the plant's RK4 against a tight DOP853 reference, 20 s of 6-DOF motion.

    The quadratic damping terms X |x| are only once differentiable where x changes sign, which limits
    any fixed-step method to third order across such a crossing; this manoeuvre keeps u, v, w, q and r
    of one sign (p decays from its start), so the full fourth order shows.
    """
    forces = [8.0, 4.0, 3.0, 2.0]
    start = initial_state(position=(0.0, 0.0, 5.0), velocity=(0.4, -0.05, 0.05), angular_rate=(0.01, 0.01, 0.05))
    start[12:] = forces
    reference = _reference_solution(symmetric_mares, start, forces, 20.0)
    errors = []
    for step in (0.2, 0.1, 0.05):
        settings = PlantSettings(step=step, control_period=1.0)
        log = _run(symmetric_mares, 20.0, start, segments=[(0.0, forces)], settings=settings)
        for name in ("u", "v", "w", "q", "r"):
            assert log[name].min() > 0 or log[name].max() < 0, f"{name} changes sign: the test loses its premise"
        errors.append(np.abs(log.data[-1, 1:17] - reference).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[-1] < 1e-7
    assert np.all((orders >= 3.7) & (orders <= 4.3)), f"observed orders {orders}, errors {errors}"
