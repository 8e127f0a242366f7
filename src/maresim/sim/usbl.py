"""The USBL block of the control tick (maresim.sim.block): the interrogations of ``[positioning] kind = "usbl"``
made, the vehicle's replies solved for, the fix the transceiver computes; and the ``usbl_fixes`` block, after the
estimation block's position fixes, which hands each fix to the estimator when the modem brings it
(:func:`apply_usbl_fixes`).

An interrogation leaves the transceiver where it is at its tick (maresim.sensing.usbl.transceiver_at) and reaches
the vehicle where it is then: the instant is solved on the vehicle's true path, a line over each tick
(maresim.sensing.travel_time.reception_time). The transponder replies a turnaround later from where the vehicle
then is, and the reply reaches the transceiver, which moves on its line: solved in closed form the same way (a
reflected reply later by its extra path, at the direct path's mean speed). The transceiver measures the slant
range (its assumed sound speed times half the round trip less the turnaround) and the direction the reply comes
from, each with its drawn error, and computes the fix (maresim.sensing.travel_time.usbl_point) and its covariance
(maresim.sensing.usbl.fix_covariance). The fix describes the vehicle at the reply's departure: it is applied at
the tick the reply left in (within a control period of it: 1 cm at 1 m/s), whose estimate is kept in the latency
history now, and reaches the vehicle ``delay`` s after the reply reached the transceiver: the estimator rewinds to
it and replays the predictions since (maresim.navigation.estimator.take_fix, as for the position fixes). Every
interrogation is a row of the run's USBL ping table (maresim.sim.tables.UsblPing), the run's USBL fixes once it
has flown. A mission without USBL flies a loop without either block (Block.sensor).
"""

from __future__ import annotations

import numpy as np

from ..compiled import inline_kernel, kernel, view
from ..layout import Fields
from ..model.state import State
from ..navigation.contract import FIX_MEASUREMENT_SIZE, FixMeasurement
from ..navigation.estimator import FIX_LOG_SIZE, FixLog, save_estimate, take_fix
from ..sensing.draws import FIX_BEYOND_RANGE, FIX_LOST, FIX_NONE
from ..sensing.registry import USBL_SENSOR
from ..sensing.sound_speed import travel_time
from ..sensing.table import Sample, SensorRow
from ..sensing.travel_time import reception_time, two_way_range, usbl_direction, usbl_point
from ..sensing.usbl import fix_covariance, transceiver_at
from .block import Block
from .estimation import EstimationState
from .settings import Settings
from .tables import Column, UsblPing

#: Added to a fix's variances (m^2): a transceiver without error still gives the filter a measurement it can
#: invert (as the fixes' sigma is floored at 1e-6 m).
VARIANCE_FLOOR = 1e-12


class UsblState(Fields):
    PATH_START = 3  # the vehicle's true x, y, z at the last tick (its path to this tick is a line)
    NEXT_INTERROGATION = 1  # the first interrogation not made yet
    FIRST_UNSOLVED = 1  # the first interrogation whose fix is not computed yet


@inline_kernel
def start(state, usbl):
    """Where the vehicle starts: the first tick's path begins there."""
    for i in range(3):
        usbl[UsblState.PATH_START + i] = state[State.X + i]


@kernel
def _interrogate(ping, sample, tick, t, state, settings):
    """Interrogation ``ping`` (a row of the USBL ping table) at ``t``: lost, beyond range, or on its way."""
    ping[UsblPing.EMIT_TIME] = t
    for i in range(3):
        ping[UsblPing.EMIT_TRUE + i] = state[State.X + i]
    for column in (UsblPing.VEHICLE_RECEIVES, UsblPing.REPLY_LEAVES, UsblPing.RECEIVE_TIME, UsblPing.RANGE,
                   UsblPing.BEARING, UsblPing.ELEVATION, UsblPing.INNOVATION):
        ping[column] = np.nan
    ping[UsblPing.STATUS], ping[UsblPing.READY] = FIX_NONE, 0.0
    ping[UsblPing.VALID_TICK] = ping[UsblPing.ARRIVAL_TICK] = tick
    ping[UsblPing.REFLECTED] = sample[Sample.OUTLIER]
    sx, sy, sz = transceiver_at(settings[Settings.TRANSCEIVER:Settings.TRANSCEIVER + 5], t)
    ping[UsblPing.EMIT_TRANSCEIVER], ping[UsblPing.EMIT_TRANSCEIVER + 1], ping[UsblPing.EMIT_TRANSCEIVER + 2] = sx, sy, sz
    dx, dy, dz = state[State.X] - sx, state[State.Y] - sy, state[State.Z] - sz
    if sample[Sample.LOST] == 1.0:
        ping[UsblPing.STATUS], ping[UsblPing.READY] = FIX_LOST, 1.0
    elif np.sqrt(dx * dx + dy * dy + dz * dz) > settings[Settings.MAX_RANGE]:
        ping[UsblPing.STATUS], ping[UsblPing.READY] = FIX_BEYOND_RANGE, 1.0


