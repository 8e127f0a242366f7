"""Ocean current: constant and Gauss-Markov profiles, their interpolation and their seeding."""

from __future__ import annotations

import numpy as np
import pytest

from maresim.model.current import CurrentProfile, current_at
from maresim.model.plant import initial_state
from maresim.sim.openloop import run_thrust_schedule


def _profile(seed, duration=20000.0):
    return CurrentProfile.gauss_markov(mean_velocity=(0.2, 0.3, 0.0), speed_sigma=0.05, direction_sigma_deg=10.0,
                                      time_constant=300.0, duration=duration, rng=np.random.default_rng(seed))


def test_same_seed_same_current_and_different_seed_different_current():
    assert np.array_equal(_profile(7).velocities, _profile(7).velocities)
    assert not np.allclose(_profile(7).velocities, _profile(8).velocities)


def test_gauss_markov_statistics_match_their_parameters():
    profile = _profile(3, duration=500000.0)
    speed = np.hypot(profile.velocities[:, 0], profile.velocities[:, 1])
    direction = np.degrees(np.arctan2(profile.velocities[:, 1], profile.velocities[:, 0]))
    mean_speed, mean_direction = np.hypot(0.2, 0.3), np.degrees(np.arctan2(0.3, 0.2))
    assert speed.mean() == pytest.approx(mean_speed, abs=0.005)
    assert speed.std() == pytest.approx(0.05, rel=0.1)
    assert direction.std() == pytest.approx(10.0, rel=0.1)
    assert direction.mean() == pytest.approx(mean_direction, abs=1.0)
    lag = 300  # one time constant at 1 s samples: correlation exp(-1)
    deviation = speed - speed.mean()
    correlation = (deviation[:-lag] @ deviation[lag:]) / (deviation @ deviation)
    assert correlation == pytest.approx(np.exp(-1.0), abs=0.06)
    assert np.all(profile.velocities[:, 2] == 0.0)


def test_current_is_interpolated_linearly_and_held_beyond_the_ends():
    profile = CurrentProfile(times=np.array([0.0, 10.0]), velocities=np.array([[0.0, 0.0, 0.0], [1.0, -2.0, 0.5]]))
    out = np.empty(3)
    current_at(2.5, profile.times, profile.velocities, out)
    assert np.allclose(out, [0.25, -0.5, 0.125], atol=1e-15)
    current_at(50.0, profile.times, profile.velocities, out)
    assert np.allclose(out, [1.0, -2.0, 0.5], atol=1e-15)


def test_vehicle_at_rest_in_the_water_moves_with_a_varying_current(neutral_mares):
    profile = _profile(11, duration=200.0)
    log = run_thrust_schedule(neutral_mares, np.zeros((2000, 4)), start=initial_state(position=(0, 0, 5.0)),
                              current=profile)
    drift_x = np.trapezoid(profile.velocities[:201, 0], profile.times[:201])
    drift_y = np.trapezoid(profile.velocities[:201, 1], profile.times[:201])
    assert log["x"][-1] == pytest.approx(drift_x, abs=1e-6)
    assert log["y"][-1] == pytest.approx(drift_y, abs=1e-6)
