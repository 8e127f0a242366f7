"""Flying a validated mission: leg table, compiled closed loop, and the result (log, legs, summary).

Python prepares the arrays (packed nominal and plant vehicles, controller vector, leg table, current)
and reads the result; the loop over ticks runs in :func:`maresim.sim.closed_loop.run_ticks`, driven by a
:class:`maresim.flight.simulation.Simulation`.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..mission.loading import STREAM_CHUNK_SECONDS, LoadedMission, leg_modes, log_every
from ..guidance.registry import BY_NAME as HORIZONTAL_BY_NAME
from ..mission.schema import Leg
from ..model.current import CurrentProfile
from ..model.vehicle import THRUSTER_NAMES
from ..output_folder import OutputFolder, same_file, using
from ..sim.legs import LegInfo
from ..sensing.draws import SensorDraws, sensor_streams
from ..sim import closed_loop as C
from ..sim import leg_table as L
from ..sim.closed_loop import ABORTED, COMPLETED, SUPERVISOR_NAMES, TIME_LIMIT
from ..errors import InputError, SimulationError
from ..sim.integrator import PlantSettings, stop_error
from ..sim.log import TickLog
from ..sim.tables import logs_measured

if TYPE_CHECKING:
    from ..report.figure_log import FigureSummary

STATUS_NAMES = {COMPLETED: "completed", TIME_LIMIT: "time_limit", ABORTED: "aborted"}
#: The status of the result of a Simulation that has not ended.
RUNNING_STATUS = "running"
#: The files a run writes besides its figures; summary.json is written last.
LOG_NAME, CSV_NAME, SUMMARY_NAME = "log.parquet", "log.csv", "summary.json"
#: summary.json's record of the log (its run's id, rows and parts: maresim.flight.log_parts), and of the
#: values a sweep's dispersion drew for the run (maresim run --sweep-run).
LOG_RECORD_KEY, DISPERSED_KEY = "log", "dispersed"
#: The kind of folder a run writes (OutputFolder.claim): a sweep's folder is refused.
FOLDER_KIND = "run"
#: Seconds of mission a streamed run flies per chunk (its log buffer holds that many ticks; one log part each).
CHUNK_SECONDS = STREAM_CHUNK_SECONDS
#: How long the safe action may last after an abort before the run ends (s).
SAFE_ACTION_DURATION = 300.0
logger = logging.getLogger(__name__)


class LegFigures:
    """The legs' summary figures of a run, computed on every tick (whatever the log's rate): from an
    accumulator fed chunk by chunk as the run flew, or from the log held whole, when first asked."""

    def __init__(self, accumulator=None, *, log: TickLog | None = None, legs: list[LegInfo] | None = None,
                 max_force: np.ndarray | None = None, chunk_rows: int = 1) -> None:
        from ..report.metrics import LegFiguresAccumulator

        if accumulator is None:
            accumulator = LegFiguresAccumulator(legs, max_force, max_rows=len(log))
            self._log, self._chunk_rows = log, chunk_rows
        else:
            self._log = None
        self.accumulator = accumulator

    def figures(self, legs: list[LegInfo]) -> list[dict]:
        """Each flown leg's figures (maresim.report.metrics), JSON-ready. A log held whole is fed in the chunks
        a streamed run flies (CHUNK_SECONDS from t = 0), so that both give the same figures to the last bit."""
        if self._log is not None:
            for chunk in self._log.chunks(self._chunk_rows):
                self.accumulator.add(chunk)
            self._log = None
        return self.accumulator.figures(legs)


@dataclasses.dataclass(frozen=True, slots=True)
class MissionResult:
    """What a run produced: the tick log (at the mission's ``[log] rate_hz``; a :class:`StoredLog` of a run
    streamed to a folder; None for a sweep's run flown without figures), the legs as flown, how it ended,
    and the current; ``figure_log`` is what the figures draw (the whole log, or a streamed run's bounded
    FigureSummary: maresim.report.figure_log) and ``leg_figures`` the legs' summary figures; ``duration``
    and ``supervisor`` are the time and the supervisor's verdict of the last tick (0.0 and "normal" before
    the first)."""

    mission: LoadedMission
    log: TickLog | None
    legs: list[LegInfo]
    status: str
    message: str | None
    current: tuple[float, float, float]
    max_force: np.ndarray
    figure_log: TickLog | FigureSummary | None
    leg_figures: LegFigures
    duration: float
    supervisor: str


def leg_row(leg: Leg) -> np.ndarray:
    """One leg as a row of the leg table (NaN where the leg sets nothing)."""
    return L.leg_row(leg.vertical, leg.horizontal, leg.until)


def _leg_info(index: int, leg: Leg, times: np.ndarray) -> LegInfo:
    vertical_mode, horizontal_mode = leg_modes(leg)  # a missing part is its mode's default
    horizontal = leg.horizontal
    mode = HORIZONTAL_BY_NAME[horizontal_mode]
    geometry = mode.geometry(horizontal) if horizontal is not None and mode.geometry is not None else {}
    until = {key: value for key, value in dataclasses.asdict(leg.until).items() if value is not None}
    return LegInfo(
        index=index,
        name=leg.name,
        vertical_mode=vertical_mode,
        horizontal_mode=horizontal_mode,
        geometry=geometry,
        until=until,
        start_time=float(times[0]),
        end_time=float(times[1]),
        end_condition_met=bool(times[2] == 1.0),
    )


def loop_settings(loaded: LoadedMission, settings: PlantSettings, draws: SensorDraws) -> np.ndarray:
    """The settings vector of :func:`~maresim.sim.closed_loop.run_ticks`."""
    mission = loaded.mission
    positioning, estimator, safety = mission.positioning, mission.estimator, mission.safety
    velocity = mission.sensors.velocity
    return C.SETTINGS.pack(
        S_STEP=settings.step, S_STEPS=settings.steps_per_tick, S_MAX_TIME=mission.max_time,
        S_PITCH_LIMIT=settings.pitch_limit, S_THRUST_SCALE=loaded.thrust_scale,
        S_POSITIONING=float(positioning is not None),
        S_FIX_SIGMA=0.0 if positioning is None else max(positioning.sigma, 1e-6),  # read only with positioning
        S_GATE=estimator.gate, S_POSITION_NOISE=estimator.position_noise, S_CURRENT_NOISE=estimator.current_noise,
        S_INITIAL_SIGMA=estimator.initial_sigma, S_INITIAL_CURRENT_SIGMA=estimator.initial_current_sigma,
        S_LATENCY_TICKS=draws.latency_ticks, S_MAX_SIGMA=safety.max_position_sigma,
        S_MAX_DEPTH=safety.max_depth if safety.max_depth is not None else loaded.vehicle.limits.rated_depth,
        S_ABORT_ON_FAULT=float(safety.on_fault == "abort"), S_SAFE_SURFACE=float(safety.action == "surface"),
        S_VELOCITY_GROUND=float(velocity.reference == "ground"), S_VELOCITY_SIGMA=velocity.sigma,
        S_SAFE_DURATION=SAFE_ACTION_DURATION, S_INITIAL_ERROR_X=draws.initial_error[0],
        S_INITIAL_ERROR_Y=draws.initial_error[1], S_MAX_REJECTIONS=estimator.max_rejections,
        S_LOG_MEASURED=float(logs_measured(mission.sensors)),
    )


def current_profile(mission, duration: float) -> CurrentProfile:
    """The mission's current: constant, or Gauss-Markov about its velocity (own seeded stream)."""
    if mission.current is None:
        return CurrentProfile.constant()
    variation = mission.current.variation
    if variation is None:
        return CurrentProfile.constant(mission.current.velocity)
    return CurrentProfile.gauss_markov(
        mean_velocity=mission.current.velocity, speed_sigma=variation.speed_sigma,
        direction_sigma_deg=variation.direction_sigma_deg, time_constant=variation.time_constant,
        duration=duration, rng=sensor_streams(mission.seed)["current"],
    )


