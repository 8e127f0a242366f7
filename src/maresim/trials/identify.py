"""``maresim identify``: a vehicle's coefficients from its trials, with what the trials determine and how well
(issue 21, section 3; docs/trials.md, "Identifying coefficients").

1. First estimate: equation-error least squares on the rows of eq. (4) of the free parameters' subsystems
   (:mod:`.equation_error`).
2. Output error: the trials replayed through the compiled plant in windows of ``window`` seconds, each
   started from the measured state (multiple shooting, :class:`.replay.ReplayProblem`), the misfit of every
   measured sample divided by its channel's noise, minimised by ``scipy.optimize.least_squares`` within the
   parameters' sign bounds (:mod:`.parameters`), each parameter in units of its size. The noise of each
   channel is the RMS of its residuals: estimated at the start, then again at the first optimum, and the fit
   run once more.
3. Uncertainty (:mod:`.uncertainty`): the covariance from the Jacobian at the optimum and the residuals,
   standard errors, 95 % intervals, the correlation matrix, the condition number of the information matrix
   and its weakest directions; what the trials cannot determine is flagged by name, with the combination they
   do determine.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InputError
from ..model.vehicle import Vehicle
from ..model.vehicle_file import load_vehicle
from .equation_error import Smoothed, first_estimate
from .parameters import FreeParameter, bounds_for, free_parameters, packed_with, thrust_efficiency, with_values
from .replay import DEFAULT_WINDOW, ReplayProblem
from .trial import Trial
from .uncertainty import Uncertainty, uncertainty_of

#: The size a parameter is measured in when its value is 0 (its unit's typical magnitude on an AUV).
_ZERO_SCALE = {"m": 0.01, "N": 1.0, "1": 1.0}
#: Relative step of the Jacobian's central differences at the optimum (in units of each parameter's size).
JACOBIAN_STEP = 1e-4
#: Passes of the output error: noise from the start's residuals, then from the first optimum's.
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
    evaluations: int
    seconds: float
    source: str | None = None

    def to_json(self) -> dict[str, Any]:
        """identify.json: ``{"parameters": {name: {"initial", "estimate", "std", "ci95": [lo, hi]}}, "flagged",
        "correlation", "condition", "fit_before", "fit_after"}`` and what else was found."""
        from .identify_output import identification_json

        return identification_json(self)

    def save(self, out_dir: str | os.PathLike[str]) -> list[os.PathLike[str]]:
        """Write ``vehicle.toml`` (with ``vehicle.gains.toml`` beside it when the initial vehicle has a gains
        file), ``identify.json`` and ``identify.png`` into ``out_dir``; returns the paths written."""
        from .identify_output import save_identification

        return save_identification(self, out_dir)


def identify(trials: Sequence[Trial | str | os.PathLike[str]] | Trial | str | os.PathLike[str],
             vehicle: Vehicle | str | os.PathLike[str] = "mares", free: Sequence[str] | str = (), *,
             window: float = DEFAULT_WINDOW, columns: Any = None, current: Sequence[float] | None = None,
             channels: Sequence[str] | None = None) -> Identification:
    """Identify the ``free`` coefficients of ``vehicle`` (a built-in's name, a vehicle file, or a Vehicle) from
    ``trials`` (Trials, or paths read with :func:`maresim.trials.read` and the column map ``columns``).

    ``window`` is the multiple-shooting window (s); ``current`` a constant (x, y, z) current in m/s, or None to
    estimate one per trial from the fixes; ``channels`` those fitted (default: every state channel the trials
    have). A free parameter no trial excites is flagged, not refused; an unknown name is refused (InputError
    listing the allowed ones)."""
    import time

    from scipy.optimize import least_squares

    clock = time.perf_counter()
    parameters = free_parameters(free)
    base, source = _vehicle_of(vehicle)
    trial_list = _trials_of(trials, columns)
    names = [entry.name for entry in parameters]
    initial = np.array([entry.value_in(base) for entry in parameters])
    lower, upper = bounds_for(parameters, base)
    scale = np.array([abs(value) if value != 0.0 else _ZERO_SCALE.get(entry.unit, 1.0)
                      for entry, value in zip(parameters, initial)])
    problem = ReplayProblem.of(trial_list, window=window, current=current, channels=channels)
    model = _Model(problem, base, parameters, initial, scale)
    smoothed = Smoothed(trial_list, base)
    if len(smoothed):
        guess = first_estimate(smoothed, base, parameters, initial, (lower, upper), scale)
    else:
        guess = initial.copy()
    x_lower, x_upper = lower / scale, upper / scale
    start_x = np.clip(guess / scale, x_lower, x_upper)
    initial_x = initial / scale
    # the better start of the two: the vehicle's values or the equation error's
    costs = [float(np.sum(model.weighted(x, model.noise(initial_x)) ** 2)) for x in (initial_x, start_x)]
    x = start_x if costs[1] <= costs[0] else initial_x
    noise = model.noise(x)
    for _ in range(PASSES):
        result = least_squares(model.weighted, x, args=(noise,), bounds=(x_lower, x_upper), method="trf",
                               x_scale=1.0, diff_step=JACOBIAN_STEP * 10, max_nfev=60 * (len(names) + 1))
        x = result.x
        noise = model.noise(x)
    residual = model.weighted(x, noise)
    jacobian = model.jacobian(x, noise, x_lower, x_upper)
    estimate = x * scale
    found = uncertainty_of(names, estimate, initial, scale, jacobian, residual, model.clusters)
    values = dict(zip(names, estimate))
    identified = with_values(base, values, source=f"{base.name} identified")
    gains = {name: float(values[name]) for name in names if name.startswith("thrust_gain.")}
    frame = _parameter_frame(parameters, initial, guess, estimate, found)
    return Identification(
        parameters=frame, flagged=found.flagged, correlation=pd.DataFrame(found.correlation, index=names,
                                                                          columns=names),
        condition=found.condition, weakest=found.weakest,
        fit_before=model.fits(initial_x), fit_after=model.fits(x), vehicle=identified, initial_vehicle=base,
        thrust_gain=gains, noise=dict(zip(problem.channels, model.channel_noise(noise))),
        trials={trial.name: trial.source.path for trial in trial_list}, window=float(window),
        evaluations=model.evaluations, seconds=time.perf_counter() - clock, source=source)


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
    """The output-error problem in the scaled parameters x = value / scale."""

    def __init__(self, problem: ReplayProblem, base: Vehicle, parameters: Sequence[FreeParameter],
                 initial: np.ndarray, scale: np.ndarray) -> None:
        self.problem, self.base, self.scale = problem, base, scale
        self.names = [entry.name for entry in parameters]
        self.channel_of = np.empty(len(problem.measured), np.int64)
        self.clusters = np.empty(len(problem.measured), np.int64)
        offset = 0
        for (trial, channel), block in problem.blocks.items():
            self.channel_of[block] = problem.channels.index(channel)
            starts = problem.window_starts[trial]
            window = np.clip(np.searchsorted(starts, problem.times[block], side="left") - 1, 0, len(starts) - 1)
            self.clusters[block] = offset + window
            offset += len(starts)
        self.evaluations = 0
        self._cache: tuple[bytes, np.ndarray] | None = None

    def values(self, x: np.ndarray) -> dict[str, float]:
        return dict(zip(self.names, np.asarray(x) * self.scale))

    def difference(self, x: np.ndarray) -> np.ndarray:
        """measured - simulated at x."""
        key = np.asarray(x, float).tobytes()
        if self._cache is not None and self._cache[0] == key:
            return self._cache[1]
        values = self.values(x)
        try:
            params = packed_with(self.base, values)
        except InputError:  # a combination the vehicle file refuses (a mass matrix not positive definite)
            return np.full(len(self.problem.measured), 1e3)
        self.evaluations += 1
        simulated = self.problem.replay(params, thrust_efficiency(values), strict=False).simulated
        difference = self.problem.difference(simulated)
        difference[~np.isfinite(difference)] = 1e3
        self._cache = (key, difference)
        return difference

    def channel_noise(self, noise: np.ndarray) -> np.ndarray:
        return noise

    def noise(self, x: np.ndarray) -> np.ndarray:
        """Each channel's noise: the RMS of its residuals at x (a floor of 1e-9 of its spread)."""
        difference = self.difference(x)
        noise = np.empty(len(self.problem.channels))
        for k in range(len(noise)):
            chosen = difference[self.channel_of == k]
            spread = float(np.std(self.problem.measured[self.channel_of == k])) if chosen.size else 1.0
            noise[k] = max(float(np.sqrt(np.mean(chosen ** 2))) if chosen.size else 1.0, 1e-9 * max(spread, 1e-9))
        return noise

    def weighted(self, x: np.ndarray, noise: np.ndarray) -> np.ndarray:
        return self.difference(x) / noise[self.channel_of]

    def jacobian(self, x: np.ndarray, noise: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """d(weighted residual)/dx by central differences (one-sided against a bound)."""
        columns = []
        for k in range(len(x)):
            step = JACOBIAN_STEP * max(abs(x[k]), 1.0)
            up, down = x.copy(), x.copy()
            up[k] = min(x[k] + step, upper[k])
            down[k] = max(x[k] - step, lower[k])
            # the simulated samples are measured - difference: the derivative of the residual is minus theirs
            columns.append((self.weighted(up, noise) - self.weighted(down, noise)) / (up[k] - down[k]))
        return -np.column_stack(columns)

    def fits(self, x: np.ndarray) -> dict[str, Any]:
        """Per trial and channel: RMSE and fit % = 100 (1 - |y - y_sim| / |y - mean(y)|), as compare.json."""
        difference = self.difference(x)
        result: dict[str, Any] = {"trials": {}}
        for (trial, channel), block in self.problem.blocks.items():
            measured = self.problem.measured[block]
            error = difference[block]
            spread = float(np.linalg.norm(measured - measured.mean()))
            fit = 100.0 * (1.0 - float(np.linalg.norm(error)) / spread) if spread > 0 else math.nan
            result["trials"].setdefault(trial, {"channels": {}})["channels"][channel] = {
                "rmse": float(np.sqrt(np.mean(error ** 2))), "fit_percent": fit}
        return result


def _vehicle_of(vehicle: Vehicle | str | os.PathLike[str]) -> tuple[Vehicle, str | None]:
    if isinstance(vehicle, Vehicle):
        return vehicle, None
    if isinstance(vehicle, (str, os.PathLike)):
        from ..model.vehicle_file import resolve_vehicle_path

        return load_vehicle(vehicle if isinstance(vehicle, str) else os.fspath(vehicle)), \
            str(resolve_vehicle_path(vehicle if isinstance(vehicle, str) else os.fspath(vehicle)))
    raise InputError([f"vehicle = {vehicle!r}: expected a built-in vehicle's name, a vehicle file or a Vehicle"])


def _trials_of(trials, columns) -> list[Trial]:
    from . import read

    if isinstance(trials, (Trial, str, os.PathLike)):
        trials = [trials]
    result = [trial if isinstance(trial, Trial) else read(trial, columns) for trial in trials]
    if not result:
        raise InputError(["trials: none given; expected at least one trial"])
    return result
