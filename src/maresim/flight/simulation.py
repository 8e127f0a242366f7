"""A mission flown a control period at a time: the steppable form of :func:`maresim.flight.mission_run.fly`.

A :class:`Simulation` holds the packed inputs of a run (vehicles, gains, legs, sensor draws, current) and
its state between ticks, in one vector (:func:`maresim.sim.closed_loop.new_run`: the fields of
:data:`~maresim.sim.closed_loop.RUN` with the plant's state, the latency history, the legs' times, the log).
:meth:`Simulation.step` flies one or more control periods in one compiled call of ``run_ticks``; ``fly`` is
the same with every tick in one call, so the two give the same log bit for bit.

Legs whose vertical or horizontal part has ``mode = "external"`` take their references from the caller:
``set_references(u=..., r=..., w=..., q=...)`` (tracked by the paper's velocity controllers, eq. 12) or,
with ``control = "thrust"``, ``set_thrust([port, starboard, fore, aft])``. Both hold until set again;
they start at zero.

A Simulation is flown by one thread at a time: ``step``, ``run``, ``chunks`` and ``result`` called while
another thread is inside one of them raise :class:`SimulationInUseError` (two threads stepping one run
vector at once would corrupt it: the compiled call releases the GIL).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import operator
import struct
import sys
from collections.abc import Iterator, Sequence

import numpy as np

from ..control.gains import pack_controller
from ..errors import InputError, MaresimError, describe_value
from ..mission.loading import LoadedMission, check_whole_log_memory
from ..model.packed import max_force, pack_vehicle
from ..model.plant import initial_state
from ..model.state import State
from ..sensing.draws import draw_sensors
from ..sensing.acoustic import water_profile
from ..sensing.lbl import LblPositioning, beacon_table
from ..sensing.usbl import UsblPositioning
from .ranges import ranges_frame
from .usbl_fixes import usbl_fixes_frame
from ..sim import closed_loop as C
from ..control.leg_blocks import LegRow
from ..sim.leg_table import LEG_WIDTH, leg_row
from ..sim.log import TickLog
from ..sim.plant_settings import PlantSettings
from ..sim.supervisor import REQUESTED_VERDICTS, SupervisorState, request_abort
from ..sim.tables import MEASURED_COLUMNS, STATE_COLUMNS, log_columns, logs_measured
from .loop_inputs import current_profile, fault_table, leg_tables, loop_settings, wave_table
from .mission_result import result_of

#: The true state's named fields, in the plant's order (pose in NED, velocity through the water).
STATE_FIELDS = STATE_COLUMNS
#: What the controllers read, field by field (``z_meas``: the depth they read), named as the log's columns.
MEASURED_FIELDS = MEASURED_COLUMNS
#: The estimator's named fields (positioning on), and where each is read from the run vector.
ESTIMATE_FIELDS = ("x_est", "y_est", "current_x_est", "current_y_est", "sigma_x", "sigma_y")
#: The references an external part takes, by name, and their slot in the run's external block.
REFERENCE_SLOTS = {"u": int(C.External.U), "r": int(C.External.R), "w": int(C.External.W), "q": int(C.External.Q)}


class SimulationState(tuple):
    """The state at time ``t``: the true pose and velocity (``x`` ... ``r``, SI units and radians); what the
    controllers read at ``t`` (``measured``, the 12 of them in the same order, or one by one ``x_meas`` ...
    ``r_meas``: x, y the estimate with positioning, else the truth; depth, attitude and rates with the noise and
    bias of [sensors]; u, v, w the estimator's model with positioning, else the truth); and, with positioning
    on, the navigation estimate (``x_est``, ``y_est``, ``current_x_est``, ``current_y_est``, ``sigma_x``,
    ``sigma_y``). A snapshot (a tuple of floats): later steps leave it as it is. Asking for an estimate of a
    mission without positioning is an AttributeError.

    ``measured`` is the row the log holds for tick ``t`` (its ``*_meas`` columns, logged when [sensors] adds
    noise or bias), except that with positioning a fix or a velocity sample arriving at ``t`` corrects x, y
    (and u, v) during the next step: the state shows the filter's prediction before it, as ``x_est`` does."""

    __slots__ = ()

    def _covariance_sigma(self, axis: int) -> float:
        if len(self) < _ESTIMATE_END:
            raise AttributeError(f"{'sigma_x' if axis == 0 else 'sigma_y'}: this mission has no [positioning]; "
                                 f"its controllers read the true position")
        return math.sqrt(self[_TRUTH_END + 4 + axis])

    def __repr__(self) -> str:
        fields = ", ".join(f"{name}={getattr(self, name):.4g}" for name in ("t", *STATE_FIELDS))
        return f"SimulationState({fields})"


def _estimate_field(name: str, index: int) -> property:
    def read(self: SimulationState) -> float:
        if len(self) < _ESTIMATE_END:
            raise AttributeError(f"{name}: this mission has no [positioning]; its controllers read the true position")
        return self[index]

    return property(read, doc=f"estimated {name}")


#: Where the fields sit in Run.SNAPSHOT: t, the true state, the estimate (x, y, current x, current y) and its
#: variances (x, y), what the controllers read (a SimulationState holds the part of it its mission needs:
#: _STATE_READINGS).
_TRUTH_END = 1 + len(STATE_FIELDS)
_ESTIMATE_END = _TRUTH_END + 4 + 2
assert C.SNAPSHOT_FILTER - C.Run.SNAPSHOT == _TRUTH_END and C.SNAPSHOT_MEASURED - C.Run.SNAPSHOT == _ESTIMATE_END
#: Where a SimulationState holds the true state (x ... r, in the plant's order: ``state[TRUE_STATE]``).
TRUE_STATE = slice(1, _TRUTH_END)
_TRUTH_AT = tuple(range(TRUE_STATE.start, TRUE_STATE.stop))
SimulationState.t = property(operator.itemgetter(0), doc="time (s)")
for _index, _name in enumerate(STATE_FIELDS):
    setattr(SimulationState, _name, property(operator.itemgetter(1 + _index), doc=f"true {_name}"))
for _index, _name in enumerate(ESTIMATE_FIELDS[:4]):
    setattr(SimulationState, _name, _estimate_field(_name, _TRUTH_END + _index))
SimulationState.sigma_x = property(lambda self: self._covariance_sigma(0), doc="1-sigma of x_est (m)")
SimulationState.sigma_y = property(lambda self: self._covariance_sigma(1), doc="1-sigma of y_est (m)")


def _measured_fields(cls: type, at: Sequence[int]) -> type:
    """Give ``cls`` its ``measured`` and ``x_meas`` ... ``r_meas``, read at ``at`` (12 positions of the tuple)."""
    cls.measured = property(operator.itemgetter(*at), doc="what the controllers read at t: x, y, z, phi, theta, "
                                                          "psi, u, v, w, p, q, r (MEASURED_FIELDS)")
    for name, field, index in zip(MEASURED_FIELDS, STATE_FIELDS, at):
        setattr(cls, name, property(operator.itemgetter(index), doc=f"{field} as the controllers read it"))
    return cls


_measured_fields(SimulationState, _TRUTH_AT)  # exact instruments, no positioning: they read the truth


def _state_reading(noisy: bool, positioning: bool) -> tuple[str, tuple[int, ...]]:
    """How Simulation.state reads Run.SNAPSHOT for a mission whose instruments are ``noisy`` (logs_measured) and
    which has ``positioning``: a struct format whose pad bytes skip the slots the mission does not need (a float
    read costs some 12 ns, and a user's loop reads the state every tick), and where the 12 values the controllers
    read are in the tuple read."""
    double = struct.calcsize("d")
    if not noisy and not positioning:  # t and the truth, which is what the controllers read
        return f"{_TRUTH_END}d", _TRUTH_AT
    if not positioning:  # t, the truth, (not the filter), what the controllers read
        return f"{_TRUTH_END}d{(_ESTIMATE_END - _TRUTH_END) * double}x12d", tuple(range(_TRUTH_END, _TRUTH_END + 12))
    if not noisy:  # t, the truth, the filter, and of the rest u, v, w (the model's): x, y are the filter's, the
        # attitude, depth and rates the truth
        return f"{_ESTIMATE_END}d{6 * double}x3d", (_TRUTH_END, _TRUTH_END + 1, *_TRUTH_AT[State.Z:State.PSI + 1],
                                                     _ESTIMATE_END, _ESTIMATE_END + 1, _ESTIMATE_END + 2,
                                                     *_TRUTH_AT[State.P:State.R + 1])
    return f"{_ESTIMATE_END + 12}d", tuple(range(_ESTIMATE_END, _ESTIMATE_END + 12))  # the whole block


def _state_class(at: tuple[int, ...]) -> type:
    if at == _TRUTH_AT:
        return SimulationState
    return _measured_fields(type("SimulationState", (SimulationState,), {"__slots__": ()}), at)


#: (noisy instruments, positioning) -> (the struct format of Run.SNAPSHOT, the class of the state read).
_STATE_READINGS = {(noisy, positioning): (reading[0], _state_class(reading[1]))
                   for noisy in (False, True) for positioning in (False, True)
                   for reading in [_state_reading(noisy, positioning)]}
assert C.RUN.widths["SNAPSHOT"] == _ESTIMATE_END + 12
_E_U, _E_R, _E_W, _E_Q, _E_THRUST = map(int, (C.External.U, C.External.R, C.External.W, C.External.Q,
                                              C.External.THRUST))
#: The types of a thrust taken without numpy's checks.
_FLOATS = (float, np.float64)
_R_STATUS, _R_TICK, _RUN_GOING, _FROM_WHERE_IT_IS = int(C.Run.STATUS), int(C.Run.TICK), C.RUN_GOING, C.FROM_WHERE_IT_IS
#: Offsets as plain ints: numpy indexes faster with an int than with an IntEnum member (some 20 ns a read, and
#: C.Run.ROWS costs an enum lookup, some 100 ns).
_R_ROWS, _R_LEG = int(C.Run.ROWS), int(C.Run.LEG)
#: step()'s default: an int 1 is this very object in CPython (its small ints are cached), so the usual call is
#: checked by identity; any other value (True, 1.0, a numpy int) takes the full check.
_ONE = 1
#: The supervisor block's state in the run vector (maresim.sim.supervisor.SupervisorState).
_SUPERVISOR = slice(int(C.Run.VERDICT), int(C.Run.VERDICT) + sum(field.width for field in SupervisorState))


_FLOAT_MAX = sys.float_info.max


def _finite(name: str, value) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not abs(value) <= _FLOAT_MAX:  # NaN, inf, and an int past a float's range fail
        raise InputError([f"{name} = {describe_value(value)}: must be a finite number"], source="set_references")
    return float(value)  # the run's memoryview takes Python floats (numpy's scalars and ints convert exactly)


class SimulationInUseError(MaresimError, RuntimeError):
    """A Simulation was stepped (or read) from one thread while another thread was stepping it."""


def _compiled_entry(kernel, args):
    """The compiled entry point of ``kernel`` for ``args``' types: calling it skips numba's dispatch by
    type (about 0.4 us a call, a tenth of a step). The dispatcher itself where numba offers no such entry."""
    import numba

    kernel(C.FROM_WHERE_IT_IS, 0, *args)  # compiles (or loads) the version for these types
    try:
        return kernel.overloads[tuple(numba.typeof(value) for value in (C.FROM_WHERE_IT_IS, 0, *args))].entry_point
    except (AttributeError, KeyError):
        return kernel


class Simulation:
    """A mission ready to fly: ``step()`` advances it one control period (or ``ticks`` of them).

    ``loaded`` is a validated mission (:func:`maresim.mission.loading.load_mission`); its seed fixes every
    random stream, so the same mission gives the same log however it is stepped.
    """

    def __init__(self, loaded: LoadedMission, *, settings: PlantSettings | None = None,
                 log_rows: int | None = None) -> None:
        if log_rows is None:  # the whole log in memory: a long mission streams instead (fly_to_folder)
            check_whole_log_memory(loaded)
        mission = loaded.mission
        control_period = loaded.gains.loop.control_period
        self._loaded, self._leg_records = loaded, None  # leg_records: the legs as written, before loaded is rebuilt
        self.plant_settings = settings or PlantSettings.for_control_period(control_period)
        self.control_period = self.plant_settings.control_period
        nominal, plant = pack_vehicle(loaded.vehicle), pack_vehicle(loaded.plant_vehicle)
        self.max_force = max_force(plant)
        controller = pack_controller(loaded.vehicle, loaded.gains)
        legs, leg_data = leg_tables(mission.legs)
        current = current_profile(mission, mission.max_time)
        start = mission.start
        ticks = int(math.floor(mission.max_time / self.control_period + 1e-9)) + 1
        draws = draw_sensors(mission, mission.max_time, self.control_period)
        settings_vector = loop_settings(loaded, self.plant_settings, draws)
        # the state, the history, the legs' times, the LBL and USBL interrogations and the log are views of the run
        # vector; the log buffer holds every tick, or log_rows of them for a run flown in chunks (chunks())
        buffer_rows = ticks if log_rows is None else max(1, min(int(log_rows), ticks))
        self._run, self._state, history, self._leg_times, self._pings, self._usbl_pings, self._log = C.new_run(
            settings_vector, len(mission.legs), buffer_rows)
        #: The log's columns: LOG_COLUMNS, and the measured ones when [sensors] adds noise (sim.tables.log_columns)
        self.log_columns = log_columns(mission.sensors, mission.waves)
        self._state[:] = initial_state(position=start.position, attitude=np.radians(start.attitude_deg),
                                       velocity=start.velocity)
        C.start_run(self._state, settings_vector, self._run, history, self._leg_times)
        inputs = C.pack_inputs(nominal, plant, controller, settings_vector, fault_table(mission), draws.sensors,
                               draws.samples, current.times, current.velocities, legs, leg_data,
                               beacon_table(mission.positioning), water_profile(mission.positioning),
                               waves=wave_table(mission))
        self._args = (inputs, self._run)
        assert np.array_equal(self._leg_table(), legs, equal_nan=True), "INPUT_TABLE['legs'] is not the leg table"
        # Python reads and writes the run vector through a memoryview: a scalar read or write is about half the
        # cost of numpy's indexing, and this runs every tick of a user's loop
        self._words = memoryview(self._run)
        self._external = self._words[C.Run.EXTERNAL:C.Run.EXTERNAL + C.EXTERNAL.size]
        self._positioning = mission.positioning is not None
        shown, self._state_class = _STATE_READINGS[logs_measured(mission.sensors, mission.waves), self._positioning]
        # Run.SNAPSHOT, refreshed by every call of run_ticks (its measured block too: _compiled_entry's call of
        # none fills it for t = 0), read as one tuple of floats
        self._snapshot = functools.partial(struct.Struct(shown).unpack_from, self._words.cast("B"),
                                           C.Run.SNAPSHOT * self._run.itemsize)
        self.ticks = ticks
        # the loop compiled for what this run uses (an LBL or USBL block only when it has one)
        self._run_ticks = _compiled_entry(C.run_ticks_of(C.needed_blocks(draws.sensors)), self._args)
        # a token taken without waiting by every call that runs the compiled loop or reads its log: a second
        # thread finds none and is refused (SimulationInUseError), never interleaved. list.pop and list.append
        # are atomic (one C call each, under the GIL or the list's own lock) and cost less than a
        # threading.Lock's acquire and release, which step() would pay every tick of a user's loop
        token = [True]
        self._take, self._give = token.pop, token.append

    def _acquire(self) -> bool:
        """Take the token (never waiting); False when another thread holds it."""
        try:
            self._take()
        except IndexError:
            return False
        return True

    def _release(self) -> None:
        self._give(True)

    def _in_use(self) -> SimulationInUseError:
        return SimulationInUseError(f"{self._name()} is in use from another thread (a step, run, chunks or result "
                                    f"call is under way there); a Simulation is flown by one thread at a time: give "
                                    f"each thread its own Simulation, or hold a lock of your own around its calls")

    def _name(self) -> str:
        return f"Simulation of mission {self.loaded.mission.name!r} (id 0x{id(self):x})"

    def _checked_ticks(self, ticks) -> int:
        """``ticks`` of step(): a whole number >= 0; more than the mission has is the rest of the run."""
        if isinstance(ticks, (bool, np.bool_)) or not isinstance(ticks, (int, np.integer)) or ticks < 0:
            raise InputError([f"ticks = {describe_value(ticks)}: must be a whole number >= 0 (control periods to "
                              f"fly; more than the {self.ticks:,} of the mission fly the rest of it)"],
                             source=f"{self._name()}.step")
        return int(min(ticks, self.ticks))

    @property
    def done(self) -> bool:
        """Whether the run has ended (every leg done, max_time, an abort, or a stopped integrator)."""
        return self._words[_R_STATUS] != _RUN_GOING

    @property
    def t(self) -> float:
        """The time of the next tick (s)."""
        return float(self._run[_R_TICK]) * self.control_period

    @property
    def state(self) -> SimulationState:
        """A snapshot of the state at the next tick (see SimulationState)."""
        return self._state_class(self._snapshot())

    @property
    def rows(self) -> int:
        """Ticks flown and logged so far (the final state's row included once the run has ended)."""
        return int(self._run[_R_ROWS])

    @property
    def leg(self) -> int:
        """The index of the active leg."""
        return int(self._run[_R_LEG])

    def set_references(self, *, u: float | None = None, r: float | None = None, w: float | None = None,
                       q: float | None = None) -> None:
        """References for the external parts of the legs: surge u (m/s), yaw rate r (rad/s), heave w (m/s),
        pitch rate q (rad/s), each held until set again. Those not given keep their value."""
        external = self._external  # a float is checked in place: this runs every tick of a user's loop
        if u is not None:
            external[_E_U] = u if type(u) is float and u - u == 0.0 else _finite("u", u)
        if r is not None:
            external[_E_R] = r if type(r) is float and r - r == 0.0 else _finite("r", r)
        if w is not None:
            external[_E_W] = w if type(w) is float and w - w == 0.0 else _finite("w", w)
        if q is not None:
            external[_E_Q] = q if type(q) is float and q - q == 0.0 else _finite("q", q)

    def set_thrust(self, thrusts: Sequence[float]) -> None:
        """Thrusts (N) of port, starboard, fore, aft for the external parts with ``control = "thrust"``;
        the allocation and the thrusters' limits apply as to any command."""
        # four finite floats (a list, a tuple, a float64 array) are taken as they are: this runs every tick of a
        # user's loop, and numpy's checks cost more than the step; anything else goes through numpy
        values = thrusts.tolist() if isinstance(thrusts, np.ndarray) else thrusts
        if not isinstance(values, (list, tuple)) or len(values) != 4 or not all(
                type(value) in _FLOATS and value - value == 0.0 for value in values):
            try:
                array = np.asarray(thrusts, dtype=float)
            except (TypeError, ValueError, OverflowError):  # OverflowError: an int past a float's range
                array = np.empty(0)
            if array.shape != (4,) or not np.all(np.isfinite(array)):
                raise InputError([f"thrusts = {thrusts!r}: must be 4 finite numbers (port, starboard, fore, aft; "
                                  f"N)"], source="set_thrust")
            values = array.tolist()
        external = self._external
        external[_E_THRUST], external[_E_THRUST + 1], external[_E_THRUST + 2], external[_E_THRUST + 3] = values

    def abort(self, reason: str = "deadman") -> bool:
        """Ask the supervisor for an abort from outside the loop (a link's deadman: maresim.link). The next step
        logs ``reason`` in the supervisor column, ends the leg unmet and flies the mission's safe action, as a
        breach of its [safety] limits does; the run ends "aborted". ``reason`` is one of REQUESTED_VERDICTS'
        names. False (nothing changed) when the run has ended or an abort is already under way."""
        verdict = REQUESTED_VERDICTS.get(reason) if isinstance(reason, str) else None
        if verdict is None:
            raise InputError([f"reason = {describe_value(reason)}: must be one of {sorted(REQUESTED_VERDICTS)} (the "
                              f"verdicts an abort asked from outside the loop carries)"], source=f"{self._name()}.abort")
        if self.done:
            return False
        return request_abort(self._run[_SUPERVISOR], verdict)

    # --- the legs ahead, rewritten mid-run (maresim.link.vehicle: a vehicle commanded as DUNE's is) ------------
    def _leg_table(self) -> np.ndarray:
        """The leg table inside the run's inputs (a view: what the compiled loop reads at every tick)."""
        inputs, header = self._args[0], C.TABLES_HEADER + 2 * C.INPUT_TABLE["legs"]
        start, rows = int(inputs[header]), int(inputs[header + 1])
        return inputs[start:start + rows * LEG_WIDTH].reshape(rows, LEG_WIDTH)

    def write_leg(self, index: int, leg) -> None:
        """Make leg ``index`` of the run ``leg`` (a mission Leg record, of a mode without variable data: no path
        points), read by the loop from the next tick on. A leg after the active one starts as any leg does (its
        memory cleared) when the legs before it end; the active leg itself may be rewritten with the same modes
        only (a new setpoint: its memory, e.g. an integral, kept; one ended by end_leg stays ended). ``loaded``'s
        legs follow, so that the result names what was flown. The number of legs is the mission's (a run cannot grow)."""
        legs, active = self._leg_table(), self.leg
        if isinstance(index, bool) or not isinstance(index, int) or not active <= index < legs.shape[0]:
            raise InputError([f"index = {describe_value(index)}: must be a leg in [{active}, {legs.shape[0] - 1}] "
                              f"(the active leg or one after it)"], source=f"{self._name()}.write_leg")
        if self.done:
            raise MaresimError("the simulation has ended; read sim.result()")
        row = leg_row(leg.vertical, leg.horizontal, leg.until, 0, None)
        if row[LegRow.DATA_SIZE] != 0:
            raise InputError([f"leg {leg.name!r}: its horizontal mode {leg.horizontal.mode!r} has variable data "
                              f"(points), which a leg written mid-run cannot have"], source=f"{self._name()}.write_leg")
        if index == active and (row[LegRow.HORIZONTAL_MODE] != legs[index, LegRow.HORIZONTAL_MODE]
                                or row[LegRow.VERTICAL_MODE] != legs[index, LegRow.VERTICAL_MODE]):
            raise InputError([f"leg {index} is active: it may be rewritten with its own modes only (a new setpoint); "
                              f"write the next leg and end_leg() instead"], source=f"{self._name()}.write_leg")
        row[LegRow.DATA_ADDRESS] = legs[index, LegRow.DATA_ADDRESS]
        if index == active and legs[index, LegRow.UNTIL_TIME] == 0.0:
            row[LegRow.UNTIL_TIME] = 0.0  # ended by end_leg: it stays ended
        legs[index] = row
        if self._leg_records is None:
            self._leg_records = list(self._loaded.mission.legs)
        self._leg_records[index] = leg  # loaded follows when next read (a mission rebuilt costs more than a row)

    @property
    def loaded(self) -> LoadedMission:
        """The mission flown (its legs as write_leg left them)."""
        if self._leg_records is not None:
            mission = self._loaded.mission
            self._loaded = dataclasses.replace(self._loaded, mission=dataclasses.replace(
                mission, legs=tuple(self._leg_records)))
            self._leg_records = None
        return self._loaded

    @loaded.setter
    def loaded(self, loaded: LoadedMission) -> None:
        self._loaded, self._leg_records = loaded, None

    def leg_record(self, index: int):
        """Leg ``index`` of the mission flown (as write_leg left it), without rebuilding ``loaded``."""
        return self._leg_records[index] if self._leg_records is not None else self._loaded.mission.legs[index]

    def end_leg(self) -> None:
        """End the active leg at the next tick, as if its end condition were met (the next leg starts then)."""
        if self.done:
            raise MaresimError("the simulation has ended; read sim.result()")
        self._leg_table()[self.leg, LegRow.UNTIL_TIME] = 0.0

    def step(self, ticks: int = 1) -> None:
        """Fly ``ticks`` control periods (fewer if the run ends), in one compiled call. Called while another
        thread is stepping this Simulation: SimulationInUseError."""
        if ticks is not _ONE and (type(ticks) is not int or not 0 <= ticks <= self.ticks):  # the usual 1: one test
            ticks = self._checked_ticks(ticks)
        if self._words[_R_STATUS] != _RUN_GOING:
            raise MaresimError("the simulation has ended; read sim.result()")
        try:
            self._take()
        except IndexError:
            raise self._in_use() from None
        try:
            self._run_ticks(_FROM_WHERE_IT_IS, ticks, *self._args)
        finally:
            self._give(True)

    def run(self) -> Simulation:
        """Fly every tick left, in one compiled call."""
        if not self._acquire():
            raise self._in_use()
        try:
            if not self.done:
                self._run_ticks(C.FROM_WHERE_IT_IS, self.ticks, *self._args)
        finally:
            self._release()
        return self

    def chunks(self) -> Iterator[tuple[int, TickLog]]:
        """Fly to the end a log buffer at a time (``log_rows`` of the constructor), yielding each buffer's
        first tick and its rows as a TickLog: a view of the buffer, overwritten by the next chunk."""
        run, buffer_rows = self._run, self._log.shape[0]
        while not self.done:
            if not self._acquire():
                raise self._in_use()
            try:
                first = int(run[C.Run.TICK])
                run[C.Run.LOG_BASE] = first
                self._run_ticks(C.FROM_WHERE_IT_IS, buffer_rows, *self._args)
                rows = int(run[C.Run.ROWS]) - first
            finally:
                self._release()
            yield first, TickLog(columns=self.log_columns, data=self._log[:rows], categories=C.LOG_CATEGORIES)

    def result(self):
        """What was flown, as :func:`maresim.flight.mission_run.fly` returns it (the same type and contents);
        before the end, the run so far with status "running". A run the integrator stopped raises its
        SimulationError with the result up to then as ``partial``, as fly does."""
        if not self._acquire():
            raise self._in_use()
        try:
            return result_of(self)
        finally:
            self._release()

    @property
    def ranges(self):
        """The LBL ranges so far, a row per interrogation made (maresim.flight.ranges.ranges_frame: a pandas
        DataFrame); None for a mission without LBL."""
        positioning = self.loaded.mission.positioning
        if not isinstance(positioning, LblPositioning):
            return None
        return ranges_frame(self._pings, int(self._run[C.Run.NEXT_PING]), positioning)

    @property
    def usbl_fixes(self):
        """The USBL fixes so far, a row per interrogation made (maresim.flight.usbl_fixes.usbl_fixes_frame: a
        pandas DataFrame); None for a mission without USBL."""
        positioning = self.loaded.mission.positioning
        if not isinstance(positioning, UsblPositioning):
            return None
        return usbl_fixes_frame(self._usbl_pings, int(self._run[C.Run.NEXT_INTERROGATION]), positioning,
                                self.control_period)

    # the run as flown so far, for result_of
    def _flown(self) -> tuple[np.ndarray, int, int, float, int]:
        run = self._run
        status = int(run[C.Run.STATUS])
        stop_time = run[C.Run.STOP_TIME] if status != C.RUN_GOING else (self.rows - 1) * self.control_period
        return self._leg_times, status, int(run[C.Run.BAD_INDEX]), stop_time, int(run[C.Run.VERDICT])

    def logged(self, start: int = 0) -> TickLog:
        """The ticks logged so far from row ``start`` on, every tick (a view of the log buffer, valid until the next
        step), of a Simulation that holds its whole log (no ``log_rows``): what a live view publishes as it flies."""
        return TickLog(columns=self.log_columns, data=self._log[start:self.rows], categories=C.LOG_CATEGORIES)

    def _whole_log(self) -> TickLog:
        """Every tick flown so far, of a Simulation that holds its whole log (no ``log_rows``)."""
        return TickLog(columns=self.log_columns, data=self._log[:self.rows], categories=C.LOG_CATEGORIES)


__all__ = ["Simulation", "SimulationInUseError", "SimulationState", "STATE_FIELDS", "MEASURED_FIELDS",
           "ESTIMATE_FIELDS"]
