"""``maresim tune``: gains tuned against a mission's requirements over a Monte Carlo campaign (optuna).

Each trial of the study sets the free gains (:mod:`.tune_space`), writes the mission as flown with them
(``trials/trial-NNNNN/input``) and flies it as a seeded sweep of R runs through :func:`.sweep.run_sweep`
(local processes, or a Dask cluster), scored by :mod:`.tune_objective`. Every trial flies the same R runs
(one sweep seed for all: common random numbers, so that two trials differ by their gains only). The first
trial flies the mission's own gains (where they lie within the bounds); then optuna's CMA-ES sampler
searches (its default independent sampler where CMA-ES cannot yet be used).

Seeds, all from the tuning's ``seed`` (:func:`stream_seed`): the tuning sweeps' seed is stream 0, the
held-out sweeps' stream 1, trial k's sampler stream (2, k). A sweep's run k flies
``SeedSequence(S, spawn_key=(k,))``: the tuning and held-out runs are children of different seeds S, and
the mission seeds they give are also compared run by run (disjoint, else the tuning stops with an error).

Resuming: the study lives in ``study.db`` (SQLite, study name STUDY_NAME). The sampler of trial k is built
afresh from its own seed, so trial k's gains depend only on the seed and the trials before it: a tuning
stopped at any point and started again with the same inputs continues to the same trials as one never
stopped. A trial left running (killed mid-sweep) is flown again with its recorded gains, its sweep resumed.
``tune.plan.json`` records the inputs; a folder holding another plan is refused. ``trials`` is the total.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import InputError, MaresimError, describe_value
from ..mission.loading import LoadedMission, load_mission, record_input
from ..output_folder import OutputFolder, using
from .sweep import MAX_RUNS, run_sweep, sweep_plan
from .sweep_folder import RUNS_FILE
from .tune_objective import Objective, evaluate, parse_objective
from .tune_space import FreeGain, overrides_of, parse_free, start_point

#: The files and folders of a tuning's folder (docs/campaigns.md, "Tuning gains").
STUDY_FILE, PLAN_FILE, RESULT_FILE, GAINS_FILE, FIGURE_FILE = (
    "study.db", "tune.plan.json", "tune.json", "gains.toml", "tune.png")
TRIALS_FOLDER, HELD_OUT_FOLDER, INPUT_FOLDER, SWEEP_FOLDER = "trials", "held_out", "input", "sweep"
FOLDER_KIND = "tune"
STUDY_NAME = "maresim-tune"
#: The seed streams of a tuning (stream_seed).
TUNING_STREAM, HELD_OUT_STREAM, SAMPLER_STREAM = 0, 1, 2
#: The most trials a tuning may ask for.
MAX_TRIALS = 10_000
#: Defaults of maresim.tune and maresim tune.
DEFAULT_TRIALS, DEFAULT_RUNS, DEFAULT_EFFORT_WEIGHT = 30, 20, 0.1


class TuneStopped(MaresimError):
    """The tuning was stopped from outside (a signal); the study keeps every trial for a resume."""


@dataclasses.dataclass(frozen=True)
class TuneResult:
    """What a tuning found: ``best`` (the free gains' values), ``gains`` (the complete tuned gains, as in
    gains.toml), the objective on the tuning seeds (``tuning``, the best trial's) and on the held-out seeds
    (``held_out``), the mission's own gains on the same held-out seeds (``shipped``), and the record of
    tune.json (``record``)."""

    out_dir: Path
    best: dict[str, float]
    gains: object
    objective: str
    tuning: dict
    held_out: dict
    shipped: dict
    trials: dict
    seeds: dict
    wall_time: float
    record: dict


def stream_seed(seed: int, *stream: int) -> int:
    """The sweep or sampler seed of ``stream`` of a tuning with ``seed`` (63 bits of its SeedSequence)."""
    return int(np.random.SeedSequence(seed, spawn_key=tuple(stream)).generate_state(1, dtype=np.uint64)[0]
               >> np.uint64(1))


def _require_optuna():
    try:
        import optuna
    except ImportError:
        raise InputError(["needs optuna, which is not installed: pip install 'maresim[tune]'"], source="tune") from None
    return optuna


def _checked_counts(trials: int, runs: int, held_out_runs: int, seed: int) -> None:
    problems = []
    for name, value, high in (("trials", trials, MAX_TRIALS), ("runs", runs, MAX_RUNS),
                              ("held-out runs", held_out_runs, MAX_RUNS)):
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= high:
            problems.append(f"{name} = {describe_value(value)}: must be a whole number in [1, {high}]")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        problems.append(f"seed = {describe_value(seed)}: must be a whole number >= 0")
    if problems:
        raise InputError(problems, source="tune")


def _sha256(path: Path | None) -> str | None:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest() if path is not None else None


def _plan(path: Path, dispersion: Path | None, free: tuple[FreeGain, ...], objective: Objective, runs: int,
          held_out_runs: int, seed: int) -> dict:
    return {"mission": {"path": str(path.resolve()), "sha256": _sha256(path)},
            "dispersion": None if dispersion is None else {"path": str(Path(dispersion).resolve()),
                                                           "sha256": _sha256(dispersion)},
            "free": [dataclasses.asdict(gain) for gain in free], "objective": objective.text,
            "effort_weight": objective.effort_weight, "runs": runs, "held_out_runs": held_out_runs, "seed": seed}


def _check_plan(folder: OutputFolder, plan: dict) -> None:
    """Record the plan, or refuse a folder holding a tuning of another (its study would mix two searches)."""
    recorded_path = folder.path / PLAN_FILE
    if recorded_path.exists():
        try:
            recorded = json.loads(recorded_path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError([f"is not a readable plan record ({exc}); choose another --out"],
                             source=str(recorded_path)) from None
        differences = [f"{key}: this tuning was started with {json.dumps(recorded.get(key))}, now "
                       f"{json.dumps(value)}" for key, value in plan.items()
                       if key not in ("mission", "dispersion") and recorded.get(key) != value]
        for key in ("mission", "dispersion"):
            then, now = recorded.get(key), plan[key]
            if (then or {}).get("sha256") != (now or {}).get("sha256"):
                differences.append(f"{key}: this tuning was started with {(then or {}).get('path')}, now "
                                   f"{(now or {}).get('path')} (another file, or changed since)")
        if differences:
            raise InputError(differences, source=f"{folder.path} holds a tuning of another plan (choose another --out)")
        return
    if (folder.path / STUDY_FILE).exists():
        raise InputError([f"holds {STUDY_FILE} but no {PLAN_FILE}: its plan cannot be checked; choose another --out"],
                         source=str(folder.path))
    folder.write_text(PLAN_FILE, json.dumps(plan, indent=2) + "\n")


def _write_inputs(folder: Path, loaded: LoadedMission) -> Path:
    """The mission as flown with its gains (flight.provenance) in ``folder``; returns its mission file."""
    from ..flight.provenance import FLOWN_MISSION, flown_files

    with OutputFolder(folder) as inputs:
        for name, content in flown_files(loaded).items():
            inputs.write_bytes(name, content)
    return folder / FLOWN_MISSION


def _fly(mission_path: Path, out: Path, runs: int, sweep_seed: int, dispersion: Path | None, workers: int | None,
         scheduler: str | None):
    """A seeded sweep of ``runs`` runs of ``mission_path`` into ``out`` (resumed if begun); its runs table."""
    import pyarrow.parquet as pq

    plan = sweep_plan(mission_path, runs, sweep_seed, dispersion)
    run_sweep(plan, out, jobs=workers, scheduler=scheduler, resume=True, plots=False)
    return pq.read_table(out / RUNS_FILE)


def _seeds_of(table) -> set[int]:
    return {int(seed) for seed in table.column("seed").to_pylist() if seed is not None and seed >= 0}


@dataclasses.dataclass
class _Study:
    """One tuning in progress: its inputs, its folder, its study storage."""

    optuna: object
    path: Path
    loaded: LoadedMission
    dispersion: Path | None
    free: tuple[FreeGain, ...]
    objective: Objective
    runs: int
    seed: int
    folder: OutputFolder
    workers: int | None
    scheduler: str | None

    @functools.cached_property
    def storage(self):
        """The study's storage, study.db (optuna's public RDBStorage: the trials' user attributes are set on it by
        trial id)."""
        return self.optuna.storages.RDBStorage(f"sqlite:///{self.folder.path / STUDY_FILE}")

    def study(self, number: int):
        """The study with the sampler of trial ``number``, built from that trial's own seed."""
        optuna = self.optuna
        sampler_seed = stream_seed(self.seed, SAMPLER_STREAM, number) % (2 ** 32)
        sampler = optuna.samplers.CmaEsSampler(seed=sampler_seed, warn_independent_sampling=False,
                                               independent_sampler=optuna.samplers.RandomSampler(seed=sampler_seed))
        return optuna.create_study(study_name=STUDY_NAME, storage=self.storage, sampler=sampler,
                                   direction="minimize", load_if_exists=True)

    def distributions(self) -> dict:
        from optuna.distributions import FloatDistribution

        return {gain.name: FloatDistribution(gain.low, gain.high, log=gain.log) for gain in self.free}

    def fly_trial(self, study, trial_id: int, number: int, params: dict[str, float]) -> None:
        """Fly trial ``number`` with ``params`` and tell the study its value (or why it has none)."""
        state = self.optuna.trial.TrialState
        storage = self.storage
        try:
            loaded = load_mission(self.path, gains=overrides_of(self.free, params))
        except InputError as exc:  # the free gains together break a rule of the gains file (hysteresis, ...)
            storage.set_trial_user_attr(trial_id, "refused", "; ".join(exc.problems))
            study.tell(number, state=state.PRUNED)
            return
        trial_dir = self.folder.subfolder(TRIALS_FOLDER) / f"trial-{number:05d}"
        trial_dir.mkdir(exist_ok=True)
        mission_path = _write_inputs(trial_dir / INPUT_FOLDER, loaded)
        table = _fly(mission_path, trial_dir / SWEEP_FOLDER, self.runs, stream_seed(self.seed, TUNING_STREAM),
                     self.dispersion, self.workers, self.scheduler)
        figures = evaluate(self.objective, table, loaded)
        for key, value in figures.items():
            storage.set_trial_user_attr(trial_id, key, _json_number(value))
        if math.isfinite(figures["value"]):
            study.tell(number, figures["value"])
        else:
            study.tell(number, state=state.FAIL)


