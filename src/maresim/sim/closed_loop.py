"""The closed loop, compiled whole: legs in sequence, guidance, position and velocity controllers,
thrust allocation, the plant, and the tick log.

Every control period: end conditions of the active leg are checked on the navigation state (here the
true state and current), the leg's guidance and vertical controller produce velocity references (or
thrust, for the backstepping controller), the velocity controllers of eq. (12) produce the thrust
commands, the allocation keeps the differential modes within the limits, the tick is logged, and the
plant advances with the command held.
"""

from __future__ import annotations

import numpy as np

from ..compiled import kernel, released_kernel, view
from ..control.allocation import allocate_pair
from ..control.gains import CONTROLLER_SIZE
from ..control.leg_blocks import (  # noqa: F401  (EXTERNAL, External and MEMORY_SIZE re-exported for Simulation)
    EXTERNAL, MEMORY_SIZE, External, LegRow, Memory,
)
from ..control.velocity import horizontal_velocity_control, vertical_velocity_control
from ..control.vertical_modes import THRUST_SET, TRACK_HEAVE_AND_PITCH, VERTICAL_MODES, vertical_thrust
from ..control.vertical_position import pitch_reference
from ..guidance import APPROACH, NO_PHASE, PHASE_NAMES
from ..guidance.registry import HORIZONTAL_MODES, horizontal_references
from ..model.current import current_at
from ..model.packed import VEHICLE, VehicleParams
from ..model.plant import STATE_SIZE, WORKSPACE_ROWS
from ..model.state import State
from ..navigation.contract import TUNING_SIZE
from ..navigation.estimator import (
    ESTIMATE_LOG_SIZE, FIX_LOG_SIZE, FixLog, apply_fixes, apply_velocity_samples, largest_position_variance,
    log_estimate,
    predict, remember, water_velocity_and_attitude,
)
from ..navigation.registry import (
    COVARIANCE_CAPACITY, COVARIANCE_SIZES, STATE_CAPACITY, STATE_SIZES, estimator_current, estimator_initialise,
    estimator_position, estimator_position_variance,
)
from ..sensing.instruments import measure
from ..sensing.draws import FIX_NONE, FIX_STATUS_NAMES
from ..sensing.table import SAMPLE_WIDTH, SENSOR_WIDTH
from ..layout import Fields, Layout
from .tables import (  # noqa: F401  (the columns re-exported)
    HISTORY, HISTORY_WIDTH, LOG_COLUMNS, LOG_WIDTH, MEASURED_COLUMNS, MEASURED_WIDTH, Column, History,
)
from . import leg_table as L
from .integrator import RUNNING, advance_control_period

#: The log row, one slot per column (Column.T, Column.LEG, Column.STATE + State.X, ... are the columns' offsets); the measured
#: columns (Column.MEASURED ...) follow LOG_COLUMNS in a run that logs them (Settings.LOG_MEASURED).
LOG_ROW = Layout.of("log", Column)

# Why a run stopped, besides the integrator's codes.
COMPLETED, TIME_LIMIT, ABORTED = 10, 11, 12

# The supervisor's verdicts, as logged in the supervisor column.
SUPERVISOR_NAMES = ("normal", "depth limit", "position uncertainty", "thruster fault")
SAFE, DEPTH_LIMIT, UNCERTAIN, THRUSTER_FAULT = 0, 1, 2, 3
#: The categorical columns of the log and the labels of their codes (code k is labels[k]).
LOG_CATEGORIES = {
    "horizontal_mode": HORIZONTAL_MODES, "vertical_mode": VERTICAL_MODES, "guidance_phase": PHASE_NAMES,
    "fix_status": FIX_STATUS_NAMES, "supervisor": SUPERVISOR_NAMES,
}
#: After an abort the loop flies the safe action until the vehicle is this shallow (m), or SAFE_DURATION.
SURFACED_DEPTH = 0.3


