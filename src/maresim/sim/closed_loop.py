"""The closed loop, compiled whole, written out from its blocks (maresim.sim.loop_blocks: the environment, the
instruments, the estimator, the supervisor, the leg sequence, the controllers, the thrusters, the plant).

Every control period the blocks' tick kernels run in that order: the current and faults at t, what the
instruments read, the fixes into the estimate, the supervisor's verdict, the leg's end conditions, the leg's
guidance and vertical controller and the velocity controllers of eq. (12) (thrust commands), the allocation
within the limits, the plant one control period on with the command held, the estimator's prediction. The run
vector (Run) is the loop's own slots, the signals the blocks share, and each block's state, laid out from the
list; run_ticks and start_run are generated from it (RUN_TICKS_SOURCE is the loop of every block). A run flies
the loop of the blocks it uses: the optional ones (a sensor's, Block.sensor: LBL's, USBL's) only when its sensor
table has their samples (needed_blocks, run_ticks_of: one compiled loop for each set of them).
"""

from __future__ import annotations

import ast
import functools

import numpy as np

from ..compiled import inline_kernel, kernel, released_kernel, view
from ..control.gains import CONTROLLER_SIZE
from ..control.leg_blocks import (  # noqa: F401  (EXTERNAL, External and MEMORY_SIZE re-exported for Simulation)
    EXTERNAL, MEMORY_SIZE, External,
)
from ..guidance import PHASE_NAMES
from ..guidance.registry import HORIZONTAL_MODES
from ..control.vertical_modes import VERTICAL_MODES
from ..model.packed import VEHICLE
from ..model.plant import STATE_SIZE, WORKSPACE_ROWS
from ..model.kinematics import ATTITUDE_MEMO_SIZE
from ..model.state import State
from ..navigation.contract import TUNING_SIZE
from ..navigation.registry import (
    COVARIANCE_CAPACITY, COVARIANCE_SIZES, STATE_CAPACITY, STATE_SIZES, estimator_current, estimator_position,
    estimator_position_variance,
)
from ..sensing.instruments import read_instruments
from ..sensing.draws import FIX_STATUS_NAMES
from ..sensing.table import SAMPLE_WIDTH, SENSOR_WIDTH, SensorRow
from ..layout import Fields, Layout
from .block import Loop, block_views, check_blocks, start_lines, state_offsets, tick_lines
from .loop_blocks import BLOCKS
from .run_status import ABORTED, COMPLETED, RUN_GOING, TIME_LIMIT  # noqa: F401  (re-exported)
from .settings import SETTINGS, SETTINGS_SIZE, Settings  # noqa: F401  (re-exported)
from .supervisor import SUPERVISOR_NAMES, SURFACED_DEPTH  # noqa: F401  (re-exported)
from .tables import (  # noqa: F401  (the columns re-exported)
    HISTORY, HISTORY_WIDTH, LOG_COLUMNS, LOG_WIDTH, MEASURED_COLUMNS, MEASURED_WIDTH, PING_WIDTH, USBL_PING_WIDTH,
    WAVE_COLUMNS, WAVE_WIDTH, Column, History,
)
from ..model.waves import COMPONENT_WIDTH, NO_WAVES, SEA_SIZE, refresh_sea, sea_velocity
from . import leg_table as L

#: The log row, one slot per column (Column.T, Column.LEG, Column.STATE + State.X, ... are the columns' offsets); the measured
#: columns (Column.MEASURED ...) follow LOG_COLUMNS in a run that logs them (Settings.LOG_MEASURED).
LOG_ROW = Layout.of("log", Column)
#: The categorical columns of the log and the labels of their codes (code k is labels[k]).
LOG_CATEGORIES = {
    "horizontal_mode": HORIZONTAL_MODES, "vertical_mode": VERTICAL_MODES, "guidance_phase": PHASE_NAMES,
    "fix_status": FIX_STATUS_NAMES, "supervisor": SUPERVISOR_NAMES,
}


