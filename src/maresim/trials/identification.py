"""``maresim identify``: a vehicle's coefficients from its trials, with what the trials determine and how well
(issue 21, section 3; docs/trials.md, "Identifying coefficients").

1. First estimate: equation-error least squares on the rows of eq. (4) of the free parameters' subsystems
   (:mod:`.equation_error`).
2. Output error: the trials replayed through the compiled plant in windows of ``window`` seconds, each
   started from the measured state (multiple shooting, :class:`.replay.ReplayProblem`), the misfit of every
   measured sample divided by its channel's noise, minimised by ``scipy.optimize.least_squares`` within the
   parameters' sign bounds (:mod:`.parameters`), each parameter in units of its size. The noise of each
   channel is the RMS of its residuals: estimated at the start, then again at the optimum, and the fit run once
   more where it moved by more than NOISE_TOLERANCE.
3. Uncertainty (:mod:`.uncertainty`): the covariance from the Jacobian at the optimum and the residuals,
   standard errors, 95 % intervals, the correlation matrix, the condition number of the information matrix
   and its weakest directions; what the trials cannot determine is flagged by name, with the combination they
   do determine.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InputError
from ..model.state import POSE_AND_VELOCITY, STATE_NAMES
from ..model.vehicle import Vehicle
from ..model.vehicle_file import resolve_vehicle_path
from .comparison import ALL_TRIALS, channel_figures, read_trials, vehicle_of
from .equation_error import Smoothed, first_estimate
from .parameters import FreeParameter, bounds_for, free_parameters, packed_with, thrust_efficiency, with_values
from .replay import ReplayProblem
from .trial import Trial
from .uncertainty import Uncertainty, uncertainty_of

#: The default multiple-shooting window (s): short, because a finless hull is open-loop unstable in pitch and
#: yaw at speed (a start's error grows several-fold within seconds), and each window's start is fitted anyway.
IDENTIFY_WINDOW = 2.0
#: The size a parameter is measured in when its value is 0 (its unit's typical magnitude on an AUV).
_ZERO_SCALE = {"m": 0.01, "N": 1.0, "1": 1.0}
#: Relative step of the Jacobian's central differences at the optimum (in units of each parameter's size).
JACOBIAN_STEP = 1e-4
#: The channels fitted by default: the state's but the position (x, y).
FITTED_CHANNELS = tuple(name for name in POSE_AND_VELOCITY if name not in ("x", "y"))
#: Step of a window start's offset in the Jacobian (in units of its channel's noise); iterations of a pass.
START_STEP = 1e-2
MAX_ITERATIONS = 30
#: Relative tolerance of least_squares (ftol, xtol); Gauss-Newton iterations of the starts at one x, and the
#: relative decrease of the cost below which they stop.
TOLERANCE = 1e-6
START_ITERATIONS, START_TOLERANCE = 3, 1e-6
#: A pass whose channels' noise moved by less than this fraction is the last.
NOISE_TOLERANCE = 0.1
#: Passes of the output error (at most): noise from the start's residuals, then from the first optimum's.
PASSES = 2


@dataclasses.dataclass(frozen=True, eq=False)
class Identification:
    """What :func:`identify` found. ``parameters``: a DataFrame by parameter name (``key`` in the vehicle
    file, ``unit``, ``initial``, ``first_estimate`` (equation error), ``estimate``, ``std``, ``ci95_low``,
    ``ci95_high``, ``relative_std``, ``flagged``); ``flagged``: the undetermined groups (each with its
    ``parameters``, ``why`` and the ``determined`` combinations); ``correlation`` (DataFrame); ``condition``
    (of the normalised information matrix) and ``weakest`` (its weakest directions); ``fit_before`` and
    ``fit_after`` (per trial and channel, fit % and RMSE, as compare.json); ``vehicle``, the identified Vehicle
    (the thrust gains, which a vehicle file cannot hold, are in ``thrust_gain``); ``noise`` the channels'
    noise estimated from the residuals; ``trials`` the trials' names and sources; ``seconds`` the time taken."""

    parameters: pd.DataFrame
    flagged: list[dict[str, Any]]
    correlation: pd.DataFrame
    condition: float
    weakest: list[dict[str, Any]]
    fit_before: dict[str, Any]
    fit_after: dict[str, Any]
    vehicle: Vehicle
    initial_vehicle: Vehicle
    thrust_gain: dict[str, float]
    noise: dict[str, float]
    trials: dict[str, str]
    window: float
    method: str
    evaluations: int
    seconds: float
    source: str | None = None

    def to_json(self) -> dict[str, Any]:
        """identify.json: ``{"parameters": {name: {"initial", "estimate", "std", "ci95": [lo, hi]}}, "flagged",
        "correlation", "condition", "fit_before", "fit_after"}`` and what else was found."""
        from .identify_output import identification_json

        return identification_json(self)

    def save(self, out_dir: str | os.PathLike[str]) -> list[Path]:
        """Write ``vehicle.toml`` (with ``vehicle.gains.toml`` beside it when the initial vehicle has a gains
        file), ``identify.json`` and ``identify.png`` into ``out_dir``; returns the paths written."""
        from .identify_output import save_identification

        return save_identification(self, out_dir)


