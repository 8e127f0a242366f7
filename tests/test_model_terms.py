"""The terms of eq. (4) and the kinematics: physical identities that hold for any state."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from maresim.model.dynamics import (
    added_mass_coriolis_matrix, coriolis_vector, damping_vector, restoring_vector, rigid_body_coriolis_matrix,
)
from maresim.model.kinematics import euler_rate_matrix, pose_rate, rotation_matrix, wrap_angle
from maresim.model.packed import pack_vehicle
from maresim.model.vehicle import added_mass_matrix, thrust_allocation_matrix
from maresim.model.vehicle_file import builtin_vehicles, load_vehicle

VEHICLES = {name: load_vehicle(name) for name in builtin_vehicles()}
velocity = st.floats(-3.0, 3.0, allow_nan=False)
rate = st.floats(-2.0, 2.0, allow_nan=False)
angle = st.floats(-np.pi, np.pi, allow_nan=False)
nu_strategy = st.tuples(velocity, velocity, velocity, rate, rate, rate).map(np.array)
vehicle_name = st.sampled_from(sorted(VEHICLES))


def coriolis_matrix(vehicle, nu):
    body = vehicle.rigid_body
    return rigid_body_coriolis_matrix(nu, body.mass, np.array(body.center_of_gravity), np.array(body.inertia)) + \
        added_mass_coriolis_matrix(nu, added_mass_matrix(vehicle.added_mass))


@settings(max_examples=200, deadline=None)
@given(name=vehicle_name, nu=nu_strategy)
def test_coriolis_does_no_work(name, nu):
    vehicle = VEHICLES[name]
    matrix = coriolis_matrix(vehicle, nu)
    scale = np.abs(matrix).max() * (nu @ nu) + 1e-300
    assert abs(nu @ matrix @ nu) <= 1e-12 * scale
    assert np.abs(matrix + matrix.T).max() <= 1e-12 * (np.abs(matrix).max() + 1e-300)


@settings(max_examples=200, deadline=None)
@given(name=vehicle_name, nu=nu_strategy)
def test_coriolis_kernel_equals_the_matrix_form(name, nu):
    vehicle = VEHICLES[name]
    out = np.empty(6)
    coriolis_vector(nu, pack_vehicle(vehicle), out)
    expected = coriolis_matrix(vehicle, nu) @ nu
    assert np.allclose(out, expected, rtol=1e-12, atol=1e-12 * (np.abs(expected).max() + 1.0))


@settings(max_examples=200, deadline=None)
@given(name=vehicle_name, nu=nu_strategy)
def test_damping_dissipates(name, nu):
    out = np.empty(6)
    damping_vector(nu, pack_vehicle(VEHICLES[name]), out)
    assert nu @ out >= 0.0


def test_munk_moment_is_destabilising_in_pitch(mares):
    """With u > 0 and w > 0 the Munk moment (X_udot - Z_wdot) u w pitches the nose up (docs/conventions.md)."""
    nu = np.array([1.0, 0.0, 0.2, 0.0, 0.0, 0.0])
    out = np.empty(6)
    coriolis_vector(nu, pack_vehicle(mares), out)
    munk = (mares.added_mass.X_udot - mares.added_mass.Z_wdot) * 1.0 * 0.2
    assert -out[4] == pytest.approx(munk, rel=1e-12)
    assert -out[4] > 0


@settings(max_examples=200, deadline=None)
@given(phi=angle, theta=st.floats(-1.5, 1.5), psi=angle)
def test_rotation_is_orthonormal(phi, theta, psi):
    rotation = rotation_matrix(phi, theta, psi)
    assert np.abs(rotation @ rotation.T - np.eye(3)).max() <= 1e-12
    assert np.linalg.det(rotation) == pytest.approx(1.0, abs=1e-12)


@settings(max_examples=100, deadline=None)
@given(phi=angle, theta=st.floats(-1.5, 1.5), psi=angle, nu=nu_strategy)
def test_pose_rate_is_rotation_and_euler_rates_plus_current(phi, theta, psi, nu):
    current = np.array([0.2, -0.3, 0.05])
    out = np.empty(6)
    pose_rate(np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi), nu, current, out)
    assert np.allclose(out[:3], rotation_matrix(phi, theta, psi) @ nu[:3] + current, atol=1e-12)
    assert np.allclose(out[3:], euler_rate_matrix(phi, theta) @ nu[3:], rtol=1e-12, atol=1e-11)


def test_rotation_follows_zyx_order():
    """J = Rz(psi) Ry(theta) Rx(phi): a body x axis pitched up 30 deg and turned 90 deg points east and up."""
    rotation = rotation_matrix(0.0, np.radians(30.0), np.radians(90.0))
    assert np.allclose(rotation @ [1.0, 0.0, 0.0], [0.0, np.cos(np.radians(30.0)), -0.5], atol=1e-15)


def test_restoring_vanishes_upright_and_rights_the_vehicle(mares):
    params = pack_vehicle(mares)
    out = np.empty(6)
    restoring_vector(10.0, 1.0, 0.0, 1.0, 0.0, params, out)
    # g enters eq. (4) with a minus sign: the force -g = (0, 0, -3) N is B - W pushing up (z is down)
    assert np.allclose(out, [0, 0, 3.0, 0, 0, 0], atol=1e-12)
    theta = np.radians(10.0)
    restoring_vector(10.0, 1.0, 0.0, np.cos(theta), np.sin(theta), params, out)
    weight = mares.rigid_body.weight
    assert out[4] == pytest.approx(0.02 * weight * np.sin(theta), rel=1e-12)  # -g_5 < 0: nose pushed back down


def test_allocation_matrix_of_mares(mares):
    allocation = thrust_allocation_matrix(mares.thrusters_in_order())
    expected = np.array([
        [1, 1, 0, 0],
        [0, 0, 0, 0],
        [0, 0, 1, 1],
        [0, 0, 0, 0],
        [0, 0, -0.5, 0.5],
        [0.1, -0.1, 0, 0],
    ])
    assert np.allclose(allocation, expected, atol=1e-15)


@pytest.mark.parametrize("angle_in, expected", [(np.pi, np.pi), (-np.pi, np.pi), (3 * np.pi / 2, -np.pi / 2),
                                                (-7.0, -7.0 + 2 * np.pi), (0.25, 0.25)])
def test_wrap_angle(angle_in, expected):
    assert wrap_angle(angle_in) == pytest.approx(expected, abs=1e-12)


def test_buoyancy_fades_as_the_hull_leaves_the_water(mares):
    params = pack_vehicle(mares)
    out = np.empty(6)
    buoyancy, weight = mares.rigid_body.buoyancy, mares.rigid_body.weight
    for depth, fraction in ((0.1, 1.0), (0.0, 0.5), (-0.05, 0.25), (-0.2, 0.0)):
        restoring_vector(depth, 1.0, 0.0, 1.0, 0.0, params, out)
        assert out[2] == pytest.approx(-(weight - fraction * buoyancy), rel=1e-12)
