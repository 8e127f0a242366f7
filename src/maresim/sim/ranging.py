"""The LBL ranging block of the control tick (maresim.sim.block): the interrogations of ``[positioning] kind =
"lbl"`` made, their replies solved for, and each range handed to the estimator when it arrives.

At an interrogation's tick the vehicle is where the true state says; the interrogation reaches the beacon one
travel time later (maresim.sensing.sound_speed), the reply leaves it a turnaround later (and a reflected path's
extra length later, travelled at the direct path's mean speed), and reaches the vehicle where it is then: the
instant is solved on the vehicle's true path, a line over each tick (maresim.sensing.travel_time). The vehicle
turns the round trip into a range with the sound speed it assumes, plus the drawn error, and the estimator takes
it at the tick it arrives (its ``correct_range``), with the horizontal displacement since the interrogation that
its own velocity estimate gives; after ``max_rejections`` ranges of one beacon rejected in a row, the estimator
reopens its uncertainty and the range is offered again (counted per beacon: a filter misled in its current
drifts away from the beacons across its track while one along it keeps being accepted). Every interrogation is a row of the run's ping table
(maresim.sim.tables.Ping), the run's ranges once it has flown. A mission without LBL costs a comparison a tick.
"""

from __future__ import annotations

import numpy as np

from ..compiled import inline_kernel, kernel
from ..layout import Fields
from ..model.state import State
from ..navigation.contract import RANGE_MEASUREMENT_SIZE, RangeMeasurement, Tuning
from ..navigation.registry import estimator_correct_range, estimator_current, estimator_reopen
from ..sensing.draws import FIX_ACCEPTED, FIX_BEYOND_RANGE, FIX_LOST, FIX_NONE, FIX_REJECTED, FIX_RESET
from ..sensing.registry import RANGE_SENSOR
from ..sensing.table import Sample, SensorRow
from ..sensing.travel_time import reception_time, reply_leave_time, two_way_range
from .block import Block
from .estimation import EstimationState
from .settings import Settings
from .tables import Ping


class RangingState(Fields):
    PREVIOUS = 3  # the vehicle's true x, y, z at the last tick (its path to this tick is a line)
    NEXT_PING = 1  # the first interrogation not made yet
    FIRST_OPEN = 1  # the first interrogation whose reply may still come
    MEASUREMENT = RANGE_MEASUREMENT_SIZE  # the range offered to the estimator (RangeMeasurement)


@inline_kernel
def start(state, ranging):
    """Where the vehicle starts: the first tick's path begins there."""
    for i in range(3):
        ranging[RangingState.PREVIOUS + i] = state[State.X + i]


@kernel
def _interrogate(ping, sample, beacon, t, state, nav, settings, sound_profile):
    """Interrogation ``ping`` (a row of the ping table) of ``beacon`` (x, y, z, turnaround) at ``t``: lost, beyond
    range, or its reply's departure from the beacon."""
    ping[Ping.EMIT_TIME] = t
    for i in range(3):
        ping[Ping.EMIT_TRUE + i] = state[State.X + i]
    ping[Ping.EMIT_DEPTH] = nav[State.Z]
    ping[Ping.RECEIVE_TIME] = ping[Ping.RANGE] = ping[Ping.PREDICTED] = ping[Ping.INNOVATION] = np.nan
    if sample[Sample.LOST] == 1.0:
        ping[Ping.STATUS] = FIX_LOST
        return
    emitted = ping[Ping.EMIT_TRUE:Ping.EMIT_TRUE + 3]
    dx, dy, dz = beacon[0] - emitted[0], beacon[1] - emitted[1], beacon[2] - emitted[2]
    distance = np.sqrt(dx * dx + dy * dy + dz * dz)
    if distance > settings[Settings.MAX_RANGE]:
        ping[Ping.STATUS] = FIX_BEYOND_RANGE
        return
    leaves = reply_leave_time(emitted, t, beacon, beacon[3], sound_profile)
    # a reflected reply's extra path, at the direct path's mean speed (distance over its travel time)
    reflected = sample[Sample.VALUES + 1] * (leaves - t - beacon[3]) / distance if distance > 0.0 else 0.0
    ping[Ping.REPLY_LEAVES] = leaves + reflected
    ping[Ping.STATUS] = FIX_NONE


@inline_kernel
def _rejected_in_a_row(pings, k, beacon_count, enough):
    """Whether the latest ranges of ping ``k``'s beacon, ``k``'s own included, were rejected more than ``enough``
    times in a row (its earlier interrogations are every ``beacon_count`` rows back; a lost reply neither breaks
    nor extends the row). It looks back no further than that, whatever the run's length."""
    count = 0
    row = k
    while row >= 0 and count <= enough:
        status = pings[row, Ping.STATUS]
        if status == FIX_REJECTED:
            count += 1
        elif status != FIX_LOST and status != FIX_BEYOND_RANGE:
            break
        row -= beacon_count
    return count > enough


