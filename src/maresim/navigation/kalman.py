"""The horizontal position estimator: a linear Kalman filter with known attitude.

State s = [x, y, c_x, c_y]: north and east position and the current (earth frame). Between fixes it
predicts with the vehicle's velocity through the water, taken from the nominal model of eq. (4)
driven by the commanded thrust and the measured attitude and rates, rotated to the earth frame by
the measured attitude (hence linear: the heading is known):

    x_{k+1} = x_k + dt (v_water,x + c_x),   c_{k+1} = c_k,

with white process noise of densities ``position_noise`` (on the position: the model's velocity
error) and ``current_noise`` (on the current: a slowly varying current). Each acoustic fix updates
the position; a fix whose normalised innovation sqrt(nu^T S^-1 nu) exceeds the gate (4 by default:
a good fix does so about 3 times in 10,000) is rejected. A fix that arrives late is applied at its
time of validity and the filter replays the predictions since then (latency-aware update). The
covariance grows during outages, by the process noise. The current estimate feeds eq. (60) and the
ground velocity estimate is v_water + c.

A gate alone can lock a filter out for good: when the model's velocity is wrong (a thruster that has
failed, a bad model) the estimate drifts, every fix then falls beyond the gate and none can bring it
back. So after ``max_rejections`` rejections in a row the filter is re-initialised on the next fix
(:func:`kf_reset`): position from the fix, the current's uncertainty back to its initial value. Five
wild fixes in a row happen about 3 times in 10 million at 5 % outliers.

``ESTIMATOR`` declares it for the loop (:mod:`maresim.navigation.contract`), as the estimator ``kalman``.
"""

from __future__ import annotations

import numpy as np

from ..compiled import inline_kernel
from ..sensing.draws import FIX_ACCEPTED, FIX_REJECTED
from .contract import Estimator, FixMeasurement, Tuning, ignore_range, nothing_to_reopen


@inline_kernel
def kf_initialise(state, covariance, x, y, position_sigma, current_sigma):
    state[0], state[1], state[2], state[3] = x, y, 0.0, 0.0
    for i in range(4):
        for j in range(4):
            covariance[i, j] = 0.0
    covariance[0, 0] = covariance[1, 1] = position_sigma * position_sigma
    covariance[2, 2] = covariance[3, 3] = current_sigma * current_sigma


@inline_kernel
def kf_reset(state, covariance, fix, current_sigma):
    """Re-initialise on a fix (a FIX_MEASUREMENT): position from it, with its covariance, the current estimate
    kept but its variance back to current_sigma^2, no other correlation."""
    state[0], state[1] = fix[FixMeasurement.X], fix[FixMeasurement.Y]
    for i in range(4):
        for j in range(4):
            covariance[i, j] = 0.0
    covariance[0, 0], covariance[1, 1] = fix[FixMeasurement.VARIANCE_X], fix[FixMeasurement.VARIANCE_Y]
    covariance[0, 1] = covariance[1, 0] = fix[FixMeasurement.COVARIANCE_XY]
    covariance[2, 2] = covariance[3, 3] = current_sigma * current_sigma


@inline_kernel
def kf_predict(state, covariance, water_x, water_y, dt, position_noise, current_noise):
    """One prediction step of dt with the velocity through the water (earth frame)."""
    state[0] += dt * (water_x + state[2])
    state[1] += dt * (water_y + state[3])
    # P <- F P F^T + Q with F = [[I, dt I], [0, I]]
    for axis in range(2):
        p, c = axis, axis + 2
        for other in range(4):
            covariance[p, other] += dt * covariance[c, other]
        for other in range(4):
            covariance[other, p] += dt * covariance[other, c]
    q_position = position_noise * position_noise * dt
    q_current = current_noise * current_noise * dt
    covariance[0, 0] += q_position
    covariance[1, 1] += q_position
    covariance[2, 2] += q_current
    covariance[3, 3] += q_current