class Shared(Fields):
    """The signals the blocks share in the run vector (each a view named after its field in lower case, in the
    kernels' parameters), after Loop's slots."""

    EXTERNAL = 8  # what the caller sets for external legs (EXTERNAL)
    MEMORY = MEMORY_SIZE  # the active leg's memory (maresim.control.leg_blocks.Memory)
    CURRENT = 3  # the true current at t
    SEA = SEA_SIZE  # the waves' last sample (maresim.model.waves.SeaSample)
    WAVE = 4  # the wave velocity at the vehicle at t (NED) and the pressure head of the waves (m)
    NAV_CURRENT = 3  # the current the controllers read
    COMMANDS = 4  # the controllers' thrust commands
    APPLIED = 4  # after allocation
    SATURATED = 4
    NEXT_STATE = STATE_SIZE
    NAV = STATE_SIZE  # what the controllers read (x, y, z, phi, theta, psi, u, v, w, p, q, r)
    MODEL_STATE = STATE_SIZE  # the estimator's process model
    MODEL_RATE = STATE_SIZE
    FAULT_EFFICIENCY = 4
    EFFICIENCY = 4
    UNIT_EFFICIENCY = 4
    FILTER = STATE_CAPACITY  # the estimator's state and covariance
    COVARIANCE = COVARIANCE_CAPACITY
    WORK = WORKSPACE_ROWS * STATE_SIZE
    CONTROL_WORK = 8 * 6
    ATTITUDE_MEMO = ATTITUDE_MEMO_SIZE  # the tick's attitude cosines and sines (maresim.model.kinematics.cos_sin)
    # after each call: the next tick's time, the true state, the estimate (x, y, current x, current y), its
    # variance (x, y), what the controllers read at that tick
    SNAPSHOT = 1 + 12 + 4 + 2 + 12


def _run_fields() -> list[tuple[str, int]]:
    """Run's fields: Loop's, Shared's, each block's state (its fields' names, unique across the blocks), and the
    plant's state last (start_run sets every slot before it)."""
    parts = [Loop, Shared, *(block.state for block in BLOCKS if block.state is not None)]
    fields = [(member.name, member.width) for part in parts for member in part] + [("STATE", STATE_SIZE)]
    names = [name for name, _ in fields]
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise ValueError(f"the run vector's fields {repeated} are declared by more than one block")
    return fields


#: What a run carries from one call of run_ticks to the next: where it is, how it stands, the signals the blocks
#: share and every block's state. Python reads it through Simulation; the kernels through views.
Run = Fields("Run", _run_fields(), module=__name__)
RUN = Layout.of("run", Run)
#: Where the latency history starts in the vector of a run (new_run); the legs' times follow it.
RUN_SIZE = RUN.size
#: Where each block's state starts in the run vector.
BLOCK_OFFSETS, _ = state_offsets(BLOCKS, Run.SNAPSHOT + Run.SNAPSHOT.width)
assert all(BLOCK_OFFSETS[block.name] == Run[next(iter(block.state)).name]
           for block in BLOCKS if block.state is not None)
#: As ``first`` of run_ticks: the run's next tick (Run.TICK).
FROM_WHERE_IT_IS = -1
#: The parts of ``params`` (pack_inputs): the nominal and the plant vehicle, the gains, the settings.
VEHICLE_SIZE = VEHICLE.size
PARAMS_SIZES = (VEHICLE_SIZE, VEHICLE_SIZE, CONTROLLER_SIZE, SETTINGS_SIZE)
#: Where the tables' header starts in the inputs of pack_inputs (after the parts of PARAMS_SIZES).
TABLES_HEADER = VEHICLE_SIZE + VEHICLE_SIZE + CONTROLLER_SIZE + SETTINGS_SIZE


