"""The estimator in the loop, around the estimator a mission chose (:mod:`maresim.navigation.registry`): the
position fixes applied at their time of validity (the latency replay) with the rejections in a row, the
velocity sensor's aiding (both read from the samples table, maresim.sensing.table, at their sensor's
address), the process model between fixes, and what the log shows of the estimate. Every estimator's own
kernels are called through the registry's dispatch on its ``code``.

The kernels take the estimator's state and covariance, the latency history (a row per tick of latency: the
true position the fix measures, the estimate before the tick, the water velocity it was predicted with) and
the estimator's tuning (TUNING); the loop (maresim.sim.closed_loop) owns the vectors.
"""

from __future__ import annotations

import numpy as np

from ..compiled import inline_kernel, kernel
from ..layout import Fields, Layout
from ..model.kinematics import PITCH_SLOT, ROLL_SLOT, YAW_SLOT, body_to_earth, cos_sin
from ..model.plant import velocity_rate
from ..sensing.draws import FIX_LOST, FIX_REJECTED, FIX_RESET
from ..sensing.registry import FIX_SENSOR, VELOCITY_SENSOR
from ..sensing.table import Sample, SensorRow, arrived
from .contract import FixMeasurement, Tuning
from .registry import (
    estimator_correct, estimator_correct_current, estimator_current, estimator_position,
    estimator_position_variance, estimator_predict, estimator_reset,
)


class FixLog(Fields):
    """What the log shows of the fixes of a tick (the last one of the tick), in the log's column order."""

    X = 1
    Y = 1
    STATUS = 1
    INNOVATION = 1
    OUTLIER = 1


FIX_LOG = Layout.of("fix log", FixLog)


class EstimateLog(Fields):
    """What the log shows of the estimate, in the log's column order: every estimator's, from its accessors."""

    X_EST = 1
    Y_EST = 1
    VX_EST = 1
    VY_EST = 1
    CURRENT_X_EST = 1
    CURRENT_Y_EST = 1
    SIGMA_X = 1
    SIGMA_Y = 1


ESTIMATE_LOG = Layout.of("estimate log", EstimateLog)
FIX_LOG_SIZE, ESTIMATE_LOG_SIZE = FIX_LOG.size, ESTIMATE_LOG.size  # as constants the loop compiles in


@inline_kernel
def water_velocity_and_attitude(attitude_and_velocity, memo):
    """(north, east) of the velocity through the water: body velocity [6:9] turned by the attitude [3:6]; and
    the cosines and sines of roll and pitch it was turned with, (cphi, sphi, ctheta, stheta) (the process
    model's: :func:`predict`). The cosines and sines through the attitude memo ``memo``
    (maresim.model.kinematics.cos_sin: the controllers and the plant read them from it)."""
    a = attitude_and_velocity
    cphi, sphi = cos_sin(memo, ROLL_SLOT, a[3])
    cth, sth = cos_sin(memo, PITCH_SLOT, a[4])
    cpsi, spsi = cos_sin(memo, YAW_SLOT, a[5])
    north, east, _ = body_to_earth(cphi, sphi, cth, sth, cpsi, spsi, a[6], a[7], a[8])
    return north, east, (cphi, sphi, cth, sth)


@inline_kernel
def water_velocity_earth(attitude_and_velocity):
    """(north, east) of the velocity through the water: body velocity [6:9] turned by the attitude [3:6]."""
    a = attitude_and_velocity
    cphi, sphi, cth, sth = np.cos(a[3]), np.sin(a[3]), np.cos(a[4]), np.sin(a[4])
    north, east, _ = body_to_earth(cphi, sphi, cth, sth, np.cos(a[5]), np.sin(a[5]), a[6], a[7], a[8])
    return north, east


@inline_kernel
def save_estimate(slot, filter_state, covariance, history_state, history_cov):
    """Row ``slot`` of the history := the estimate (state, then the covariance row-major)."""
    for i in range(filter_state.shape[0]):
        history_state[slot, i] = filter_state[i]
    size = covariance.shape[0]
    for i in range(size):
        for j in range(size):
            history_cov[slot, size * i + j] = covariance[i, j]


@inline_kernel
def _restore(slot, filter_state, covariance, history_state, history_cov):
    """The estimate := row ``slot`` of the history."""
    for i in range(filter_state.shape[0]):
        filter_state[i] = history_state[slot, i]
    size = covariance.shape[0]
    for i in range(size):
        for j in range(size):
            covariance[i, j] = history_cov[slot, size * i + j]


