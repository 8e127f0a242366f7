"""Synthetic sea trials (issue 21, tests): the designed manoeuvres (maresim.trials.design) flown closed loop, as at
sea, against a plant whose coefficients differ from the nominal MARES, logged as a real vehicle logs them.

API (what the tests of compare and identify use):

- ``synthetic_trials(designs=None, *, plant_scale=None, seed=0, duration_scale=1.0, noise=True, vehicle="mares")
  -> list[Trial]``: one :class:`maresim.trials.Trial` per design, named after it (``surge_steps``, ...).
- ``synthetic_flights(...)`` (the same arguments) ``-> list[SyntheticFlight]``: each with its ``trial``, the
  ``truth`` (the true state and thrusts at every 50 Hz tick), the true ``start`` state, the true ``plant``
  (a Vehicle), its ``thrust_scale``, the ``design`` and the ``mission`` flown.
- ``true_plant(plant_scale=None, vehicle="mares") -> Vehicle``: the plant the trials fly (TRUE_SCALE by default):
  read the true value of any coefficient from it (``true_plant().damping.linear.X_u``, or
  ``coefficient(true_plant(), "X_u")``; ``with_coefficient(vehicle, name, value)`` sets one).
- ``replay(flight) -> TickLog``: the flight's commands flown open loop through its true plant from its true start
  (maresim.sim.openloop.run_thrust_schedule); reproduces ``flight.truth`` exactly (the tests check 1e-9).
- ``windowed_replay(flight, plant=None, window=5.0)``: the same in windows, each from the true state (multiple
  shooting); ``cramer_rao(flight, names)``: the Cramer-Rao bound of coefficients from the trial (relative std,
  correlation), a lower bound for identify's intervals.

``designs``: None (all of ``design_trials(vehicle)``), or names of them, or TrialDesign records (then
``duration_scale`` must be 1: their times are theirs), such as ``steady_surge()``, a trial at one speed that
cannot separate X_u from X_uu (for the test that identify flags the pair).

``plant_scale``: {key: factor}, a key a ``[plant] scale`` group (``linear_damping``, ``added_mass``, ...,
``thrust``) or a coefficient's vehicle-file name (COEFFICIENTS: ``X_u``, ``Z_wdot``, ``Y_uv``, ``net_buoyancy``,
``mass``, ``center_of_gravity`` for z_g), whose factor replaces its group's for it. None means TRUE_SCALE (made
for MARES: REMUS 100's vertical pair cannot hold 1.4 times its buoyancy), ``{}`` the nominal vehicle.
``duration_scale`` scales every step's time (shorter trials for cheap tests). ``noise=False``: exact sensors,
the same rates.

Channels, rates and noise (Gaussian, zero mean; SENSORS):

=====================  =======  ==========  ==================================================================
channels               rate     sigma       source
=====================  =======  ==========  ==================================================================
phi, theta, psi        50 Hz    0.2 deg     the mission's ``[sensors.attitude]``: the controllers fly on them
p, q, r                50 Hz    0.2 deg/s   ``[sensors.rates]``, the same
z                      10 Hz    0.02 m      ``[sensors.depth]`` (the controllers read it every tick; the trial
                                            keeps every fifth reading)
u, v, w                5 Hz     0.01 m/s    a DVL's water track, drawn here from the true velocity
x, y                   0.5 Hz   1.5 m       acoustic fixes (the paper's), drawn here from the true position
f_*_cmd                50 Hz    exact       the commands the plant flew: the controllers' through the
                                            thrust allocation (``allocated``), as a vehicle logs them
=====================  =======  ==========  ==================================================================

Every noise comes from ``seed``: the mission's seed (its [sensors] streams) and the DVL's and the fixes'
generator are derived from (seed, the design's name). The missions fly with ``[gains] loop.control_period =
0.02`` (the vehicle's loop at 50 Hz; the plant still steps at 0.01 s, two RK4 steps per tick), so every logged
command is the one held over its tick: replayed open loop it reproduces the flown state exactly. The still
water of the missions is the truth (no current).

Flights are cached for the test session per (design, plant, seed, noise): the trials come back as fresh
copies.
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import pandas as pd

import maresim
from maresim.control.allocation import allocate_pair
from maresim.model.perturbation import SCALE_GROUPS, scaled_vehicle
from maresim.model.plant import initial_state
from maresim.model.vehicle import AddedMass, BodyLift, LinearDamping, QuadraticDamping, Vehicle
from maresim.model.vehicle_file import load_vehicle, vehicle_from_dict
from maresim.sim.log import TickLog
from maresim.sim.log_units import LOG_UNITS
from maresim.sim.openloop import run_thrust_schedule
from maresim.sim.plant_settings import PlantSettings
from maresim.trials import Trial, TrialSource
from maresim.trials.design import TrialDesign, design_trials

#: The plant the trials fly against by default: each group 20-50 % off the nominal MARES.
TRUE_SCALE = {"linear_damping": 1.3, "quadratic_damping": 0.7, "added_mass": 1.2, "buoyancy": 1.4, "lift": 0.75}
#: The control period the trials fly at (s): 50 Hz, the rate the thrust commands are logged at.
CONTROL_PERIOD = 0.02
#: {channels: (rate Hz, sigma in SI units)} of the sensors the trials have.
SENSORS = {
    ("phi", "theta", "psi"): (50.0, math.radians(0.2)),
    ("p", "q", "r"): (50.0, math.radians(0.2)),
    ("z",): (10.0, 0.02),
    ("u", "v", "w"): (5.0, 0.01),
    ("x", "y"): (0.5, 1.5),
}
#: The thrust commands' channels, logged at every tick (50 Hz), exact.
COMMANDS = ("f_port_cmd", "f_starboard_cmd", "f_fore_cmd", "f_aft_cmd")
#: The true state's columns (the log's, at every tick).
STATE = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
#: The channels whose noise the mission's [sensors] draws (the controllers fly on them); the others' is drawn here.
FROM_MISSION_SENSORS = ("z", "phi", "theta", "psi", "p", "q", "r")
#: Each channel's (rate Hz, sigma).
CHANNEL_SENSORS = {channel: spec for channels, spec in SENSORS.items() for channel in channels}

#: The vehicle file's tables of coefficients a plant_scale (and coefficient, with_coefficient) may name one by one:
#: (section, table), with ``center_of_gravity`` its height z_g and ``net_buoyancy``, ``mass`` the rigid body's.
_TABLES = (("added_mass", None), ("damping", "linear"), ("damping", "quadratic"), ("damping", "lift"))
COEFFICIENTS = (*AddedMass.__dataclass_fields__, *LinearDamping.__dataclass_fields__,
                *QuadraticDamping.__dataclass_fields__, *BodyLift.__dataclass_fields__, "net_buoyancy", "mass",
                "center_of_gravity")


def _slot(data: dict[str, Any], name: str) -> tuple[Any, Any]:
    """The container and key of coefficient ``name`` in a vehicle's dict (dataclasses.asdict)."""
    body = data["rigid_body"]
    if name == "center_of_gravity":
        body[name] = list(body[name])
        return body[name], 2
    if name in ("net_buoyancy", "mass"):
        return body, name
    for section, table in _TABLES:
        entries = data[section] if table is None else data[section][table]
        if name in entries:
            return entries, name
    raise KeyError(f"{name!r}: not a coefficient of a vehicle file; expected one of {COEFFICIENTS}")