@kernel
def log_width(settings):
    """Columns of a row of the run's log: LOG_COLUMNS, MEASURED_COLUMNS with Settings.LOG_MEASURED, and WAVE_COLUMNS
    with Settings.WAVES (which logs the measured ones too)."""
    width = LOG_WIDTH + MEASURED_WIDTH if settings[Settings.LOG_MEASURED] == 1.0 else LOG_WIDTH
    return width + WAVE_WIDTH if settings[Settings.WAVES] == 1.0 else width


def new_run(settings: np.ndarray, legs: int, log_rows: int) -> tuple[np.ndarray, ...]:
    """The vector a run carries from one call of run_ticks to the next (one array to unbox a call): RUN (the
    plant's state at Run.STATE), then the latency history (a row per tick of latency, and two; stored column
    block by column block, HISTORY, so that each block is a contiguous table), then the legs' times (legs x 3,
    NaN for a leg never started), then the ping table (Settings.PINGS rows of PING_WIDTH: the LBL
    interrogations, none without) and the USBL ping table (Settings.USBL_PINGS rows of USBL_PING_WIDTH), then the
    log (``log_rows`` x log_width; the loop writes every column of every row it keeps). Returned with its views
    of the state, the history, the legs' times, the ping table, the USBL ping table and the log."""
    rows = int(settings[Settings.LATENCY_TICKS]) + 2
    width = log_width(settings)
    pings_start = RUN_SIZE + rows * HISTORY_WIDTH + legs * 3
    pings, usbl_pings = int(settings[Settings.PINGS]), int(settings[Settings.USBL_PINGS])
    usbl_start = pings_start + pings * PING_WIDTH
    log_start = usbl_start + usbl_pings * USBL_PING_WIDTH
    run = np.zeros(log_start + log_rows * width)
    history = run[RUN_SIZE:RUN_SIZE + rows * HISTORY_WIDTH]
    leg_times = run[RUN_SIZE + rows * HISTORY_WIDTH:pings_start].reshape((legs, 3))
    leg_times[:] = np.nan
    return (run, run[Run.STATE:Run.STATE + STATE_SIZE], history, leg_times,
            run[pings_start:usbl_start].reshape((pings, PING_WIDTH)),
            run[usbl_start:log_start].reshape((usbl_pings, USBL_PING_WIDTH)),
            run[log_start:].reshape((log_rows, width)))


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
def _snapshot_measured(run, state, tick, sensors, samples, positioning, nav, going, waves, sea, wave, work, period):
    """Run.SNAPSHOT's measured block: what the controllers will read at ``tick``, the next one (the loop's
    navigation state before that tick's fixes and velocity samples: instruments as measure() reads them, x, y
    the estimate and u, v, w from the estimator's model with positioning, else the truth). A run that has
    ended (not ``going``) flies no next tick: the block is what its last tick read (``nav``), as its last row.
    Called after _snapshot (it reads the estimate _snapshot wrote). In waves, the depth read is the pressure depth at
    the next tick (``wave`` then holds the sea there, as the next tick's environment will find it)."""
    measured = view(run, SNAPSHOT_MEASURED, 12)
    if not going:
        for i in range(12):
            measured[i] = nav[i]
        return
    if waves.shape[0] > 0:
        t = tick * period
        refresh_sea(t, state[State.X], state[State.Y], state[State.Z], waves, sea)
        wave[3] = sea_velocity(t, state[State.X], state[State.Y], state[State.Z], sea, wave[0:3], work[1][9:12],
                               work[2][6:15])
    read_instruments(state, tick, sensors, samples, wave, measured)
    if positioning:
        measured[0], measured[1] = run[SNAPSHOT_FILTER], run[SNAPSHOT_FILTER + 1]
        for i in range(3):
            measured[6 + i] = run[Run.MODEL_STATE + 6 + i]
    else:
        measured[0], measured[1] = state[State.X], state[State.Y]
        for i in range(3):
            measured[6 + i] = state[6 + i]