def fault_table(mission) -> np.ndarray:
    """Thruster faults as rows (time, thruster index, efficiency), in time order."""
    rows = [(f.time, THRUSTER_NAMES.index(f.thruster), f.efficiency) for f in mission.faults if f.kind == "thruster"]
    return np.array(sorted(rows), dtype=float).reshape(-1, 3)


def fly(loaded: LoadedMission, *, settings: PlantSettings | None = None) -> MissionResult:
    """Fly ``loaded`` to its end in one compiled call; a run stopped by the integrator raises
    SimulationError with the result as ``partial``. The same as stepping a Simulation to its end."""
    from .simulation import Simulation

    simulation = Simulation(loaded, settings=settings)
    logger.info("flying %s: %d legs, %d ticks at most, control period %g s", loaded.mission.name,
                len(loaded.mission.legs), simulation.ticks, simulation.control_period)
    return simulation.run().result()


def chunk_ticks(control_period: float, chunk_seconds: float = CHUNK_SECONDS) -> int:
    """Control ticks in a chunk of a streamed run."""
    return max(1, round(chunk_seconds / control_period))


def kept_rows(first_tick: int, rows: int, every: int, final: bool) -> slice | np.ndarray:
    """The rows of a log buffer starting at tick ``first_tick`` that the log keeps at one row every
    ``every`` ticks (ticks that are multiples of ``every``), and the last row when it is the run's
    ``final`` one."""
    if every == 1:
        return slice(0, rows)
    kept = np.arange((-first_tick) % every, rows, every)
    if final and rows and (kept.size == 0 or kept[-1] != rows - 1):
        kept = np.append(kept, rows - 1)
    return kept


