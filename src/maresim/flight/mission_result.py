"""What a run produced (:class:`MissionResult`), read off a :class:`maresim.flight.simulation.Simulation` as
flown so far (:func:`result_of`): the legs as flown, the log at its rate (``[log] rate_hz``), the legs'
figures (fed in the chunks a streamed run flies), how the run ended."""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ..guidance.registry import BY_NAME as HORIZONTAL_BY_NAME
from ..mission.loading import STREAM_CHUNK_SECONDS, LoadedMission, leg_modes, log_every
from ..mission.schema import Leg
from ..sim import closed_loop as C
from ..sim.closed_loop import ABORTED, COMPLETED, SUPERVISOR_NAMES, TIME_LIMIT
from ..sim.integrator import stop_error
from ..sim.legs import LegInfo
from ..sim.log import TickLog

if TYPE_CHECKING:
    from ..report.figure_log import FigureSummary

STATUS_NAMES = {COMPLETED: "completed", TIME_LIMIT: "time_limit", ABORTED: "aborted"}
#: The status of the result of a Simulation that has not ended.
RUNNING_STATUS = "running"
#: Seconds of mission a streamed run flies per chunk (its log buffer holds that many ticks; one log part each).
CHUNK_SECONDS = STREAM_CHUNK_SECONDS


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

    def figures(self, legs: list[LegInfo], ranges=None) -> list[dict]:
        """Each flown leg's figures (maresim.report.metrics), JSON-ready, with its LBL ``ranges`` counted (the
        run's ranges table, None without LBL). A log held whole is fed in the chunks a streamed run flies
        (CHUNK_SECONDS from t = 0), so that both give the same figures to the last bit."""
        if self._log is not None:
            for chunk in self._log.chunks(self._chunk_rows):
                self.accumulator.add(chunk)
            self._log = None
        return self.accumulator.figures(legs, ranges)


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
    ranges: Any = None  # the LBL ranges (maresim.flight.ranges.ranges_frame), None without LBL
    usbl_fixes: Any = None  # the USBL fixes (maresim.flight.usbl_fixes.usbl_fixes_frame), None without USBL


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

    ranges, usbl_fixes = simulation.ranges, simulation.usbl_fixes

    def result(status_name: str, message: str | None = None) -> MissionResult:
        return MissionResult(loaded, log, flown, status_name, message, current_velocity, simulation.max_force,
                             figure_log, leg_figures, duration, supervisor, ranges, usbl_fixes)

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
