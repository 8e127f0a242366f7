"""Runs that cannot go on stop with an error that says why, and keep what they produced."""

from __future__ import annotations

import numpy as np
import pytest

from maresim.errors import InputError, NonFiniteStateError, PitchSingularityError
from maresim.model.plant import initial_state
from maresim.sim.integrator import PlantSettings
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
