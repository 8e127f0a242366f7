"""Flying a validated mission: in one call (:func:`fly`), a chunk at a time (:func:`fly_streamed`), or into its
folder as it goes (:func:`fly_to_folder`), and the run's files (summary.json, the log, figures, provenance).

The loaded mission is packed into the compiled loop's arrays (:mod:`maresim.flight.loop_inputs`) by a
:class:`maresim.flight.simulation.Simulation`, which runs :func:`maresim.sim.closed_loop.run_ticks`; the
result is read off it (:mod:`maresim.flight.mission_result`).
"""

from __future__ import annotations

import collections
import dataclasses
import json
import logging
import os
from collections.abc import Callable, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ..errors import InputError, SimulationError
from ..mission.loading import LoadedMission, log_every
from ..output_folder import OutputFolder, refuse_replacing_inputs, same_file, using
from ..sim.integrator import PlantSettings
from ..sim.log import TickLog
from .log_parts import LogPartWriter, StoredLog
from .loop_inputs import current_profile, fault_table, leg_tables, loop_settings  # noqa: F401  (offered here too)
from .mission_result import (  # noqa: F401  (RUNNING_STATUS and flown_legs offered here too)
    CHUNK_SECONDS, RUNNING_STATUS, STATUS_NAMES, LegFigures, MissionResult, chunk_ticks, flown_legs, kept_rows,
    planned_legs, result_of,
)
from .provenance import PARQUET_KEY, PROVENANCE_FILES, flown_files, provenance
from .run_folder import (
    CSV_NAME, DISPERSED_KEY, FOLDER_KIND, LOG_NAME, LOG_RECORD_KEY, RANGES_NAME, SUMMARY_NAME, USBL_FIXES_NAME,
)
from .simulation import Simulation
from ..sensing.lbl import LblPositioning
from ..sim.tables import RANGE_STATUSES

logger = logging.getLogger(__name__)


def fly(loaded: LoadedMission, *, settings: PlantSettings | None = None) -> MissionResult:
    """Fly ``loaded`` to its end in one compiled call; a run stopped by the integrator raises
    SimulationError with the result as ``partial``. The same as stepping a Simulation to its end."""
    simulation = Simulation(loaded, settings=settings)
    logger.info("flying %s: %d legs, %d ticks at most, control period %g s", loaded.mission.name,
                len(loaded.mission.legs), simulation.ticks, simulation.control_period)
    return simulation.run().result()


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
    return summary_document(result.leg_figures.figures(result.legs, result.ranges), result.legs, extra)


def figure_inputs(result: MissionResult) -> dict:
    """The keyword arguments of ``report.mission_figures.mission_figure`` for this run (all picklable): the
    figures are drawn from the bounded FigureSummary, the same for a run held whole as for a streamed one."""
    from ..report.figure_log import summarize

    drawn = result.figure_log
    if isinstance(drawn, TickLog):
        drawn = summarize(drawn, chunk_ticks(result.mission.gains.loop.control_period), legs=result.legs)
    positioning = result.mission.mission.positioning
    ranged = isinstance(positioning, LblPositioning)
    return {"log": drawn, "legs": result.legs, "current": result.current, "max_force": result.max_force,
            "title": f"{result.mission.mission.name}: {result.mission.vehicle.name}, {result.status}",
            "requirements": dict(result.mission.mission.requirements),
            "beacons": [beacon.position for beacon in positioning.beacons] if ranged else None,
            "beacon_names": tuple(beacon.name for beacon in positioning.beacons) if ranged else (),
            "range_counts": _range_counts(result.ranges)}


def _range_counts(ranges) -> dict[str, int] | None:
    """{status: count} of a run's LBL ranges, in RANGE_STATUSES' order; None without them."""
    if ranges is None:
        return None
    counts = ranges["status"].value_counts()
    return {status: int(counts.get(status, 0)) for status in RANGE_STATUSES}


def figure_pngs(result: MissionResult) -> dict[str, bytes]:
    """Every mission figure of ``result`` as PNG bytes by file name, drawn in this process."""
    from ..report.mission_figures import figure_names, render_mission_figure

    inputs = figure_inputs(result)
    return {name: render_mission_figure(name, **inputs)
            for name in figure_names(inputs["log"], ranged=inputs["beacons"] is not None)}


#: Chunks flown and not yet taken by fly_streamed's consumer thread, at most (bounds the copies they hold).
PENDING_CHUNKS = 2