@inline_kernel
def remember(tick, sensors, samples, next_valid, filter_state, covariance, history_state, history_cov):
    """Keep the estimate before ``tick`` in the history if a fix describes this tick (a late fix rewinds to
    it); the other rows are never read. ``next_valid``: the first fix not taken before ``tick`` (the fixes
    are in the order they are taken); returns it for the next tick."""
    address, count = int(sensors[FIX_SENSOR, SensorRow.ADDRESS]), int(sensors[FIX_SENSOR, SensorRow.COUNT])
    while next_valid < count and samples[address + next_valid, Sample.VALID] < tick:
        next_valid += 1
    if next_valid < count and samples[address + next_valid, Sample.VALID] == tick:
        save_estimate(tick % history_state.shape[0], filter_state, covariance, history_state, history_cov)
    return next_valid


@inline_kernel
def apply_fixes(code, tick, sensors, samples, next_fix, rejections, truth_history, filter_state, covariance,
                history_state, history_cov, history_input, tuning, period, fix, fix_log):
    """Apply every fix of the position-fix sensor arriving at ``tick`` at its time of validity (take_fix): the
    true position then plus the sample's drawn error, of variance FIX_SIGMA^2 per axis; ``fix`` is the scratch
    FIX_MEASUREMENT vector they are offered in. Returns (next fix, rejections in a row). A tick without a fix
    (most of them) costs a comparison, not a call."""
    if arrived(sensors, samples, FIX_SENSOR, next_fix, tick) >= 0:
        return _apply_due_fixes(code, tick, sensors, samples, next_fix, rejections, truth_history, filter_state,
                                covariance, history_state, history_cov, history_input, tuning, period, fix, fix_log)
    return next_fix, rejections


@kernel
def _apply_due_fixes(code, tick, sensors, samples, next_fix, rejections, truth_history, filter_state, covariance,
                     history_state, history_cov, history_input, tuning, period, fix, fix_log):
    """apply_fixes on a tick some fix arrives at."""
    size = history_state.shape[0]
    row = arrived(sensors, samples, FIX_SENSOR, next_fix, tick)
    while row >= 0:
        sample = samples[row]
        next_fix += 1
        row = arrived(sensors, samples, FIX_SENSOR, next_fix, tick)
        if sample[Sample.LOST] == 1.0:
            fix_log[FixLog.STATUS] = FIX_LOST
            continue
        valid = int(sample[Sample.VALID])
        slot = valid % size
        fix[FixMeasurement.X] = truth_history[slot, 0] + sample[Sample.VALUES]
        fix[FixMeasurement.Y] = truth_history[slot, 1] + sample[Sample.VALUES + 1]
        variance = tuning[Tuning.FIX_SIGMA] * tuning[Tuning.FIX_SIGMA]
        fix[FixMeasurement.VARIANCE_X] = fix[FixMeasurement.VARIANCE_Y] = variance
        fix[FixMeasurement.COVARIANCE_XY] = 0.0
        _, _, rejections = take_fix(code, tick, valid, fix, sample[Sample.OUTLIER], rejections, filter_state,
                                    covariance, history_state, history_cov, history_input, tuning, period, fix_log)
    return next_fix, rejections


@inline_kernel
def take_fix(code, tick, valid, fix, outlier, rejections, filter_state, covariance, history_state, history_cov,
             history_input, tuning, period, fix_log):
    """One fix (a FIX_MEASUREMENT) arriving at ``tick``, applied at its time of validity, tick ``valid``: the
    estimate rewound to the one kept in the history then, corrected (after ``max_rejections`` rejections in a
    row, re-initialised on it: its reset), and the predictions since replayed, each estimate kept again (the one
    of ``tick`` too: a fix valid now, kept before this one came, would rewind to an estimate without it). Into
    ``fix_log`` (FIX_LOG). Returns (status, normalised innovation, rejections in a row)."""
    size = history_state.shape[0]
    if valid < tick:  # rewind to the time of validity
        _restore(valid % size, filter_state, covariance, history_state, history_cov)
    status, innovation = estimator_correct(code, filter_state, covariance, fix, tuning)
    rejections = rejections + 1 if status == FIX_REJECTED else 0
    if rejections > tuning[Tuning.MAX_REJECTIONS]:
        estimator_reset(code, filter_state, covariance, fix, tuning)
        status, rejections = FIX_RESET, 0
    for past in range(valid, tick):  # replay the predictions since then
        save_estimate(past % size, filter_state, covariance, history_state, history_cov)
        estimator_predict(code, filter_state, covariance, history_input[past % size, 0],
                          history_input[past % size, 1], period, tuning)
    if valid < tick:
        save_estimate(tick % size, filter_state, covariance, history_state, history_cov)
    fix_log[FixLog.X], fix_log[FixLog.Y] = fix[FixMeasurement.X], fix[FixMeasurement.Y]
    fix_log[FixLog.STATUS] = status
    fix_log[FixLog.INNOVATION] = innovation
    fix_log[FixLog.OUTLIER] = outlier
    return status, innovation, rejections