def flown_legs(loaded: LoadedMission, leg_times: np.ndarray) -> list[LegInfo]:
    """The legs started so far, with their times (``leg_times``: start, end, end condition met)."""
    legs = loaded.mission.legs
    return [_leg_info(i, leg, leg_times[i]) for i, leg in enumerate(legs) if not np.isnan(leg_times[i, 0])]


def planned_legs(loaded: LoadedMission) -> list[LegInfo]:
    """Every leg of the mission with its modes and geometry, its times not known yet (NaN)."""
    return [_leg_info(i, leg, np.array([np.nan, np.nan, 0.0])) for i, leg in enumerate(loaded.mission.legs)]


def result_of(simulation, *, log: TickLog | None = None, figure_log: TickLog | None = None,
              leg_figures: LegFigures | None = None) -> MissionResult:
    """The result of a Simulation as flown so far (status "running" before its end). A Simulation that
    holds its whole log gives it (at the log's rate) and the figures; a streamed run passes its own."""
    loaded = simulation.loaded
    mission = loaded.mission
    leg_times, status, index, stop_time, verdict = simulation._flown()
    current_velocity = tuple(mission.current.velocity) if mission.current is not None else (0.0, 0.0, 0.0)
    flown = flown_legs(loaded, leg_times)
    ended = status in STATUS_NAMES
    if not ended:  # still running, or stopped by the integrator: the active leg ends where the run is
        flown = [info if not math.isnan(info.end_time) else dataclasses.replace(info, end_time=stop_time)
                 for info in flown]
    if leg_figures is None:  # the Simulation holds its whole log
        whole = simulation._whole_log()
        every = log_every(mission.log.rate_hz, simulation.control_period)
        log = TickLog(whole.columns, whole.data[kept_rows(0, len(whole), every, True)], whole.categories)
        figure_log = whole  # every tick, summarised as a streamed run's when drawn (figure_inputs)
        leg_figures = LegFigures(log=whole, legs=planned_legs(loaded), max_force=simulation.max_force,
                                 chunk_rows=chunk_ticks(simulation.control_period))
    rows = simulation.rows
    duration = (rows - 1) * simulation.control_period if rows else 0.0
    supervisor = SUPERVISOR_NAMES[verdict] if rows else SUPERVISOR_NAMES[0]

    def result(status_name: str, message: str | None = None) -> MissionResult:
        return MissionResult(loaded, log, flown, status_name, message, current_velocity, simulation.max_force,
                             figure_log, leg_figures, duration, supervisor)

    if status == C.RUN_GOING:
        return result(RUNNING_STATUS)
    if not ended:
        raise stop_error(status, index, stop_time, simulation._state, simulation.plant_settings,
                         partial=result("failed"))
    message = None
    if status == ABORTED:
        abort_time = flown[-1].end_time
        message = (f"aborted by the supervisor at t = {abort_time:.2f} s: {SUPERVISOR_NAMES[verdict]}; the safe action "
                   f"({mission.safety.action}) ran until t = {stop_time:.2f} s")
    return result(STATUS_NAMES[status], message)