def _json_number(value):
    if isinstance(value, dict):
        return {key: _json_number(item) for key, item in value.items()}
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _finished(study, optuna) -> int:
    return sum(1 for trial in study.trials if trial.state.is_finished())


def _search(run: _Study, trials: int, progress: Callable[[int, int, int | None], None] | None) -> None:
    """Fly trials until ``trials`` are finished, first any left running by a stopped tuning."""
    optuna = run.optuna
    state = optuna.trial.TrialState
    study = run.study(0)
    for trial in study.trials:  # a trial killed mid-sweep: flown again with the gains it was given
        if trial.state == state.RUNNING and set(trial.params) == {gain.name for gain in run.free}:
            if progress:
                progress(_finished(study, optuna), trials, trial.number)
            run.fly_trial(study, trial._trial_id, trial.number, dict(trial.params))  # noqa: SLF001
        elif trial.state == state.RUNNING:  # killed before its gains were set: it never flew
            study.tell(trial.number, state=state.FAIL)
    while (done := _finished(study, optuna)) < trials:
        number = len(study.trials)
        study = run.study(number)
        if number == 0:
            start = start_point(run.free, run.loaded.gains)
            if start:
                study.enqueue_trial(start)
        trial = study.ask(run.distributions())
        if progress:
            progress(done, trials, trial.number)
        run.fly_trial(study, trial._trial_id, trial.number, dict(trial.params))  # noqa: SLF001
        if progress:
            progress(_finished(study, optuna), trials, None)


