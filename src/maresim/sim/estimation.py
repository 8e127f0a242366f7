"""The estimator's three blocks of the control tick (maresim.sim.block): ``estimation`` at the start of a tick,
which takes the position fixes that arrive (the latency replay of maresim.navigation.estimator); ``navigation``
after every fix of the tick (USBL's come between: maresim.sim.usbl), which takes the velocity samples and sets
the position, the water velocity and the current the controllers read; and ``prediction`` at its end, the
process model's step once the tick's thrust is known. Without [positioning] the controllers read the true
position, velocity and current, and none of them does more."""

from __future__ import annotations

import numpy as np

from ..compiled import inline_kernel, view
from ..layout import Fields
from ..model.state import State
from .block import Block
from .settings import Settings
from .tables import Column
from ..sensing.draws import FIX_NONE
from ..navigation.estimator import (
    ESTIMATE_LOG_SIZE, FIX_LOG_SIZE, FixLog, apply_fixes, apply_velocity_samples, log_estimate, predict, remember,
    water_velocity_and_attitude,
)
from ..navigation.contract import FIX_MEASUREMENT_SIZE
from ..navigation.registry import estimator_current, estimator_initialise, estimator_position


class EstimationState(Fields):
    NEXT_FIX = 1  # the first fix not applied yet
    REJECTIONS = 1  # fixes rejected in a row
    NEXT_VELOCITY = 1  # the first velocity sample not applied yet
    NEXT_VALID = 1  # the first fix not taken yet (maresim.navigation.estimator.remember)
    FIX_MEASUREMENT = FIX_MEASUREMENT_SIZE  # the fix offered to the estimator (FixMeasurement)
    WATER_NORTH = 1  # the velocity through the water of the tick's process model (earth frame)
    WATER_EAST = 1
    ATTITUDE = 4  # the cosines and sines of roll and pitch it was turned with (cphi, sphi, ctheta, stheta)


@inline_kernel
def start(state, settings, estimator, tuning, filter_state, covariance, model_state):
    """The estimate at t = 0: the start position with its initial error, the process model at the start state."""
    estimator_initialise(estimator, filter_state, covariance, state[State.X] + settings[Settings.INITIAL_ERROR_X],
                         state[State.Y] + settings[Settings.INITIAL_ERROR_Y], tuning)
    for i in range(12):
        model_state[i] = state[i]


@inline_kernel
def tick(tick, row, state, positioning, estimator, tuning, period, sensors, samples, truth_history, history_state,
         history_cov, history_input, filter_state, covariance, nav, nav_current, current, estimation):
    """The fixes of the position-fix sensor due at ``tick`` into the estimate (their cursor is NEXT_FIX, which
    USBL's fixes share: a mission has one or the other); the tick's estimate and fix columns cleared. Without
    [positioning] the controllers read the true position, velocity and current (into ``nav`` and
    ``nav_current``)."""
    for i in range(Column.ESTIMATE, Column.SUPERVISOR):
        row[i] = np.nan
    row[Column.FIX + FixLog.STATUS] = FIX_NONE
    if not positioning:
        nav[State.X], nav[State.Y] = state[State.X], state[State.Y]
        for i in range(3):
            nav[6 + i] = state[6 + i]
            nav_current[i] = current[i]
        return
    h = truth_history.shape[0]
    truth_history[tick % h, 0], truth_history[tick % h, 1] = state[State.X], state[State.Y]
    estimation[EstimationState.NEXT_VALID] = remember(
        tick, sensors, samples, int(estimation[EstimationState.NEXT_VALID]), filter_state, covariance, history_state,
        history_cov)
    next_fix, rejections = apply_fixes(
        estimator, tick, sensors, samples, int(estimation[EstimationState.NEXT_FIX]), int(estimation[EstimationState.REJECTIONS]),
        truth_history, filter_state, covariance, history_state, history_cov, history_input, tuning, period,
        view(estimation, EstimationState.FIX_MEASUREMENT, FIX_MEASUREMENT_SIZE), view(row, Column.FIX, FIX_LOG_SIZE))
    estimation[EstimationState.NEXT_FIX], estimation[EstimationState.REJECTIONS] = next_fix, rejections


@inline_kernel
def navigation_tick(tick, row, settings, positioning, estimator, tuning, sensors, samples, state, filter_state,
                    covariance, nav, nav_current, current, model_state, attitude_memo, estimation):
    """After the tick's fixes (estimation's, then USBL's): the velocity samples due at ``tick`` into the estimate;
    x, y, u, v, w and the current the controllers read into ``nav`` and ``nav_current``; the estimate logged.
    Without [positioning] the estimation block has set them from the truth."""
    if not positioning:
        return
    for i in range(3):
        nav[6 + i] = model_state[6 + i]
    estimation[EstimationState.NEXT_VELOCITY] = apply_velocity_samples(
        estimator, tick, sensors, samples, int(estimation[EstimationState.NEXT_VELOCITY]), state, nav, current,
        model_state, filter_state, covariance, settings[Settings.VELOCITY_GROUND] == 1.0, tuning)
    nav[State.X], nav[State.Y] = estimator_position(estimator, filter_state)
    nav_current[0], nav_current[1] = estimator_current(estimator, filter_state)
    water_north, water_east, attitude = water_velocity_and_attitude(nav, attitude_memo)
    estimation[EstimationState.WATER_NORTH], estimation[EstimationState.WATER_EAST] = water_north, water_east
    for i in range(4):
        estimation[EstimationState.ATTITUDE + i] = attitude[i]
    log_estimate(estimator, filter_state, covariance, water_north, water_east,
                 view(row, Column.ESTIMATE, ESTIMATE_LOG_SIZE))


@inline_kernel
def prediction_tick(tick, positioning, estimator, tuning, period, vehicle, nav, applied, model_state, model_rate,
                    unit_efficiency, work, filter_state, covariance, history_input, estimation):
    """The estimator's process model one control period ahead with the tick's thrust (maresim.navigation.estimator
    .predict), from the water velocity of the tick's estimation."""
    if not positioning:
        return
    water_north, water_east = estimation[EstimationState.WATER_NORTH], estimation[EstimationState.WATER_EAST]
    h = history_input.shape[0]
    history_input[tick % h, 0], history_input[tick % h, 1] = water_north, water_east
    a = EstimationState.ATTITUDE
    attitude = (estimation[a], estimation[a + 1], estimation[a + 2], estimation[a + 3])
    predict(estimator, nav, applied, model_state, model_rate, unit_efficiency, vehicle, attitude, work, period,
            filter_state, covariance, water_north, water_east, tuning)


ESTIMATION = Block(name="estimation", description="the position fixes into the estimate (the truth read "
                   "without positioning)", tick=tick, start=start, state=EstimationState,
                   columns=(Column.ESTIMATE, Column.FIX))
NAVIGATION = Block(name="navigation", description="velocity samples into the estimate: the position, velocity and "
                   "current the controllers read", tick=navigation_tick)
PREDICTION = Block(name="prediction", description="the estimator's process model one control period ahead",
                   tick=prediction_tick)