def summary_of(result: MissionResult) -> dict:
    """summary.json's contents: the mission, how it ended, and each leg's figures."""
    from ..report.metrics import summary_document

    extra = {
        "mission": result.mission.mission.name,
        "vehicle": result.mission.vehicle.name,
        "status": result.status,
        "message": result.message,
        "supervisor": result.supervisor,
        "duration": result.duration,
        "current": list(result.current),
        "origin": dataclasses.asdict(result.mission.mission.origin) if result.mission.mission.origin else None,
        "hull": {"length": result.mission.vehicle.vehicle.length,  # the body drawn in log.mcap
                 "diameter": result.mission.vehicle.vehicle.diameter},
    }
    return summary_document(result.leg_figures.figures(result.legs), result.legs, extra)


def figure_inputs(result: MissionResult) -> dict:
    """The keyword arguments of ``report.mission_figures.mission_figure`` for this run (all picklable): the
    figures are drawn from the bounded FigureSummary, the same for a run held whole as for a streamed one."""
    from ..report.figure_log import summarize

    drawn = result.figure_log
    if isinstance(drawn, TickLog):
        drawn = summarize(drawn, chunk_ticks(result.mission.gains.loop.control_period), legs=result.legs)
    return {"log": drawn, "legs": result.legs, "current": result.current, "max_force": result.max_force,
            "title": f"{result.mission.mission.name}: {result.mission.vehicle.name}, {result.status}",
            "requirements": dict(result.mission.mission.requirements)}


def figure_pngs(result: MissionResult) -> dict[str, bytes]:
    """Every mission figure of ``result`` as PNG bytes by file name, drawn in this process."""
    from ..report.mission_figures import figure_names, render_mission_figure

    inputs = figure_inputs(result)
    return {name: render_mission_figure(name, **inputs) for name in figure_names(inputs["log"])}


def fly_streamed(loaded: LoadedMission, *, log_sink: Callable[[TickLog], object] | None = None, figures: bool = True,
                 settings: PlantSettings | None = None, chunk_seconds: float = CHUNK_SECONDS) -> MissionResult:
    """Fly ``loaded`` to its end ``chunk_seconds`` of mission at a time, in memory that does not grow with
    the mission: every tick of each chunk feeds the legs' figures and the bounded figure log, and the rows
    the log keeps (``[log] rate_hz``) go to ``log_sink`` as they are flown. The result's ``log`` is the figure
    log's plan rows (real rows, thinned by distance; a streamed run's log is where ``log_sink`` put it);
    without ``figures`` (a sweep's run: 30 % of the time of the tour goes to the figure log) there is no
    figure log, and the result's ``log`` and ``figure_log`` are None. A run stopped by the integrator
    raises SimulationError with the result up to then as ``partial``, after every chunk flown went to
    ``log_sink``."""
    from ..report.figure_log import FigureLog
    from ..report.metrics import LegFiguresAccumulator
    from .simulation import Simulation

    simulation = Simulation(loaded, settings=settings,
                            log_rows=chunk_ticks(loaded.gains.loop.control_period, chunk_seconds))
    every = log_every(loaded.mission.log.rate_hz, simulation.control_period)
    accumulator = LegFiguresAccumulator(planned_legs(loaded), simulation.max_force, max_rows=simulation.ticks)
    figure_log = FigureLog(legs=planned_legs(loaded)) if figures else None
    logger.info("flying %s in chunks of %g s: %d legs, %d ticks at most", loaded.mission.name, chunk_seconds,
                len(loaded.mission.legs), simulation.ticks)
    for first, chunk in simulation.chunks():
        if log_sink is not None:  # first: its writer thread works while the rest of the chunk is read
            rows = kept_rows(first, len(chunk), every, simulation.done)
            log_sink(TickLog(chunk.columns, chunk.data[rows], chunk.categories))
        accumulator.add(chunk)
        if figure_log is not None:
            figure_log.add(chunk)
    drawn = figure_log.summary() if figure_log is not None else None
    return result_of(simulation, log=drawn.plan if drawn is not None else None, figure_log=drawn,
                     leg_figures=LegFigures(accumulator))


def run_id(files: Mapping[str, bytes], origin: Mapping) -> str:
    """A run's id: the first 32 hex digits of the SHA-256 of what makes its flight, the mission as flown and
    the input files beside it (``files``: flown_files) and the versions of maresim, Python, numpy and numba
    (``origin``: provenance). Two runs share it only when they fly the same, bit for bit; it is in every
    part of the log and in summary.json, so that a folder's files are known to be of one run."""
    import hashlib

    made_of = {"files": {name: hashlib.sha256(content).hexdigest() for name, content in sorted(files.items())},
               "versions": {key: origin[key] for key in ("maresim", "python", "numpy", "numba")}}
    return hashlib.sha256(json.dumps(made_of, sort_keys=True).encode()).hexdigest()[:32]