def identify(trials: Sequence[Trial | str | os.PathLike[str]] | Trial | str | os.PathLike[str],
             vehicle: Vehicle | str | os.PathLike[str] = "mares", free: Sequence[str] | str = (), *,
             window: float = IDENTIFY_WINDOW, columns: Any = None, current: Sequence[float] | None = None,
             channels: Sequence[str] | None = None) -> Identification:
    """Identify the ``free`` coefficients of ``vehicle`` (a built-in's name, a vehicle file, or a Vehicle) from
    ``trials`` (Trials, or paths read with :func:`maresim.trials.read` and the column map ``columns``).

    ``window`` is the multiple-shooting window (s); ``current`` a constant (x, y, z) current in m/s, or None to
    estimate one per trial from the fixes; ``channels`` those fitted (default: every state channel the trials
    have). A free parameter no trial excites is flagged, not refused; an unknown name is refused (InputError
    listing the allowed ones)."""
    import time

    try:
        from scipy.optimize import least_squares
    except ImportError:
        raise InputError(["identifying coefficients needs scipy: pip install maresim[identify]"]) from None

    clock = time.perf_counter()
    parameters = free_parameters(free)
    base, source = _vehicle_of(vehicle)
    trial_list = list(read_trials(trials, columns))
    names = [entry.name for entry in parameters]
    initial = np.array([entry.value_in(base) for entry in parameters])
    lower, upper = bounds_for(parameters, base)
    scale = np.array([abs(value) if value != 0.0 else _ZERO_SCALE.get(entry.unit, 1.0)
                      for entry, value in zip(parameters, initial)])
    if channels is None:
        channels = _channels_of(trial_list)
    problem = ReplayProblem.of(trial_list, window=window, current=current, channels=channels)
    model = _Model(problem, base, parameters, scale)
    smoothed = Smoothed(trial_list, base)
    guess = first_estimate(smoothed, base, parameters, initial, (lower, upper), scale) if len(smoothed) \
        else initial.copy()
    x_lower, x_upper = lower / scale, upper / scale
    initial_x, guess_x = initial / scale, np.clip(guess / scale, x_lower, x_upper)
    noise = model.noise_of(model.difference(initial_x, model.offsets))
    model.start_scale = noise.copy()  # a start's offset in units of its channel's noise (fixed from here on)
    noise = model.noise_of(model.weighted(initial_x, noise) * noise[model.channel_of])
    # the better start of the two: the vehicle's values or the equation error's
    x = min((guess_x, initial_x), key=lambda point: float(np.sum(model.weighted(point, noise) ** 2)))
    noise = model.noise_of(model.weighted(x, noise) * noise[model.channel_of])
    for _ in range(PASSES):
        result = least_squares(model.weighted, x, jac=lambda point, sigma: model.jacobian(point, sigma, x_upper),
                               args=(noise,), bounds=(x_lower, x_upper), method="trf", x_scale=1.0,
                               ftol=TOLERANCE, xtol=TOLERANCE, max_nfev=MAX_ITERATIONS)
        x = result.x
        found_noise = model.noise_of(model.weighted(x, noise) * noise[model.channel_of])
        settled = bool(np.all(np.abs(found_noise / noise - 1.0) < NOISE_TOLERANCE))
        noise = found_noise
        if settled:  # the weights the fit used are the noise it leaves: no need for another pass
            break
    residual = model.weighted(x, noise)
    jacobian = model.jacobian(x, noise, x_upper)
    estimate = x * scale
    found = uncertainty_of(names, estimate, initial, scale, jacobian, residual, model.window_of,
                           nuisance=model.offsets.size)
    fit_after = model.fits(x, noise)
    fit_before = model.fits(initial_x, noise)
    values = dict(zip(names, estimate))
    identified = with_values(base, values, source=f"{base.name} identified")
    gains = {name: float(values[name]) for name in names if name.startswith("thrust_gain.")}
    frame = _parameter_frame(parameters, initial, guess, estimate, found)
    return Identification(
        parameters=frame, flagged=found.flagged, correlation=pd.DataFrame(found.correlation, index=names,
                                                                          columns=names),
        condition=found.condition, weakest=found.weakest,
        fit_before=fit_before, fit_after=fit_after, vehicle=identified, initial_vehicle=base,
        thrust_gain=gains, noise=dict(zip(problem.channels, map(float, noise))),
        trials={trial.name: trial.source.path for trial in trial_list}, window=float(window),
        method=found.method, evaluations=model.evaluations, seconds=time.perf_counter() - clock, source=source)