class Settings(Fields):
    """The run's settings vector (see maresim.flight.mission_run.loop_settings)."""

    STEP = 1
    STEPS = 1
    MAX_TIME = 1
    PITCH_LIMIT = 1
    THRUST_SCALE = 1
    POSITIONING = 1
    ESTIMATOR = 1  # the estimator's code (maresim.navigation.registry)
    TUNING = TUNING_SIZE  # its tuning (maresim.navigation.contract.TUNING)
    LATENCY_TICKS = 1
    MAX_SIGMA = 1
    MAX_DEPTH = 1
    ABORT_ON_FAULT = 1
    SAFE_SURFACE = 1
    VELOCITY_GROUND = 1
    SAFE_DURATION = 1
    INITIAL_ERROR_X = 1
    INITIAL_ERROR_Y = 1
    LOG_MEASURED = 1  # 1: the log has MEASURED_COLUMNS after LOG_COLUMNS (maresim.sim.tables.logs_measured)


SETTINGS = Layout.of("settings", Settings)
SETTINGS_SIZE = SETTINGS.size


@kernel
def start_leg(t, state, memory):
    for i in range(MEMORY_SIZE):
        memory[i] = 0.0
    memory[Memory.PHASE] = APPROACH
    memory[Memory.LEG_START] = t
    memory[Memory.START_DEPTH] = state[State.Z]


@kernel
def leg_is_over(t, state, leg, memory):
    """Whether any of the leg's end conditions holds (the first met ends the leg)."""
    limit = leg[LegRow.UNTIL_TIME]
    if not np.isnan(limit) and t - memory[Memory.LEG_START] >= limit - 1e-9:
        return True
    depth = leg[LegRow.UNTIL_DEPTH]
    if not np.isnan(depth):
        if memory[Memory.START_DEPTH] <= depth and state[State.Z] >= depth:
            return True
        if memory[Memory.START_DEPTH] > depth and state[State.Z] <= depth:
            return True
    if leg[LegRow.UNTIL_ARRIVED] == 1.0 and memory[Memory.ARRIVED] == 1.0:
        return True
    laps = leg[LegRow.UNTIL_LAPS]
    return not np.isnan(laps) and memory[Memory.LAPS] >= laps


@kernel
def control_tick(t, state, leg, leg_data, memory, current, dt, vehicle, ctrl, work, row, commands, external):
    """Thrust commands (4, before allocation) for one tick from the leg's vertical and horizontal modes
    (or the caller's thrusts for an external part with ``control = "thrust"``); fills the references of
    ``row``. ``leg_data`` is the mission's leg data table (the legs' variable parts)."""
    for i in range(Column.U_REF, Column.GUIDANCE_PHASE + 1):
        row[i] = np.nan
    cphi, sphi = np.cos(state[State.PHI]), np.sin(state[State.PHI])
    cth, sth = np.cos(state[State.THETA]), np.sin(state[State.THETA])
    pair = work[6]
    if leg[LegRow.VERTICAL_THRUST] == 1.0:
        commands[2], commands[3] = external[External.THRUST + 2], external[External.THRUST + 3]
        row[Column.V_VERTICAL] = np.nan
    else:
        z_ref, theta_ref, w_ref, q_ref, track, v = vertical_thrust(int(leg[LegRow.VERTICAL_MODE]), state, leg, memory,
                                                                   dt, vehicle, ctrl, cphi, sphi, cth, sth, work, pair,
                                                                   external)
        if track != THRUST_SET:  # the mode's references to the vertical velocity controller of eq. (12)
            heave = track == TRACK_HEAVE_AND_PITCH
            v = vertical_velocity_control(state[State.Z], state[6:12], cphi, sphi, cth, sth, w_ref if heave else 0.0,
                                          q_ref,
                                          heave, vehicle, ctrl, work, pair)
        row[Column.Z_REF], row[Column.THETA_REF], row[Column.W_REF], row[Column.Q_REF] = z_ref, theta_ref, w_ref, q_ref
        row[Column.V_VERTICAL] = v
        commands[2], commands[3] = pair[0], pair[1]
    if leg[LegRow.HORIZONTAL_THRUST] == 1.0:
        commands[0], commands[1] = external[External.THRUST], external[External.THRUST + 1]
        row[Column.GUIDANCE_PHASE], row[Column.V_HORIZONTAL] = NO_PHASE, np.nan
        return
    u_ref, r_ref, psi_ref, path_error, phase = horizontal_references(int(leg[LegRow.HORIZONTAL_MODE]), state, leg,
                                                                     leg_data, memory, current, dt, ctrl, external)
    row[Column.U_REF], row[Column.R_REF], row[Column.PSI_REF] = u_ref, r_ref, psi_ref
    row[Column.CROSS_TRACK] = path_error
    row[Column.GUIDANCE_PHASE] = phase
    row[Column.V_HORIZONTAL] = horizontal_velocity_control(state[State.Z], state[6:12], cphi, sphi, cth, sth, u_ref,
                                                           r_ref,
                                                      vehicle, ctrl, work, pair)
    commands[0], commands[1] = pair[0], pair[1]


