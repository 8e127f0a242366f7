"""The replay of trials through the plant: multiple shooting on the logged thrust (issue 21, section 2).

Each trial's logged thrust is held between its samples on a grid of control periods from its first thrust
sample, and flown through the plant of a packed vehicle (its thruster lag and limits apply) in windows of
``window`` seconds, each window started from the trial's measured state at its start time (each channel
interpolated from its own samples). The simulated states at the ticks are read at each measured channel's
own sample times (linear between two ticks); nothing in the measured data is resampled. One compiled call
(:func:`maresim.sim.openloop.fly_windows`) flies every window of every trial, so that
:meth:`ReplayProblem.simulate` is cheap enough to be called hundreds of times by an identification.

The rules, one by one (docs/trials.md, "Comparing with the model"):

- thrust: the four commands ``f_*_cmd`` where the trial has any of them, else the four delivered ``f_*``
  (then flown with the lag turned off: the log's force already went through it); each thruster's samples
  held from one to the next (its own times), from the time every thruster has a first sample to the last
  thrust sample;
- control period: the median interval of the trial's thrust samples (or ``control_period``), flown in RK4
  steps of at most maresim's plant step, a whole number of them per period (``ReplayProblem.settings``);
- the start state of a window: every state channel the trial has, interpolated (linearly, psi unwrapped) at
  the window's start from its own samples (held beyond its first and last); a channel the trial lacks starts
  at 0 and is not compared; the thrusters' state is carried from window to window (it depends on the
  commands alone) and starts at the trial's delivered thrust where it has one, else at the first command
  saturated;
- a sample at a window's end time belongs to that window (its prediction over the whole window), except the
  trial's first sample, which starts the first window;
- the current: given (a constant (x, y, z) in m/s, flown through the kinematics), or estimated per trial by
  least squares on the drift of x and y (the measured fixes) against the water-relative path simulated in
  still water (in a constant current, position drifts by current x time since the window's start and nothing
  else changes: the velocity is relative to the water); 0 for a trial without x or y samples.

The measured samples are stacked trial by trial (the trials' order), within a trial channel by channel
(:attr:`ReplayProblem.channels`' order), within a channel by time: ``ReplayProblem.blocks[(trial, channel)]``
is the slice of one trial's channel in ``measured`` (and in ``times``, and in what :meth:`simulate` returns).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from ..errors import InputError, SimulationError, describe_value
from ..model.current import CurrentProfile
from ..model.packed import VEHICLE
from ..model.state import POSE_AND_VELOCITY, STATE_NAMES, THRUST_SLOTS, State
from ..model.vehicle import THRUSTER_NAMES
from ..sim.integrator import RUNNING, PlantSettings, stop_error
from ..sim.openloop import APPLIED_COLUMNS, COMMAND_COLUMNS, fly_windows
from ..sim.plant_settings import PLANT_STEP
from .trial import Trial

#: The channels a replay can compare: the plant's pose and velocity through the water, in the state's order.
REPLAY_CHANNELS = POSE_AND_VELOCITY
#: The channels whose difference is an angle wrapped to (-pi, pi] (a log's heading jumps at +-180 deg).
WRAPPED_CHANNELS = ("psi",)
#: What a trial's replayed thrust was: its commands ``f_*_cmd``, or the thrust delivered ``f_*``.
COMMANDED, DELIVERED = "commanded", "delivered"
#: Default length of a multiple-shooting window (s).
DEFAULT_WINDOW = 20.0
_STATE_WIDTH = len(STATE_NAMES)
_TIME_CONSTANTS = VEHICLE.slice("TIME_CONSTANT")


def wrapped_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a - b as angles, wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - (np.asarray(a) - np.asarray(b)), 2.0 * np.pi)


@dataclasses.dataclass(frozen=True)
class Replay:
    """One replay: ``simulated`` in the order of ``ReplayProblem.measured``; ``current`` (trials x 3, m/s) the
    current of each trial (given or estimated); ``stopped`` a message for each window the integrator stopped
    (its state held to the window's end; empty when every window flew)."""

    simulated: np.ndarray
    current: np.ndarray
    stopped: tuple[str, ...]


@dataclasses.dataclass(frozen=True, eq=False)
class ReplayProblem:
    """Trials ready to be replayed through any packed vehicle (:meth:`of` builds it; module docstring for the
    rules). ``measured``, ``times`` and ``blocks``: the measured samples, their times and each (trial,
    channel)'s slice of them; ``window_starts`` the restart times of each trial's windows; ``thrust_source``
    each trial's replayed thrust (COMMANDED or DELIVERED); ``missing`` the state channels each trial lacks (they
    start at 0 and are not compared); ``current`` the given current, or None where it is estimated."""

    trials: tuple[str, ...]
    channels: tuple[str, ...]
    measured: np.ndarray
    times: np.ndarray
    blocks: dict[tuple[str, str], slice]
    window: float
    window_starts: dict[str, np.ndarray]
    thrust_source: dict[str, str]
    missing: dict[str, tuple[str, ...]]
    current: tuple[float, float, float] | None
    settings: dict[str, PlantSettings]
    # the compiled call's inputs
    _starts: np.ndarray = dataclasses.field(repr=False)
    _carry: np.ndarray = dataclasses.field(repr=False)
    _first_tick: np.ndarray = dataclasses.field(repr=False)
    _tick_count: np.ndarray = dataclasses.field(repr=False)
    _first_row: np.ndarray = dataclasses.field(repr=False)
    _start_time: np.ndarray = dataclasses.field(repr=False)
    _commands: np.ndarray = dataclasses.field(repr=False)
    _window_trial: np.ndarray = dataclasses.field(repr=False)
    _vehicle_of: np.ndarray = dataclasses.field(repr=False)  # 1 where the window flies delivered thrust (no lag)
    _step: np.ndarray = dataclasses.field(repr=False)  # each window's RK4 step (s) and steps per control period
    _steps: np.ndarray = dataclasses.field(repr=False)
    # each measured sample: the state row before it, its weight on the next row, its state slot, its drift time
    _row: np.ndarray = dataclasses.field(repr=False)
    _weight: np.ndarray = dataclasses.field(repr=False)
    _slot: np.ndarray = dataclasses.field(repr=False)
    _since_start: np.ndarray = dataclasses.field(repr=False)

    @classmethod
    def of(cls, trials: Sequence[Trial], *, window: float = DEFAULT_WINDOW, current=None,
           control_period: float | None = None, channels: Sequence[str] | None = None) -> "ReplayProblem":
        """The replay of ``trials`` in windows of ``window`` s; ``current`` a constant (x, y, z) m/s or None
        (estimated); ``control_period`` the hold of the thrust (default: each trial's own, the median interval of its
        thrust samples); ``channels`` those compared (default: every channel of
        REPLAY_CHANNELS some trial has). Bad input raises InputError naming the trial, the key and the value."""
        trials = tuple(trials)
        if not trials:
            raise InputError(["trials: none given; expected at least one trial"])
        names = [trial.name for trial in trials]
        twice = sorted({name for name in names if names.count(name) > 1})
        if twice:
            raise InputError([f"trials: the name {twice[0]!r} is given to more than one trial; expected one name per "
                              f"trial (maresim.trials.read(path, name=...))"])
        if not (isinstance(window, (int, float)) and math.isfinite(window) and window > 0):
            raise InputError([f"window = {describe_value(window)}: must be a number of seconds > 0"])
        current = _checked_current(current)
        if control_period is not None and not (isinstance(control_period, (int, float))
                                               and math.isfinite(control_period) and control_period > 0):
            raise InputError([f"control_period = {describe_value(control_period)}: must be a number of seconds > 0"])
        if channels is None:
            channels = tuple(name for name in REPLAY_CHANNELS if any(name in trial.channels for trial in trials))
        else:
            channels = tuple(channels)
            unknown = [name for name in channels if name not in REPLAY_CHANNELS]
            if unknown:
                raise InputError([f"channels: {unknown[0]!r} is not a channel a replay compares; expected some of "
                                  f"{', '.join(REPLAY_CHANNELS)}"])
        if not channels:
            raise InputError([f"trials {', '.join(names)}: none has a channel to compare; expected some of "
                              f"{', '.join(REPLAY_CHANNELS)}"])
        builder = _Builder(channels, window)
        for trial in trials:
            builder.add(trial, control_period)
        if not builder.samples:
            raise InputError([f"trials {', '.join(names)}: no sample of {', '.join(channels)} within their thrust's "
                              f"span; expected some of those channels measured while the thrust was logged"])
        return builder.problem(current)

    def replay(self, params: np.ndarray, thrust_gain: np.ndarray | None = None, *, strict: bool = True) -> Replay:
        """Fly every window of every trial through the packed vehicle ``params`` (with ``thrust_gain``, (4,),
        multiplying each thruster's delivered force: port, starboard, fore, aft). A window the integrator
        stops raises its SimulationError (naming the trial and the window) when ``strict``; otherwise its state
        is held to the window's end and :attr:`Replay.stopped` says so."""
        params = np.array(params, dtype=float)
        if params.shape != (VEHICLE.size,):
            raise InputError([f"params: shape {params.shape}; expected a packed vehicle ({VEHICLE.size},) "
                              f"(maresim.model.packed.pack_vehicle)"])
        gain = np.ones(4) if thrust_gain is None else np.array(thrust_gain, dtype=float)
        if gain.shape != (4,):
            raise InputError([f"thrust_gain: shape {gain.shape}; expected one factor per thruster (4,): "
                              f"{', '.join(THRUSTER_NAMES)}"])
        flown = CurrentProfile.constant(self.current or (0.0, 0.0, 0.0))
        states = np.empty((int(self._first_row[-1] + self._tick_count[-1] + 1), _STATE_WIDTH))
        stops = np.empty((len(self._starts), 3))
        vehicles = np.stack([params, _without_lag(params)])
        fly_windows(self._starts, self._carry, self._first_tick, self._tick_count, self._first_row, self._start_time,
                    self._commands, gain, self._step, self._steps, flown.times, flown.velocities, vehicles,
                    self._vehicle_of, PlantSettings().pitch_limit, states, stops)
        simulated = (1.0 - self._weight) * states[self._row, self._slot] \
            + self._weight * states[self._row + 1, self._slot]
        drift = np.zeros((len(self.trials), 3))
        if self.current is None:
            drift = self._estimated_current(simulated)
            for index, name in enumerate(self.trials):
                for axis, channel in enumerate(("x", "y")):
                    block = self.blocks.get((name, channel))
                    if block is not None:
                        simulated[block] += drift[index, axis] * self._since_start[block]
        else:
            drift[:] = self.current
        stopped = self._stops(stops, states, strict)
        return Replay(simulated=simulated, current=drift, stopped=stopped)

    @property
    def starts(self) -> np.ndarray:
        """Each window's start state (windows x 16, trial by trial, in the order of ``window_starts``): a copy."""
        return self._starts.copy()

    def with_starts(self, starts: np.ndarray) -> "ReplayProblem":
        """The same problem with other window start states (shape as :attr:`starts`), for a fit that moves them."""
        starts = np.ascontiguousarray(starts, dtype=float)
        if starts.shape != self._starts.shape:
            raise ValueError(f"starts: shape {starts.shape}: must be {self._starts.shape}")
        return dataclasses.replace(self, _starts=starts)

    def simulate(self, params: np.ndarray) -> np.ndarray:
        """The simulated samples of the packed vehicle ``params``, in the order of :attr:`measured`."""
        return self.replay(params).simulated

    def simulate_with(self, params: np.ndarray, thrust_gain: np.ndarray | None = None) -> np.ndarray:
        """As :meth:`simulate`, each thruster's delivered force times ``thrust_gain`` (4,: port, starboard,
        fore, aft)."""
        return self.replay(params, thrust_gain).simulated

    def residuals(self, params: np.ndarray, thrust_gain: np.ndarray | None = None) -> np.ndarray:
        """measured - simulated, in the order of :attr:`measured` (psi's wrapped to (-pi, pi])."""
        return self.difference(self.simulate_with(params, thrust_gain))

    def difference(self, simulated: np.ndarray) -> np.ndarray:
        """measured - ``simulated``, the WRAPPED_CHANNELS' differences wrapped to (-pi, pi]."""
        difference = self.measured - simulated
        for (_, channel), block in self.blocks.items():
            if channel in WRAPPED_CHANNELS:
                difference[block] = wrapped_difference(self.measured[block], simulated[block])
        return difference

    def _estimated_current(self, simulated: np.ndarray) -> np.ndarray:
        """Each trial's (x, y, 0) current: least squares of x and y's misfit on the time since the window's start."""
        drift = np.zeros((len(self.trials), 3))
        for index, name in enumerate(self.trials):
            for axis, channel in enumerate(("x", "y")):
                block = self.blocks.get((name, channel))
                if block is None:
                    continue
                since = self._since_start[block]
                energy = float(since @ since)
                if energy > 0.0:
                    drift[index, axis] = float(since @ (self.measured[block] - simulated[block])) / energy
        return drift

    def _stops(self, stops: np.ndarray, states: np.ndarray, strict: bool) -> tuple[str, ...]:
        messages = []
        for w in np.flatnonzero(stops[:, 0] != RUNNING):
            name = self.trials[self._window_trial[w]]
            number = int(np.sum(self._window_trial[:w] == self._window_trial[w]))
            status, index, time = int(stops[w, 0]), int(stops[w, 1]), float(stops[w, 2])
            last = states[self._first_row[w] + self._tick_count[w]]  # held from the stop to the window's end
            error = stop_error(status, max(index, 0), time, last, self.settings[name])
            where = f"trial {name!r}, window {number} (from t = {self._start_time[w]:.3f} s)"
            if strict:
                raise type(error)(f"{where}: {error}", time=time)
            messages.append(f"{where}: {error}")
        return tuple(messages)


def _without_lag(params: np.ndarray) -> np.ndarray:
    """The packed vehicle with every thruster's lag off (a delivered force is flown as it was delivered)."""
    flat = params.copy()
    flat[_TIME_CONSTANTS] = 0.0
    return flat


def _checked_current(current) -> tuple[float, float, float] | None:
    if current is None:
        return None
    try:
        values = tuple(float(value) for value in current)
    except (TypeError, ValueError):
        values = ()
    if len(values) != 3 or not all(math.isfinite(value) for value in values):
        raise InputError([f"current = {describe_value(current)}: expected a constant (x, y, z) in m/s (north, east, "
                          f"down), three finite numbers, or None to estimate it"])
    return values  # type: ignore[return-value]


def thrust_channels(trial: Trial) -> tuple[str, tuple[str, ...]]:
    """The trial's thrust: (COMMANDED, the f_*_cmd columns) where it has any command, else (DELIVERED, the f_*
    columns); InputError naming the trial where it has neither, or only some thrusters of one kind."""
    where = f"trial {trial.name!r} ({trial.source.path})"
    for source, columns in ((COMMANDED, COMMAND_COLUMNS), (DELIVERED, APPLIED_COLUMNS)):
        present = [name for name in columns if name in trial.channels and trial.data[name].notna().any()]
        if present:
            lacking = [name for name in columns if name not in present]
            if lacking:
                raise InputError([f"{where}: has {', '.join(present)} but no {', '.join(lacking)}; expected the "
                                  f"{source} thrust of all four thrusters ({', '.join(columns)})"])
            return source, columns
    raise InputError([f"{where}: no thrust channel; expected the commanded thrusts {', '.join(COMMAND_COLUMNS)} or "
                      f"the delivered {', '.join(APPLIED_COLUMNS)} (in a column map: f_port_cmd = ...)"])


def _median_interval(times: np.ndarray) -> float:
    steps = np.diff(times)
    steps = steps[steps > 0]
    return float(np.median(steps)) if steps.size else math.nan


def plant_settings(control_period: float) -> PlantSettings:
    """RK4 steps of at most maresim's plant step, a whole number of them per control period."""
    steps = max(1, math.ceil(control_period / PLANT_STEP - 1e-9))
    return PlantSettings(step=control_period / steps, control_period=control_period)


class _Builder:
    """Gathers the trials' windows, commands and samples into a ReplayProblem."""

    def __init__(self, channels: tuple[str, ...], window: float) -> None:
        self.channels, self.window = channels, window
        self.settings: dict[str, PlantSettings] = {}
        self.names: list[str] = []
        self.starts, self.carry, self.first_tick, self.tick_count, self.first_row = [], [], [], [], []
        self.start_time, self.window_trial, self.commands = [], [], []
        self.measured, self.times, self.row, self.weight, self.slot, self.since = [], [], [], [], [], []
        self.blocks: dict[tuple[str, str], slice] = {}
        self.window_starts: dict[str, np.ndarray] = {}
        self.thrust_source: dict[str, str] = {}
        self.missing: dict[str, tuple[str, ...]] = {}
        self.ticks = self.rows = self.samples = 0

    def add(self, trial: Trial, control_period: float | None) -> None:
        where = f"trial {trial.name!r} ({trial.source.path})"
        source, columns = thrust_channels(trial)
        thrust = [trial.samples(name) for name in columns]
        if control_period is None:
            control_period = float(np.median([_median_interval(frame["t"].to_numpy()) for frame in thrust]))
            if not math.isfinite(control_period):
                raise InputError([f"{where}: its thrust has a single sample time; expected samples at two times at "
                                  f"least (or control_period=...)"])
            control_period = float(f"{control_period:.9g}")
        period = control_period
        begin = max(float(frame["t"].iloc[0]) for frame in thrust)
        end = max(float(frame["t"].iloc[-1]) for frame in thrust)
        ticks = int(math.floor((end - begin) / period + 1e-9))  # the last sample ends the span
        per_window = max(1, int(round(self.window / period)))
        if ticks < per_window:
            raise InputError([f"{where}: its thrust spans {ticks * period:g} s (t = {begin:g} ... {end:g} s at "
                              f"{period:g} s); expected at least one window of {self.window:g} s (or a shorter "
                              f"window)"])
        tick_times = begin + np.arange(ticks) * period
        commands = np.empty((ticks, 4))
        for k, frame in enumerate(thrust):
            t, values = frame["t"].to_numpy(), frame[columns[k]].to_numpy(dtype=float)
            held = np.searchsorted(t, tick_times + 1e-9 * period, side="right") - 1
            commands[:, k] = values[np.maximum(held, 0)]
        starts_at = np.arange(0, ticks, per_window)
        counts = np.minimum(per_window, ticks - starts_at)
        window_times = begin + starts_at * period
        trial_index = len(self.names)
        own = {name: trial.samples(name) for name in REPLAY_CHANNELS if name in trial.channels
               and trial.data[name].notna().any()}
        starts = np.zeros((len(starts_at), _STATE_WIDTH))
        for name, frame in own.items():
            t, values = frame["t"].to_numpy(), frame[name].to_numpy(dtype=float)
            if name in WRAPPED_CHANNELS:
                values = np.unwrap(values)
            starts[:, STATE_NAMES.index(name)] = np.interp(window_times, t, values)
        delivered = [name for name in APPLIED_COLUMNS if name in trial.channels and trial.data[name].notna().any()]
        if len(delivered) == 4:
            starts[0, THRUST_SLOTS] = [np.interp(begin, *trial.samples(name).to_numpy(dtype=float).T)
                                       for name in APPLIED_COLUMNS]
        else:
            starts[0, THRUST_SLOTS] = commands[0]  # saturated by the vehicle's limits in the kernel
        carry = np.ones(len(starts_at), bool)
        carry[0] = False
        for w in range(len(starts_at)):
            self.first_row.append(self.rows)
            self.rows += int(counts[w]) + 1
        self.starts.append(starts)
        self.carry.append(carry)
        self.first_tick.append(self.ticks + starts_at)
        self.tick_count.append(counts)
        self.start_time.append(window_times)
        self.window_trial.append(np.full(len(starts_at), trial_index))
        self.commands.append(commands)
        first_row = np.asarray(self.first_row[-len(starts_at):])
        span_end = begin + ticks * period
        for name in self.channels:
            if name not in own:
                continue
            frame = own[name]
            t = frame["t"].to_numpy()
            keep = (t >= begin - 1e-9 * period) & (t <= span_end + 1e-9 * period)
            t, values = t[keep], frame[name].to_numpy(dtype=float)[keep]
            window = np.clip(np.ceil((t - begin) / (per_window * period) - 1e-9).astype(int) - 1, 0, len(starts_at) - 1)
            position = (t - window_times[window]) / period
            tick = np.clip(np.floor(position + 1e-9).astype(int), 0, counts[window] - 1)
            self.blocks[(trial.name, name)] = slice(self.samples, self.samples + len(t))
            self.samples += len(t)
            self.measured.append(values)
            self.times.append(t)
            self.row.append(first_row[window] + tick)
            self.weight.append(np.clip(position - tick, 0.0, 1.0))
            self.slot.append(np.full(len(t), STATE_NAMES.index(name)))
            self.since.append(t - window_times[window])
        self.ticks += ticks
        self.names.append(trial.name)
        self.settings[trial.name] = plant_settings(period)
        self.window_starts[trial.name] = window_times
        self.thrust_source[trial.name] = source
        self.missing[trial.name] = tuple(name for name in REPLAY_CHANNELS if name not in own)

    def problem(self, current) -> ReplayProblem:
        def joined(parts, dtype=float):
            return np.concatenate(parts).astype(dtype) if parts else np.zeros(0, dtype)

        window_trial = joined(self.window_trial, np.int64)
        settings = [self.settings[name] for name in self.names]

        return ReplayProblem(
            trials=tuple(self.names), channels=self.channels, measured=joined(self.measured),
            times=joined(self.times), blocks=self.blocks, window=float(self.window),
            window_starts=self.window_starts, thrust_source=self.thrust_source, missing=self.missing,
            current=current, settings=self.settings,
            _starts=np.concatenate(self.starts), _carry=np.concatenate(self.carry),
            _first_tick=joined(self.first_tick, np.int64), _tick_count=joined(self.tick_count, np.int64),
            _first_row=np.asarray(self.first_row, np.int64), _start_time=joined(self.start_time),
            _commands=np.ascontiguousarray(np.concatenate(self.commands)),
            _window_trial=window_trial,
            _vehicle_of=np.array([self.thrust_source[self.names[t]] == DELIVERED for t in window_trial], np.int64),
            _step=np.array([settings[t].step for t in window_trial]),
            _steps=np.array([settings[t].steps_per_tick for t in window_trial], np.int64),
            _row=joined(self.row, np.int64), _weight=joined(self.weight), _slot=joined(self.slot, np.int64),
            _since_start=joined(self.since),
        )
