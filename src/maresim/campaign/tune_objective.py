"""What ``maresim tune`` minimises, computed from a sweep's runs table (runs.parquet).

``requirements`` (the default): each run's score is the largest, over the mission's requirements, of its
worst leg's figure divided by the requirement's bound (1.0 is exactly at the bound, above 1 fails it); a run
not flown to its end, or without a required figure, scores ``FAILED_RUN_SCORE``. The objective is the mean
of the worst decile of those scores (the worst ``ceil(runs / 10)`` runs: the conditional value at risk at
90 %, which every run past the 90th percentile moves, unlike the percentile itself) plus ``effort_weight``
times the mean over the runs of the worst leg's ``thrust_effort`` (the RMS of the applied thrusts over
their limits, maresim.report.metrics: 0 idle, 1 every thruster at its limit throughout; 1.0 for a run not
flown to its end).

``NAME:STAT`` (``cross_track_rms:p90``): the statistic STAT (``p90``, ``max``, ``mean``, ``decile``: the
worst decile's mean) over the runs of the worst leg's figure NAME, plus the same effort term. A run not
flown to its end or without the figure counts as infinitely bad: a statistic it reaches is infinite and
the trial fails (optuna leaves failed trials out of the search).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import InputError, describe_value
from ..mission.loading import LoadedMission, leg_entries, leg_modes
from ..mission.schema import REQUIREMENT_METRICS
from ..sensing.lbl import LblPositioning
from .summary import flown_statuses, worst

#: The default objective's name.
REQUIREMENTS = "requirements"
#: The score of a run that did not fly to its end or lacks a required figure: ten times every bound.
FAILED_RUN_SCORE = 10.0
#: The share of the runs whose mean is the worst decile.
DECILE = 0.1
#: The figure of the effort term, and the statistics a figure objective may name.
EFFORT_FIGURE = "thrust_effort"
STATISTICS = ("p90", "max", "mean", "decile")


@dataclasses.dataclass(frozen=True, slots=True)
class Objective:
    """``figure`` None: the requirements objective; else the statistic ``statistic`` of that figure."""

    figure: str | None
    statistic: str
    effort_weight: float

    @property
    def text(self) -> str:
        return REQUIREMENTS if self.figure is None else f"{self.figure}:{self.statistic}"


def reported_figures(loaded: LoadedMission) -> set[str]:
    """Every figure some leg of the mission reports."""
    mission = loaded.mission
    return {entry for leg in mission.legs
            for entry in leg_entries(*leg_modes(leg), positioning=mission.positioning is not None,
                                     ranges=isinstance(mission.positioning, LblPositioning))}


def parse_objective(text: str | None, effort_weight: float, loaded: LoadedMission) -> Objective:
    """The objective ``text`` (None or 'requirements', or NAME:STAT) of ``loaded``; an InputError if the mission
    has no requirements to minimise, the figure is reported by no leg, or the statistic is unknown."""
    problems = []
    if not (isinstance(effort_weight, (int, float)) and math.isfinite(effort_weight) and effort_weight >= 0.0):
        problems.append(f"--effort-weight = {describe_value(effort_weight)}: must be a finite number >= 0")
    text = REQUIREMENTS if text is None else str(text).strip()
    if text == REQUIREMENTS:
        if not loaded.mission.requirements:
            problems.append(f"--objective {REQUIREMENTS}: the mission {loaded.mission.name!r} has no [requirements]; "
                            f"add some, or name a figure (for example --objective cross_track_rms:p90)")
        objective = Objective(None, "decile", float(effort_weight) if not problems else 0.0)
    else:
        name, _, statistic = text.partition(":")
        reported = reported_figures(loaded)
        if not statistic or statistic not in STATISTICS:
            problems.append(f"--objective {text!r}: the form is NAME:STAT with STAT one of {', '.join(STATISTICS)} "
                            f"(or '{REQUIREMENTS}')")
        elif name not in REQUIREMENT_METRICS:
            problems.append(f"--objective {text!r}: {name!r} is not a figure of the summary that can be minimised "
                            f"(allowed: {', '.join(REQUIREMENT_METRICS)})")
        elif name not in reported:
            problems.append(f"--objective {text!r}: no leg of the mission {loaded.mission.name!r} reports {name} "
                            f"(its legs report: {', '.join(sorted(reported & set(REQUIREMENT_METRICS)))})")
        objective = Objective(name, statistic, float(effort_weight) if not problems else 0.0)
    if problems:
        raise InputError(problems, source="tune")
    return objective


def worst_decile(values: np.ndarray) -> float:
    """The mean of the largest ceil(DECILE * n) values (infinite values count)."""
    count = max(1, math.ceil(DECILE * values.size))
    return float(np.mean(np.sort(values)[-count:]))


def _statistic(values: np.ndarray, statistic: str) -> float:
    if statistic == "decile":
        return worst_decile(values)
    if statistic == "max":
        return float(np.max(values))
    if statistic == "mean":
        return float(np.mean(values))
    if np.isinf(values).any():  # np.percentile interpolates inf - inf = nan
        ordered = np.sort(values)
        position = 0.9 * (values.size - 1)
        below, above = ordered[math.floor(position)], ordered[math.ceil(position)]
        return float(above if math.isinf(below) or math.isinf(above) else np.percentile(values, 90))
    return float(np.percentile(values, 90))


def _flown(table, loaded: LoadedMission) -> np.ndarray:
    return np.isin(np.asarray(table.column("status").to_pylist(), dtype=object), flown_statuses(loaded))


def run_scores(table, loaded: LoadedMission) -> np.ndarray:
    """Per run: the largest requirement figure over its bound, FAILED_RUN_SCORE if not flown or missing one."""
    flown = _flown(table, loaded)
    scores = np.zeros(table.num_rows)
    for name, bound in loaded.mission.requirements.items():
        values = worst(table, name)
        scores = np.fmax(scores, np.where(np.isfinite(values), values / bound, FAILED_RUN_SCORE))
    return np.where(flown, np.minimum(scores, FAILED_RUN_SCORE), FAILED_RUN_SCORE)


def effort(table, loaded: LoadedMission) -> float:
    """The mean over the runs of the worst leg's thrust effort (1 for a run not flown to its end)."""
    values = worst(table, EFFORT_FIGURE)
    return float(np.mean(np.where(_flown(table, loaded) & np.isfinite(values), values, 1.0)))


def figure_values(table, loaded: LoadedMission, name: str) -> np.ndarray:
    """Per run: the worst leg's figure ``name``; +inf for a run not flown to its end or without it."""
    values = worst(table, name)
    return np.where(_flown(table, loaded) & np.isfinite(values), values, math.inf)


def evaluate(objective: Objective, table, loaded: LoadedMission) -> dict:
    """The objective's value on a sweep's runs, with its parts: ``value``, ``score`` (the part before the effort
    term), ``effort``, ``failed_runs`` and, per requirement (or the objective's figure), its worst decile."""
    spent = effort(table, loaded)
    flown = _flown(table, loaded)
    if objective.figure is None:
        score = worst_decile(run_scores(table, loaded))
        names = list(loaded.mission.requirements)
    else:
        score = _statistic(figure_values(table, loaded, objective.figure), objective.statistic)
        names = [objective.figure]
    figures = {name: worst_decile(figure_values(table, loaded, name)) for name in names}
    return {"value": score + objective.effort_weight * spent, "score": score, "effort": spent,
            "failed_runs": int(np.count_nonzero(~flown)), "worst_decile": figures}
