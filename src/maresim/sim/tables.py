"""The shapes of a run's tables: the columns of the tick log and the rows of the estimator's latency
history. Plain Python, so that sizing a run at validation does not load the compiled loop."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..layout import Fields, Layout
from ..model.state import POSE_AND_VELOCITY
from ..navigation.estimator import EstimateLog, FixLog
from ..sensing.draws import FIX_STATUS_NAMES
from ..navigation.registry import COVARIANCE_CAPACITY, STATE_CAPACITY

if TYPE_CHECKING:
    from ..sensing.records import Sensors

#: The plant's pose (NED) and velocity through the water, in the plant's order: the true state's columns.
STATE_COLUMNS = POSE_AND_VELOCITY


class Column(Fields):
    """The log's columns, in order: one row per controller tick (SI units, radians; README "The main job").
    A column's name is its field's in lower case (the Lyapunov functions keep the paper's V: ``V_vertical``).

    After SUPERVISOR, the navigation state the controllers read each tick, one column per column of
    STATE_COLUMNS (``z_meas`` is the depth they read): x, y the estimate with [positioning] (else the truth),
    depth, attitude and rates with the noise and bias of [sensors], u, v, w the estimator's model with
    [positioning] (else the truth). The log has them (MEASURED_COLUMNS) only when [sensors] adds noise or bias
    (log_columns)."""

    T = 1
    LEG = 1
    HORIZONTAL_MODE = 1
    VERTICAL_MODE = 1
    STATE = len(STATE_COLUMNS)  # the true state: STATE_COLUMNS (x ... r, maresim.model.state.State)
    U_REF = 1
    W_REF = 1
    Q_REF = 1
    R_REF = 1
    PSI_REF = 1
    Z_REF = 1
    THETA_REF = 1
    CROSS_TRACK = 1
    GUIDANCE_PHASE = 1
    V_VERTICAL = 1
    V_HORIZONTAL = 1
    F_PORT = 1
    F_STARBOARD = 1
    F_FORE = 1
    F_AFT = 1
    F_PORT_CMD = 1
    F_STARBOARD_CMD = 1
    F_FORE_CMD = 1
    F_AFT_CMD = 1
    CURRENT_X = 1
    CURRENT_Y = 1
    ESTIMATE = len(EstimateLog)  # the estimate: EstimateLog's fields (x_est ... sigma_y)
    FIX = len(FixLog)  # the tick's last fix: FixLog's fields, as fix_x ... fix_outlier
    SUPERVISOR = 1
    MEASURED = len(STATE_COLUMNS)  # the measured state: MEASURED_COLUMNS (x_meas ... r_meas)
    WAVE = 3  # the wave velocity at the vehicle (NED, m/s): WAVE_COLUMNS, in a log of a mission with [waves]


#: The columns of each block of Column wider than one slot, each declared where its block is.
_BLOCK_COLUMNS = {
    Column.STATE: STATE_COLUMNS,
    Column.ESTIMATE: tuple(field.name.lower() for field in EstimateLog),
    Column.FIX: tuple("fix_" + field.name.lower() for field in FixLog),
    Column.MEASURED: tuple(name + "_meas" for name in STATE_COLUMNS),
    Column.WAVE: ("wave_u", "wave_v", "wave_w"),
}


def _column_names(field: Column) -> tuple[str, ...]:
    """The names of the columns of ``field``: its block's, or its own in lower case (V_vertical keeps its V)."""
    if field in _BLOCK_COLUMNS:
        return _BLOCK_COLUMNS[field]
    lower = field.name.lower()
    return ("V" + lower[1:] if field in (Column.V_VERTICAL, Column.V_HORIZONTAL) else lower,)


#: The log's columns, in order (Column up to SUPERVISOR).
LOG_COLUMNS = tuple(name for field in Column if field < Column.MEASURED for name in _column_names(field))
LOG_WIDTH = len(LOG_COLUMNS)
#: The columns of the navigation state the controllers read (Column.MEASURED), after LOG_COLUMNS in a log that
#: has them.
MEASURED_COLUMNS = _column_names(Column.MEASURED)
MEASURED_WIDTH = len(MEASURED_COLUMNS)
#: The wave velocity at the vehicle (Column.WAVE), after MEASURED_COLUMNS in the log of a mission with [waves].
WAVE_COLUMNS = _column_names(Column.WAVE)
WAVE_WIDTH = len(WAVE_COLUMNS)


def logs_measured(sensors: Sensors, waves=None) -> bool:
    """Whether the log of a mission with these ``[sensors]`` (and ``[waves]``) has MEASURED_COLUMNS: when depth,
    attitude or rates add noise or bias, or the sea's pressure moves the depth read. Otherwise the controllers
    read the true depth, attitude and rates, and the log stays as it was (the golden logs): without
    [positioning] every column would repeat the truth, and with it the x, y read are the log's x_est, y_est
    (their u, v, w, the estimator's model's, are in Simulation.state)."""
    return waves is not None or not sensors.instruments_exact


def log_columns(sensors: Sensors, waves=None) -> tuple[str, ...]:
    """The columns of the log of a mission with these ``[sensors]`` and ``[waves]`` (see logs_measured; with
    waves, WAVE_COLUMNS last)."""
    columns = LOG_COLUMNS + MEASURED_COLUMNS if logs_measured(sensors, waves) else LOG_COLUMNS
    return columns + WAVE_COLUMNS if waves is not None else columns


class History(Fields):
    """Columns of a row of the estimator's latency history (stored block by block: closed_loop.new_run): the true
    position at the tick, the estimator's state and covariance (row-major) before it, and the water velocity it
    was predicted with. The estimator's blocks are as large as the largest estimator's."""

    TRUTH = 2
    STATE = STATE_CAPACITY
    COVARIANCE = COVARIANCE_CAPACITY
    INPUT = 2


HISTORY = Layout.of("history", History)
HISTORY_WIDTH = HISTORY.size


class Ping(Fields):
    """Columns of a row of the run's table of LBL interrogations (one row per interrogation, in the order of the
    samples of the ranging sensor; written by maresim.sim.ranging, read back as the run's ranges): where the
    vehicle was (true) at the interrogation, what it measured there, when the
    beacon's reply left and reached it, the range it measured, what the estimator made of it."""

    STATUS = 1  # a code of maresim.sensing.draws.FIX_STATUS_NAMES ("none" while the reply travels)
    BEACON = 1  # the beacon's index in [positioning] beacons
    EMIT_TIME = 1  # s
    EMIT_TRUE = 3  # the vehicle's true x, y, z at the interrogation (m)
    EMIT_DEPTH = 1  # the depth it measured then (m)
    REPLY_LEAVES = 1  # when the reply left the beacon (s; later by a reflected path's extra length)
    RECEIVE_TIME = 1  # when it reached the vehicle (s; NaN for none)
    RECEIVE_TRUE = 3  # the vehicle's true x, y, z then
    RANGE = 1  # the range measured (m)
    PREDICTED = 1  # the estimator's prediction of it (m)
    INNOVATION = 1  # normalised innovation


PING = Layout.of("ping table", Ping)
PING_WIDTH = PING.size

class UsblPing(Fields):
    """Columns of a row of the run's table of USBL interrogations (one row per interrogation, in the order of the
    samples of the USBL sensor; written by maresim.sim.usbl, read back as the run's USBL fixes): where the vehicle
    was (true) at the interrogation, when it heard it and replied and where it then was, when the transceiver
    heard the reply, what it measured, the fix it computed with its covariance, the ticks the fix describes and
    reaches the vehicle at, and what the estimator made of it."""

    STATUS = 1  # a code of maresim.sensing.draws.FIX_STATUS_NAMES ("none" until the fix is applied)
    READY = 1  # 1 once the fix is computed, or known lost: ARRIVAL_TICK is set
    EMIT_TIME = 1  # s
    EMIT_TRUE = 3  # the vehicle's true x, y, z at the interrogation (m)
    EMIT_TRANSCEIVER = 3  # the transceiver's x, y, z then (m)
    REFLECTED = 1  # 1: the reply took a reflected path
    VEHICLE_RECEIVES = 1  # when the interrogation reached the vehicle (s)
    REPLY_LEAVES = 1  # when the vehicle's reply left (s): a turnaround later
    REPLY_TRUE = 3  # the vehicle's true x, y, z then: what the fix describes
    RECEIVE_TIME = 1  # when the reply reached the transceiver (s; later by a reflected path's extra length)
    RANGE = 1  # the slant range measured (m)
    BEARING = 1  # the bearing measured (rad, from north toward east)
    ELEVATION = 1  # the elevation measured (rad, below the horizontal)
    FIX = 3  # the fix's x, y, z (m)
    FIX_COVARIANCE = 3  # its horizontal covariance: variance x, covariance xy, variance y (m^2)
    VALID_TICK = 1  # the tick the fix describes (the reply's)
    ARRIVAL_TICK = 1  # the tick it reaches the vehicle at: the reply's reception plus the delay
    INNOVATION = 1  # normalised innovation


USBL_PING = Layout.of("USBL ping table", UsblPing)
USBL_PING_WIDTH = USBL_PING.size

#: A reply still travelling when the run ended (the code "none" of the fix statuses, FIX_STATUS_NAMES).
TRAVELLING = "travelling"
#: The statuses of a range (the ranges table's ``status``), by their code of the ping table's STATUS.
RANGE_STATUSES = (TRAVELLING, *FIX_STATUS_NAMES[1:])
#: Those of a reply that reached the vehicle (whatever the estimator made of it), and of one that never will.
RANGES_RECEIVED = ("accepted", "rejected", "reset", "unused")
RANGES_LOST = ("lost", "beyond_range")
assert set(RANGES_RECEIVED) | set(RANGES_LOST) | {TRAVELLING} == set(RANGE_STATUSES)