def coefficient(vehicle: Vehicle, name: str) -> float:
    """The value of the vehicle file's coefficient ``name`` (X_u, Z_wdot, net_buoyancy, center_of_gravity: z_g)."""
    entries, key = _slot(dataclasses.asdict(vehicle), name)
    return float(entries[key])


def with_coefficient(vehicle: Vehicle, name: str, value: float) -> Vehicle:
    """``vehicle`` with its coefficient ``name`` set to ``value`` (validated as a vehicle file)."""
    data = dataclasses.asdict(vehicle)
    entries, key = _slot(data, name)
    entries[key] = value
    return vehicle_from_dict(data, source=f"{vehicle.name} with {name} = {value!r}")


@dataclasses.dataclass(frozen=True, eq=False)
class SyntheticFlight:
    """One designed trial flown: the ``trial`` (measured, at the sensors' rates), the ``truth`` (t, the leg's
    index, the true state, the commands (allocated) and the delivered thrusts at every tick), the true ``start``
    state (16, thrusts included), the true ``plant`` and its ``thrust_scale``, the ``design`` and the ``mission``
    dict flown."""

    trial: Trial
    truth: pd.DataFrame
    start: np.ndarray
    plant: Vehicle
    thrust_scale: float
    design: TrialDesign
    mission: dict[str, Any]