def _refuse_overwriting_inputs(folder: OutputFolder, loaded: LoadedMission, names: tuple[str, ...]) -> None:
    """InputError when a file the run would replace in ``folder`` is one of the mission's inputs (by identity:
    ``maresim run DIR/mission.toml --out DIR``, or through a symlink or a hard link)."""
    for role, file in loaded.inputs.items():
        for name in names:
            if file.path is not None and same_file(file.path, folder.file(name)):
                raise InputError([f"its {name} is the {role} file this run reads ({file.path}): a run never "
                                  f"replaces its own input; choose another output folder, or fly a copy of "
                                  f"the file"], source=f"output folder {folder.path}")


def clear_run(folder: OutputFolder) -> None:
    """Remove the run a folder holds before another one writes its first file: summary.json first (the
    folder no longer says complete), then the log (moved aside in one rename, then removed), then the rest;
    a process killed at any point leaves the files of that one run, or fewer, never two runs' files."""
    from ..report.mcap_export import MCAP_NAME
    from ..report.mission_figures import FIGURE_NAMES
    from .provenance import PROVENANCE_FILES

    folder.remove((SUMMARY_NAME,))
    folder.discard(LOG_NAME)
    folder.remove((CSV_NAME, MCAP_NAME, *FIGURE_NAMES, *PROVENANCE_FILES))


def _write_outputs(loaded: LoadedMission, out_dir: Path | OutputFolder, fill_log: Callable[..., MissionResult], *,
                   csv: bool, plots: bool, render: Callable[[MissionResult], Mapping[str, bytes]],
                   dispersed: Mapping[str, float] | None = None) -> tuple[MissionResult, list[Path]]:
    """The outputs of a run into ``out_dir``: ``fill_log(writer)`` writes the log through ``writer`` (a
    LogPartWriter) and returns the result; see write_outputs."""
    from ..report.mcap_export import MCAP_NAME
    from ..report.mission_figures import FIGURE_NAMES
    from .log_parts import LogPartWriter, StoredLog
    from .provenance import PARQUET_KEY, PROVENANCE_FILES, flown_files, provenance

    origin = provenance(loaded)
    files = flown_files(loaded)
    run = run_id(files, origin)
    with using(out_dir) as folder:
        folder.claim(FOLDER_KIND)
        taken = [name for name in (SUMMARY_NAME, *([CSV_NAME] if csv else ()), *(FIGURE_NAMES if plots else ()),
                                   *PROVENANCE_FILES) if folder.file(name).is_dir()]
        if taken:  # refused before anything is removed or flown: the run's end would fail on it, losing summary.json
            raise InputError([f"{', '.join(taken)}: a folder where this run writes a file; move it away or "
                              f"choose another output folder"], source=os.fspath(folder.path))
        _refuse_overwriting_inputs(folder, loaded, (SUMMARY_NAME, CSV_NAME, MCAP_NAME, *FIGURE_NAMES,
                                                     *PROVENANCE_FILES))
        clear_run(folder)
        written = [folder.write_bytes(name, content) for name, content in files.items()]
        log_folder = folder.subfolder(LOG_NAME)
        writer = LogPartWriter(log_folder, {PARQUET_KEY: json.dumps(origin)}, run=run,
                               csv=folder.file(CSV_NAME) if csv else None)

        def stored(result: MissionResult) -> MissionResult:  # its log read from the folder, bound to this run
            return dataclasses.replace(result, log=StoredLog(log_folder, run=run, record=writer.record()))

        def write_summary(result: MissionResult) -> None:
            written.append(log_folder)
            if csv:
                written.append(folder.file(CSV_NAME))
            if plots and result.status != "failed":
                pngs = render(result)
                written.extend(folder.write_bytes(name, png) for name, png in pngs.items())
            summary = {**summary_of(result), "complete": result.status in STATUS_NAMES.values(),
                       "files": [p.name for p in written], "provenance": origin, LOG_RECORD_KEY: writer.record()}
            if dispersed is not None:
                summary[DISPERSED_KEY] = dict(dispersed)
            written.append(folder.write_text(SUMMARY_NAME, json.dumps(summary, indent=2, allow_nan=False)))

        try:
            try:
                result = fill_log(writer)
            finally:
                writer.close()  # every chunk flown is written, whatever stopped the run
        except SimulationError as exc:
            if isinstance(exc.partial, MissionResult):
                exc.partial = stored(exc.partial)
                write_summary(exc.partial)
            raise
        result = stored(result)
        write_summary(result)
    return result, written