@kernel
def _apply_faults(t, faults, next_fault, efficiency):
    """Apply the thruster faults (time, thruster, efficiency) due by t; returns (next index, any applied)."""
    applied = False
    while next_fault < faults.shape[0] and faults[next_fault, 0] <= t + 1e-9:
        efficiency[int(faults[next_fault, 1])] = faults[next_fault, 2]
        next_fault += 1
        applied = True
    return next_fault, applied


@kernel
def _log_final_state(row, t, leg_index, leg, state):
    for i in range(Column.ESTIMATE):
        row[i] = np.nan
    row[Column.T], row[Column.LEG] = t, leg_index
    row[Column.HORIZONTAL_MODE], row[Column.VERTICAL_MODE] = leg[LegRow.HORIZONTAL_MODE], leg[LegRow.VERTICAL_MODE]
    row[Column.GUIDANCE_PHASE] = NO_PHASE
    for i in range(12):
        row[Column.STATE + i] = state[i]


@kernel
def _safe_commands(nav, settings, memory, period, vehicle, ctrl, work, commands):
    """The safe action after an abort: all thrust off, or surface at 0.3 m/s with what still works."""
    for k in range(4):
        commands[k] = 0.0
    if settings[Settings.SAFE_SURFACE] == 1.0:
        cphi, sphi = np.cos(nav[State.PHI]), np.sin(nav[State.PHI])
        cth, sth = np.cos(nav[State.THETA]), np.sin(nav[State.THETA])
        pair = work[6]
        q_ref, memory[Memory.INT_THETA] = pitch_reference(nav[State.THETA], 0.0, memory[Memory.INT_THETA], period, ctrl)
        vertical_velocity_control(nav[State.Z], nav[6:12], cphi, sphi, cth, sth, -0.3, q_ref, True, vehicle, ctrl, work,
                                  pair)
        commands[2], commands[3] = pair[0], pair[1]
        horizontal_velocity_control(nav[State.Z], nav[6:12], cphi, sphi, cth, sth, 0.0, 0.0, vehicle, ctrl, work, pair)
        commands[0], commands[1] = pair[0], pair[1]


class Run(Fields):
    """What a run carries from one call of run_ticks to the next: where it is, how it stands, and every block's
    memory. Python reads it through Simulation; the kernels through views."""

    TICK = 1  # the next tick to fly
    STATUS = 1  # RUNNING, then COMPLETED, TIME_LIMIT, ABORTED or an integrator code
    ROWS = 1  # log rows written (since the run's start)
    LOG_BASE = 1  # the tick of the log buffer's first row (0, or the first tick of a streamed chunk)
    BAD_INDEX = 1  # the state index an integrator failure names (-1 otherwise)
    STOP_TIME = 1  # when the run ended (s)
    LEG = 1  # the active leg
    VERDICT = 1  # the supervisor's verdict (SAFE until an abort)
    ABORT_TIME = 1
    NEXT_FAULT = 1
    NEXT_FIX = 1
    REJECTIONS = 1
    NEXT_VELOCITY = 1
    NEXT_VALID = 1  # the first fix not taken yet (maresim.navigation.estimator.remember)
    WATER_NORTH = 1  # the estimator's water velocity of the last prediction
    WATER_EAST = 1
    EXTERNAL = 8  # what the caller sets for external legs (EXTERNAL)
    MEMORY = MEMORY_SIZE
    CURRENT = 3
    NAV_CURRENT = 3
    COMMANDS = 4
    APPLIED = 4
    SATURATED = 4
    NEXT_STATE = STATE_SIZE
    NAV = STATE_SIZE
    MODEL_STATE = STATE_SIZE
    MODEL_RATE = STATE_SIZE
    FAULT_EFFICIENCY = 4
    EFFICIENCY = 4
    UNIT_EFFICIENCY = 4
    FILTER = STATE_CAPACITY  # the estimator's state and covariance
    COVARIANCE = COVARIANCE_CAPACITY
    WORK = WORKSPACE_ROWS * STATE_SIZE
    CONTROL_WORK = 8 * 6
    # after each call: the next tick's time, the true state, the estimate (x, y, current x, current y), its
    # variance (x, y), what the controllers read at that tick
    SNAPSHOT = 1 + 12 + 4 + 2 + 12
    STATE = STATE_SIZE  # the plant's state (last: start_run sets every slot before it)


