"""Dead reckoning: the position integrated from the process model's velocity through the water alone.

State s = [x, y] (north, east), covariance diag(var_x, var_y). It assumes still water (no current
estimate) and takes no fixes:

    x_{k+1} = x_k + dt v_water,x,      var_{k+1} = var_k + position_noise^2 dt,

from x_0 = the start position (with its initial error) and var_0 = initial_sigma^2, so that sigma(t) =
sqrt(initial_sigma^2 + position_noise^2 t) grows without bound and the supervisor's ``max_position_sigma``
ends a long enough mission. A ground-referenced velocity sensor is not used either (it measures the
current, which this estimator does not hold). A baseline for the Kalman filter, and the second
estimator of the contract (:mod:`maresim.navigation.contract`).
"""

from __future__ import annotations

import numpy as np

from ..compiled import inline_kernel
from ..sensing.draws import FIX_UNUSED
from .contract import Estimator, Tuning, ignore_range, nothing_to_reopen


@inline_kernel
def _initialise(state, covariance, x, y, tuning):
    state[0], state[1] = x, y
    variance = tuning[Tuning.INITIAL_SIGMA] * tuning[Tuning.INITIAL_SIGMA]
    covariance[0, 0], covariance[0, 1], covariance[1, 0], covariance[1, 1] = variance, 0.0, 0.0, variance


@inline_kernel
def _predict(state, covariance, water_north, water_east, dt, tuning):
    state[0] += dt * water_north
    state[1] += dt * water_east
    growth = tuning[Tuning.POSITION_NOISE] * tuning[Tuning.POSITION_NOISE] * dt
    covariance[0, 0] += growth
    covariance[1, 1] += growth


@inline_kernel
def _correct(state, covariance, fix, tuning):
    return FIX_UNUSED, np.nan


@inline_kernel
def _correct_current(state, covariance, current_x, current_y, tuning):
    pass


@inline_kernel
def _reset(state, covariance, fix, tuning):
    pass  # never called: no fix is ever rejected


@inline_kernel
def _position(state):
    return state[0], state[1]


@inline_kernel
def _current(state):
    return 0.0, 0.0


@inline_kernel
def _position_variance(covariance):
    return covariance[0, 0], covariance[1, 1]


ESTIMATOR = Estimator(
    name="dead_reckoning", takes=(),
    description="the model's velocity through the water integrated, in still water; "
    "takes no fixes, and its uncertainty grows by the process noise",
    state_size=2, covariance_size=2, initialise=_initialise, predict=_predict, correct=_correct,
    correct_current=_correct_current, reset=_reset, correct_range=ignore_range, reopen=nothing_to_reopen,
    position=_position, current=_current, position_variance=_position_variance,
)