def true_plant(plant_scale: Mapping[str, float] | None = None, vehicle: str = "mares") -> Vehicle:
    """The vehicle the trials' water is: ``vehicle`` with ``plant_scale`` applied (module docstring)."""
    scale = dict(TRUE_SCALE if plant_scale is None else plant_scale)
    unknown = sorted(set(scale) - set(SCALE_GROUPS) - set(COEFFICIENTS))
    if unknown:
        raise KeyError(f"plant_scale: unknown keys {unknown}: groups {SCALE_GROUPS} or coefficients "
                       f"{COEFFICIENTS}")
    nominal = load_vehicle(vehicle)
    plant = scaled_vehicle(nominal, {key: value for key, value in scale.items() if key in SCALE_GROUPS})
    for key, factor in scale.items():
        if key in COEFFICIENTS:
            plant = with_coefficient(plant, key, coefficient(nominal, key) * factor)
    return plant


def _thrust_scale(plant_scale: Mapping[str, float] | None) -> float:
    return float((TRUE_SCALE if plant_scale is None else plant_scale).get("thrust", 1.0))


def _designs(designs, vehicle: str, duration_scale: float) -> list[TrialDesign]:
    if designs is not None and all(isinstance(design, TrialDesign) for design in designs):
        if duration_scale != 1.0:
            raise ValueError("duration_scale applies to designs by name; TrialDesign records keep their times")
        return list(designs)
    every = {design.name: design for design in design_trials(vehicle, time_scale=duration_scale)}
    if designs is None:
        return list(every.values())
    names = [designs] if isinstance(designs, str) else list(designs)
    unknown = [name for name in names if name not in every]
    if unknown:
        raise KeyError(f"designs: unknown {unknown}; the designs are {sorted(every)}")
    return [every[name] for name in names]


def steady_surge(speed: float = 0.8, duration: float = 60.0, vehicle: str = "mares", *,
                 start_speed: float | None = None) -> TrialDesign:
    """A trial that cannot separate the linear from the quadratic surge damping: ``duration`` s with u_ref =
    ``speed`` (m/s) on a held heading and depth, started at ``start_speed`` (default ``speed``); only the steady
    drag X_u u + X_uu u|u| at one speed is determined, and what the transient from ``start_speed`` to the speed
    the plant settles at adds. The true plant (TRUE_SCALE) settles at 0.9363 m/s for u_ref = 0.8 (its
    controller's model is the nominal one): start it there for no transient at all."""
    base = next(design for design in design_trials(vehicle) if design.name == "surge_steps")
    legs = [{"name": "steady", "vertical": base.mission["legs"][0]["vertical"],
             "horizontal": {"mode": "heading", "heading_deg": 0.0, "u": speed}, "until": {"time": duration}}]
    mission = {**base.mission, "name": "steady_surge", "max_time": duration + 5.0, "legs": legs,
               "start": {**base.mission["start"],
                         "velocity": [speed if start_speed is None else start_speed, 0.0, 0.0]}}
    return TrialDesign("steady_surge", f"surge held at u = {speed:g} m/s from the start", ("X_u u + X_uu u|u|",),
                       "X_u and X_uu not apart.", duration, mission)


def _derived_seed(seed: int, name: str, stream: int) -> int:
    return int(np.random.SeedSequence([seed, zlib.crc32(name.encode()), stream]).generate_state(1)[0])


def _flown_mission(design: TrialDesign, seed: int, noise: bool, thrust_scale: float) -> dict[str, Any]:
    (_, attitude), (_, rates), (_, depth) = (CHANNEL_SENSORS[name] for name in ("phi", "p", "z"))
    mission = {**design.mission, "seed": _derived_seed(seed, design.name, 0)}
    if noise:
        mission["sensors"] = {"depth": {"sigma": depth}, "attitude": {"sigma_deg": math.degrees(attitude)},
                              "rates": {"sigma_deg_s": math.degrees(rates)}}
    if thrust_scale != 1.0:
        mission["plant"] = {"scale": {"thrust": thrust_scale}}
    return mission


_CACHE: dict[tuple, SyntheticFlight] = {}