def tune(mission: str | os.PathLike, *, free: list[str] | tuple[str, ...], out: str | os.PathLike | OutputFolder,
         disperse: str | os.PathLike | None = None, objective: str | None = None, trials: int = DEFAULT_TRIALS,
         runs: int = DEFAULT_RUNS, seed: int = 0, effort_weight: float = DEFAULT_EFFORT_WEIGHT,
         workers: int | None = None, scheduler: str | None = None, held_out_runs: int | None = None,
         progress: Callable[[int, int, int | None], None] | None = None) -> TuneResult:
    """Tune the ``free`` gains of ``mission`` (a file or a shipped mission's name) over ``trials`` trials of ``runs``
    dispersed runs each (``disperse``: a dispersion file); write study.db, gains.toml, tune.json and tune.png in
    ``out``, and return the same as a :class:`TuneResult`. ``held_out_runs`` (default ``runs``) runs on fresh
    seeds judge the best gains and the mission's own. ``progress(done, total, flying)`` is called before each
    trial flies (``flying``: its number) and after it (``flying`` None); an exception it raises stops the tuning
    there, to be resumed by the same call. Runs on ``workers`` local processes (default: every core) or on the
    Dask cluster ``scheduler`` (as ``maresim sweep``)."""
    from ..missions import resolve_mission

    started = time.monotonic()
    optuna = _require_optuna()
    held_out_runs = runs if held_out_runs is None else held_out_runs
    _checked_counts(trials, runs, held_out_runs, seed)
    path = resolve_mission(mission)
    loaded = load_mission(path)
    problems: list[str] = []
    try:
        free_gains = parse_free(free, loaded.gains)
    except InputError as exc:
        problems.extend(exc.problems)
        free_gains = ()
    try:
        goal = parse_objective(objective, effort_weight, loaded)
    except InputError as exc:
        problems.extend(exc.problems)
        goal = None
    dispersion = Path(disperse) if disperse is not None else None
    if dispersion is not None:
        from .dispersion import check_against, load_dispersion

        try:
            check_against(load_dispersion(dispersion), loaded)
        except InputError as exc:
            problems.extend(f"--disperse {dispersion}: {problem}" for problem in exc.problems)
    if problems:
        raise InputError(problems, source="tune")
    sweep_plan(path, runs, 0, dispersion)  # the sweep's own checks of runs (and a grid's size), before any work
    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)  # the library never prints; the CLI reports the trials
    try:
        with using(out) as folder:
            folder.claim(FOLDER_KIND)
            _check_plan(folder, _plan(path, dispersion, free_gains, goal, runs, held_out_runs, seed))
            run = _Study(optuna, path, loaded, dispersion, free_gains, goal, runs, seed, folder, workers, scheduler)
            _search(run, trials, progress)
            return _conclude(run, trials, held_out_runs, started)
    finally:
        optuna.logging.set_verbosity(verbosity)