#: The tables of a run's inputs, in pack_inputs' order: each its name (what run_ticks's prologue binds it to) and the
#: width of its rows as the prologue reads it (None: a vector, one entry a row).
INPUT_TABLES = (("faults", "3"), ("sensors", "SENSOR_WIDTH"), ("samples", "SAMPLE_WIDTH"), ("current_times", None),
                ("current_velocities", "3"), ("legs", "L.LEG_WIDTH"), ("leg_data", None), ("beacons", "4"),
                ("sound_profile", "2"), ("waves", "COMPONENT_WIDTH"))
#: Each input table's index, by its name (its (offset, rows) is entry TABLES_HEADER + 2 index of the inputs).
INPUT_TABLE = {name: k for k, (name, _) in enumerate(INPUT_TABLES)}


def pack_inputs(vehicle, plant, ctrl, settings, faults, sensors, samples, current_times, current_velocities, legs,
                leg_data, beacons, sound_profile, waves=NO_WAVES) -> np.ndarray:
    """The constant inputs of a run as one vector (one array to unbox a call of run_ticks: Simulation.step
    calls it every control period): the vehicles, gains and settings (PARAMS_SIZES), then a header of
    (offset, rows) per table, then the tables row-major, in the order of the arguments. ``legs`` and
    ``leg_data`` are the leg table and the leg data (maresim.sim.leg_table.leg_tables), each packed once; ``sensors``
    and ``samples`` the sensor table and the samples table (maresim.sensing.table); ``beacons`` and
    ``sound_profile`` the LBL beacons and the water's sound speed (maresim.sensing.lbl); ``waves`` the wave table
    (maresim.model.waves.draw_components; none by default: calm water)."""
    parts = (vehicle, plant, ctrl, settings)
    assert [part.size for part in parts] == [PARAMS_SIZES[k] for k in range(4)]
    tables = (faults, sensors, samples, current_times, current_velocities, legs, leg_data, beacons, sound_profile,
              waves)
    assert len(tables) == len(INPUT_TABLES)
    header, offset = [], TABLES_HEADER + 2 * len(tables)
    for table in tables:
        header += [offset, table.shape[0]]
        offset += table.size
    return np.concatenate([*parts, np.array(header, dtype=float),
                           *(np.ascontiguousarray(t, dtype=float).ravel() for t in tables)])


@inline_kernel
def _table(tables, index, width):
    """Table ``index`` of the inputs, ``width`` columns wide (a view, as _vector's: both inlined into the loop)."""
    start, rows = int(tables[TABLES_HEADER + 2 * index]), int(tables[TABLES_HEADER + 2 * index + 1])
    return view(tables, start, (rows, width))


@inline_kernel
def _vector(tables, index):
    """Table ``index`` of the inputs when it is one-dimensional (its rows are its entries)."""
    return view(tables, int(tables[TABLES_HEADER + 2 * index]), int(tables[TABLES_HEADER + 2 * index + 1]))



#: The signals of the loop that are views of the run vector, each named after its Shared field in lower case.
_SHARED_VECTORS = tuple(field for field in Shared
                        if field not in (Shared.FILTER, Shared.COVARIANCE, Shared.WORK, Shared.CONTROL_WORK,
                                         Shared.SNAPSHOT))