def _fly(design: TrialDesign, plant: Vehicle, plant_key: tuple, thrust_scale: float, seed: int,
         noise: bool) -> SyntheticFlight:
    key = (design.toml(), plant_key, seed, noise)
    if key in _CACHE:
        return _CACHE[key]
    mission = _flown_mission(design, seed, noise, thrust_scale)
    flown = maresim.fly(mission, plant=plant, gains={"loop": {"control_period": CONTROL_PERIOD}})
    if flown.status != "completed":
        raise RuntimeError(f"{design.name}: the flight ended {flown.status}: {flown.message}")
    log = flown.log.copy()
    log[list(COMMANDS)] = allocated(log[list(COMMANDS)].to_numpy(), plant)
    truth = log[["t", "leg", *STATE, *COMMANDS, "f_port", "f_starboard", "f_fore", "f_aft"]].copy()
    start_spec = design.mission["start"]
    start = initial_state(position=start_spec["position"], attitude=np.radians(start_spec["attitude_deg"]),
                          velocity=start_spec["velocity"])
    trial = _trial(design.name, log, noise, np.random.default_rng(_derived_seed(seed, design.name, 1)))
    flight = SyntheticFlight(trial, truth, start, plant, thrust_scale, design, mission)
    _CACHE[key] = flight
    return flight


def allocated(commands: np.ndarray, plant: Vehicle) -> np.ndarray:
    """The controllers' thrust commands (rows x 4) as the allocation sends them to the thrusters, each pair
    within its limit keeping its differential mode (maresim.control.allocation, as the closed loop does):
    the commands the plant flew, which a vehicle logs as its thruster commands."""
    limits = [thruster.max_force for thruster in plant.thrusters_in_order()]
    out = np.empty_like(commands)
    for row in range(len(commands)):
        for first in (0, 2):
            out[row, first], out[row, first + 1] = allocate_pair(commands[row, first], commands[row, first + 1],
                                                                 limits[first])
    return out


def _trial(name: str, log: pd.DataFrame, noise: bool, rng: np.random.Generator) -> Trial:
    """The trial a real vehicle would have logged of this flight: each channel at its rate (NaN between)."""
    t = log["t"].to_numpy()
    ticks = np.rint(t / CONTROL_PERIOD).astype(np.int64)
    data = {"t": t}
    for channels, (rate, sigma) in SENSORS.items():
        every = int(round(1.0 / (rate * CONTROL_PERIOD)))
        sampled = ticks % every == 0
        for channel in channels:
            if noise and channel in FROM_MISSION_SENSORS:
                values = log[f"{channel}_meas"].to_numpy().copy()  # what the controllers read
            else:
                values = log[channel].to_numpy().copy()
                if noise:
                    values = values + rng.normal(0.0, sigma, len(values))
            data[channel] = np.where(sampled, values, np.nan)
    for channel in COMMANDS:
        data[channel] = log[channel].to_numpy().copy()
    frame = pd.DataFrame(data)
    frame.attrs["units"] = {column: LOG_UNITS[column] for column in frame.columns}
    source = TrialSource(path=f"synthetic:{name}", format="synthetic",
                         columns={channel: f"{channel} at {CHANNEL_SENSORS[channel][0]:g} Hz, sigma "
                                  f"{CHANNEL_SENSORS[channel][1] if noise else 0.0:g}" for channel in STATE}
                         | {channel: f"{channel} at 50 Hz, exact" for channel in COMMANDS})
    return Trial(name, frame, source)


def synthetic_flights(designs: Iterable[str | TrialDesign] | str | None = None, *,
                      plant_scale: Mapping[str, float] | None = None, seed: int = 0, duration_scale: float = 1.0,
                      noise: bool = True, vehicle: str = "mares") -> list[SyntheticFlight]:
    """The designed trials flown against the true plant (module docstring), with their truth."""
    plant = true_plant(plant_scale, vehicle)
    plant_key = (vehicle, tuple(sorted((TRUE_SCALE if plant_scale is None else plant_scale).items())))
    thrust_scale = _thrust_scale(plant_scale)
    return [_fly(design, plant, plant_key, thrust_scale, seed, noise)
            for design in _designs(designs, vehicle, duration_scale)]


def synthetic_trials(designs: Iterable[str | TrialDesign] | str | None = None, *,
                     plant_scale: Mapping[str, float] | None = None, seed: int = 0, duration_scale: float = 1.0,
                     noise: bool = True, vehicle: str = "mares") -> list[Trial]:
    """The designed trials as a vehicle would have logged them (module docstring): fresh copies."""
    flights = synthetic_flights(designs, plant_scale=plant_scale, seed=seed, duration_scale=duration_scale,
                                noise=noise, vehicle=vehicle)
    return [_copy(flight.trial) for flight in flights]