def fly_streamed(loaded: LoadedMission, *, log_sink: Callable[[TickLog], object] | None = None, figures: bool = True,
                 settings: PlantSettings | None = None, chunk_seconds: float = CHUNK_SECONDS) -> MissionResult:
    """Fly ``loaded`` to its end ``chunk_seconds`` of mission at a time, in memory that does not grow with
    the mission: every tick of each chunk feeds the legs' figures and the bounded figure log, and the rows
    the log keeps (``[log] rate_hz``) go to ``log_sink`` as they are flown. The result's ``log`` is the figure
    log's plan rows (real rows, thinned by distance; a streamed run's log is where ``log_sink`` put it);
    without ``figures`` (a sweep's run: the figure log takes 19 % of the CPU of the streamed tour) there is no
    figure log, and the result's ``log`` and ``figure_log`` are None. A run stopped by the integrator
    raises SimulationError with the result up to then as ``partial``, after every chunk flown went to
    ``log_sink``.

    Each chunk is copied out of the loop's buffer and taken (log_sink, figures) by one thread, in order,
    while the compiled loop (which releases the GIL) flies the next one; at most PENDING_CHUNKS wait. That
    thread makes the copy column-major (each column contiguous: the figures read columns, and the log's
    Arrow table wraps them without a copy), so what ``log_sink`` receives is its own: nothing changes it
    afterwards. An error of log_sink or of the figures is raised here, at the next chunk or at the end."""
    from ..report.figure_log import FigureLog
    from ..report.metrics import LegFiguresAccumulator

    simulation = Simulation(loaded, settings=settings,
                            log_rows=chunk_ticks(loaded.gains.loop.control_period, chunk_seconds))
    every = log_every(loaded.mission.log.rate_hz, simulation.control_period)
    accumulator = LegFiguresAccumulator(planned_legs(loaded), simulation.max_force, max_rows=simulation.ticks)
    figure_log = FigureLog(legs=planned_legs(loaded)) if figures else None
    logger.info("flying %s in chunks of %g s: %d legs, %d ticks at most", loaded.mission.name, chunk_seconds,
                len(loaded.mission.legs), simulation.ticks)

    def take(first: int, chunk: TickLog, final: bool) -> None:
        chunk = TickLog(chunk.columns, np.asfortranarray(chunk.data), chunk.categories)
        if log_sink is not None:
            log_sink(TickLog(chunk.columns, chunk.data[kept_rows(first, len(chunk), every, final)], chunk.categories))
        accumulator.add(chunk)
        if figure_log is not None:
            figure_log.add(chunk)

    pool = ThreadPoolExecutor(1, thread_name_prefix="maresim-chunks")
    pending: collections.deque[Future] = collections.deque()
    taking_failed = False

    def settle(future: Future) -> None:
        nonlocal taking_failed
        try:
            future.result()
        except BaseException:
            taking_failed = True
            raise

    try:
        for first, chunk in simulation.chunks():
            while len(pending) >= PENDING_CHUNKS:
                settle(pending.popleft())
            pending.append(pool.submit(take, first, TickLog(chunk.columns, np.array(chunk.data), chunk.categories),
                                       simulation.done))
        while pending:
            settle(pending.popleft())
    finally:
        # the loop stopped (an interrupt, an error) with chunks flown and not taken yet: they are still taken, so
        # that what was flown reaches log_sink; after an error of the taking itself the rest is dropped
        pool.shutdown(wait=True, cancel_futures=taking_failed)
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
    refuse_replacing_inputs(folder, names, {role: file.path for role, file in loaded.inputs.items()})


def clear_run(folder: OutputFolder) -> None:
    """Remove the run a folder holds before another one writes its first file: summary.json first (the
    folder no longer says complete), then the log (moved aside in one rename, then removed), then the rest;
    a process killed at any point leaves the files of that one run, or fewer, never two runs' files."""
    from ..report.mcap_export import MCAP_NAME
    from ..report.mission_figures import ALL_FIGURE_NAMES

    folder.remove((SUMMARY_NAME,))
    folder.discard(LOG_NAME)
    folder.remove((CSV_NAME, RANGES_NAME, USBL_FIXES_NAME, MCAP_NAME, *ALL_FIGURE_NAMES, *PROVENANCE_FILES))


def write_streamed_outputs(loaded: LoadedMission, out_dir: Path | OutputFolder, fill_log: Callable[..., MissionResult], *,
                   csv: bool, plots: bool, render: Callable[[MissionResult], Mapping[str, bytes]],
                   dispersed: Mapping[str, float] | None = None) -> tuple[MissionResult, list[Path]]:
    """The outputs of a run into ``out_dir``: ``fill_log(writer)`` writes the log through ``writer`` (a
    LogPartWriter) and returns the result; see write_outputs."""
    from ..report.mcap_export import MCAP_NAME
    from ..report.mission_figures import ALL_FIGURE_NAMES

    origin = provenance(loaded)
    files = flown_files(loaded)
    run = run_id(files, origin)
    with using(out_dir) as folder:
        folder.claim(FOLDER_KIND)
        taken = [name for name in (SUMMARY_NAME, *([CSV_NAME] if csv else ()), *(ALL_FIGURE_NAMES if plots else ()),
                                   *PROVENANCE_FILES, RANGES_NAME, USBL_FIXES_NAME) if folder.file(name).is_dir()]
        if taken:  # refused before anything is removed or flown: the run's end would fail on it, losing summary.json
            raise InputError([f"{', '.join(taken)}: a folder where this run writes a file; move it away or "
                              f"choose another output folder"], source=os.fspath(folder.path))
        _refuse_overwriting_inputs(folder, loaded, (SUMMARY_NAME, CSV_NAME, MCAP_NAME, *ALL_FIGURE_NAMES,
                                                     *PROVENANCE_FILES, RANGES_NAME, USBL_FIXES_NAME))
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
            if result.ranges is not None:
                written.append(folder.write_text(RANGES_NAME, result.ranges.to_csv(index=False)))
            if result.usbl_fixes is not None:
                written.append(folder.write_text(USBL_FIXES_NAME, result.usbl_fixes.to_csv(index=False)))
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
    def fill_log(writer: LogPartWriter) -> MissionResult:  # fly_streamed's chunks are the sink's own: not copied
        return fly_streamed(loaded, log_sink=lambda chunk: writer.append(chunk, copy=False), settings=settings)

    return write_streamed_outputs(loaded, out_dir, fill_log,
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

    return write_streamed_outputs(result.mission, out_dir, fill_log, csv=csv, plots=plots, render=render)[1]


__all__ = ["CHUNK_SECONDS", "CSV_NAME", "DISPERSED_KEY", "FOLDER_KIND", "LOG_NAME", "LOG_RECORD_KEY", "LegFigures", "MissionResult", "SUMMARY_NAME", "figure_inputs",
           "figure_pngs", "clear_run", "fly", "fly_streamed", "fly_to_folder", "leg_tables", "run_id", "summary_of",
           "write_outputs"]