#: What every kernel of run_ticks's prologue binds, in order: the inputs' vectors and tables (pack_inputs), the run
#: vector's views, the run's settings. Every name bound here (and ``t``, ``tick``, ``row`` of the tick) is a signal
#: a block's tick kernel may take as a parameter.
_TICK_PROLOGUE = """\
vehicle = view(inputs, 0, VEHICLE_SIZE)
plant = view(inputs, VEHICLE_SIZE, VEHICLE_SIZE)
ctrl = view(inputs, 2 * VEHICLE_SIZE, CONTROLLER_SIZE)
settings = view(inputs, 2 * VEHICLE_SIZE + CONTROLLER_SIZE, SETTINGS_SIZE)
""" + "".join(f"{name} = _vector(inputs, {k})\n" if width is None else f"{name} = _table(inputs, {k}, {width})\n"
              for k, (name, width) in enumerate(INPUT_TABLES)) + """\
state = view(run, Run.STATE, STATE_SIZE)
history_rows = int(settings[Settings.LATENCY_TICKS]) + 2
history = view(run, RUN_SIZE, history_rows * HISTORY_WIDTH)
leg_times_at = RUN_SIZE + history_rows * HISTORY_WIDTH
pings_at = leg_times_at + legs.shape[0] * 3
pings = view(run, pings_at, (int(settings[Settings.PINGS]), PING_WIDTH))
usbl_pings_at = pings_at + pings.shape[0] * PING_WIDTH
usbl_pings = view(run, usbl_pings_at, (int(settings[Settings.USBL_PINGS]), USBL_PING_WIDTH))
log_start = usbl_pings_at + usbl_pings.shape[0] * USBL_PING_WIDTH
width = log_width(settings)
log = view(run, log_start, ((run.shape[0] - log_start) // width, width))
logs_measured = settings[Settings.LOG_MEASURED] == 1.0
step, steps = settings[Settings.STEP], int(settings[Settings.STEPS])
period = step * steps
ticks = int(np.floor(settings[Settings.MAX_TIME] / period + 1e-9))
positioning = settings[Settings.POSITIONING] == 1.0
work = view(run, Run.WORK, (WORKSPACE_ROWS, STATE_SIZE))
control_work = view(run, Run.CONTROL_WORK, (8, 6))
estimator = int(settings[Settings.ESTIMATOR])
tuning = view(settings, Settings.TUNING, TUNING_SIZE)
filter_state = view(run, Run.FILTER, STATE_SIZES[estimator])
covariance = view(run, Run.COVARIANCE, (COVARIANCE_SIZES[estimator], COVARIANCE_SIZES[estimator]))
h = history.shape[0] // HISTORY_WIDTH
truth_history = view(history, History.TRUTH * h, (h, 2))
history_state = view(history, History.STATE * h, (h, STATE_CAPACITY))
history_cov = view(history, History.COVARIANCE * h, (h, COVARIANCE_CAPACITY))
history_input = view(history, History.INPUT * h, (h, 2))
loop = view(run, 0, LOOP_SIZE)
"""
#: What start_run binds before the blocks' start kernels (the signals they may take, with start_run's arguments
#: state, settings, run, history and leg_times).
_START_PROLOGUE = """\
for i in range(Run.STATE):
    run[i] = 0.0
for i in range(history.shape[0]):
    history[i] = 0.0
run[Run.STATUS], run[Run.BAD_INDEX] = RUN_GOING, -1.0
estimator = int(settings[Settings.ESTIMATOR])
tuning = view(settings, Settings.TUNING, TUNING_SIZE)
filter_state = view(run, Run.FILTER, STATE_SIZES[estimator])
covariance = view(run, Run.COVARIANCE, (COVARIANCE_SIZES[estimator], COVARIANCE_SIZES[estimator]))
"""
LOOP_SIZE = len(Loop)


def _bound_names(prologue: str) -> tuple[str, ...]:
    """The names a prologue binds at its top level (the targets of its assignments, in order)."""
    targets = [target for node in ast.parse(prologue).body if isinstance(node, ast.Assign) for target in node.targets]
    return tuple(name.id for target in targets for name in (target.elts if isinstance(target, ast.Tuple) else (target,))
                 if isinstance(name, ast.Name))


_VECTOR_LINES = [f"{field.name.lower()} = view(run, Run.{field.name}, {field.width})" for field in _SHARED_VECTORS]
#: The signals a block's tick kernel may take, and its start kernel.
TICK_SIGNALS = ("inputs", "run", *_bound_names(_TICK_PROLOGUE), *(field.name.lower() for field in _SHARED_VECTORS), "t", "tick",
                "row")
START_SIGNALS = ("state", "settings", "run", "history", "leg_times", *_bound_names(_START_PROLOGUE),
                 *(field.name.lower() for field in _SHARED_VECTORS))
