"""Runs that cannot go on stop with an error that says why, and keep what they produced."""

from __future__ import annotations

import numpy as np
import pytest

from maresim.errors import DivergedStateError, InputError, NonFiniteStateError, PitchSingularityError, SimulationError
from maresim.model.plant import initial_state
from maresim.model.vehicle_file import load_vehicle
from maresim.sim.integrator import PITCH_MARGIN_DEG, PLANT_STEP, PlantSettings, stop_error
from maresim.sim.openloop import piecewise_thrust, run_thrust_schedule


#: Deep enough that the surface plays no part.
DEEP = initial_state(position=(0.0, 0.0, 10.0))


def test_non_finite_state_stops_with_quantity_time_and_last_value(symmetric_mares):
    """A 5 s step makes RK4 unstable on the quadratic damping; the run stops before any NaN is logged."""
    settings = PlantSettings(step=5.0, control_period=5.0)
    with pytest.raises(NonFiniteStateError) as caught:
        run_thrust_schedule(symmetric_mares, piecewise_thrust([(0.0, [21.5, 21.5, 0.0, 0.0])], 100.0, 5.0),
                            start=initial_state(position=(0.0, 0.0, 10.0), velocity=(1.4, 0.0, 0.0)), settings=settings)
    error = caught.value
    assert error.time > 0
    assert str(error).startswith(f"the simulation stopped at t = {error.time:.3f} s: u (surge velocity) became "
                                 f"non-finite; its last finite value was ")
    partial = error.partial
    assert len(partial) >= 2 and np.all(np.isfinite(partial.data))
    assert partial.t[-1] == pytest.approx(error.time)


def test_pitch_near_ninety_degrees_stops_with_a_clear_error(mares):
    start = initial_state(position=(0.0, 0.0, 5.0), attitude=(0.0, np.radians(85.0), 0.0), angular_rate=(0, 1.0, 0))
    with pytest.raises(PitchSingularityError) as caught:
        run_thrust_schedule(mares, np.zeros((100, 4)), start=start, settings=PlantSettings(pitch_margin_deg=2.0))
    error = caught.value
    assert "pitch left the range +-88 deg" in str(error)
    assert "where the zyx Euler-angle rates become singular (margin 2 deg)" in str(error)
    assert np.degrees(np.abs(error.partial["theta"])).max() <= 88.0
    assert 0.0 < error.time < 1.0


@pytest.mark.parametrize("kwargs, message", [
    (dict(step=0.0), "plant settings: step = 0.0: must be > 0 s"),
    (dict(step=0.01, control_period=0.015), "plant settings: control_period = 0.015: must be a whole number of "
                                             "plant steps (step = 0.01 s)"),
    (dict(pitch_margin_deg=95.0), "plant settings: pitch_margin_deg = 95.0: must be in (0, 90) deg"),
])
def test_bad_plant_settings_are_refused(kwargs, message):
    with pytest.raises(InputError) as caught:
        PlantSettings(**kwargs)
    assert str(caught.value) == message


def test_a_state_that_diverges_is_named_instead_of_the_pitch(mares):
    """A vehicle with far too little inertia for its thrust: the pitch rate blows up in the first step and
    throws the pitch from 0 deg past the margin. The old report, "pitch left the range (last value 0.00
    deg)", blamed a pitch that never moved; the error must name the pitch rate."""
    tiny = load_vehicle("mares", overrides={
        "rigid_body.inertia": [[0.001, 0.0, 0.0], [0.0, 0.001, 0.0], [0.0, 0.0, 0.001]],
        "added_mass.K_pdot": -1e-6, "added_mass.M_qdot": -1e-6, "added_mass.N_rdot": -1e-6,
        "rigid_body.center_of_gravity": [0.0, 0.0, 0.0],
        **{f"thrusters[{i}].max_force": 1000.0 for i in range(4)},
    })
    with pytest.raises(DivergedStateError) as caught:
        run_thrust_schedule(tiny, np.tile([0.0, 0.0, 1000.0, -1000.0], (10, 1)), start=DEEP,
                            settings=PlantSettings(step=0.01, control_period=0.01))
    assert str(caught.value) == (
        "the simulation stopped at t = 0.000 s: the state diverged: q (pitch rate) jumped from 0 within one plant "
        "step of 0.01 s and threw the pitch from 0.00 deg past +-89 deg (a vehicle whose mass or inertia is far too "
        "small for its forces does this). The log up to t = 0.000 s is kept."
    )
    assert caught.value.partial["theta"].tolist() == [0.0, 0.0]


def test_a_non_finite_state_names_the_velocity_not_the_position_it_dragged_along(symmetric_mares):
    """With a 5 s step from 5 m/s, one RK4 step makes every pose and velocity entry non-finite at once; the
    old report named the first index, x (north position), whose rate is the velocity that blew up."""
    with pytest.raises(NonFiniteStateError) as caught:
        run_thrust_schedule(symmetric_mares, piecewise_thrust([(0.0, [21.5, 21.5, 0.0, 0.0])], 100.0, 5.0),
                            start=initial_state(position=(0.0, 0.0, 10.0), velocity=(5.0, 0.0, 0.0)),
                            settings=PlantSettings(step=5.0, control_period=5.0))
    assert "u (surge velocity) became non-finite" in str(caught.value)


def test_a_status_the_integrator_does_not_define_is_not_reported_as_pitch():
    """stop_error used to turn any status but NON_FINITE into a pitch error."""
    error = stop_error(99, -1, 1.5, initial_state(), PlantSettings())
    assert type(error) is SimulationError
    assert str(error) == ("the simulation stopped at t = 1.500 s with status 99, which the integrator does not "
                          "define. The log up to t = 1.500 s is kept.")


def test_the_default_plant_settings_are_the_declared_step_and_margin():
    """The mission check of the start pitch and the gains check of the control period derive from these."""
    settings = PlantSettings.for_control_period(0.1)
    assert (settings.step, settings.steps_per_tick, settings.pitch_margin_deg) == (PLANT_STEP, 10, PITCH_MARGIN_DEG)
    assert PlantSettings.for_control_period(0.004).step == 0.004
    assert np.degrees(settings.pitch_limit) == pytest.approx(90.0 - PITCH_MARGIN_DEG)
