"""The range EKF: the Kalman filter of :mod:`maresim.navigation.kalman` corrected by acoustic ranges (LBL).

State s = [x, y, c_x, c_y] and its prediction, position fixes, current measurements and reset are the Kalman
filter's own (its kernels, imported). A range is what the vehicle computes from a two-way travel time to a seabed
beacon b = (b_x, b_y, b_z): half the path from its position at the interrogation to the beacon and back to its
position at the reception. With p = s[0:2] the position at the reception (the caller rewinds the filter to it),
d the estimate's own horizontal displacement from the interrogation to the reception (RangeMeasurement), z_e
and z_r the depths measured at the two instants, the measurement model is

    h(s) = 1/2 (|(p - d, z_e) - b| + |(p, z_r) - b|),

linearised at the estimate (an extended Kalman filter): H = [dh/dx, dh/dy, 0, 0], each leg contributing half its
unit vector from the beacon. The depth is not estimated (the depth sensor's), nor is the displacement (its
error is the estimate's velocity error over the travel time, a few centimetres at 1 m/s and 0.7 s, which the
process noise already holds). With the innovation nu = r - h(s) and S = H P H^T + sigma^2, the normalised
innovation is |nu| / sqrt(S), chi-square with one degree of freedom when the filter is consistent. The update
is the Kalman filter's, in Joseph form (P <- (I - K H) P (I - K H)^T + K sigma^2 K^T, K = P H^T / S).

The gate (after DUNE's, Navigation/AUV/Navigation through DUNE::Navigation::BasicNavigation, from Vaganay,
Leonard and Bellingham, "Outlier rejection for autonomous acoustic navigation", ICRA 1996). DUNE rejects a range
when nu^2 / (H P H^T + max(k, H P H^T)) reaches a threshold (6 in its AUV configuration), with k = k_0 + k_1 r^2
(10 m^2 and 0.001 there) at the expected range r: the measurement's own variance does not enter, a variance
floor growing with the range does; nothing in it depends on the time. Here the range's own variance does enter
(S, above), and the floor is on the standard deviation the gate is applied to: a range is rejected when

    |nu| > RANGE_GATE * max(sqrt(S), sqrt(RANGE_GATE_FLOOR^2 + (RANGE_GATE_SLOPE r)^2)),

r = h(s). The floor is for what the filter does not know of, a sound-speed error above all (c_err / c of the
range: 3 m/s is 0.6 m at 300 m, the slope's 0.002, the default). A reflected path is always longer, by metres
(the issue's 2-30 m). A constant part of the floor (RANGE_GATE_FLOOR, DUNE's k_0) is 0 by default: flown in the
loop (tests/test_lbl.py, 5 % multipath of 2-30 m path, 16 seeds), a floor of 1 m let a 3 m reflected reply in
while the filter converged from its 2 m start, and in 7 seeds of 16 the position RMS was over 1.2 times the clean
one, in one (seed 8) the filter locked onto the mirror image of two beacons, 400 m off; without it every seed
held within 1.12 times. The filter's own recovery is its reopening (below), not a wide gate. As measured by
tests/test_range_ekf.py in its own Python-driven simulation (100 runs, multipath from 60 s): the position RMS
1.13 times the clean one with a 1 m floor, 1.03 without (5.3 times without the gate); with multipath from the
first ping it lost 3 runs in 200 without the floor, 1 with it: an outlier taken before the current is known.

After MAX_REJECTIONS rejections in a row the caller calls :func:`reopen`: the position's variances increased by
INITIAL_SIGMA^2, the current's by INITIAL_CURRENT_SIGMA^2, every correlation cleared, the estimate kept; then it offers the range again. Count the
rejections in a row by beacon: a filter that has lost one beacon's ranges while another's still agree (the
common failure: the error along the one beacon's direction) never has MAX_REJECTIONS in a row over all ranges.
A reopen that does not take the range is followed, MAX_REJECTIONS later, by another one, wider: a filter whose
error is more than RANGE_GATE * INITIAL_SIGMA (1 % of starts from the prior, at 3 and 2 m) comes back.

The mirror ambiguity of two beacons. The ranges to two beacons A and B are the same from a position and from its
mirror image in the vertical plane through A and B: a range pair fixes the position up to that reflection, and
the EKF, which linearises at its estimate, stays on the side its estimate is on (its gradient points away from
the plane on either side; nothing pulls it across). Whether the innovations can tell the wrong side depends on
the motion: the mirror image of the true track moves with the mirrored velocity, the estimate with the velocity
the process model gives it (through the water, plus the current estimate). Along the baseline the two are the
same, and the wrong side is not detected at all. Across it they differ by twice the speed across, and the filter
takes the difference into its current estimate: measured (tests/test_range_ekf.py, started 100 m on the wrong
side), along the baseline and at 0.5 m/s across it no range rejected, the normalised innovations' mean square
0.93 and 1.01 (a consistent filter's 1; 1.23 at 1 m/s, none rejected either), the estimate the mirror image of
the track; at 2 m/s across, half the ranges rejected. So the innovations do not detect it at a vehicle's
speeds; a third beacon off the baseline removes it.

``ESTIMATOR`` declares it for the loop (:mod:`maresim.navigation.contract`), as the estimator ``range_ekf``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..compiled import inline_kernel
from ..sensing.draws import FIX_ACCEPTED, FIX_REJECTED
from . import kalman
from .contract import RangeMeasurement, Tuning


@inline_kernel
def _leg(x, y, depth, bx, by, bz):
    """One leg of the path, from the beacon to (x, y, depth): its length and its unit vector's x, y (0, 0 at the
    beacon itself, where the direction is undefined)."""
    dx, dy, dz = x - bx, y - by, depth - bz
    length = np.sqrt(dx * dx + dy * dy + dz * dz)
    if length == 0.0:
        return 0.0, 0.0, 0.0
    return length, dx / length, dy / length


@inline_kernel
def predicted_range(x, y, measurement):
    """h at the position (x, y) at the reception, and its gradient (dh/dx, dh/dy): the model of the module's
    docstring, the mean of the two legs."""
    m = measurement
    bx, by, bz = m[RangeMeasurement.BEACON], m[RangeMeasurement.BEACON + 1], m[RangeMeasurement.BEACON + 2]
    out, out_x, out_y = _leg(x - m[RangeMeasurement.DISPLACEMENT], y - m[RangeMeasurement.DISPLACEMENT + 1],
                             m[RangeMeasurement.EMIT_DEPTH], bx, by, bz)
    back, back_x, back_y = _leg(x, y, m[RangeMeasurement.DEPTH], bx, by, bz)
    return 0.5 * (out + back), 0.5 * (out_x + back_x), 0.5 * (out_y + back_y)


@inline_kernel
def gate_sigma(innovation_variance, predicted, tuning):
    """The standard deviation the gate is applied to: sqrt(S), floored at sqrt(floor^2 + (slope r)^2) m."""
    floor, slope = tuning[Tuning.RANGE_GATE_FLOOR], tuning[Tuning.RANGE_GATE_SLOPE] * predicted
    return np.sqrt(max(innovation_variance, floor * floor + slope * slope))


@inline_kernel
def _correct_range(state, covariance, measurement, tuning):
    predicted, gx, gy = predicted_range(state[0], state[1], measurement)
    innovation = measurement[RangeMeasurement.RANGE] - predicted
    variance = measurement[RangeMeasurement.SIGMA] * measurement[RangeMeasurement.SIGMA]
    along = np.empty(4)  # P H^T (and H P, P being symmetric)
    for i in range(4):
        along[i] = gx * covariance[i, 0] + gy * covariance[i, 1]
    innovation_variance = gx * along[0] + gy * along[1] + variance
    normalised = abs(innovation) / np.sqrt(innovation_variance)
    if abs(innovation) > tuning[Tuning.RANGE_GATE] * gate_sigma(innovation_variance, predicted, tuning):
        return FIX_REJECTED, normalised, predicted
    gain = np.empty(4)
    for i in range(4):
        gain[i] = along[i] / innovation_variance
        state[i] += gain[i] * innovation
    # Joseph form: P <- (I - K H) P (I - K H)^T + K R K^T
    reduced = np.empty((4, 4))
    for i in range(4):
        for j in range(4):
            reduced[i, j] = covariance[i, j] - gain[i] * along[j]
    for i in range(4):
        reduced_h = gx * reduced[i, 0] + gy * reduced[i, 1]
        for j in range(4):
            covariance[i, j] = reduced[i, j] - reduced_h * gain[j] + variance * gain[i] * gain[j]
    return FIX_ACCEPTED, normalised, predicted


@inline_kernel
def _reopen(state, covariance, tuning):
    """The position's variances increased by INITIAL_SIGMA^2 and the current's by INITIAL_CURRENT_SIGMA^2 (from a
    confident filter: back to about the start's uncertainty; reopened again, wider each time), every correlation
    cleared, the estimate kept. The current is reopened too: a filter that refuses a beacon's every range has
    usually been misled in its current (it drifts by it between ranges; measured in the loop: 0.7 m/s off after a
    reflected reply taken during convergence), and reopening the position alone let it drift away again."""
    added_position = tuning[Tuning.INITIAL_SIGMA] * tuning[Tuning.INITIAL_SIGMA]
    added_current = tuning[Tuning.INITIAL_CURRENT_SIGMA] * tuning[Tuning.INITIAL_CURRENT_SIGMA]
    for axis in range(4):
        variance = covariance[axis, axis]
        for other in range(4):
            covariance[axis, other] = 0.0
        covariance[axis, axis] = variance + (added_position if axis < 2 else added_current)


ESTIMATOR = dataclasses.replace(
    kalman.ESTIMATOR, name="range_ekf", takes=("fixes", "ranges"),
    description="the Kalman filter of the position and the current, corrected by the acoustic ranges to seabed "
    "beacons it accepts (an EKF) and by the fixes it accepts",
    correct_range=_correct_range, reopen=_reopen,
)
