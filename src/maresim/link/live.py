"""A flight shown live in Foxglove: ``maresim run MISSION --live [PORT]`` (docs/foxglove.md).

:func:`fly_live` flies a mission into its run folder as ``maresim run`` does (the flight layer's streamed run,
a chunk of mission time at a time) and serves, over the Foxglove WebSocket protocol (foxglove-sdk's server,
``pip install "maresim[mcap]"``), the messages of the MCAP export (maresim.report.mcap_export: the same
topics, schemas and builders) of each row the log keeps, when its mission time comes up on the wall clock
times ``rate``: row k at ``t0_wall + (t_k - t_0) / rate``. The flight runs ahead of the wall clock by at most
the flight layer's pending chunks, so that memory stays bounded. Stamps are mission time, as in the file.

The plan (``/mission/plan``) and the hull (``/vehicle/body``) are published again at each chunk, so that a
client that connects late still draws them; a leg is drawn at the depth of its ticks in the first chunk (the
surface, for a leg not flown yet). The LBL beacons and ranges are in the file only (``maresim run --mcap``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from ..errors import InputError
from ..flight.mission_result import MissionResult, kept_rows, planned_legs
from ..flight.mission_run import write_streamed_outputs, figure_pngs, fly_streamed
from ..mission.loading import LoadedMission, log_every
from ..output_folder import OutputFolder
from ..report.mcap_export import (ExportedRun, McapWriter, leg_entries, require_foxglove, run_of_result,
                                  tick_columns)
from ..sim.integrator import PlantSettings
from ..sim.log import TickLog

DEFAULT_PORT = 8765  # Foxglove's own default for a WebSocket connection
DEFAULT_HOST = "127.0.0.1"
MAX_PORT = 65535


@dataclass
class LiveRun:
    """What :func:`fly_live` did: the result and files of the run (as fly_to_folder's), the port it served on,
    the rows published (each a message on every per-tick topic) and the largest lateness of a row behind its
    wall-clock time (s)."""

    result: MissionResult
    written: list[Path]
    port: int
    rows: int
    late: float


def check_live(port, rate) -> None:
    """InputError naming each bad argument of ``--live PORT`` and ``--rate K``, the value and what is allowed."""
    problems = []
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= MAX_PORT:
        problems.append(f"--live {port!r}: not a port; allowed: an integer in [0, {MAX_PORT}] (0: one the OS "
                        f"chooses; default {DEFAULT_PORT})")
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not (math.isfinite(rate) and rate > 0):
        problems.append(f"--rate {rate!r}: allowed: a finite number > 0 (mission seconds per wall second)")
    if problems:
        raise InputError(problems)


class _Publisher:
    """The export's channels on a foxglove Context served by a WebSocket server, fed the log's chunks in order."""

    def __init__(self, loaded: LoadedMission, *, host: str, port: int, rate: float,
                 on_ready: Callable[[int], object] | None, clock: Callable[[], float],
                 sleep: Callable[[float], object]) -> None:
        self.loaded, self.host, self.port, self.rate = loaded, host, port, rate
        self.on_ready, self.clock, self.sleep = on_ready, clock, sleep
        self.writer: McapWriter | None = None
        self.server = None
        self.rows, self.late = 0, 0.0
        self.start: tuple[float, float] | None = None  # (wall time, mission time) of the first row

    def open(self, chunk: TickLog) -> None:
        """The channels (from the first chunk: which topics the run has), then the server on their context."""
        import foxglove

        flight = SimpleNamespace(log=chunk, legs=planned_legs(self.loaded), mission=self.loaded, status="running",
                                 ranges=None)
        self.writer = McapWriter(run_of_result(flight))
        self.server = foxglove.start_server(name=f"maresim {self.loaded.mission.name}", host=self.host,
                                            port=self.port, context=self.writer.context)
        self.port = self.server.port  # the one the OS chose, for port 0
        if self.on_ready is not None:
            self.on_ready(self.server.port)

    def publish(self, chunk: TickLog) -> None:
        """Every row of ``chunk`` when its mission time comes up on the wall clock (times the rate)."""
        if not len(chunk):
            return
        if self.writer is None:
            self.open(chunk)
            whole = self.writer.times
        else:
            whole = np.concatenate([self.writer.times, np.rint(np.asarray(chunk["t"], float) * 1e9).astype(np.int64)])
        writer, first = self.writer, len(whole) - len(chunk)
        writer.times = whole  # write_fixes finds a row's log time at its index in the whole log
        columns = tick_columns(chunk)
        t = np.asarray(columns["t"], float)
        if self.start is None:
            self.start = (self.clock(), float(t[0]))
        due = self.start[0] + (t - self.start[1]) / self.rate  # each row's wall-clock time
        writer.write_plan()
        writer.write_body()
        k = 0
        while k < len(t):
            now = self.clock()
            if due[k] > now:
                self.sleep(due[k] - now)
                now = self.clock()
            end = max(k + 1, int(np.searchsorted(due, now, side="right")))
            part = self.part(columns, k, end)
            writer.write_ticks(part, whole[first + k:first + end])
            writer.write_fixes(part, first + k)
            self.late = max(self.late, now - float(due[k]))
            self.rows += end - k
            k = end

    def part(self, columns: Mapping[str, np.ndarray], start: int, end: int) -> ExportedRun:
        run = self.writer.run
        return ExportedRun({name: values[start:end] for name, values in columns.items()}, run.legs, run.metadata, run.hull,
                    run.origin)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
        if self.server is not None:
            self.server.stop()


def fly_live(loaded: LoadedMission, out_dir: Path | OutputFolder, *, port: int = DEFAULT_PORT,
             host: str = DEFAULT_HOST, rate: float = 1.0, csv: bool = False, plots: bool = True,
             render: Callable[[MissionResult], Mapping[str, bytes]] = figure_pngs,
             settings: PlantSettings | None = None, on_ready: Callable[[int], object] | None = None,
             clock: Callable[[], float] = time.monotonic,
             sleep: Callable[[float], object] = time.sleep) -> LiveRun:
    """Fly ``loaded`` into ``out_dir`` (what fly_to_folder writes) while serving it to Foxglove on ``host:port``
    (port 0: one the OS chooses), paced to ``rate`` mission seconds per wall second (see the module).

    ``on_ready(port)`` is called once the server listens (after the first chunk is flown, before its first
    message is published); the pacing starts when it returns. The server stops when the run ends, whatever
    ended it. InputError for a bad port or rate, or without foxglove-sdk; a run stopped by the integrator
    raises SimulationError after writing what was flown, as fly_to_folder does."""
    check_live(port, rate)
    require_foxglove()
    publisher = _Publisher(loaded, host=host, port=port, rate=float(rate), on_ready=on_ready, clock=clock,
                           sleep=sleep)

    def take(log_writer, chunk: TickLog) -> None:
        log_writer.append(chunk, copy=False)  # the run's folder first: a failed publish leaves it whole
        publisher.publish(chunk)

    def fill_log(log_writer) -> MissionResult:
        return fly_streamed(loaded, log_sink=lambda chunk: take(log_writer, chunk), settings=settings)

    try:
        result, written = write_streamed_outputs(loaded, out_dir, fill_log, csv=csv, plots=plots, render=render)
    finally:
        publisher.close()
    return LiveRun(result, written, publisher.port, publisher.rows, publisher.late)


class LiveView:
    """A run flown by another loop (a serve's link: ``maresim serve --live``) shown live over the same server, topics
    and schemas as fly_live's. ``feed(simulation)`` publishes at once the rows logged since the last call (one
    every ``log.rate_hz`` of the mission, as the log keeps them; the serve's own clock paces them), and the plan
    again when the legs have changed (vehicle mode writes them mid-run). The server starts at the first rows;
    ``on_ready(port)`` then."""

    def __init__(self, loaded: LoadedMission, *, port: int = DEFAULT_PORT, host: str = DEFAULT_HOST,
                 on_ready: Callable[[int], object] | None = None) -> None:
        check_live(port, 1.0)
        require_foxglove()
        self.publisher = _Publisher(loaded, host=host, port=port, rate=math.inf, on_ready=on_ready,
                                    clock=time.monotonic, sleep=time.sleep)
        self.fed = 0  # rows of the simulation's log looked at
        self._published = -1  # the last of them published
        self._legs = None

    def feed(self, simulation, loaded: LoadedMission | None = None, last: bool = False) -> None:
        """Publish ``simulation``'s rows logged since the last call; ``loaded``: the mission whose legs are drawn
        (the simulation's by default); ``last``: the final feed (its last row published, as the log keeps it)."""
        loaded = loaded or simulation.loaded
        rows = simulation.rows
        final = simulation.done or last
        start = self.fed
        if final and rows and self._published < rows - 1:
            start = min(start, rows - 1)  # the last row, kept by the log whatever the rate
        if rows <= start:
            return
        every = log_every(loaded.mission.log.rate_hz, simulation.control_period)
        chunk = simulation.logged(start)
        kept = np.asarray(range(len(chunk)))[kept_rows(start, len(chunk), every, final)]
        kept = kept[start + kept > self._published]
        if not len(kept):
            self.fed = rows
            return
        chunk = TickLog(chunk.columns, chunk.data[kept], chunk.categories)
        self._published = start + int(kept[-1])
        self.fed = rows
        publisher = self.publisher
        publisher.loaded = loaded
        if loaded.mission.legs != self._legs and publisher.writer is not None:
            run = publisher.writer.run
            publisher.writer.run = ExportedRun(run.columns, leg_entries(planned_legs(loaded)), run.metadata,
                                               run.hull, run.origin, beacons=run.beacons, ranges=run.ranges)
        self._legs = loaded.mission.legs
        publisher.publish(chunk)

    @property
    def port(self) -> int:
        return self.publisher.port

    @property
    def rows(self) -> int:
        """Rows published."""
        return self.publisher.rows

    def close(self) -> None:
        self.publisher.close()


__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "LiveRun", "LiveView", "check_live", "fly_live"]
