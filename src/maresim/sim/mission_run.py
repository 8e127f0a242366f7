"""Flying a validated mission: leg table, compiled closed loop, and the result (log, legs, summary).

Python prepares the arrays (packed nominal and plant vehicles, controller vector, leg table, current)
and reads the result; the loop over ticks runs in :func:`maresim.sim.closed_loop.fly_mission`.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
from pathlib import Path

import numpy as np

from ..control.gains import load_gains, pack_controller
from ..mission.loading import LoadedMission
from ..mission.schema import (
    HorizontalCircle, HorizontalGoto, HorizontalHeading, HorizontalLine, HorizontalVelocity, Leg, VerticalDepth,
    VerticalHeave, VerticalPitch, VerticalVelocity,
)
from ..model.current import CurrentProfile
from ..model.packed import max_force, pack_vehicle
from ..model.plant import initial_state
from ..model.vehicle import THRUSTER_NAMES
from ..model.vehicle_file import gains_path_for, resolve_vehicle_path
from ..output_folder import OutputFolder, using
from ..report.legs import LegInfo
from ..sensing.draws import SensorDraws, draw_sensors, sensor_streams
from . import leg_table as L
from . import closed_loop as C
from .closed_loop import ABORTED, COMPLETED, LOG_COLUMNS, LOG_WIDTH, SUPERVISOR_NAMES, TIME_LIMIT, fly_mission
from .integrator import PlantSettings, stop_error
from .log import TickLog

STATUS_NAMES = {COMPLETED: "completed", TIME_LIMIT: "time_limit", ABORTED: "aborted"}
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


def _vertical_row(row: np.ndarray, vertical) -> None:
    if vertical is None:  # hold the depth at the start of the leg
        row[L.VERTICAL_MODE], row[L.DEPTH_CONTROLLER], row[L.PITCH] = L.V_DEPTH, 0.0, 0.0
    elif isinstance(vertical, VerticalVelocity):
        row[L.VERTICAL_MODE], row[L.W_REF], row[L.Q_REF] = L.V_VELOCITY, vertical.w, vertical.q
    elif isinstance(vertical, VerticalHeave):
        row[L.VERTICAL_MODE], row[L.W_REF], row[L.PITCH] = L.V_HEAVE, vertical.w, math.radians(vertical.pitch_deg)
    elif isinstance(vertical, VerticalDepth):
        row[L.VERTICAL_MODE], row[L.DEPTH], row[L.PITCH] = L.V_DEPTH, vertical.depth, math.radians(vertical.pitch_deg)
        row[L.DEPTH_CONTROLLER] = L.DEPTH_CONTROLLERS.index(vertical.controller)
    elif isinstance(vertical, VerticalPitch):
        row[L.VERTICAL_MODE], row[L.PITCH] = L.V_PITCH, math.radians(vertical.pitch_deg)
    else:
        raise TypeError(f"unknown vertical part {vertical!r}")


def _horizontal_row(row: np.ndarray, horizontal) -> None:
    if horizontal is None or isinstance(horizontal, HorizontalVelocity):
        row[L.HORIZONTAL_MODE] = L.H_VELOCITY
        row[L.SPEED], row[L.YAW_RATE] = (0.0, 0.0) if horizontal is None else (horizontal.u, horizontal.r)
    elif isinstance(horizontal, HorizontalHeading):
        row[L.HORIZONTAL_MODE], row[L.SPEED] = L.H_HEADING, horizontal.u
        row[L.HEADING] = math.radians(horizontal.heading_deg)
    elif isinstance(horizontal, HorizontalLine):
        row[L.HORIZONTAL_MODE], row[L.SPEED] = L.H_LINE, horizontal.u
        row[L.POINT_X], row[L.POINT_Y] = horizontal.start
        row[L.END_X], row[L.END_Y] = horizontal.end
    elif isinstance(horizontal, HorizontalCircle):
        row[L.HORIZONTAL_MODE], row[L.SPEED] = L.H_CIRCLE, horizontal.u
        row[L.POINT_X], row[L.POINT_Y] = horizontal.center
        row[L.RADIUS] = horizontal.radius
        row[L.DIRECTION] = L.CIRCLE_DIRECTIONS[horizontal.direction]
        row[L.CIRCLE_LAW] = L.CIRCLE_LAWS.index(horizontal.law)
    elif isinstance(horizontal, HorizontalGoto):
        row[L.HORIZONTAL_MODE], row[L.SPEED] = L.H_GOTO, horizontal.u
        row[L.POINT_X], row[L.POINT_Y] = horizontal.target
        row[L.TOLERANCE] = horizontal.tolerance
    else:
        raise TypeError(f"unknown horizontal part {horizontal!r}")


def leg_row(leg: Leg) -> np.ndarray:
    """One leg as a row of the leg table (NaN where the leg sets nothing)."""
    row = np.full(L.LEG_WIDTH, np.nan)
    _vertical_row(row, leg.vertical)
    _horizontal_row(row, leg.horizontal)
    until = leg.until
    row[L.UNTIL_TIME] = np.nan if until.time is None else until.time
    row[L.UNTIL_DEPTH] = np.nan if until.depth is None else until.depth
    row[L.UNTIL_ARRIVED] = 1.0 if until.arrived else np.nan
    row[L.UNTIL_LAPS] = np.nan if until.laps is None else until.laps
    return row


def _leg_info(index: int, leg: Leg, times: np.ndarray) -> LegInfo:
    horizontal = leg.horizontal
    geometry: dict = {}
    if isinstance(horizontal, HorizontalLine):
        geometry = {"start": tuple(horizontal.start), "end": tuple(horizontal.end)}
    elif isinstance(horizontal, HorizontalCircle):
        geometry = {"center": tuple(horizontal.center), "radius": horizontal.radius, "direction": horizontal.direction}
    elif isinstance(horizontal, HorizontalGoto):
        geometry = {"target": tuple(horizontal.target), "tolerance": horizontal.tolerance}
    until = {key: value for key, value in dataclasses.asdict(leg.until).items() if value is not None}
    return LegInfo(
        index=index,
        name=leg.name,
        vertical_mode="depth" if leg.vertical is None else leg.vertical.mode,
        horizontal_mode="velocity" if horizontal is None else horizontal.mode,
        geometry=geometry,
        until=until,
        start_time=float(times[0]),
        end_time=float(times[1]),
        end_condition_met=bool(times[2] == 1.0),
    )


def loop_settings(loaded: LoadedMission, settings: PlantSettings, draws: SensorDraws) -> np.ndarray:
    """The settings vector of :func:`~maresim.sim.closed_loop.fly_mission`."""
    mission = loaded.mission
    values = np.zeros(C.SETTINGS_SIZE)
    values[C.S_STEP], values[C.S_STEPS] = settings.step, settings.steps_per_tick
    values[C.S_MAX_TIME], values[C.S_PITCH_LIMIT] = mission.max_time, settings.pitch_limit
    values[C.S_THRUST_SCALE] = loaded.thrust_scale
    if mission.positioning is not None:
        values[C.S_POSITIONING], values[C.S_FIX_SIGMA] = 1.0, max(mission.positioning.sigma, 1e-6)
    estimator = mission.estimator
    values[C.S_GATE], values[C.S_POSITION_NOISE] = estimator.gate, estimator.position_noise
    values[C.S_CURRENT_NOISE], values[C.S_INITIAL_SIGMA] = estimator.current_noise, estimator.initial_sigma
    values[C.S_INITIAL_CURRENT_SIGMA], values[C.S_LATENCY_TICKS] = estimator.initial_current_sigma, draws.latency_ticks
    safety = mission.safety
    values[C.S_MAX_SIGMA] = safety.max_position_sigma
    values[C.S_MAX_DEPTH] = safety.max_depth if safety.max_depth is not None else loaded.vehicle.limits.rated_depth
    values[C.S_ABORT_ON_FAULT] = 1.0 if safety.on_fault == "abort" else 0.0
    values[C.S_SAFE_SURFACE] = 1.0 if safety.action == "surface" else 0.0
    velocity = mission.sensors.velocity
    values[C.S_VELOCITY_GROUND], values[C.S_VELOCITY_SIGMA] = float(velocity.reference == "ground"), velocity.sigma
    values[C.S_SAFE_DURATION] = SAFE_ACTION_DURATION
    values[C.S_INITIAL_ERROR_X], values[C.S_INITIAL_ERROR_Y] = draws.initial_error
    values[C.S_MAX_REJECTIONS] = estimator.max_rejections
    return values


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
    """Fly ``loaded``; a run stopped by the integrator raises SimulationError with the result as ``partial``."""
    mission = loaded.mission
    base = loaded.path.parent if loaded.path is not None else None
    gains = load_gains(gains_path_for(resolve_vehicle_path(mission.vehicle, relative_to=base)))
    control_period = gains.loop.control_period
    settings = settings or PlantSettings(step=min(0.01, control_period), control_period=control_period)
    nominal = pack_vehicle(loaded.vehicle)
    plant = pack_vehicle(loaded.plant_vehicle)
    controller = pack_controller(loaded.vehicle, gains)
    legs = np.array([leg_row(leg) for leg in mission.legs])
    current_velocity = tuple(mission.current.velocity) if mission.current is not None else (0.0, 0.0, 0.0)
    current = current_profile(mission, mission.max_time)
    start = mission.start
    state = initial_state(position=start.position, attitude=np.radians(start.attitude_deg), velocity=start.velocity)
    ticks = int(math.floor(mission.max_time / settings.control_period + 1e-9)) + 1
    draws = draw_sensors(mission, mission.max_time, settings.control_period)
    log = np.empty((ticks, LOG_WIDTH))  # the loop writes every column of every row it keeps
    leg_times = np.full((len(mission.legs), 3), np.nan)
    logger.info("flying %s: %d legs, %d ticks at most, control period %g s", mission.name, len(mission.legs), ticks,
                settings.control_period)
    rows, status, index, stop_time, verdict = fly_mission(
        state, legs, nominal, plant, controller, loop_settings(loaded, settings, draws), fault_table(mission),
        draws.fixes, draws.instruments, draws.velocity, current.times, current.velocities, log, leg_times,
    )
    tick_log = TickLog(columns=LOG_COLUMNS, data=log[:rows], categories=C.LOG_CATEGORIES)
    flown = [_leg_info(i, leg, leg_times[i]) for i, leg in enumerate(mission.legs) if not np.isnan(leg_times[i, 0])]
    if status not in STATUS_NAMES:
        for info_index, info in enumerate(flown):
            if math.isnan(info.end_time):
                flown[info_index] = dataclasses.replace(info, end_time=stop_time)
        partial = MissionResult(loaded, tick_log, flown, "failed", None, current_velocity, max_force(plant))
        error = stop_error(status, index, stop_time, state, settings, partial=partial)
        raise error
    message = None
    if status == ABORTED:
        abort_time = flown[-1].end_time
        message = (f"aborted by the supervisor at t = {abort_time:.2f} s: {SUPERVISOR_NAMES[verdict]}; the safe action "
                   f"({mission.safety.action}) ran until t = {stop_time:.2f} s")
    return MissionResult(loaded, tick_log, flown, STATUS_NAMES[status], message, current_velocity, max_force(plant))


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


def write_results(result: MissionResult, out_dir: Path, *, csv: bool = False) -> list[Path]:
    """Write log.parquet (and log.csv) and summary.json into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    written = [result.log.write_parquet(out_dir / "log.parquet")]
    if csv:
        written.append(result.log.write_csv(out_dir / "log.csv"))
    summary_path = out_dir / "summary.json"
    summary_path.write_text(json.dumps(summary_of(result), indent=2, allow_nan=False))
    written.append(summary_path)
    return written


def write_figures(result: MissionResult, out_dir: Path) -> list[Path]:
    """Write the mission's PNG figures into ``out_dir``."""
    from ..report.mission_figures import write_mission_figures

    title = f"{result.mission.mission.name}: {result.mission.vehicle.name}, {result.status}"
    return write_mission_figures(result.log, result.legs, current=result.current, max_force=result.max_force,
                                 title=title, out_dir=out_dir)


def write_outputs(result: MissionResult, out_dir: Path, *, csv: bool = False, plots: bool = True) -> list[Path]:
    """Write log, summary and (with ``plots``) the figures into ``out_dir``."""
    written = write_results(result, out_dir, csv=csv)
    return written + (write_figures(result, out_dir) if plots else [])


__all__ = ["MissionResult", "fly", "leg_row", "summary_of", "write_results", "write_figures", "write_outputs"]