def _conclude(run: _Study, trials: int, held_out_runs: int, started: float) -> TuneResult:
    """Fly the best gains and the mission's own on the held-out seeds; write gains.toml, tune.json, tune.png."""
    from .tune_figure import tune_figure

    optuna = run.optuna
    study = run.study(0)
    complete = [trial for trial in study.trials if trial.state == optuna.trial.TrialState.COMPLETE]
    if not complete:
        raise MaresimError(f"no trial of the tuning in {run.folder.path} has a finite objective (every one failed, "
                           f"or gave gains the gains file refuses): widen or move the bounds of --free")
    best = study.best_trial
    tuned = load_mission(run.path, gains=overrides_of(run.free, best.params))
    held_seed, tuning_seed = stream_seed(run.seed, HELD_OUT_STREAM), stream_seed(run.seed, TUNING_STREAM)
    held = run.folder.subfolder(HELD_OUT_FOLDER)
    tables = {}
    for name, mission_path in (("tuned", None), ("shipped", run.path)):
        if mission_path is None:
            (held / name).mkdir(exist_ok=True)
            mission_path = _write_inputs(held / name / INPUT_FOLDER, tuned)
        tables[name] = _fly(mission_path, held / name / SWEEP_FOLDER, held_out_runs, held_seed, run.dispersion,
                            run.workers, run.scheduler)
    tuning_seeds: set[int] = set()
    trials_folder = run.folder.path / TRIALS_FOLDER
    for runs_file in sorted(trials_folder.glob(f"trial-*/{SWEEP_FOLDER}/{RUNS_FILE}")):
        import pyarrow.parquet as pq

        tuning_seeds |= _seeds_of(pq.read_table(runs_file, columns=["seed"]))
    held_seeds = _seeds_of(tables["tuned"]) | _seeds_of(tables["shipped"])
    shared = tuning_seeds & held_seeds
    if shared or held_seed == tuning_seed:
        raise MaresimError(f"the held-out runs share {len(shared)} mission seed(s) with the trials' runs; the "
                           f"held-out check would not be independent (choose another --seed)")
    held_out = evaluate(run.objective, tables["tuned"], tuned)
    shipped = evaluate(run.objective, tables["shipped"], run.loaded)
    tuning = {key: best.user_attrs.get(key) for key in ("value", "score", "effort", "failed_runs", "worst_decile")}
    gap = held_out["value"] - best.value
    counts = {state.name.lower(): sum(1 for trial in study.trials if trial.state == state)
              for state in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL,
                            optuna.trial.TrialState.PRUNED)}
    seeds = {"tuning_sweep_seed": tuning_seed, "held_out_sweep_seed": held_seed,
             "tuning_run_seeds": sorted(tuning_seeds), "held_out_run_seeds": sorted(_seeds_of(tables["tuned"]))}
    wall = time.monotonic() - started
    record = {
        "mission": run.loaded.mission.name, "objective": run.objective.text,
        "effort_weight": run.objective.effort_weight, "runs": run.runs, "held_out_runs": held_out_runs,
        "free": [dataclasses.asdict(gain) for gain in run.free],
        "best_trial": best.number, "best": dict(best.params),
        "shipped_values": {gain.name: float(getattr(getattr(run.loaded.gains, gain.section), gain.key))
                           for gain in run.free},
        "tuning": _json_number(tuning), "held_out": _json_number(held_out), "shipped": _json_number(shipped),
        "gap": {"held_out_minus_tuning": _json_number(gap),
                "relative": _json_number(gap / best.value) if best.value else None},
        "trials": {"asked": trials, **counts,
                   "history": [{"number": trial.number, "state": trial.state.name.lower(), "value": trial.value,
                                "params": dict(trial.params)} for trial in study.trials]},
        "seeds": seeds, "wall_time_s": wall,
    }
    folder = run.folder
    header = (f"# The gains of {run.loaded.mission.name!r} tuned by maresim tune ({run.objective.text}, trial "
              f"{best.number}): a complete gains file.\n")
    folder.write_bytes(GAINS_FILE, header.encode("utf-8") + record_input(tuned.gains).content)
    folder.write_text(RESULT_FILE, json.dumps(record, indent=2, allow_nan=False) + "\n")
    figure = tune_figure(record, tables, run.loaded, tuned)
    folder.write(FIGURE_FILE, lambda file: figure.savefig(file, format="png", dpi=100))
    return TuneResult(out_dir=folder.path, best=dict(best.params), gains=tuned.gains, objective=run.objective.text,
                      tuning=tuning, held_out=held_out, shipped=shipped, trials=record["trials"], seeds=seeds,
                      wall_time=wall, record=record)
