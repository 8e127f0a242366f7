"""Open-loop runs: the plant flown on a given thrust schedule, logged at every control tick.

This is the plant-only path (no controllers), used by the tests of the model and by the open-loop
demonstration. The loop over control ticks runs in compiled code; Python builds the schedule and
reads the log.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
from ..compiled import kernel

from ..control.allocation import allocate_pair
from ..errors import InputError
from ..model.current import CurrentProfile
from ..model.kinematics import ATTITUDE_MEMO_SIZE
from ..model.packed import VehicleParams, pack_vehicle
from ..model.waves import COMPONENT_WIDTH, SEA_SIZE
from ..model.plant import STATE_NAMES, STATE_SIZE, WORKSPACE_ROWS, initial_state, rk4_step
from ..model.state import State
from ..model.thrusters import saturate
from ..model.vehicle import THRUSTER_NAMES, Vehicle
from .integrator import FINISHED, RUNNING, PlantSettings, advance_control_period, stop_error
from .log import TickLog

COMMAND_COLUMNS = tuple(f"f_{name}_cmd" for name in THRUSTER_NAMES)
APPLIED_COLUMNS = tuple(f"f_{name}" for name in THRUSTER_NAMES)
COLUMNS = ("t",) + STATE_NAMES + COMMAND_COLUMNS + APPLIED_COLUMNS
FIRST_COMMAND, FIRST_APPLIED = COLUMNS.index(COMMAND_COLUMNS[0]), COLUMNS.index(APPLIED_COLUMNS[0])


@dataclasses.dataclass(frozen=True, slots=True)
class ThrusterEvent:
    """From ``time`` (s) on, thruster ``thruster`` delivers ``efficiency`` (0 to 1) of its force."""

    time: float
    thruster: str
    efficiency: float


def piecewise_thrust(segments: Sequence[tuple[float, Sequence[float]]], duration: float,
                     control_period: float) -> np.ndarray:
    """Commands (ticks x 4) from ``[(start_time, [port, starboard, fore, aft]), ...]``; zero before the first."""
    ticks = int(round(duration / control_period))
    times = np.arange(ticks) * control_period
    commands = np.zeros((ticks, 4))
    for start, forces in sorted(segments, key=lambda item: item[0]):
        commands[times >= start - 1e-12] = np.asarray(forces, dtype=float)
    return commands


def efficiency_schedule(events: Sequence[ThrusterEvent], ticks: int, control_period: float) -> np.ndarray:
    """Efficiencies (ticks x 4), 1 until each event takes effect at the first tick at or after its time."""
    efficiency = np.ones((ticks, 4))
    times = np.arange(ticks) * control_period
    for index, event in enumerate(sorted(events, key=lambda e: e.time)):
        if event.thruster not in THRUSTER_NAMES:
            raise InputError([f"thruster event {index}: thruster = {event.thruster!r}: must be one of {THRUSTER_NAMES}"])
        if not 0.0 <= event.efficiency <= 1.0:
            raise InputError([f"thruster event {index}: efficiency = {event.efficiency!r}: must be in [0, 1]"])
        efficiency[times >= event.time - 1e-12, THRUSTER_NAMES.index(event.thruster)] = event.efficiency
    return efficiency


@kernel
def _write_row(log, row, t, state, commands, efficiency, params):
    log[row, 0] = t
    for i in range(STATE_SIZE):
        log[row, 1 + i] = state[i]
    for k in range(4):
        limit = params[VehicleParams.MAX_FORCE + k]
        log[row, FIRST_COMMAND + k] = commands[k]
        lagged = params[VehicleParams.TIME_CONSTANT + k] > 0.0
        force = state[State.THRUST_PORT + k] if lagged else min(max(commands[k], -limit), limit)
        log[row, FIRST_APPLIED + k] = efficiency[k] * force


@kernel
def _fly_schedule(state, commands, efficiency, step, steps, current_times, current_velocities, params,
                  pitch_limit, log):
    """Fly the schedule; returns (rows written, status, bad state index, time of the stop)."""
    ticks = commands.shape[0]
    work = np.zeros((WORKSPACE_ROWS, STATE_SIZE))
    saturated = np.zeros(4)
    next_state = np.empty(STATE_SIZE)
    waves, sea = np.zeros((0, COMPONENT_WIDTH)), np.zeros(SEA_SIZE)  # calm water
    memo = np.full(ATTITUDE_MEMO_SIZE, np.nan)  # the attitude memo of rk4_step
    period = step * steps
    for tick in range(ticks):
        t = tick * period
        _write_row(log, tick, t, state, commands[tick], efficiency[tick], params)
        status, index, k = advance_control_period(t, state, commands[tick], efficiency[tick], step, steps,
                                                  current_times, current_velocities, waves, sea, params,
                                                  pitch_limit, saturated, work, next_state, memo)
        if status != RUNNING:
            stop_time = t + k * step
            _write_row(log, tick + 1, stop_time, state, commands[tick], efficiency[tick], params)
            return tick + 2, status, index, stop_time
    _write_row(log, ticks, ticks * period, state, commands[ticks - 1], efficiency[ticks - 1], params)
    return ticks + 1, FINISHED, -1, ticks * period


@kernel
def fly_windows(starts, carry_thrust, first_tick, tick_count, first_row, start_time, commands, efficiency, step_of,
                steps_of, current_times, current_velocities, vehicles, vehicle_of, pitch_limit, states, stops):
    """Fly each window of a multiple-shooting replay (maresim.trials.replay), one after another.

    Window ``w`` flies the packed vehicle ``vehicles[vehicle_of[w]]`` in control periods of ``steps_of[w]``
    RK4 steps of ``step_of[w]`` seconds. It starts at time ``start_time[w]``
    from ``starts[w]`` (a full state vector), its thrust state carried over from the end of window ``w - 1``
    where ``carry_thrust[w]`` (the thrusters' lag depends on the commands alone), else ``starts[w]``'s clipped
    to each thruster's limit; it flies the commands of ticks ``first_tick[w]`` ... ``+ tick_count[w] - 1``
    (held over each control period; each pair brought within its limits by maresim's allocation, which keeps
    its differential mode, as the closed loop's thrusters block does: commands within the limits pass
    unchanged; each thruster's force times ``efficiency``
    (4,)). Its states at the ``tick_count[w] + 1`` tick times go into ``states`` rows ``first_row[w]`` on. A
    window the integrator stops holds its last acceptable state to its end, and ``stops[w]`` = (status, state
    index, time) says why (status RUNNING where it flew to its end); the next window flies on.
    """
    work = np.zeros((WORKSPACE_ROWS, STATE_SIZE))
    saturated = np.zeros(4)
    applied = np.zeros(4)
    next_state = np.empty(STATE_SIZE)
    state = np.empty(STATE_SIZE)
    waves, sea = np.zeros((0, COMPONENT_WIDTH)), np.zeros(SEA_SIZE)  # calm water
    memo = np.full(ATTITUDE_MEMO_SIZE, np.nan)  # the attitude memo of rk4_step
    for w in range(starts.shape[0]):
        params = vehicles[vehicle_of[w]]
        step, steps = step_of[w], steps_of[w]
        period = step * steps
        for i in range(State.THRUST_PORT):
            state[i] = starts[w, i]
        if not carry_thrust[w]:
            saturate(starts[w, State.THRUST_PORT:], params, saturated)
            for k in range(4):
                state[State.THRUST_PORT + k] = saturated[k]
        row = first_row[w]
        states[row, :] = state
        stops[w, 0], stops[w, 1], stops[w, 2] = RUNNING, -1.0, 0.0
        for k in range(tick_count[w]):
            t = start_time[w] + k * period
            if stops[w, 0] == RUNNING:
                command = commands[first_tick[w] + k]
                applied[0], applied[1] = allocate_pair(command[0], command[1], params[VehicleParams.MAX_FORCE])
                applied[2], applied[3] = allocate_pair(command[2], command[3], params[VehicleParams.MAX_FORCE + 2])
                status, index, j = advance_control_period(t, state, applied, efficiency, step, steps, current_times,
                                                          current_velocities, waves, sea, params, pitch_limit,
                                                          saturated, work, next_state, memo)
                if status != RUNNING:
                    stops[w, 0], stops[w, 1], stops[w, 2] = status, index, t + j * step
            states[row + k + 1, :] = state


def run_thrust_schedule(
    vehicle: Vehicle | np.ndarray,
    commands: np.ndarray,
    *,
    start: np.ndarray | None = None,
    current: CurrentProfile | None = None,
    settings: PlantSettings | None = None,
    efficiency: np.ndarray | None = None,
) -> TickLog:
    """Fly ``commands`` (ticks x 4, N, held over each control period) from ``start`` (a state vector).

    Returns the log with one row per tick plus the final state. A run that stops early raises
    :class:`~maresim.errors.SimulationError` whose ``partial`` is the log up to the stop.
    """
    settings = settings or PlantSettings()
    params = vehicle if isinstance(vehicle, np.ndarray) else pack_vehicle(vehicle)
    current = current or CurrentProfile.constant()
    commands = np.ascontiguousarray(commands, dtype=float)
    if commands.ndim != 2 or commands.shape[1] != 4 or commands.shape[0] == 0:
        raise InputError([f"commands: shape {commands.shape}: must be (ticks, 4) with ticks >= 1"])
    efficiency = np.ones_like(commands) if efficiency is None else np.ascontiguousarray(efficiency, dtype=float)
    if efficiency.shape != commands.shape:
        raise InputError([f"efficiency: shape {efficiency.shape}: must equal the commands' shape {commands.shape}"])
    state = (initial_state() if start is None else np.array(start, dtype=float)).copy()
    log = np.full((commands.shape[0] + 1, len(COLUMNS)), np.nan)
    rows, status, index, stop_time = _fly_schedule(
        state, commands, efficiency, settings.step, settings.steps_per_tick, current.times, current.velocities,
        params, settings.pitch_limit, log,
    )
    result = TickLog(columns=COLUMNS, data=log[:rows])
    if status != FINISHED:
        raise stop_error(status, index, stop_time, state, settings, partial=result)
    return result



@kernel
def bare_plant_steps(steps, h, state, thrust, params, current_times, current_velocities):
    """``steps`` RK4 steps of the plant under constant thrust, nothing else (the benchmark of one step)."""
    work = np.zeros((WORKSPACE_ROWS, STATE_SIZE))
    efficiency = np.ones(4)
    next_state = np.empty(STATE_SIZE)
    waves, sea = np.zeros((0, COMPONENT_WIDTH)), np.zeros(SEA_SIZE)  # calm water
    memo = np.full(ATTITUDE_MEMO_SIZE, np.nan)  # the attitude memo of rk4_step
    for k in range(steps):
        rk4_step(k * h, h, state, thrust, efficiency, current_times, current_velocities, waves, sea, params, work,
                 next_state, memo)
        state[:] = next_state
    return state
