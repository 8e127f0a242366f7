"""The alpha-beta tracker: a fixed-gain (steady-state) filter of the position and the current, per axis.

State s = [x, y, c_x, c_y, since_fix, since_velocity]: north and east position, the current (earth frame), and
the time (s) since the last fix and the last current measurement it applied. It predicts exactly as the Kalman
filter does (maresim.navigation.kalman.kf_predict: x_{k+1} = x_k + dt (v_water,x + c_x)), and corrects each axis
by fixed gains instead of the Kalman gain:

    r = z - x,     x <- x + alpha r,     c <- c + (beta / T) r,

with T the time since the last fix it applied. alpha and beta are the steady-state gains of the discrete white
noise acceleration model for the tracking index lambda = sigma_a T^2 / sigma_w (Bar-Shalom, Li and Kirubarajan,
*Estimation with Applications to Tracking and Navigation*, 2001, section 6.5, the alpha-beta filter): the
current as a random walk of density ``current_noise`` q changes by q sqrt(T) over T, which that model gives an
acceleration sigma_a = q / sqrt(T), so lambda = q T^(3/2) / sigma_w, sigma_w the fix's own standard deviation
on the axis. Of the two relations given there, lambda^2 = beta^2 / (1 - alpha) and beta = 2 (2 - alpha) -
4 sqrt(1 - alpha), u = sqrt(1 - alpha) solves 2 u^2 - (4 + lambda) u + 2 = 0: the smaller root, written
u = 4 / (4 + lambda + sqrt(lambda^2 + 8 lambda)) so that it does not cancel for a large lambda (an exact fix).
With regular fixes T and so the gains are constant; a lost fix lengthens T and the gains are those of the
longer interval (not the Kalman filter's transient). ``position_noise`` does not enter the gains: the classical
tracker has no noise on the position between fixes.

A ground-referenced velocity sensor measures the current: c <- c + g (m - c), the steady-state gain of a random
walk observed in white noise, g = (-l^2 + sqrt(l^4 + 4 l^2)) / 2 with l = q sqrt(D) / velocity_sigma, D the time
since the last one (the scalar Riccati equation's fixed point, solved by hand).

The variance it reports is the error covariance its fixed gains imply under the Kalman filter's model: predicted
as the Kalman filter's (the same process noise), and at each correction P <- (I - K H) P (I - K H)^T + K R K^T
with its own gain K (the Joseph form, valid for any gain, not only the optimal one). It converges to the steady
state of that recursion, never below the Kalman filter's for the same model; the supervisor's
``max_position_sigma`` bounds it as it bounds the others'. Each axis is corrected alone: the fix's x-y
correlation (a USBL fix's ellipse) is not used, and the covariance stays block-diagonal per axis. The gate
is the Kalman filter's, on sqrt(r_x^2 / S_x + r_y^2 / S_y) with S = P_xx + sigma_w^2 per axis, and a reset
after ``max_rejections`` in a row is the Kalman filter's (position from the fix, the current kept).

``ESTIMATOR`` declares it for the loop (maresim.navigation.contract), as the estimator ``alpha_beta``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..compiled import inline_kernel
from ..sensing.draws import FIX_ACCEPTED, FIX_REJECTED
from . import kalman
from .contract import FixMeasurement, Tuning
from .kalman import kf_initialise, kf_predict, kf_reset

#: The state's slots after the Kalman filter's four: the time since the last fix, and since the last current
#: measurement, it applied (s).
SINCE_FIX, SINCE_VELOCITY = 4, 5


@inline_kernel
def tracking_gains(index):
    """(alpha, beta) of the alpha-beta filter for the tracking index ``index`` (lambda >= 0; the module's
    docstring): 0, 0 for 0, tending to 1, 2 as it grows."""
    u = 4.0 / (4.0 + index + np.sqrt(index * (index + 8.0)))
    return 1.0 - u * u, 2.0 * (1.0 - u) * (1.0 - u)


@inline_kernel
def random_walk_gain(index):
    """The steady-state gain of a random walk observed in white noise, for the index l (process over measurement
    standard deviation per sample)."""
    square = index * index
    return 0.5 * (np.sqrt(square * square + 4.0 * square) - square)


@inline_kernel
def _correct_axis(state, covariance, axis, innovation, variance, elapsed, current_noise):
    """One axis's fixed-gain correction by a fix of error ``variance`` (m^2), ``elapsed`` s after the last one:
    the state, and the axis's 2 x 2 block (position ``axis``, current ``axis + 2``) in Joseph form."""
    if elapsed > 0.0:
        alpha, beta = tracking_gains(current_noise * elapsed * np.sqrt(elapsed) / np.sqrt(variance))
        gain_position, gain_current = alpha, beta / elapsed
    else:  # a second fix at the same instant: an interval of 0 gives no gain
        gain_position = gain_current = 0.0
    p, c = axis, axis + 2
    state[p] += gain_position * innovation
    state[c] += gain_current * innovation
    a, b, d = covariance[p, p], covariance[p, c], covariance[c, c]
    keep = 1.0 - gain_position
    covariance[p, p] = keep * keep * a + gain_position * gain_position * variance
    covariance[p, c] = covariance[c, p] = (keep * (b - gain_current * a)
                                           + gain_position * gain_current * variance)
    covariance[c, c] = (d - 2.0 * gain_current * b + gain_current * gain_current * a
                        + gain_current * gain_current * variance)