@inline_kernel
def _update(state, covariance, first, innovation_x, innovation_y, variance_x, covariance_xy, variance_y, gate):
    """Update with a measurement of state[first:first+2] whose error has the covariance [[variance_x,
    covariance_xy], [covariance_xy, variance_y]]; returns (accepted, normalised innovation)."""
    a = covariance[first, first] + variance_x
    b = covariance[first, first + 1] + covariance_xy
    d = covariance[first + 1, first + 1] + variance_y
    determinant = a * d - b * b
    inv_a, inv_b, inv_d = d / determinant, -b / determinant, a / determinant
    distance = np.sqrt(innovation_x * (inv_a * innovation_x + inv_b * innovation_y)
                       + innovation_y * (inv_b * innovation_x + inv_d * innovation_y))
    if distance > gate:
        return False, distance
    gain = np.empty((4, 2))
    for i in range(4):
        p0, p1 = covariance[i, first], covariance[i, first + 1]
        gain[i, 0] = p0 * inv_a + p1 * inv_b
        gain[i, 1] = p0 * inv_b + p1 * inv_d
    for i in range(4):
        state[i] += gain[i, 0] * innovation_x + gain[i, 1] * innovation_y
    # Joseph form: P <- (I - K H) P (I - K H)^T + K R K^T, with H selecting [first, first + 1]. K R K^T is
    # summed as its part of equal variances (variance_y I) and the rest, which is zero for a measurement of
    # equal variances and no correlation: such a one is computed to the bit as it was before R had a shape.
    excess = variance_x - variance_y
    reduced = np.empty((4, 4))
    for i in range(4):
        for j in range(4):
            reduced[i, j] = covariance[i, j] - gain[i, 0] * covariance[first, j] - gain[i, 1] * covariance[first + 1, j]
    for i in range(4):
        for j in range(4):
            covariance[i, j] = (reduced[i, j] - reduced[i, first] * gain[j, 0] - reduced[i, first + 1] * gain[j, 1]
                                + variance_y * (gain[i, 0] * gain[j, 0] + gain[i, 1] * gain[j, 1])
                                + (excess * gain[i, 0] * gain[j, 0]
                                   + covariance_xy * (gain[i, 0] * gain[j, 1] + gain[i, 1] * gain[j, 0])))
    return True, distance


@inline_kernel
def kf_update_position(state, covariance, fix, gate):
    """Update with an acoustic fix (a FIX_MEASUREMENT: where, and its error covariance); returns (accepted,
    normalised innovation)."""
    return _update(state, covariance, 0, fix[FixMeasurement.X] - state[0], fix[FixMeasurement.Y] - state[1],
                   fix[FixMeasurement.VARIANCE_X], fix[FixMeasurement.COVARIANCE_XY], fix[FixMeasurement.VARIANCE_Y],
                   gate)


@inline_kernel
def kf_update_current(state, covariance, current_x, current_y, sigma):
    """Update with a measurement of the current (ground velocity minus velocity through the water)."""
    variance = sigma * sigma
    return _update(state, covariance, 2, current_x - state[2], current_y - state[3], variance, 0.0, variance, np.inf)


# --- the estimator's kernels (maresim.navigation.contract) ----------------------------------------------


@inline_kernel
def _initialise(state, covariance, x, y, tuning):
    kf_initialise(state, covariance, x, y, tuning[Tuning.INITIAL_SIGMA], tuning[Tuning.INITIAL_CURRENT_SIGMA])


@inline_kernel
def _predict(state, covariance, water_north, water_east, dt, tuning):
    kf_predict(state, covariance, water_north, water_east, dt, tuning[Tuning.POSITION_NOISE],
               tuning[Tuning.CURRENT_NOISE])


@inline_kernel
def _correct(state, covariance, fix, tuning):
    accepted, innovation = kf_update_position(state, covariance, fix, tuning[Tuning.GATE])
    return (FIX_ACCEPTED if accepted else FIX_REJECTED), innovation


@inline_kernel
def _correct_current(state, covariance, current_x, current_y, tuning):
    kf_update_current(state, covariance, current_x, current_y, tuning[Tuning.VELOCITY_SIGMA])


@inline_kernel
def _reset(state, covariance, fix, tuning):
    kf_reset(state, covariance, fix, tuning[Tuning.INITIAL_CURRENT_SIGMA])


@inline_kernel
def _position(state):
    return state[0], state[1]


@inline_kernel
def _current(state):
    return state[2], state[3]


@inline_kernel
def _position_variance(covariance):
    return covariance[0, 0], covariance[1, 1]


ESTIMATOR = Estimator(
    name="kalman", takes=("fixes",),
    description="a Kalman filter of the position and the current, corrected by every fix it accepts",
    state_size=4, covariance_size=4, initialise=_initialise, predict=_predict, correct=_correct,
    correct_current=_correct_current, reset=_reset, correct_range=ignore_range, reopen=nothing_to_reopen,
    position=_position, current=_current, position_variance=_position_variance,
)