def fly_to_folder(loaded: LoadedMission, out_dir: Path | OutputFolder, *, csv: bool = False, plots: bool = True,
                  render: Callable[[MissionResult], Mapping[str, bytes]] = figure_pngs,
                  settings: PlantSettings | None = None,
                  dispersed: Mapping[str, float] | None = None) -> tuple[MissionResult, list[Path]]:
    """Fly ``loaded`` into ``out_dir`` as it goes (fly_streamed), in memory that does not grow with the
    mission: what write_outputs writes, the log part by part as it is flown. Returns the result (its
    ``log`` a StoredLog of the folder, read when asked) and the files written. A run stopped by the
    integrator raises SimulationError after writing what was flown (summary.json with ``complete`` false);
    a run killed leaves every part written before (and no summary.json). ``dispersed`` (the values a
    sweep's dispersion drew for this run) is recorded in summary.json."""
    return _write_outputs(loaded, out_dir, lambda writer: fly_streamed(loaded, log_sink=writer.append,
                                                                       settings=settings),
                          csv=csv, plots=plots, render=render, dispersed=dispersed)


def write_outputs(result: MissionResult, out_dir: Path | OutputFolder, *, csv: bool = False, plots: bool = True,
                  render: Callable[[MissionResult], Mapping[str, bytes]] = figure_pngs) -> list[Path]:
    """Write the mission as flown and its inputs (maresim.flight.provenance), the log (``log.parquet``, a
    folder of parts: maresim.flight.log_parts; log.csv with ``csv``), the figures (with ``plots``; never
    for a failed run) and summary.json into ``out_dir``.

    The folder is claimed as a run's (a sweep's folder is refused), a file the run would replace that is
    one of its inputs is refused, and every file a previous run wrote there is removed before the first
    new one is written (clear_run). Each file is written atomically, and summary.json comes last with
    ``complete`` (true: the run flew to its end, completed, time_limit or aborted, and every file of its
    ``files`` list is whole; false for a failed run and for the result of a Simulation still running),
    ``files``, ``provenance`` (also in the Parquet parts' metadata) and ``log``, the record of the log (the
    run's id, its rows, each part's name, rows, bytes and SHA-256), which every read checks: a folder
    without summary.json holds a run that was killed or failed while writing. ``render`` draws the
    figures (the CLI draws them in parallel).
    """
    from .log_parts import StoredLog

    log = result.log
    if isinstance(log, StoredLog):  # a streamed run's: copied part by part, never onto itself
        target = out_dir.path if isinstance(out_dir, OutputFolder) else Path(out_dir)
        if same_file(target, log.path.parent) or same_file(target / LOG_NAME, log.path):  # by identity, not name
            raise InputError([f"{target}: this run's log is already written there (a run streamed into it); "
                              f"save it into another folder"], source="write_outputs")

    def fill_log(writer) -> MissionResult:
        if isinstance(log, StoredLog):  # its own parts
            chunks = log.chunks()
        else:  # a part per chunk of ticks, as fly_to_folder writes
            period = result.mission.gains.loop.control_period
            chunks = log.chunks(max(1, chunk_ticks(period) // log_every(result.mission.mission.log.rate_hz, period)))
        for chunk in chunks:
            writer.append(chunk)
        return result

    return _write_outputs(result.mission, out_dir, fill_log, csv=csv, plots=plots, render=render)[1]


__all__ = ["CHUNK_SECONDS", "CSV_NAME", "DISPERSED_KEY", "FOLDER_KIND", "LOG_NAME", "LOG_RECORD_KEY", "LegFigures", "MissionResult", "SUMMARY_NAME", "figure_inputs",
           "figure_pngs", "clear_run", "fly", "fly_streamed", "fly_to_folder", "leg_row", "run_id", "summary_of",
           "write_outputs"]