@kernel
def _offer(pings, k, beacon, beacon_count, t, nav, settings, estimator, filter_state, covariance, tuning,
           estimation, ranging):
    """The range of ping ``k`` into the estimator (its correct_range); when it is its beacon's ``max_rejections``
    + 1-th rejected in a row, the estimator's uncertainty is reopened and the range offered again (a reset if
    then accepted). Its status, prediction and normalised innovation into the ping's row."""
    ping = pings[k]
    measurement = ranging[RangingState.MEASUREMENT:RangingState.MEASUREMENT + RANGE_MEASUREMENT_SIZE]
    measurement[RangeMeasurement.RANGE] = ping[Ping.RANGE]
    for i in range(3):
        measurement[RangeMeasurement.BEACON + i] = beacon[i]
    measurement[RangeMeasurement.DEPTH] = nav[State.Z]
    measurement[RangeMeasurement.EMIT_DEPTH] = ping[Ping.EMIT_DEPTH]
    current_x, current_y = estimator_current(estimator, filter_state)
    elapsed = t - ping[Ping.EMIT_TIME]
    measurement[RangeMeasurement.DISPLACEMENT] = elapsed * (estimation[EstimationState.WATER_NORTH] + current_x)
    measurement[RangeMeasurement.DISPLACEMENT + 1] = elapsed * (estimation[EstimationState.WATER_EAST] + current_y)
    measurement[RangeMeasurement.SIGMA] = settings[Settings.RANGE_SIGMA]
    status, innovation, predicted = estimator_correct_range(estimator, filter_state, covariance, measurement, tuning)
    ping[Ping.STATUS] = status
    if status == FIX_REJECTED and _rejected_in_a_row(pings, k, beacon_count, tuning[Tuning.MAX_REJECTIONS]):
        estimator_reopen(estimator, filter_state, covariance, tuning)
        status, innovation, predicted = estimator_correct_range(estimator, filter_state, covariance, measurement,
                                                                tuning)
        if status == FIX_ACCEPTED:
            status = FIX_RESET
    ping[Ping.STATUS], ping[Ping.INNOVATION], ping[Ping.PREDICTED] = status, innovation, predicted


@kernel
def _ranging_tick(tick, t, period, state, nav, sensors, samples, beacons, sound_profile, pings, settings,
                  estimator, filter_state, covariance, tuning, estimation, ranging):
    """ranging's tick on a mission with LBL: the interrogations of this tick, then the replies that reached the
    vehicle since the last tick, each offered to the estimator."""
    count, address = int(sensors[RANGE_SENSOR, SensorRow.COUNT]), int(sensors[RANGE_SENSOR, SensorRow.ADDRESS])
    beacon_count = beacons.shape[0]
    next_ping = int(ranging[RangingState.NEXT_PING])
    while next_ping < count and samples[address + next_ping, Sample.VALID] <= tick:
        pings[next_ping, Ping.BEACON] = next_ping % beacon_count
        _interrogate(pings[next_ping], samples[address + next_ping], beacons[next_ping % beacon_count], t, state,
                     nav, settings, sound_profile)
        next_ping += 1
    ranging[RangingState.NEXT_PING] = next_ping
    previous = ranging[RangingState.PREVIOUS:RangingState.PREVIOUS + 3]
    here = state[State.X:State.X + 3]
    first_open = int(ranging[RangingState.FIRST_OPEN])
    for k in range(first_open, next_ping):
        ping = pings[k]
        if ping[Ping.STATUS] != FIX_NONE:
            continue
        beacon = beacons[int(ping[Ping.BEACON])]
        received = reception_time(beacon[0:3], ping[Ping.REPLY_LEAVES], sound_profile, previous, t - period, here, t)
        if received != received:  # NaN: still travelling
            continue
        fraction = (received - (t - period)) / period
        for i in range(3):
            ping[Ping.RECEIVE_TRUE + i] = previous[i] + fraction * (here[i] - previous[i])
        ping[Ping.RECEIVE_TIME] = received
        ping[Ping.RANGE] = (two_way_range(ping[Ping.EMIT_TIME], received, beacon[3],
                                          settings[Settings.ASSUMED_SOUND_SPEED])
                            + samples[address + k, Sample.VALUES])
        _offer(pings, k, beacon, beacon_count, t, nav, settings, estimator, filter_state, covariance, tuning,
               estimation, ranging)
    while first_open < next_ping and pings[first_open, Ping.STATUS] != FIX_NONE:
        first_open += 1
    ranging[RangingState.FIRST_OPEN] = first_open
    for i in range(3):
        previous[i] = here[i]


@inline_kernel
def tick(tick, t, period, state, nav, sensors, samples, beacons, sound_profile, pings, settings, estimator,
         filter_state, covariance, tuning, estimation, ranging):
    """The interrogations and replies of this tick (_ranging_tick), on a mission with LBL only."""
    if sensors[RANGE_SENSOR, SensorRow.COUNT] > 0:
        _ranging_tick(tick, t, period, state, nav, sensors, samples, beacons, sound_profile, pings, settings,
                      estimator, filter_state, covariance, tuning, estimation, ranging)


BLOCK = Block(name="ranging", description="LBL interrogations, their replies solved for, the ranges into the "
              "estimator", tick=tick, start=start, state=RangingState, sensor=RANGE_SENSOR)
