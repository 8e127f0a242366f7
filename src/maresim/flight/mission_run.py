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
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from ..mission.loading import LoadedMission, leg_modes
from ..guidance.registry import BY_NAME as HORIZONTAL_BY_NAME
from ..mission.schema import Leg
from ..model.current import CurrentProfile
from ..model.vehicle import THRUSTER_NAMES
from ..output_folder import OutputFolder, using
from ..sim.legs import LegInfo
from ..sensing.draws import SensorDraws, sensor_streams
from ..sim import closed_loop as C
from ..sim import leg_table as L
from ..sim.closed_loop import ABORTED, COMPLETED, SUPERVISOR_NAMES, TIME_LIMIT
from ..sim.integrator import PlantSettings, stop_error
from ..sim.log import TickLog

STATUS_NAMES = {COMPLETED: "completed", TIME_LIMIT: "time_limit", ABORTED: "aborted"}
#: The status of the result of a Simulation that has not ended.
RUNNING_STATUS = "running"
#: The files a run writes besides its figures; summary.json is written last.
LOG_NAME, CSV_NAME, SUMMARY_NAME = "log.parquet", "log.csv", "summary.json"
#: How long the safe action may last after an abort before the run ends (s).
SAFE_ACTION_DURATION = 300.0
logger = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True, slots=True)
class MissionResult:
    """What a run produced: the tick log, the legs as flown, how it ended, and the current."""

    mission: LoadedMission
    log: TickLog
    legs: list[LegInfo]
    status: str
    message: str | None
    current: tuple[float, float, float]
    max_force: np.ndarray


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


def result_of(simulation) -> MissionResult:
    """The result of a Simulation as flown so far (status "running" before its end)."""
    loaded = simulation.loaded
    mission = loaded.mission
    log, leg_times, status, index, stop_time, verdict = simulation._flown()
    current_velocity = tuple(mission.current.velocity) if mission.current is not None else (0.0, 0.0, 0.0)
    flown = [_leg_info(i, leg, leg_times[i]) for i, leg in enumerate(mission.legs) if not np.isnan(leg_times[i, 0])]
    ended = status in STATUS_NAMES
    if not ended:  # still running, or stopped by the integrator: the active leg ends where the run is
        flown = [info if not math.isnan(info.end_time) else dataclasses.replace(info, end_time=stop_time)
                 for info in flown]
    if status == C.RUN_GOING:
        return MissionResult(loaded, log, flown, RUNNING_STATUS, None, current_velocity, simulation.max_force)
    if not ended:
        partial = MissionResult(loaded, log, flown, "failed", None, current_velocity, simulation.max_force)
        raise stop_error(status, index, stop_time, simulation._state, simulation.plant_settings, partial=partial)
    message = None
    if status == ABORTED:
        abort_time = flown[-1].end_time
        message = (f"aborted by the supervisor at t = {abort_time:.2f} s: {SUPERVISOR_NAMES[verdict]}; the safe action "
                   f"({mission.safety.action}) ran until t = {stop_time:.2f} s")
    return MissionResult(loaded, log, flown, STATUS_NAMES[status], message, current_velocity, simulation.max_force)


def summary_of(result: MissionResult) -> dict:
    """summary.json's contents: the mission, how it ended, and each leg's figures."""
    from ..report.metrics import mission_summary

    extra = {
        "mission": result.mission.mission.name,
        "vehicle": result.mission.vehicle.name,
        "status": result.status,
        "message": result.message,
        "supervisor": result.log.labels("supervisor")[-1] if len(result.log) else "normal",
        "duration": float(result.log.t[-1]) if len(result.log) else 0.0,
        "current": list(result.current),
    }
    return mission_summary(result.log, result.legs, result.max_force, extra=extra)


def figure_inputs(result: MissionResult) -> dict:
    """The keyword arguments of ``report.mission_figures.mission_figure`` for this run (all picklable)."""
    return {"log": result.log, "legs": result.legs, "current": result.current, "max_force": result.max_force,
            "title": f"{result.mission.mission.name}: {result.mission.vehicle.name}, {result.status}"}


def figure_pngs(result: MissionResult) -> dict[str, bytes]:
    """Every mission figure of ``result`` as PNG bytes by file name, drawn in this process."""
    from ..report.mission_figures import FIGURE_NAMES, render_mission_figure

    inputs = figure_inputs(result)
    return {name: render_mission_figure(name, **inputs) for name in FIGURE_NAMES}


def write_outputs(result: MissionResult, out_dir: Path | OutputFolder, *, csv: bool = False, plots: bool = True,
                  render: Callable[[MissionResult], Mapping[str, bytes]] = figure_pngs) -> list[Path]:
    """Write the mission as flown and its inputs (maresim.flight.provenance), log.parquet (log.csv with
    ``csv``), the figures (with ``plots``) and summary.json into ``out_dir``.

    Every file a previous run wrote there is removed first (summary.json first), each file is written
    atomically, and summary.json comes last with ``complete`` (true: the run flew to its end and every
    file of its ``files`` list is whole), ``files`` and ``provenance`` (also in the Parquet file's
    metadata): a folder without summary.json holds a run that was killed or failed while writing.
    ``render`` draws the figures (the CLI draws them in parallel).
    """
    from ..report.mission_figures import FIGURE_NAMES
    from .provenance import PARQUET_KEY, PROVENANCE_FILES, flown_files, provenance

    origin = provenance(result.mission)
    metadata = {PARQUET_KEY: json.dumps(origin)}
    with using(out_dir) as folder:
        folder.remove((SUMMARY_NAME, LOG_NAME, CSV_NAME, *FIGURE_NAMES, *PROVENANCE_FILES))
        written = [folder.write_bytes(name, content) for name, content in flown_files(result.mission).items()]
        written.append(folder.write(LOG_NAME, lambda target: result.log.write_parquet(target, metadata=metadata)))
        if csv:
            written.append(folder.write(CSV_NAME, result.log.write_csv))
        if plots:
            pngs = render(result)
            written += [folder.write_bytes(name, pngs[name]) for name in FIGURE_NAMES]
        summary = {**summary_of(result), "complete": result.status != "failed", "files": [p.name for p in written],
                   "provenance": origin}
        written.append(folder.write_text(SUMMARY_NAME, json.dumps(summary, indent=2, allow_nan=False)))
    return written


__all__ = ["CSV_NAME", "LOG_NAME", "MissionResult", "SUMMARY_NAME", "figure_inputs", "figure_pngs", "fly", "leg_row",
           "summary_of", "write_outputs"]