check_blocks(BLOCKS, TICK_SIGNALS, START_SIGNALS)


def _indented(lines, indent: str = "    ") -> list[str]:
    return [indent + line for line in lines]


def _generated(name: str, lines: list[str], namespace: dict):
    """Compile the generated function ``name`` from ``lines`` in this module's namespace with ``namespace`` added
    (its blocks' kernels). It is filed under this module's file so that numba's cache keeps it (maresim.compiled: its cache file is named by its code, its freshness by the sources)."""
    source = "\n".join(lines) + "\n"
    code = compile(source, __file__, "exec")
    scope = dict(globals(), **namespace)
    exec(code, scope)
    return source, scope[name]


def _loop_lines(name: str, tick_calls: list[str], snapshot: bool = True) -> list[str]:
    """The lines of ``name(first, count, inputs, run)``, the loop of run_ticks with ``tick_calls`` as its tick: the
    prologue's views, then each tick the calls, then the run's snapshot (unless not ``snapshot``) and how it
    stands."""
    return [
        f"def {name}(first, count, inputs, run):",
        *_indented(_TICK_PROLOGUE.splitlines()),
        *_indented(_VECTOR_LINES),
        *block_views(BLOCKS, BLOCK_OFFSETS, "    "),
        "    status = RUN_GOING",
        "    tick = int(run[Run.TICK]) if first == FROM_WHERE_IT_IS else first",
        "    log_base = int(run[Run.LOG_BASE])",
        "    last = min(tick + count, ticks + 1, log_base + log.shape[0])  # never past the log buffer's end",
        "    while tick < last:",
        "        t = tick * period",
        "        row = log[tick - log_base]",
        *tick_calls,
        "        tick += 1",
        "    run[Run.TICK] = tick + 1 if status != RUN_GOING else tick",
        *(["    _snapshot(run, state, run[Run.TICK] * period, estimator)",
           "    if logs_measured or positioning:  # else they read the true state, which Simulation.state shows as read",
           "        _snapshot_measured(run, state, int(run[Run.TICK]), sensors, samples, positioning, nav, "
           "status == RUN_GOING, waves, sea, wave, work, period)"] if snapshot else []),
        "    if status != RUN_GOING:",
        "        run[Run.STATUS], run[Run.ROWS] = status, tick + 1",
        "    else:",
        "        run[Run.ROWS] = tick",
    ]


#: The blocks a run's loop may leave out (compiling what a mission uses): each works on one sensor's samples
#: (Block.sensor) and does nothing in a run without them. The others are in every run's loop.
OPTIONAL_BLOCKS = tuple(block.name for block in BLOCKS if block.sensor is not None)


def needed_blocks(sensors: np.ndarray) -> tuple[str, ...]:
    """The optional blocks (OPTIONAL_BLOCKS, in their order) a run's loop needs: those whose sensor has samples
    in the run's sensor table ``sensors`` (maresim.sensing.table)."""
    return tuple(block.name for block in BLOCKS
                 if block.sensor is not None and sensors[block.sensor, SensorRow.COUNT] > 0)


def loop_blocks(optional: tuple[str, ...] = ()) -> tuple:
    """The blocks of the loop with the optional blocks ``optional``: every block of BLOCKS without a sensor, and
    those named, in BLOCKS's order."""
    unknown = sorted(set(optional) - set(OPTIONAL_BLOCKS))
    if unknown:
        raise ValueError(f"{unknown} are not optional blocks of the loop ({', '.join(OPTIONAL_BLOCKS)})")
    return tuple(block for block in BLOCKS if block.sensor is None or block.name in optional)


@functools.cache
def _loop(optional: tuple[str, ...]) -> tuple[str, object]:
    calls, kernels = tick_lines(loop_blocks(optional), " " * 8)
    source, function = _generated("run_ticks", _loop_lines("run_ticks", calls), kernels)
    return source, released_kernel(function)