RUN = Layout.of("run", Run)
#: Where the latency history starts in the vector of a run (new_run); the legs' times follow it.
RUN_SIZE = RUN.size
#: The run has not ended yet (Run.STATUS).
RUN_GOING = RUNNING
#: As ``first`` of run_ticks: the run's next tick (Run.TICK).
FROM_WHERE_IT_IS = -1
#: The parts of ``params`` (pack_inputs): the nominal and the plant vehicle, the gains, the settings.
VEHICLE_SIZE = VEHICLE.size
PARAMS_SIZES = (VEHICLE_SIZE, VEHICLE_SIZE, CONTROLLER_SIZE, SETTINGS_SIZE)
#: Where the tables' header starts in the inputs of pack_inputs (after the parts of PARAMS_SIZES).
TABLES_HEADER = VEHICLE_SIZE + VEHICLE_SIZE + CONTROLLER_SIZE + SETTINGS_SIZE


@kernel
def log_width(settings):
    """Columns of a row of the run's log: LOG_COLUMNS, and MEASURED_COLUMNS with Settings.LOG_MEASURED."""
    return LOG_WIDTH + MEASURED_WIDTH if settings[Settings.LOG_MEASURED] == 1.0 else LOG_WIDTH


def new_run(settings: np.ndarray, legs: int, log_rows: int) -> tuple[np.ndarray, ...]:
    """The vector a run carries from one call of run_ticks to the next (one array to unbox a call): RUN (the
    plant's state at Run.STATE), then the latency history (a row per tick of latency, and two; stored column
    block by column block, HISTORY, so that each block is a contiguous table), then the legs' times (legs x 3,
    NaN for a leg never started), then the log (``log_rows`` x log_width; the loop writes every column of
    every row it keeps). Returned with its views of the state, the history, the legs' times and the log."""
    rows = int(settings[Settings.LATENCY_TICKS]) + 2
    width = log_width(settings)
    log_start = RUN_SIZE + rows * HISTORY_WIDTH + legs * 3
    run = np.zeros(log_start + log_rows * width)
    history = run[RUN_SIZE:RUN_SIZE + rows * HISTORY_WIDTH]
    leg_times = run[RUN_SIZE + rows * HISTORY_WIDTH:log_start].reshape((legs, 3))
    leg_times[:] = np.nan
    return run, run[Run.STATE:Run.STATE + STATE_SIZE], history, leg_times, run[log_start:].reshape((log_rows, width))


@kernel
def start_run(state, settings, run, history, leg_times):
    """Set ``run`` (and the history) for a run from ``state`` at t = 0: filter, model, first leg (the
    views as new_run returns them)."""
    for i in range(Run.STATE):
        run[i] = 0.0
    for i in range(history.shape[0]):
        history[i] = 0.0
    run[Run.STATUS], run[Run.BAD_INDEX], run[Run.VERDICT] = RUN_GOING, -1.0, SAFE
    for k in range(4):
        run[Run.FAULT_EFFICIENCY + k], run[Run.EFFICIENCY + k], run[Run.UNIT_EFFICIENCY + k] = 1.0, 1.0, 1.0
    code = int(settings[Settings.ESTIMATOR])
    size = COVARIANCE_SIZES[code]
    estimator_initialise(code, run[Run.FILTER:Run.FILTER + STATE_SIZES[code]],
                         run[Run.COVARIANCE:Run.COVARIANCE + size * size].reshape((size, size)),
                         state[State.X] + settings[Settings.INITIAL_ERROR_X],
                         state[State.Y] + settings[Settings.INITIAL_ERROR_Y],
                         settings[Settings.TUNING:Settings.TUNING + TUNING_SIZE])
    for i in range(12):
        run[Run.MODEL_STATE + i] = state[i]
    start_leg(0.0, state, run[Run.MEMORY:Run.MEMORY + MEMORY_SIZE])
    leg_times[0, 0] = 0.0
    _snapshot(run, state, 0.0, code)


