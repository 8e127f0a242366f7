"""The loaded mission as the compiled loop's inputs (the rows of the leg table, the settings vector, the
current, the thruster faults), packed by :class:`maresim.flight.simulation.Simulation`."""

from __future__ import annotations

import math

import numpy as np

from ..mission.loading import LoadedMission
from ..mission.schema import Leg, Positioning
from ..model.current import CurrentProfile
from ..model.vehicle import THRUSTER_NAMES
from ..model.waves import draw_components, waves_rng
from ..navigation.contract import TUNING
from ..navigation.registry import ESTIMATOR_CODES
from ..sensing.draws import SensorDraws, sensor_streams
from ..sensing.acoustic import AcousticPositioning
from ..sensing.registry import RANGE_SENSOR, USBL_SENSOR
from ..sensing.usbl import UsblPositioning, transceiver_row
from ..sensing.table import SensorRow, sensor_table
from ..sim import closed_loop as C
from ..sim import leg_table as L
from ..sim.plant_settings import PlantSettings
from ..sim.tables import logs_measured

#: How long the safe action may last after an abort before the run ends (s).
SAFE_ACTION_DURATION = 300.0


def leg_tables(legs: list[Leg]) -> tuple[np.ndarray, np.ndarray]:
    """The legs as the leg table (a row per leg, NaN where the leg sets nothing) and the leg data (the legs'
    variable parts, e.g. a path's points, where each row's DATA_ADDRESS and DATA_SIZE point)."""
    return L.leg_tables([(leg.vertical, leg.horizontal, leg.until) for leg in legs])


def loop_blocks_of(loaded: LoadedMission) -> tuple[str, ...]:
    """The optional blocks of the closed loop that ``loaded`` flies with the default plant settings
    (closed_loop.needed_blocks of its sensor table, as its Simulation finds them): what to compile for it."""
    mission = loaded.mission
    period = PlantSettings.for_control_period(loaded.gains.loop.control_period).control_period
    return C.needed_blocks(sensor_table(mission, mission.max_time, period)[0])


def loop_settings(loaded: LoadedMission, settings: PlantSettings, draws: SensorDraws) -> np.ndarray:
    """The settings vector of :func:`~maresim.sim.closed_loop.run_ticks`."""
    mission = loaded.mission
    positioning, estimator, safety = mission.positioning, mission.estimator, mission.safety
    velocity = mission.sensors.velocity
    return C.SETTINGS.pack(
        STEP=settings.step, STEPS=settings.steps_per_tick, MAX_TIME=mission.max_time,
        PITCH_LIMIT=settings.pitch_limit, THRUST_SCALE=loaded.thrust_scale,
        POSITIONING=float(positioning is not None), ESTIMATOR=ESTIMATOR_CODES[mission.estimator_kind],
        TUNING=TUNING.pack(
            FIX_SIGMA=max(positioning.sigma, 1e-6) if isinstance(positioning, Positioning) else 0.0,  # read with fixes
            GATE=estimator.gate, MAX_REJECTIONS=estimator.max_rejections,
            POSITION_NOISE=estimator.position_noise, CURRENT_NOISE=estimator.current_noise,
            INITIAL_SIGMA=estimator.initial_sigma, INITIAL_CURRENT_SIGMA=estimator.initial_current_sigma,
            VELOCITY_SIGMA=velocity.sigma, RANGE_GATE=estimator.range_gate,
            RANGE_GATE_FLOOR=estimator.range_gate_floor, RANGE_GATE_SLOPE=estimator.range_gate_slope),
        LATENCY_TICKS=draws.latency_ticks, MAX_SIGMA=safety.max_position_sigma,
        MAX_DEPTH=safety.max_depth if safety.max_depth is not None else loaded.vehicle.limits.rated_depth,
        ABORT_ON_FAULT=float(safety.on_fault == "abort"), SAFE_SURFACE=float(safety.action == "surface"),
        VELOCITY_GROUND=float(velocity.reference == "ground"),
        SAFE_DURATION=SAFE_ACTION_DURATION, INITIAL_ERROR_X=draws.initial_error[0],
        INITIAL_ERROR_Y=draws.initial_error[1],
        LOG_MEASURED=float(logs_measured(mission.sensors, mission.waves)), WAVES=float(mission.waves is not None),
        PINGS=draws.sensors[RANGE_SENSOR, SensorRow.COUNT], USBL_PINGS=draws.sensors[USBL_SENSOR, SensorRow.COUNT],
        **_acoustic_settings(positioning), **_usbl_settings(positioning),
    )


def _acoustic_settings(positioning) -> dict[str, float]:
    """What the ranging and USBL blocks read of an acoustic [positioning] (zeros without: they read nothing)."""
    if not isinstance(positioning, AcousticPositioning):
        return {"MAX_RANGE": 0.0, "ASSUMED_SOUND_SPEED": 0.0, "RANGE_SIGMA": 0.0}
    return {"MAX_RANGE": positioning.max_range, "ASSUMED_SOUND_SPEED": positioning.assumed_speed,
            "RANGE_SIGMA": max(positioning.range_sigma, 1e-6)}


def _usbl_settings(positioning) -> dict[str, float]:
    """What the USBL block reads of a USBL [positioning] besides (zeros without)."""
    usbl = isinstance(positioning, UsblPositioning)
    return {"TRANSCEIVER": transceiver_row(positioning),
            "TURNAROUND": positioning.turnaround if usbl else 0.0,
            "BEARING_SIGMA": math.radians(positioning.bearing_sigma_deg) if usbl else 0.0,
            "ELEVATION_SIGMA": math.radians(positioning.elevation_sigma_deg) if usbl else 0.0,
            "FIX_DELAY": positioning.delay if usbl else 0.0}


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


def wave_table(mission) -> np.ndarray:
    """The mission's [waves] as the wave table (maresim.model.waves.draw_components; no rows in calm water), drawn
    from the waves' own stream of its seed."""
    return draw_components(mission.waves, waves_rng(mission.seed))


def fault_table(mission) -> np.ndarray:
    """Thruster faults as rows (time, thruster index, efficiency), in time order."""
    rows = [(f.time, THRUSTER_NAMES.index(f.thruster), f.efficiency) for f in mission.faults if f.kind == "thruster"]
    return np.array(sorted(rows), dtype=float).reshape(-1, 3)