def _copy(trial: Trial) -> Trial:
    data = trial.data.copy()
    data.attrs["units"] = dict(trial.data.attrs["units"])
    return Trial(trial.name, data, trial.source)


def replay(flight: SyntheticFlight) -> TickLog:
    """The flight's logged commands (all but the final row's) flown open loop through its true plant from its
    true start, with its thrust scale as the thrusters' efficiency."""
    commands = flight.truth[list(COMMANDS)].to_numpy()[:-1]
    return run_thrust_schedule(flight.plant, commands, start=flight.start,
                               settings=PlantSettings.for_control_period(CONTROL_PERIOD),
                               efficiency=np.full_like(commands, flight.thrust_scale))


#: The multiple-shooting window of cramer_rao (s): open loop, the zig-zag and the heave at speed diverge in yaw and
#: pitch (the Munk moment) within 10-20 s of a 1 % change of a coefficient, so the windows are short.
WINDOW = 5.0


def windowed_replay(flight: SyntheticFlight, plant: Vehicle | None = None,
                    window: float = WINDOW) -> dict[str, np.ndarray]:
    """The flight's commands flown open loop through ``plant`` (default its true plant) in windows of ``window``
    seconds, each from the true state at its start (multiple shooting): {state channel: values at every tick}."""
    plant = flight.plant if plant is None else plant
    truth = flight.truth
    commands = truth[list(COMMANDS)].to_numpy()[:-1]
    states = truth[list(STATE)].to_numpy()
    thrusts = truth[["f_port", "f_starboard", "f_fore", "f_aft"]].to_numpy() / flight.thrust_scale
    settings = PlantSettings.for_control_period(CONTROL_PERIOD)
    ticks = int(round(window / CONTROL_PERIOD))
    out = np.empty((len(commands) + 1, len(STATE)))
    for first in range(0, len(commands), ticks):
        last = min(first + ticks, len(commands))
        start = flight.start if first == 0 else np.concatenate([states[first], thrusts[first]])
        log = run_thrust_schedule(plant, commands[first:last], start=start, settings=settings,
                                  efficiency=np.full((last - first, 4), flight.thrust_scale))
        out[first:last + 1] = np.column_stack([log[channel] for channel in STATE])
    return {channel: out[:, index] for index, channel in enumerate(STATE)}


def cramer_rao(flight: SyntheticFlight, names: Iterable[str], *, window: float = WINDOW, step: float = 0.01
               ) -> tuple[np.ndarray, np.ndarray]:
    """The Cramer-Rao bound of the coefficients ``names`` of the flight's true plant from its trial: relative
    standard deviations (std / |value|) and their correlation matrix, from the Fisher information of the
    channels at their rates and noise (SENSORS), the outputs' sensitivities by central differences of
    ``step`` (relative) through windowed_replay. A lower bound on what output-error identification over the
    same windows (started from the true states) can reach."""
    names = list(names)
    ticks = np.rint(flight.truth["t"].to_numpy() / CONTROL_PERIOD).astype(np.int64)
    columns = []
    for name in names:
        value = coefficient(flight.plant, name)
        plus, minus = (windowed_replay(flight, with_coefficient(flight.plant, name, value * (1 + sign * step)), window)
                       for sign in (1, -1))
        column = []
        for channel, (rate, sigma) in CHANNEL_SENSORS.items():
            sampled = ticks % int(round(1.0 / (rate * CONTROL_PERIOD))) == 0
            column.append((plus[channel][sampled] - minus[channel][sampled]) / (2 * step * sigma))
        columns.append(np.concatenate(column))
    sensitivity = np.column_stack(columns)
    covariance = np.linalg.inv(sensitivity.T @ sensitivity)
    std = np.sqrt(np.diag(covariance))
    return std, covariance / np.outer(std, std)


__all__ = ["CHANNEL_SENSORS", "COEFFICIENTS", "COMMANDS", "CONTROL_PERIOD", "FROM_MISSION_SENSORS", "SENSORS", "STATE",
           "TRUE_SCALE", "WINDOW", "SyntheticFlight", "allocated", "coefficient", "cramer_rao", "replay",
           "steady_surge", "synthetic_flights", "synthetic_trials", "true_plant", "windowed_replay", "with_coefficient"]