#: Where Run.SNAPSHOT holds the estimate (x, y, current x, current y, then the variances of x and y), and what the
#: controllers read (_snapshot_measured).
SNAPSHOT_FILTER, SNAPSHOT_MEASURED = Run.SNAPSHOT + 13, Run.SNAPSHOT + 19


@kernel
def _snapshot(run, state, t, code):
    """Run.SNAPSHOT: what Simulation.state shows, in one block (one read from Python); its measured block is
    _snapshot_measured's."""
    run[Run.SNAPSHOT] = t
    for i in range(12):
        run[Run.SNAPSHOT + 1 + i] = state[i]
    filter_state = view(run, Run.FILTER, STATE_SIZES[code])
    covariance = view(run, Run.COVARIANCE, (COVARIANCE_SIZES[code], COVARIANCE_SIZES[code]))
    run[SNAPSHOT_FILTER], run[SNAPSHOT_FILTER + 1] = estimator_position(code, filter_state)
    run[SNAPSHOT_FILTER + 2], run[SNAPSHOT_FILTER + 3] = estimator_current(code, filter_state)
    run[SNAPSHOT_FILTER + 4], run[SNAPSHOT_FILTER + 5] = estimator_position_variance(code, covariance)


@kernel
def _snapshot_measured(run, state, tick, sensors, samples, positioning, nav, going):
    """Run.SNAPSHOT's measured block: what the controllers will read at ``tick``, the next one (the loop's
    navigation state before that tick's fixes and velocity samples: instruments as measure() reads them, x, y
    the estimate and u, v, w from the estimator's model with positioning, else the truth). A run that has
    ended (not ``going``) flies no next tick: the block is what its last tick read (``nav``), as its last row.
    Called after _snapshot (it reads the estimate _snapshot wrote)."""
    measured = view(run, SNAPSHOT_MEASURED, 12)
    if not going:
        for i in range(12):
            measured[i] = nav[i]
        return
    measure(state, tick, sensors, samples, measured)
    if positioning:
        measured[0], measured[1] = run[SNAPSHOT_FILTER], run[SNAPSHOT_FILTER + 1]
        for i in range(3):
            measured[6 + i] = run[Run.MODEL_STATE + 6 + i]
    else:
        measured[0], measured[1] = state[State.X], state[State.Y]
        for i in range(3):
            measured[6 + i] = state[6 + i]


def pack_inputs(vehicle, plant, ctrl, settings, faults, sensors, samples, current_times, current_velocities, legs,
                leg_data) -> np.ndarray:
    """The constant inputs of a run as one vector (one array to unbox a call of run_ticks: Simulation.step
    calls it every control period): the vehicles, gains and settings (PARAMS_SIZES), then a header of
    (offset, rows) per table, then the tables row-major, in the order of the arguments. ``legs`` and
    ``leg_data`` are the leg table and the leg data (maresim.sim.leg_table.leg_tables), each packed once; ``sensors``
    and ``samples`` the sensor table and the samples table (maresim.sensing.table)."""
    parts = (vehicle, plant, ctrl, settings)
    assert [part.size for part in parts] == [PARAMS_SIZES[k] for k in range(4)]
    tables = (faults, sensors, samples, current_times, current_velocities, legs, leg_data)
    header, offset = [], TABLES_HEADER + 2 * len(tables)
    for table in tables:
        header += [offset, table.shape[0]]
        offset += table.size
    return np.concatenate([*parts, np.array(header, dtype=float),
                           *(np.ascontiguousarray(t, dtype=float).ravel() for t in tables)])


@kernel
def _table(tables, index, width):
    start, rows = int(tables[TABLES_HEADER + 2 * index]), int(tables[TABLES_HEADER + 2 * index + 1])
    return view(tables, start, (rows, width))


@kernel
def _vector(tables, index):
    """Table ``index`` of the inputs when it is one-dimensional (its rows are its entries)."""
    return view(tables, int(tables[TABLES_HEADER + 2 * index]), int(tables[TABLES_HEADER + 2 * index + 1]))