@kernel
def _solve_fix(ping, sample, tick, t, period, previous, here, settings, sound_profile):
    """The reply of ``ping``, which left the vehicle within this tick, to the transceiver; what it measures there;
    the fix and its covariance, valid at this tick, and the tick it reaches the vehicle at."""
    transceiver = settings[Settings.TRANSCEIVER:Settings.TRANSCEIVER + 5]
    leaves = ping[UsblPing.REPLY_LEAVES]
    fraction = min(max((leaves - (t - period)) / period, 0.0), 1.0)
    reply = np.empty(3)
    for i in range(3):
        reply[i] = previous[i] + fraction * (here[i] - previous[i])
        ping[UsblPing.REPLY_TRUE + i] = reply[i]
    start = np.array(transceiver_at(transceiver, leaves))
    horizon = 2.0 * travel_time(reply, start, sound_profile) + 1.0  # the transceiver is far slower than sound
    end = np.array(transceiver_at(transceiver, leaves + horizon))
    received = reception_time(reply, leaves, sound_profile, start, leaves, end, leaves + horizon)
    dx, dy, dz = start[0] - reply[0], start[1] - reply[1], start[2] - reply[2]
    distance = np.sqrt(dx * dx + dy * dy + dz * dz)
    extra = sample[Sample.VALUES + 3]
    if extra > 0.0 and distance > 0.0:  # a reflected reply, at the direct path's mean speed
        received += extra * (received - leaves) / distance
    ping[UsblPing.RECEIVE_TIME] = received
    head = np.array(transceiver_at(transceiver, received))
    slant_range = (two_way_range(ping[UsblPing.EMIT_TIME], received, settings[Settings.TURNAROUND],
                                 settings[Settings.ASSUMED_SOUND_SPEED]) + sample[Sample.VALUES])
    bearing, elevation = usbl_direction(head, reply)
    bearing += sample[Sample.VALUES + 1]
    elevation += sample[Sample.VALUES + 2]
    ping[UsblPing.RANGE], ping[UsblPing.BEARING], ping[UsblPing.ELEVATION] = slant_range, bearing, elevation
    x, y, z = usbl_point(head, slant_range, bearing, elevation)
    ping[UsblPing.FIX], ping[UsblPing.FIX + 1], ping[UsblPing.FIX + 2] = x, y, z
    variance_x, covariance_xy, variance_y = fix_covariance(
        slant_range, bearing, elevation, settings[Settings.RANGE_SIGMA], settings[Settings.BEARING_SIGMA],
        settings[Settings.ELEVATION_SIGMA])
    ping[UsblPing.FIX_COVARIANCE] = variance_x + VARIANCE_FLOOR
    ping[UsblPing.FIX_COVARIANCE + 1] = covariance_xy
    ping[UsblPing.FIX_COVARIANCE + 2] = variance_y + VARIANCE_FLOOR
    ping[UsblPing.VALID_TICK] = tick
    ping[UsblPing.ARRIVAL_TICK] = max(tick, np.ceil((received + settings[Settings.FIX_DELAY]) / period - 1e-9))
    ping[UsblPing.READY] = 1.0


@kernel
def _usbl_tick(tick, t, period, state, sensors, samples, usbl_pings, settings, sound_profile, filter_state,
               covariance, history_state, history_cov, usbl):
    """usbl's tick on a mission with USBL: this tick's interrogation, the interrogations that reached the vehicle
    since the last tick (its reply leaves a turnaround later), the replies that left within it (their fixes)."""
    count, address = int(sensors[USBL_SENSOR, SensorRow.COUNT]), int(sensors[USBL_SENSOR, SensorRow.ADDRESS])
    made = int(usbl[UsblState.NEXT_INTERROGATION])
    while made < count and samples[address + made, Sample.VALID] <= tick:
        _interrogate(usbl_pings[made], samples[address + made], tick, t, state, settings)
        made += 1
    usbl[UsblState.NEXT_INTERROGATION] = made
    previous = usbl[UsblState.PATH_START:UsblState.PATH_START + 3]
    here = state[State.X:State.X + 3]
    first = int(usbl[UsblState.FIRST_UNSOLVED])
    for k in range(first, made):
        ping = usbl_pings[k]
        if ping[UsblPing.READY] == 1.0:
            continue
        if ping[UsblPing.VEHICLE_RECEIVES] != ping[UsblPing.VEHICLE_RECEIVES]:  # NaN: not heard yet
            emitted = ping[UsblPing.EMIT_TRANSCEIVER:UsblPing.EMIT_TRANSCEIVER + 3]
            heard = reception_time(emitted, ping[UsblPing.EMIT_TIME], sound_profile, previous, t - period, here, t)
            if heard != heard:
                continue
            ping[UsblPing.VEHICLE_RECEIVES] = heard
            ping[UsblPing.REPLY_LEAVES] = heard + settings[Settings.TURNAROUND]
        if ping[UsblPing.REPLY_LEAVES] <= t:
            _solve_fix(ping, samples[address + k], tick, t, period, previous, here, settings, sound_profile)
            save_estimate(tick % history_state.shape[0], filter_state, covariance, history_state, history_cov)
    while first < made and usbl_pings[first, UsblPing.READY] == 1.0:
        first += 1
    usbl[UsblState.FIRST_UNSOLVED] = first
    for i in range(3):
        previous[i] = here[i]


