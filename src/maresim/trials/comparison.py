"""Trials against the model: each trial's logged thrust replayed through a vehicle, and how well it fits.

``compare(trials, vehicle)`` replays the trials (:mod:`.replay`: multiple shooting from the measured state
every ``window`` seconds) and gives, per trial and channel and over all trials, the RMSE and the fit
(docs/trials.md, "Comparing with the model"):

    rmse = sqrt(mean((y - y_sim)^2))            fit % = 100 (1 - |y - y_sim| / |y - mean(y)|)

(2-norms over the channel's samples; psi's difference wrapped to (-pi, pi], its spread about its mean taken on
each trial's unwrapped heading). ``Comparison.save(out_dir)`` writes ``compare.json`` and ``compare.png``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..errors import InputError, describe_value
from ..model.packed import pack_vehicle
from ..model.vehicle import Vehicle
from ..model.vehicle_file import load_vehicle
from ..output_folder import OutputFolder, using
from ..sim.log_units import LOG_UNITS
from .column_map import ColumnMap
from .reading import read
from .replay import DEFAULT_WINDOW, WRAPPED_CHANNELS, Replay, ReplayProblem, wrapped_difference
from .trial import Trial

#: The files Comparison.save writes.
JSON_NAME, FIGURE_NAME = "compare.json", "compare.png"
#: The name of the figures over every trial together (in the DataFrame's trial column and compare.json).
ALL_TRIALS = "all"
FIGURE_COLUMNS = ("trial", "channel", "rmse", "fit_percent", "samples")

TrialInput = Trial | str | os.PathLike[str]


def channel_figures(pairs: Sequence[tuple[np.ndarray, np.ndarray]], channel: str) -> tuple[float, float]:
    """(RMSE, fit %) of one channel over the samples of each (measured, simulated) pair (a trial each): fit % =
    100 (1 - |y - y_sim| / |y - mean(y)|), 2-norms over all the samples, one mean; psi's difference wrapped to
    (-pi, pi] and its spread taken on each trial's unwrapped heading. Fit is NaN for a constant channel (no
    spread to explain), both NaN without samples."""
    if channel in WRAPPED_CHANNELS:
        misfit = [wrapped_difference(measured, simulated) for measured, simulated in pairs]
        values = [np.unwrap(measured) for measured, _ in pairs]
    else:
        misfit = [measured - simulated for measured, simulated in pairs]
        values = [measured for measured, _ in pairs]
    misfit, values = np.concatenate(misfit), np.concatenate(values)
    if values.size == 0:
        return math.nan, math.nan
    rmse = float(np.sqrt(np.mean(misfit ** 2)))
    spread = float(np.linalg.norm(values - values.mean()))
    fit = 100.0 * (1.0 - float(np.linalg.norm(misfit)) / spread) if spread > 0.0 else math.nan
    return rmse, fit


@dataclasses.dataclass(frozen=True, eq=False)
class Comparison:
    """What :func:`compare` found. ``figures``: a DataFrame of (trial, channel, rmse, fit_percent, samples),
    one row per trial and channel, then the rows of trial ``"all"`` (every trial's samples together);
    ``series``: every measured sample beside its simulated value (trial, channel, t, measured, simulated);
    ``problem``: the replay (its windows' start times, each trial's thrust source); ``current``: each trial's
    current (m/s, north, east, down), given or estimated; ``vehicle``: the vehicle's name."""

    figures: pd.DataFrame
    series: pd.DataFrame
    problem: ReplayProblem
    current: dict[str, tuple[float, float, float]]
    vehicle: str
    stopped: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """The figures as ``compare.json`` holds them: ``{"trials": {name: {"channels": {channel: {"rmse",
        "fit_percent", "samples"}}, "thrust", "current", "windows", "control_period", "plant_step",
        "not_compared"}}, "all": {"channels": ...}, "replay": {"vehicle", "window", "current", "stopped"}}``
        (NaN as null)."""
        def channels_of(name: str) -> dict[str, dict[str, Any]]:
            rows = self.figures[self.figures["trial"] == name]
            return {row.channel: {"rmse": _number(row.rmse), "fit_percent": _number(row.fit_percent),
                                  "samples": int(row.samples)} for row in rows.itertuples()}

        problem = self.problem
        trials = {name: {"channels": channels_of(name), "thrust": problem.thrust_source[name],
                         "current": list(self.current[name]), "windows": len(problem.window_starts[name]),
                         "control_period": problem.settings[name].control_period,
                         "plant_step": problem.settings[name].step,
                         "not_compared": list(problem.missing[name])} for name in problem.trials}
        return {
            "trials": trials,
            ALL_TRIALS: {"channels": channels_of(ALL_TRIALS)},
            "replay": {"vehicle": self.vehicle, "window": problem.window,
                       "current": "estimated" if problem.current is None else list(problem.current),
                       "stopped": list(self.stopped)},
        }

    def save(self, out_dir: str | os.PathLike[str] | OutputFolder) -> list[Path]:
        """Write ``compare.json`` and ``compare.png`` into ``out_dir`` (created, locked while written; each file
        atomically); return their paths."""
        from ..report.compare_figure import plot_comparison

        text = json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n"
        title = (f"{', '.join(self.problem.trials)} against {self.vehicle}: thrust replayed, restarted from the "
                 f"measured state every {self.problem.window:g} s")
        with using(out_dir) as folder:
            written = [folder.write_text(JSON_NAME, text)]
            written.append(folder.write(FIGURE_NAME, lambda file: plot_comparison(
                self.series, self.problem.window_starts, self.figures, title, file)))
        return written


def _number(value: float) -> float | None:
    return None if not math.isfinite(value) else float(value)


def read_trials(trials: TrialInput | Sequence[TrialInput],
                columns: str | os.PathLike[str] | Mapping[str, Any] | ColumnMap | None = None) -> tuple[Trial, ...]:
    """``trials`` (a Trial, a log's path, or a sequence of them) as Trials, paths read with ``columns``."""
    if isinstance(trials, (Trial, str, os.PathLike)):
        trials = [trials]
    if not isinstance(trials, Sequence):
        raise InputError([f"trials = {describe_value(trials)}: expected a Trial, a log's path or a list of them"])
    read_in = []
    for index, trial in enumerate(trials):
        if isinstance(trial, Trial):
            read_in.append(trial)
        elif isinstance(trial, (str, os.PathLike)):
            read_in.append(read(trial, columns))
        else:
            raise InputError([f"trials[{index}] = {describe_value(trial)}: expected a Trial or a log's path"])
    return tuple(read_in)


def vehicle_of(vehicle: Vehicle | str | os.PathLike[str]) -> Vehicle:
    """A Vehicle, or the built-in vehicle or vehicle file of that name (load_vehicle)."""
    if isinstance(vehicle, Vehicle):
        return vehicle
    if isinstance(vehicle, (str, os.PathLike)):
        return load_vehicle(vehicle if isinstance(vehicle, str) else Path(vehicle))
    raise InputError([f"vehicle = {describe_value(vehicle)}: expected a Vehicle, a built-in vehicle's name or a "
                      f"vehicle file's path"])


def compare(trials: TrialInput | Sequence[TrialInput], vehicle: Vehicle | str | os.PathLike[str], *,
            window: float = DEFAULT_WINDOW, current=None,
            columns: str | os.PathLike[str] | Mapping[str, Any] | ColumnMap | None = None) -> Comparison:
    """Replay ``trials`` (Trials or logs' paths, read with the column map ``columns``) through ``vehicle`` (a
    Vehicle, a built-in name or a vehicle file), restarted from the measured state every ``window`` s, in the
    constant ``current`` (x, y, z) m/s or in one estimated per trial (None); return the figures and series.
    A window the integrator stops is held to its end and named in ``Comparison.stopped``."""
    read_in = read_trials(trials, columns)
    loaded = vehicle_of(vehicle)
    problem = ReplayProblem.of(read_in, window=window, current=current)
    return comparison_of(problem, problem.replay(pack_vehicle(loaded), strict=False), loaded.name)


def comparison_of(problem: ReplayProblem, replay: Replay, vehicle: str) -> Comparison:
    """The Comparison of one ``replay`` of ``problem`` (its figures and series), ``vehicle`` the name it
    flew (an identification's fits before and after are two of these)."""
    rows, parts = [], []
    for name in problem.trials:
        for channel in problem.channels:
            block = problem.blocks.get((name, channel))
            if block is None:
                continue
            measured, simulated = problem.measured[block], replay.simulated[block]
            rows.append((name, channel, *channel_figures([(measured, simulated)], channel), int(measured.size)))
            parts.append(pd.DataFrame({"trial": name, "channel": channel, "t": problem.times[block],
                                       "measured": measured, "simulated": simulated}))
    series = pd.concat(parts, ignore_index=True)
    for channel in problem.channels:
        chosen = [(problem.measured[block], replay.simulated[block]) for (name, each), block in problem.blocks.items()
                  if each == channel]
        if chosen:
            samples = sum(len(measured) for measured, _ in chosen)
            rows.append((ALL_TRIALS, channel, *channel_figures(chosen, channel), samples))
    figures = pd.DataFrame(rows, columns=list(FIGURE_COLUMNS))
    figures.attrs["units"] = {channel: LOG_UNITS[channel] for channel in problem.channels}
    currents = {name: tuple(float(value) for value in replay.current[index])
                for index, name in enumerate(problem.trials)}
    return Comparison(figures=figures, series=series, problem=problem, current=currents, vehicle=vehicle,
                      stopped=replay.stopped)