@inline_kernel
def apply_velocity_samples(code, tick, sensors, samples, next_velocity, state, nav, current, model_state,
                           filter_state, covariance, ground_referenced, tuning):
    """The velocity sensor's samples arrived by ``tick`` (truth plus its drawn error; a lost one skipped):
    ground-referenced, a measurement of the current; water-referenced, the body velocity through the water
    (its MEASURES slots, u and v) the model then uses. Returns the next sample's index."""
    row = arrived(sensors, samples, VELOCITY_SENSOR, next_velocity, tick)
    while row >= 0:
        sample = samples[row]
        next_velocity += 1
        row = arrived(sensors, samples, VELOCITY_SENSOR, next_velocity, tick)
        if sample[Sample.LOST] == 1.0:
            continue
        if ground_referenced:
            ground_north, ground_east = water_velocity_earth(state)
            water_north, water_east = water_velocity_earth(nav)
            estimator_correct_current(code, filter_state, covariance,
                                      ground_north + current[0] + sample[Sample.VALUES] - water_north,
                                      ground_east + current[1] + sample[Sample.VALUES + 1] - water_east, tuning)
        else:
            u = int(sensors[VELOCITY_SENSOR, SensorRow.MEASURES])
            model_state[u] = state[u] + sample[Sample.VALUES]
            model_state[u + 1] = state[u + 1] + sample[Sample.VALUES + 1]
            nav[u], nav[u + 1] = model_state[u], model_state[u + 1]
    return next_velocity


@inline_kernel
def log_estimate(code, filter_state, covariance, water_north, water_east, estimate_log):
    """``estimate_log`` (ESTIMATE_LOG): position, ground velocity (water velocity + current), current, 1 sigma."""
    x, y = estimator_position(code, filter_state)
    current_x, current_y = estimator_current(code, filter_state)
    variance_x, variance_y = estimator_position_variance(code, covariance)
    estimate_log[EstimateLog.X_EST], estimate_log[EstimateLog.Y_EST] = x, y
    estimate_log[EstimateLog.VX_EST], estimate_log[EstimateLog.VY_EST] = water_north + current_x, water_east + current_y
    estimate_log[EstimateLog.CURRENT_X_EST], estimate_log[EstimateLog.CURRENT_Y_EST] = current_x, current_y
    estimate_log[EstimateLog.SIGMA_X], estimate_log[EstimateLog.SIGMA_Y] = np.sqrt(variance_x), np.sqrt(variance_y)


@inline_kernel
def largest_position_variance(code, covariance):
    """The larger of the variances of x and y (what the supervisor bounds)."""
    variance_x, variance_y = estimator_position_variance(code, covariance)
    return max(variance_x, variance_y)


@inline_kernel
def predict(code, nav, applied, model_state, model_rate, unit_efficiency, vehicle, attitude, work, period,
            filter_state, covariance, water_north, water_east, tuning):
    """The process model between fixes: the estimator's own velocity through the water, one explicit Euler
    step of eq. (4) on the nominal model driven by the applied thrust and the measured attitude and rates
    (the velocity's time constants are seconds, the control period 0.01 s), and the estimator's prediction
    with the water velocity of this tick. ``attitude``: the cosines and sines of the measured roll and pitch
    (water_velocity_and_attitude)."""
    for i in range(6):
        model_state[i] = nav[i]
    for i in range(3, 6):
        model_state[6 + i] = nav[6 + i]
    for i in range(4):
        model_state[12 + i] = applied[i]
    cphi, sphi, cth, sth = attitude
    velocity_rate(model_state, applied, unit_efficiency, vehicle, cphi, sphi, cth, sth, work, model_rate)
    for i in range(6):
        model_state[6 + i] += period * model_rate[6 + i]
    estimator_predict(code, filter_state, covariance, water_north, water_east, period, tuning)