def _normalised(optional) -> tuple[str, ...]:
    chosen = set(optional)
    loop_blocks(tuple(chosen))  # refuses a name that is not an optional block's
    return tuple(name for name in OPTIONAL_BLOCKS if name in chosen)


def run_ticks_of(optional=()):
    """The compiled loop (as run_ticks) of a run that needs the optional blocks ``optional`` (needed_blocks),
    one dispatcher, and one cache entry, for each set of them."""
    return _loop(_normalised(optional))[1]


def loop_source(optional=()) -> str:
    """The source that compiles into run_ticks_of(``optional``)."""
    return _loop(_normalised(optional))[0]


_start_calls, _start_kernels = start_lines(BLOCKS, " " * 4)
#: The source of the loop with every block, as it compiles: the prologue's views, then each tick the blocks in
#: their order (a run's loop leaves out the optional blocks it does not need: loop_source).
RUN_TICKS_SOURCE = loop_source(OPTIONAL_BLOCKS)


def partial_loop(names: tuple[str, ...], snapshot: bool):
    """The Python function of run_ticks's loop with only the blocks ``names`` (of BLOCKS) in its tick, in their
    order, and its snapshot of the run at the end if ``snapshot``: typed as run_ticks is, it calls their kernels
    with the types run_ticks gives them (maresim.sim.parallel_compile compiles them so, in two processes). Not for
    flying: the other blocks are left out."""
    unknown = sorted(set(names) - {block.name for block in BLOCKS})
    if unknown:
        raise ValueError(f"partial_loop: {unknown} are not blocks of the loop ({', '.join(b.name for b in BLOCKS)})")
    calls, kernels = tick_lines(tuple(block for block in BLOCKS if block.name in names), " " * 8)
    return _generated("partial_loop", _loop_lines("partial_loop", calls, snapshot), kernels)[1]


#: The source of start_run as it compiles: the run vector cleared, then each block's start kernel.
START_RUN_SOURCE, _start_run = _generated("start_run", [
    "def start_run(state, settings, run, history, leg_times):",
    *_indented(_START_PROLOGUE.splitlines()),
    *_indented(_VECTOR_LINES),
    *block_views(BLOCKS, BLOCK_OFFSETS, "    "),
    *_start_calls,
    "    _snapshot(run, state, 0.0, estimator)",
], _start_kernels)

#: ``run_ticks(first, count, inputs, run)``: the loop of a run without the optional blocks (run_ticks_of gives the
#: others; they are called alike): fly ticks ``first`` .. ``first + count - 1`` (from Run.TICK with
#: FROM_WHERE_IT_IS) of a run set up by start_run, or fewer if it ends or the log buffer is full; ``inputs`` as
#: pack_inputs makes them, ``run`` as new_run (the plant's state, the latency history, the legs' times and the log
#: are views of it). Row k of the log buffer is tick ``Run.LOG_BASE + k``: a buffer of every tick up to max_time
#: (Run.LOG_BASE 0), or a chunk of a streamed run whose caller moves Run.LOG_BASE to Run.TICK before each call.
#: The legs' times (legs x 3 after the history) receive each leg's start, end and whether its end condition was met
#: (NaN for legs never started); they are written into ``run`` itself, not through a borrowed view: numba dropped
#: the store of the last leg's end when max_time came (no read of the view follows it). When the run ends,
#: ``run[Run.STATUS]`` says how: COMPLETED (every leg ended by its condition), TIME_LIMIT, ABORTED (by the
#: supervisor), or an integrator code (non-finite, pitch), with Run.ROWS, Run.STOP_TIME, Run.BAD_INDEX. Every view
#: is made by compiled.view (no call out, no check of the shape): run_ticks is called every control period by a
#: Simulation stepped from Python, and numba's reshape cost ~30 ns a view.
run_ticks = run_ticks_of(())
#: ``start_run(state, settings, run, history, leg_times)``: set ``run`` (and the history) for a run from ``state``
#: at t = 0 (the views as new_run returns them): each block's start.
start_run = kernel(_start_run)