def _channels_of(trials: Sequence[Trial]) -> tuple[str, ...]:
    """The channels fitted by default: every state channel the trials have but the position fixes (each window
    fits its own start of every channel, and a fix every few seconds would only fit its start)."""
    present = {name for trial in trials for name in trial.channels if trial.data[name].notna().any()}
    chosen = tuple(name for name in FITTED_CHANNELS if name in present)
    if not chosen:
        raise InputError([f"trials {', '.join(trial.name for trial in trials)}: none has a channel to fit; expected "
                          f"some of {', '.join(FITTED_CHANNELS)}"])
    return chosen


def _parameter_frame(parameters: Sequence[FreeParameter], initial, guess, estimate, found: Uncertainty) -> pd.DataFrame:
    flagged = {name for group in found.flagged for name in group["parameters"]}
    return pd.DataFrame({
        "key": [entry.key or "(thrust commanded x gain)" for entry in parameters],
        "unit": [entry.unit for entry in parameters],
        "initial": initial, "first_estimate": guess, "estimate": estimate, "std": found.std,
        "ci95_low": estimate - found.half_width, "ci95_high": estimate + found.half_width,
        "relative_std": found.relative_std,
        "flagged": [entry.name in flagged for entry in parameters],
    }, index=pd.Index([entry.name for entry in parameters], name="parameter"))