@released_kernel
def run_ticks(first, count, inputs, run):
    """Fly ticks ``first`` .. ``first + count - 1`` (from Run.TICK with FROM_WHERE_IT_IS) of a run set up by
    start_run, or fewer if it ends or the log buffer is full; ``inputs`` as pack_inputs makes them, ``run``
    as new_run (the plant's state, the latency history, the legs' times and the log are views of it).

    Row k of the log buffer is tick ``Run.LOG_BASE + k``: a buffer of every tick up to max_time (Run.LOG_BASE
    0), or a chunk of a streamed run whose caller moves Run.LOG_BASE to Run.TICK before each call.
    ``leg_times`` (legs x 3) receives each leg's start, end and whether its end condition was met (NaN for
    legs never started). When the run ends, ``run[Run.STATUS]`` says how: COMPLETED (every leg ended by its condition), TIME_LIMIT, ABORTED (by
    the supervisor), or an integrator code (non-finite, pitch), with Run.ROWS, Run.STOP_TIME, Run.BAD_INDEX.
    """
    # every view is made by compiled.view (no call out, no check of the shape): run_ticks is called every
    # control period by a Simulation stepped from Python, and numba's reshape cost ~30 ns a view
    vehicle = view(inputs, 0, VEHICLE_SIZE)
    plant = view(inputs, VEHICLE_SIZE, VEHICLE_SIZE)
    ctrl = view(inputs, 2 * VEHICLE_SIZE, CONTROLLER_SIZE)
    settings = view(inputs, 2 * VEHICLE_SIZE + CONTROLLER_SIZE, SETTINGS_SIZE)
    faults = _table(inputs, 0, 3)
    sensors = _table(inputs, 1, SENSOR_WIDTH)
    samples = _table(inputs, 2, SAMPLE_WIDTH)
    current_times = _vector(inputs, 3)
    current_velocities = _table(inputs, 4, 3)
    legs = _table(inputs, 5, L.LEG_WIDTH)
    leg_data = _vector(inputs, 6)
    state = view(run, Run.STATE, STATE_SIZE)
    history_rows = int(settings[Settings.LATENCY_TICKS]) + 2
    history = view(run, RUN_SIZE, history_rows * HISTORY_WIDTH)
    # the legs' times are written into ``run`` itself, not through a borrowed view: numba dropped the store of
    # the last leg's end when max_time came (no read of the view follows it), leaving that end NaN
    leg_times_at = RUN_SIZE + history_rows * HISTORY_WIDTH
    log_start = RUN_SIZE + history_rows * HISTORY_WIDTH + legs.shape[0] * 3
    width = log_width(settings)
    log = view(run, log_start, ((run.shape[0] - log_start) // width, width))
    logs_measured = settings[Settings.LOG_MEASURED] == 1.0
    step, steps = settings[Settings.STEP], int(settings[Settings.STEPS])
    period = step * steps
    ticks = int(np.floor(settings[Settings.MAX_TIME] / period + 1e-9))
    positioning = settings[Settings.POSITIONING] == 1.0
    work = view(run, Run.WORK, (WORKSPACE_ROWS, STATE_SIZE))
    control_work = view(run, Run.CONTROL_WORK, (8, 6))
    memory = view(run, Run.MEMORY, MEMORY_SIZE)
    current = view(run, Run.CURRENT, 3)
    nav_current = view(run, Run.NAV_CURRENT, 3)
    commands = view(run, Run.COMMANDS, 4)
    applied = view(run, Run.APPLIED, 4)
    saturated = view(run, Run.SATURATED, 4)
    next_state = view(run, Run.NEXT_STATE, STATE_SIZE)
    nav = view(run, Run.NAV, STATE_SIZE)
    model_state = view(run, Run.MODEL_STATE, STATE_SIZE)
    model_rate = view(run, Run.MODEL_RATE, STATE_SIZE)
    fault_efficiency = view(run, Run.FAULT_EFFICIENCY, 4)
    efficiency = view(run, Run.EFFICIENCY, 4)
    unit_efficiency = view(run, Run.UNIT_EFFICIENCY, 4)
    external = view(run, Run.EXTERNAL, 8)
    estimator = int(settings[Settings.ESTIMATOR])
    tuning = view(settings, Settings.TUNING, TUNING_SIZE)
    filter_state = view(run, Run.FILTER, STATE_SIZES[estimator])
    covariance = view(run, Run.COVARIANCE, (COVARIANCE_SIZES[estimator], COVARIANCE_SIZES[estimator]))
    h = history.shape[0] // HISTORY_WIDTH
    truth_history = view(history, History.TRUTH * h, (h, 2))
    history_state = view(history, History.STATE * h, (h, STATE_CAPACITY))
    history_cov = view(history, History.COVARIANCE * h, (h, COVARIANCE_CAPACITY))
    history_input = view(history, History.INPUT * h, (h, 2))
    water_north, water_east = run[Run.WATER_NORTH], run[Run.WATER_EAST]
    attitude = (1.0, 0.0, 1.0, 0.0)  # of the process model: set on every tick it predicts, before it does
    next_fault, next_fix = int(run[Run.NEXT_FAULT]), int(run[Run.NEXT_FIX])
    rejections, next_velocity, next_valid = (int(run[Run.REJECTIONS]), int(run[Run.NEXT_VELOCITY]),
                                             int(run[Run.NEXT_VALID]))
    verdict, abort_time, leg_index = int(run[Run.VERDICT]), run[Run.ABORT_TIME], int(run[Run.LEG])
    status, rows, bad_index, stop_time = RUN_GOING, 0, -1, 0.0
    tick = int(run[Run.TICK]) if first == FROM_WHERE_IT_IS else first
    log_base = int(run[Run.LOG_BASE])
    last = min(tick + count, ticks + 1, log_base + log.shape[0])  # never past the log buffer's end
    while tick < last:
        t = tick * period
        row = log[tick - log_base]
        for i in range(Column.ESTIMATE, LOG_WIDTH):
            row[i] = np.nan
        row[Column.FIX + FixLog.STATUS] = FIX_NONE
        current_at(t, current_times, current_velocities, current)
        next_fault, fault_now = _apply_faults(t, faults, next_fault, fault_efficiency)
        # navigation state: what the vehicle knows
        measure(state, tick, sensors, samples, nav)
        if positioning:
            truth_history[tick % h, 0], truth_history[tick % h, 1] = state[State.X], state[State.Y]
            next_valid = remember(tick, sensors, samples, next_valid, filter_state, covariance, history_state,
                                  history_cov)
            next_fix, rejections = apply_fixes(
                estimator, tick, sensors, samples, next_fix, rejections, truth_history, filter_state, covariance,
                history_state, history_cov, history_input, tuning, period, view(row, Column.FIX, FIX_LOG_SIZE))
            for i in range(3):
                nav[6 + i] = model_state[6 + i]
            next_velocity = apply_velocity_samples(estimator, tick, sensors, samples, next_velocity, state, nav,
                                                   current, model_state, filter_state, covariance,
                                                   settings[Settings.VELOCITY_GROUND] == 1.0, tuning)
            nav[State.X], nav[State.Y] = estimator_position(estimator, filter_state)
            nav_current[0], nav_current[1] = estimator_current(estimator, filter_state)
            water_north, water_east, attitude = water_velocity_and_attitude(nav)
            log_estimate(estimator, filter_state, covariance, water_north, water_east,
                         view(row, Column.ESTIMATE, ESTIMATE_LOG_SIZE))
        else:
            nav[State.X], nav[State.Y] = state[State.X], state[State.Y]
            for i in range(3):
                nav[6 + i] = state[6 + i]
                nav_current[i] = current[i]
        if logs_measured:  # what the controllers read this tick (the final row's too)
            for i in range(12):
                row[Column.MEASURED + i] = nav[i]
        # supervisor
        if verdict == SAFE:
            if nav[State.Z] > settings[Settings.MAX_DEPTH]:
                verdict = DEPTH_LIMIT
            elif positioning and largest_position_variance(estimator, covariance) > settings[Settings.MAX_SIGMA] ** 2:
                verdict = UNCERTAIN
            elif fault_now and settings[Settings.ABORT_ON_FAULT] == 1.0:
                verdict = THRUSTER_FAULT
            if verdict != SAFE:
                abort_time = t
                run[leg_times_at + 3 * leg_index + 1], run[leg_times_at + 3 * leg_index + 2] = t, 0.0
                memory[Memory.INT_THETA] = 0.0
        elif nav[State.Z] <= SURFACED_DEPTH or t - abort_time >= settings[Settings.SAFE_DURATION]:
            _log_final_state(row, t, leg_index, legs[leg_index], state)
            row[Column.SUPERVISOR] = verdict
            status, rows, stop_time = ABORTED, tick + 1, t
            break
        leg = legs[leg_index]
        if verdict == SAFE:
            finished = False
            while leg_is_over(t, nav, leg, memory):
                run[leg_times_at + 3 * leg_index + 1], run[leg_times_at + 3 * leg_index + 2] = t, 1.0
                leg_index += 1
                if leg_index == legs.shape[0]:
                    _log_final_state(row, t, leg_index - 1, legs[leg_index - 1], state)
                    row[Column.SUPERVISOR] = SAFE
                    finished = True
                    break
                start_leg(t, nav, memory)
                run[leg_times_at + 3 * leg_index] = t
                leg = legs[leg_index]
            if finished:
                leg_index -= 1
                status, rows, stop_time = COMPLETED, tick + 1, t
                break
        row[Column.T], row[Column.LEG] = t, leg_index
        row[Column.HORIZONTAL_MODE], row[Column.VERTICAL_MODE] = leg[LegRow.HORIZONTAL_MODE], leg[LegRow.VERTICAL_MODE]
        row[Column.SUPERVISOR] = verdict
        for i in range(12):
            row[Column.STATE + i] = state[i]
        if verdict == SAFE:
            control_tick(t, nav, leg, leg_data, memory, nav_current, period, vehicle, ctrl, control_work, row,
                         commands, external)
        else:
            for i in range(Column.U_REF, Column.V_HORIZONTAL + 1):
                row[i] = np.nan
            row[Column.GUIDANCE_PHASE] = NO_PHASE
            _safe_commands(nav, settings, memory, period, vehicle, ctrl, control_work, commands)
        applied[0], applied[1] = allocate_pair(commands[0], commands[1], plant[VehicleParams.MAX_FORCE])
        applied[2], applied[3] = allocate_pair(commands[2], commands[3], plant[VehicleParams.MAX_FORCE + 2])
        for k in range(4):
            efficiency[k] = settings[Settings.THRUST_SCALE] * fault_efficiency[k]
            limit = plant[VehicleParams.MAX_FORCE + k]
            lagged = plant[VehicleParams.TIME_CONSTANT + k] > 0.0
            delivered = state[State.THRUST_PORT + k] if lagged else min(max(applied[k], -limit), limit)
            row[Column.F_PORT + k] = efficiency[k] * delivered
            row[Column.F_PORT_CMD + k] = commands[k]
        row[Column.CURRENT_X], row[Column.CURRENT_X + 1] = current[0], current[1]
        if tick == ticks:
            if verdict != SAFE:  # max_time came during the safe action: still an abort, ended at abort_time
                status = ABORTED
            else:
                run[leg_times_at + 3 * leg_index + 1] = ticks * period
                status = TIME_LIMIT
            rows, stop_time = ticks + 1, ticks * period
            break
        integrator, index, k = advance_control_period(t, state, applied, efficiency, step, steps, current_times,
                                                      current_velocities, plant, settings[Settings.PITCH_LIMIT],
                                                      saturated,
                                                      work, next_state)
        if integrator != RUNNING:
            status, rows, bad_index, stop_time = integrator, tick + 1, index, t + k * step
            break
        if positioning:  # the estimator's process model and its prediction
            history_input[tick % h, 0], history_input[tick % h, 1] = water_north, water_east
            predict(estimator, nav, applied, model_state, model_rate, unit_efficiency, vehicle, attitude, work,
                    period, filter_state, covariance, water_north, water_east, tuning)
        tick += 1
    run[Run.TICK] = tick + 1 if status != RUN_GOING else tick
    _snapshot(run, state, run[Run.TICK] * period, estimator)
    if logs_measured or positioning:  # else they read the true state, which Simulation.state shows as read
        _snapshot_measured(run, state, int(run[Run.TICK]), sensors, samples, positioning, nav, status == RUN_GOING)
    run[Run.WATER_NORTH], run[Run.WATER_EAST] = water_north, water_east
    run[Run.NEXT_FAULT], run[Run.NEXT_FIX] = next_fault, next_fix
    run[Run.REJECTIONS], run[Run.NEXT_VELOCITY], run[Run.NEXT_VALID] = rejections, next_velocity, next_valid
    run[Run.VERDICT], run[Run.ABORT_TIME], run[Run.LEG] = verdict, abort_time, leg_index
    if status != RUN_GOING:
        run[Run.STATUS], run[Run.ROWS], run[Run.BAD_INDEX], run[Run.STOP_TIME] = status, rows, bad_index, stop_time
    else:
        run[Run.ROWS] = tick
