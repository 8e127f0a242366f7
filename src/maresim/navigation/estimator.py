"""The estimator in the loop, around the Kalman filter of :mod:`maresim.navigation.kalman`: the acoustic
fixes applied at their time of validity (the latency replay), the velocity sensor's aiding, the process
model between fixes, and what the log shows of the estimate.

The kernels take the filter's state and covariance, the latency history (a row per tick of latency: the
true position the fix measures, the filter before the tick, the water velocity it was predicted with) and
the estimator's settings as numbers; the loop (maresim.sim.closed_loop) owns the vectors.
"""

from __future__ import annotations

import numpy as np

from ..compiled import inline_kernel, kernel
from ..layout import Layout, publish
from ..model.kinematics import body_to_earth
from ..model.plant import state_derivative
from ..sensing.draws import (
    FIX_ACCEPTED, FIX_ARRIVAL_TICK, FIX_LOST, FIX_LOST_FLAG, FIX_NOISE_X, FIX_NOISE_Y, FIX_OUTLIER_FLAG, FIX_REJECTED,
    FIX_RESET, FIX_VALID_TICK,
)
from .kalman import kf_predict, kf_reset, kf_update_current, kf_update_position

#: What the log shows of the fixes of a tick (the last one of the tick), in the log's column order.
FIX_LOG = Layout("fix log", F_X=1, F_Y=1, F_STATUS=1, F_INNOVATION=1, F_OUTLIER=1)
#: What the log shows of the estimate, in the log's column order.
ESTIMATE_LOG = Layout("estimate log", X_EST=1, Y_EST=1, VX_EST=1, VY_EST=1, CURRENT_X_EST=1, CURRENT_Y_EST=1,
                      SIGMA_X=1, SIGMA_Y=1)
publish(globals(), FIX_LOG.offsets)
publish(globals(), ESTIMATE_LOG.offsets)
FIX_LOG_SIZE, ESTIMATE_LOG_SIZE = FIX_LOG.size, ESTIMATE_LOG.size  # as constants the loop compiles in


@kernel
def water_velocity_earth(attitude_and_velocity):
    """(north, east) of the velocity through the water: body velocity [6:9] turned by the attitude [3:6]."""
    a = attitude_and_velocity
    north, east, _ = body_to_earth(np.cos(a[3]), np.sin(a[3]), np.cos(a[4]), np.sin(a[4]), np.cos(a[5]),
                                   np.sin(a[5]), a[6], a[7], a[8])
    return north, east


@kernel
def apply_fixes(tick, fixes, next_fix, rejections, truth_history, filter_state, covariance, history_state,
                history_cov, history_input, fix_sigma, gate, max_rejections, initial_current_sigma, position_noise,
                current_noise, period, fix_log):
    """Apply every fix arriving at ``tick`` at its time of validity, replaying the predictions since then;
    the last one goes into ``fix_log`` (FIX_LOG). Returns (next fix, rejections in a row); after
    ``max_rejections`` in a row the next fix re-initialises the filter (kf_reset)."""
    size = history_state.shape[0]
    while next_fix < fixes.shape[0] and fixes[next_fix, FIX_ARRIVAL_TICK] <= tick:
        fix = fixes[next_fix]
        next_fix += 1
        if fix[FIX_LOST_FLAG] == 1.0:
            fix_log[F_STATUS] = FIX_LOST
            continue
        valid = int(fix[FIX_VALID_TICK])
        slot = valid % size
        fix_x = truth_history[slot, 0] + fix[FIX_NOISE_X]
        fix_y = truth_history[slot, 1] + fix[FIX_NOISE_Y]
        if valid < tick:  # rewind to the time of validity
            filter_state[:] = history_state[slot]
            covariance[:, :] = history_cov[slot]
        accepted, innovation = kf_update_position(filter_state, covariance, fix_x, fix_y, fix_sigma, gate)
        status = FIX_ACCEPTED if accepted else FIX_REJECTED
        rejections = 0 if accepted else rejections + 1
        if rejections > max_rejections:
            kf_reset(filter_state, covariance, fix_x, fix_y, fix_sigma, initial_current_sigma)
            status, rejections = FIX_RESET, 0
        for past in range(valid, tick):  # replay the predictions since then
            history_state[past % size] = filter_state
            history_cov[past % size] = covariance
            kf_predict(filter_state, covariance, history_input[past % size, 0], history_input[past % size, 1],
                       period, position_noise, current_noise)
        fix_log[F_X], fix_log[F_Y] = fix_x, fix_y
        fix_log[F_STATUS] = status
        fix_log[F_INNOVATION] = innovation
        fix_log[F_OUTLIER] = fix[FIX_OUTLIER_FLAG]
    return next_fix, rejections


@inline_kernel
def apply_velocity_samples(tick, velocity_samples, next_velocity, state, nav, current, model_state, filter_state,
                           covariance, ground_referenced, sigma):
    """The velocity sensor's samples due by ``tick`` (truth plus its drawn noise): ground-referenced, a
    measurement of the current; water-referenced, the body velocity through the water the model then
    uses. Returns the next sample's index."""
    while next_velocity < velocity_samples.shape[0] and velocity_samples[next_velocity, 0] <= tick:
        sample = velocity_samples[next_velocity]
        next_velocity += 1
        if ground_referenced:
            ground_north, ground_east = water_velocity_earth(state)
            water_north, water_east = water_velocity_earth(nav)
            kf_update_current(filter_state, covariance, ground_north + current[0] + sample[1] - water_north,
                              ground_east + current[1] + sample[2] - water_east, sigma)
        else:
            model_state[6], model_state[7] = state[6] + sample[1], state[7] + sample[2]
            nav[6], nav[7] = model_state[6], model_state[7]
    return next_velocity


@inline_kernel
def log_estimate(filter_state, covariance, water_north, water_east, estimate_log):
    """``estimate_log`` (ESTIMATE_LOG): position, ground velocity (water velocity + current), current, 1 sigma."""
    estimate_log[X_EST], estimate_log[Y_EST] = filter_state[0], filter_state[1]
    estimate_log[VX_EST], estimate_log[VY_EST] = water_north + filter_state[2], water_east + filter_state[3]
    estimate_log[CURRENT_X_EST], estimate_log[CURRENT_Y_EST] = filter_state[2], filter_state[3]
    estimate_log[SIGMA_X], estimate_log[SIGMA_Y] = np.sqrt(covariance[0, 0]), np.sqrt(covariance[1, 1])


@inline_kernel
def predict(t, nav, applied, model_state, model_rate, unit_efficiency, zero_current_times, zero_current, vehicle,
            work, period, filter_state, covariance, water_north, water_east, position_noise, current_noise):
    """The process model between fixes: the estimator's own velocity through the water, one explicit Euler
    step of eq. (4) on the nominal model driven by the applied thrust and the measured attitude and rates
    (the velocity's time constants are seconds, the control period 0.01 s), and the filter's prediction
    with the water velocity of this tick."""
    for i in range(6):
        model_state[i] = nav[i]
    for i in range(3, 6):
        model_state[6 + i] = nav[6 + i]
    for i in range(4):
        model_state[12 + i] = applied[i]
    state_derivative(t, model_state, applied, unit_efficiency, zero_current_times, zero_current, vehicle, work,
                     model_rate)
    for i in range(6):
        model_state[6 + i] += period * model_rate[6 + i]
    kf_predict(filter_state, covariance, water_north, water_east, period, position_noise, current_noise)