class _Model:
    """The output-error problem in the scaled parameters x = value / scale, with each window's start of every
    fitted channel as a nuisance variable (true multiple shooting: the noise of a measured start is not read as
    dynamics; a noisy start's error decays at the rate the damping sets, and fitting it would bias the damping).

    The starts are projected out (variable projection): for given x, each window's starts (their offsets from
    the measured start, in units of the channel's noise) are fitted by Gauss-Newton, window by window (a start
    moves its own window's samples only, so one replay per channel gives every window's derivatives, and those
    of the last Jacobian serve until the next: they hardly move with x); the
    residual at those starts is what least_squares sees, and its Jacobian is the parameters' columns with the
    starts' projected out."""

    def __init__(self, problem: ReplayProblem, base: Vehicle, parameters: Sequence[FreeParameter],
                 scale: np.ndarray) -> None:
        self.problem, self.base, self.scale = problem, base, scale
        self.names = [entry.name for entry in parameters]
        self.count = len(self.names)
        self.channel_of = np.empty(len(problem.measured), np.int64)
        self.window_of = np.empty(len(problem.measured), np.int64)
        first = dict(zip(problem.trials, np.cumsum([0] + [len(problem.window_starts[name])
                                                          for name in problem.trials])))
        for (trial, channel), block in problem.blocks.items():
            self.channel_of[block] = problem.channels.index(channel)
            starts = problem.window_starts[trial]
            window = np.clip(np.searchsorted(starts, problem.times[block], side="left") - 1, 0, len(starts) - 1)
            self.window_of[block] = first[trial] + window
        self.windows = int(sum(len(problem.window_starts[name]) for name in problem.trials))
        self.slots = np.array([STATE_NAMES.index(channel) for channel in problem.channels])
        self.start_scale = np.ones(len(self.slots))
        self.offsets = np.zeros((self.windows, len(self.slots)))
        self.evaluations = 0
        self._packed: tuple[bytes, np.ndarray] | None = None
        self._solved: dict[bytes, np.ndarray] = {}
        self._start_derivative: tuple[bytes, np.ndarray] | None = None
        self._order = np.argsort(self.window_of, kind="stable")  # the samples window by window
        self._bounds = np.searchsorted(self.window_of[self._order], np.arange(self.windows + 1))

    def values(self, x: np.ndarray) -> dict[str, float]:
        return dict(zip(self.names, np.asarray(x) * self.scale))

    def difference(self, x: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """measured - simulated at the parameters x and the starts' offsets."""
        key = np.asarray(x, float).tobytes()
        values = self.values(x)
        if self._packed is None or self._packed[0] != key:
            try:
                self._packed = (key, packed_with(self.base, values))
            except InputError:  # a combination the vehicle file refuses (a mass matrix not positive definite)
                return np.full(len(self.problem.measured), 1e3)
        starts = self.problem.starts  # the measured starts, moved by the offsets fitted to them
        starts[:, self.slots] += offsets * self.start_scale
        shifted = self.problem.with_starts(starts)
        self.evaluations += 1
        simulated = shifted.replay(self._packed[1], thrust_efficiency(values), strict=False).simulated
        difference = self.problem.difference(simulated)
        difference[~np.isfinite(difference)] = 1e3
        return difference

    def noise_of(self, difference: np.ndarray) -> np.ndarray:
        """Each channel's noise: the RMS of its residuals (a floor of 1e-9 of its spread)."""
        noise = np.empty(len(self.problem.channels))
        for k in range(len(noise)):
            chosen = difference[self.channel_of == k]
            spread = float(np.std(self.problem.measured[self.channel_of == k])) if chosen.size else 1.0
            noise[k] = max(float(np.sqrt(np.mean(chosen ** 2))) if chosen.size else 1.0, 1e-9 * max(spread, 1e-9))
        return noise

    def start_derivatives(self, x: np.ndarray, offsets: np.ndarray, base: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """(samples x channels): each weighted residual's derivative with respect to its window's start of each
        channel (one replay per channel: every window's start moved at once)."""
        derivative = np.empty((len(base), len(self.slots)))
        for c in range(len(self.slots)):
            moved = offsets.copy()
            moved[:, c] += START_STEP
            derivative[:, c] = (self.difference(x, moved) / noise[self.channel_of] - base) / START_STEP
        return derivative

    def _normal(self, derivative: np.ndarray, other: np.ndarray) -> np.ndarray:
        """Per window, sum over its samples of derivative_i outer other_i: (windows, channels, other's width)."""
        out = np.zeros((self.windows, derivative.shape[1], other.shape[1]))
        first, second = derivative[self._order], other[self._order]
        for w in range(self.windows):
            rows = slice(self._bounds[w], self._bounds[w + 1])
            out[w] = first[rows].T @ second[rows]
        return out

    def _solve(self, derivative: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Per window, the least-squares solution of derivative . a = right (a window lacking a channel's samples
        leaves that start where it is)."""
        normal = self._normal(derivative, derivative)
        normal += np.eye(derivative.shape[1]) * (1e-9 * np.maximum(np.trace(normal, axis1=1, axis2=2), 1e-300)
                                                 )[:, None, None]
        return np.linalg.solve(normal, self._normal(derivative, right))

    def fitted_starts(self, x: np.ndarray, noise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The starts' offsets that fit the trials best at x (Gauss-Newton from the last ones), and the weighted
        residual there."""
        key = np.asarray(x, float).tobytes() + noise.tobytes()
        offsets = self._solved.get(key, self.offsets)
        residual = self.difference(x, offsets) / noise[self.channel_of]
        if key in self._solved:
            return offsets, residual
        cost = float(residual @ residual)
        for _ in range(START_ITERATIONS):
            # the starts' derivatives from the last Jacobian where there is one (they hardly move with x)
            if self._start_derivative is None or self._start_derivative[0] != noise.tobytes():
                self._start_derivative = (noise.tobytes(), self.start_derivatives(x, offsets, residual, noise))
            derivative = self._start_derivative[1]
            step = self._solve(derivative, -residual[:, None])[:, :, 0]
            trial = offsets + step
            moved = self.difference(x, trial) / noise[self.channel_of]
            moved_cost = float(moved @ moved)
            if moved_cost >= cost:
                break
            offsets, residual, improvement = trial, moved, (cost - moved_cost) / max(cost, 1e-300)
            cost = moved_cost
            if improvement < START_TOLERANCE:
                break
        self._solved = {key: offsets}
        self.offsets = offsets
        return offsets, residual

    def weighted(self, x: np.ndarray, noise: np.ndarray) -> np.ndarray:
        return self.fitted_starts(x, noise)[1]

    def jacobian(self, x: np.ndarray, noise: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """d(weighted residual)/dx with the starts projected out: each parameter by a forward difference
        (backward at its upper bound) at the fitted starts, minus what refitting the starts takes up."""
        offsets, base = self.fitted_starts(x, noise)
        columns = np.empty((len(base), self.count))
        for k in range(self.count):
            step = JACOBIAN_STEP * max(abs(x[k]), 1.0)
            moved = x.copy()
            moved[k] = x[k] + step if x[k] + step <= upper[k] else x[k] - step
            columns[:, k] = (self.difference(moved, offsets) / noise[self.channel_of] - base) / (moved[k] - x[k])
        derivative = self.start_derivatives(x, offsets, base, noise)
        self._start_derivative = (noise.tobytes(), derivative)
        taken = self._solve(derivative, columns)  # (windows, channels, parameters)
        return columns - np.einsum("ic,icp->ip", derivative, taken[self.window_of])

    def fits(self, x: np.ndarray, noise: np.ndarray) -> dict[str, Any]:
        """Per trial and channel, and over all trials, at x (its starts fitted): RMSE and fit % = 100 (1 -
        |y - y_sim| / |y - mean(y)|) and the samples, as compare.json (NaN as None)."""
        difference = self.fitted_starts(x, noise)[1] * noise[self.channel_of]
        pairs: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
        result: dict[str, Any] = {"trials": {}, ALL_TRIALS: {"channels": {}}}

        def figures(chosen: list[tuple[np.ndarray, np.ndarray]], channel: str) -> dict[str, Any]:
            rmse, fit = channel_figures(chosen, channel)
            return {"rmse": _finite(rmse), "fit_percent": _finite(fit),
                    "samples": int(sum(len(measured) for measured, _ in chosen))}

        for (trial, channel), block in self.problem.blocks.items():
            measured = self.problem.measured[block]
            pair = (measured, measured - difference[block])
            pairs.setdefault(channel, []).append(pair)
            result["trials"].setdefault(trial, {"channels": {}})["channels"][channel] = figures([pair], channel)
        for channel, chosen in pairs.items():
            result[ALL_TRIALS]["channels"][channel] = figures(chosen, channel)
        return result


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _vehicle_of(vehicle: Vehicle | str | os.PathLike[str]) -> tuple[Vehicle, str | None]:
    """The vehicle and its file (None for a Vehicle given in Python)."""
    loaded = vehicle_of(vehicle)
    if isinstance(vehicle, Vehicle):
        return loaded, None
    return loaded, str(resolve_vehicle_path(vehicle if isinstance(vehicle, str) else Path(vehicle)))