@inline_kernel
def _correct_current_axis(state, covariance, axis, measured, variance, elapsed, current_noise):
    """One axis's fixed-gain correction of the current by a measurement of it of error ``variance``."""
    gain = random_walk_gain(current_noise * np.sqrt(elapsed) / np.sqrt(variance))
    c = axis + 2
    state[c] += gain * (measured - state[c])
    keep = 1.0 - gain
    covariance[axis, c] = covariance[c, axis] = keep * covariance[axis, c]
    covariance[c, c] = keep * keep * covariance[c, c] + gain * gain * variance


# --- the estimator's kernels (maresim.navigation.contract) ----------------------------------------------


@inline_kernel
def _initialise(state, covariance, x, y, tuning):
    kf_initialise(state, covariance, x, y, tuning[Tuning.INITIAL_SIGMA], tuning[Tuning.INITIAL_CURRENT_SIGMA])
    state[SINCE_FIX] = state[SINCE_VELOCITY] = 0.0


@inline_kernel
def _predict(state, covariance, water_north, water_east, dt, tuning):
    kf_predict(state, covariance, water_north, water_east, dt, tuning[Tuning.POSITION_NOISE],
               tuning[Tuning.CURRENT_NOISE])
    state[SINCE_FIX] += dt
    state[SINCE_VELOCITY] += dt


@inline_kernel
def _correct(state, covariance, fix, tuning):
    innovation_x, innovation_y = fix[FixMeasurement.X] - state[0], fix[FixMeasurement.Y] - state[1]
    variance_x, variance_y = fix[FixMeasurement.VARIANCE_X], fix[FixMeasurement.VARIANCE_Y]
    distance = np.sqrt(innovation_x * innovation_x / (covariance[0, 0] + variance_x)
                       + innovation_y * innovation_y / (covariance[1, 1] + variance_y))
    if distance > tuning[Tuning.GATE]:
        return FIX_REJECTED, distance
    elapsed, current_noise = state[SINCE_FIX], tuning[Tuning.CURRENT_NOISE]
    _correct_axis(state, covariance, 0, innovation_x, variance_x, elapsed, current_noise)
    _correct_axis(state, covariance, 1, innovation_y, variance_y, elapsed, current_noise)
    state[SINCE_FIX] = 0.0
    return FIX_ACCEPTED, distance


@inline_kernel
def _correct_current(state, covariance, current_x, current_y, tuning):
    variance, elapsed = tuning[Tuning.VELOCITY_SIGMA] * tuning[Tuning.VELOCITY_SIGMA], state[SINCE_VELOCITY]
    current_noise = tuning[Tuning.CURRENT_NOISE]
    _correct_current_axis(state, covariance, 0, current_x, variance, elapsed, current_noise)
    _correct_current_axis(state, covariance, 1, current_y, variance, elapsed, current_noise)
    state[SINCE_VELOCITY] = 0.0


@inline_kernel
def _reset(state, covariance, fix, tuning):
    kf_reset(state, covariance, fix, tuning[Tuning.INITIAL_CURRENT_SIGMA])
    covariance[0, 1] = covariance[1, 0] = 0.0  # the axes apart, as every correction keeps them
    state[SINCE_FIX] = 0.0


#: The Kalman filter's declaration with its own gains: its first four slots are the Kalman filter's state, so
#: the position, the current and the position's variance are read as the Kalman filter's.
ESTIMATOR = dataclasses.replace(
    kalman.ESTIMATOR, name="alpha_beta",
    description="a fixed-gain alpha-beta tracker of the position and the current (the steady-state gains of "
    "its tracking index), the Kalman filter's cheap baseline",
    state_size=6, initialise=_initialise, predict=_predict, correct=_correct, correct_current=_correct_current,
    reset=_reset,
)