@inline_kernel
def tick(tick, t, period, state, sensors, samples, usbl_pings, settings, sound_profile, filter_state, covariance,
         history_state, history_cov, usbl):
    """The interrogations, replies and fixes of this tick (_usbl_tick), on a mission with USBL only."""
    if sensors[USBL_SENSOR, SensorRow.COUNT] > 0:
        _usbl_tick(tick, t, period, state, sensors, samples, usbl_pings, settings, sound_profile, filter_state,
                   covariance, history_state, history_cov, usbl)


@kernel
def _apply_due(code, tick, usbl_pings, next_fix, rejections, filter_state, covariance, history_state, history_cov,
               history_input, tuning, period, fix, fix_log):
    """apply_usbl_fixes on a tick some fix (or the news of a lost one) arrives at."""
    while (next_fix < usbl_pings.shape[0] and usbl_pings[next_fix, UsblPing.READY] == 1.0
           and usbl_pings[next_fix, UsblPing.ARRIVAL_TICK] <= tick):
        ping = usbl_pings[next_fix]
        next_fix += 1
        if ping[UsblPing.STATUS] != FIX_NONE:  # lost, or beyond range
            fix_log[FixLog.STATUS] = ping[UsblPing.STATUS]
            continue
        fix[FixMeasurement.X], fix[FixMeasurement.Y] = ping[UsblPing.FIX], ping[UsblPing.FIX + 1]
        fix[FixMeasurement.VARIANCE_X] = ping[UsblPing.FIX_COVARIANCE]
        fix[FixMeasurement.COVARIANCE_XY] = ping[UsblPing.FIX_COVARIANCE + 1]
        fix[FixMeasurement.VARIANCE_Y] = ping[UsblPing.FIX_COVARIANCE + 2]
        status, innovation, rejections = take_fix(
            code, tick, int(ping[UsblPing.VALID_TICK]), fix, ping[UsblPing.REFLECTED], rejections, filter_state, covariance,
            history_state, history_cov, history_input, tuning, period, fix_log)
        ping[UsblPing.STATUS], ping[UsblPing.INNOVATION] = status, innovation
    return next_fix, rejections


@inline_kernel
def apply_usbl_fixes(code, tick, usbl_pings, next_fix, rejections, filter_state, covariance, history_state,
                     history_cov, history_input, tuning, period, fix, fix_log):
    """Apply every USBL fix arriving at ``tick`` (the rows of the USBL ping table from ``next_fix``, in order) at its
    time of validity (take_fix); a lost one logged so. Returns (next fix, rejections in a row). A tick without a
    fix costs a comparison."""
    if (next_fix < usbl_pings.shape[0] and usbl_pings[next_fix, UsblPing.READY] == 1.0
            and usbl_pings[next_fix, UsblPing.ARRIVAL_TICK] <= tick):
        return _apply_due(code, tick, usbl_pings, next_fix, rejections, filter_state, covariance, history_state,
                          history_cov, history_input, tuning, period, fix, fix_log)
    return next_fix, rejections


@inline_kernel
def fixes_tick(tick, row, positioning, estimator, tuning, period, usbl_pings, filter_state, covariance,
               history_state, history_cov, history_input, estimation):
    """usbl_fixes's tick: the USBL fixes arriving at ``tick`` into the estimate (apply_usbl_fixes), after the
    position fixes, on the estimation block's cursor (NEXT_FIX, REJECTIONS) and into its fix columns."""
    if not positioning:
        return
    next_fix, rejections = apply_usbl_fixes(
        estimator, tick, usbl_pings, int(estimation[EstimationState.NEXT_FIX]),
        int(estimation[EstimationState.REJECTIONS]), filter_state, covariance, history_state, history_cov,
        history_input, tuning, period, view(estimation, EstimationState.FIX_MEASUREMENT, FIX_MEASUREMENT_SIZE),
        view(row, Column.FIX, FIX_LOG_SIZE))
    estimation[EstimationState.NEXT_FIX], estimation[EstimationState.REJECTIONS] = next_fix, rejections


BLOCK = Block(name="usbl", description="USBL interrogations, the vehicle's replies solved for, the transceiver's "
              "fixes", tick=tick, start=start, state=UsblState, sensor=USBL_SENSOR)
FIXES = Block(name="usbl_fixes", description="the USBL fixes the modem brings into the estimate", tick=fixes_tick,
              sensor=USBL_SENSOR)
