"""The closed loop, compiled whole: legs in sequence, guidance, position and velocity controllers,
thrust allocation, the plant, and the tick log.

Every control period: end conditions of the active leg are checked on the navigation state (here the
true state and current), the leg's guidance and vertical controller produce velocity references (or
thrust, for the backstepping controller), the velocity controllers of eq. (12) produce the thrust
commands, the allocation keeps the differential modes within the limits, the tick is logged, and the
plant advances with the command held.
"""

from __future__ import annotations

import numpy as np

from ..compiled import kernel
from ..control.allocation import allocate_pair
from ..control.velocity import horizontal_velocity_control, vertical_velocity_control
from ..control.vertical_position import backstepping_thrust, depth_reference, pitch_reference
from ..guidance import APPROACH, NO_PHASE, PROXIMITY
from ..guidance.circle import circle_guidance
from ..guidance.goto import goto_guidance
from ..guidance.heading import heading_hold
from ..guidance.line import line_errors, line_guidance
from ..model.current import current_at
from ..model.kinematics import wrap_angle
from ..model.packed import MAX_FORCE, TIME_CONSTANT
from ..model.plant import STATE_SIZE, WORKSPACE_ROWS
from . import leg_table as L
from .integrator import FINISHED, RUNNING, advance_control_period

LOG_COLUMNS = (
    "t", "leg", "horizontal_mode", "vertical_mode",
    "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
    "u_ref", "w_ref", "q_ref", "r_ref", "psi_ref", "z_ref", "theta_ref",
    "cross_track", "guidance_phase", "V_vertical", "V_horizontal",
    "f_port", "f_starboard", "f_fore", "f_aft",
    "f_port_cmd", "f_starboard_cmd", "f_fore_cmd", "f_aft_cmd",
    "current_x", "current_y",
)
_INDEX = {name: i for i, name in enumerate(LOG_COLUMNS)}
C_T, C_LEG, C_HMODE, C_VMODE, C_X = _INDEX["t"], _INDEX["leg"], _INDEX["horizontal_mode"], _INDEX["vertical_mode"], _INDEX["x"]
C_U_REF, C_W_REF, C_Q_REF, C_R_REF = _INDEX["u_ref"], _INDEX["w_ref"], _INDEX["q_ref"], _INDEX["r_ref"]
C_PSI_REF, C_Z_REF, C_THETA_REF = _INDEX["psi_ref"], _INDEX["z_ref"], _INDEX["theta_ref"]
C_CROSS, C_PHASE, C_VV, C_VH = _INDEX["cross_track"], _INDEX["guidance_phase"], _INDEX["V_vertical"], _INDEX["V_horizontal"]
C_F, C_F_CMD, C_CURRENT = _INDEX["f_port"], _INDEX["f_port_cmd"], _INDEX["current_x"]
LOG_WIDTH = len(LOG_COLUMNS)

# The controller memory of the active leg.
M_INT_Z, M_INT_THETA, M_INT_PATH, M_INT_X, M_INT_Y = 0, 1, 2, 3, 4
M_PHASE, M_LEG_START, M_START_DEPTH, M_LAPS, M_PREVIOUS_ANGLE, M_PROXIMITY_REACHED, M_ARRIVED = 5, 6, 7, 8, 9, 10, 11
MEMORY_SIZE = 12

# Why a run stopped, besides the integrator's codes.
COMPLETED, TIME_LIMIT = 10, 11


@kernel
def start_leg(t, state, memory):
    for i in range(MEMORY_SIZE):
        memory[i] = 0.0
    memory[M_PHASE] = APPROACH
    memory[M_LEG_START] = t
    memory[M_START_DEPTH] = state[2]
    memory[M_PREVIOUS_ANGLE] = np.nan


@kernel
def leg_is_over(t, state, leg, memory):
    """Whether any of the leg's end conditions holds (the first met ends the leg)."""
    limit = leg[L.UNTIL_TIME]
    if not np.isnan(limit) and t - memory[M_LEG_START] >= limit - 1e-9:
        return True
    depth = leg[L.UNTIL_DEPTH]
    if not np.isnan(depth):
        if memory[M_START_DEPTH] <= depth and state[2] >= depth:
            return True
        if memory[M_START_DEPTH] > depth and state[2] <= depth:
            return True
    if leg[L.UNTIL_ARRIVED] == 1.0 and memory[M_ARRIVED] == 1.0:
        return True
    laps = leg[L.UNTIL_LAPS]
    return not np.isnan(laps) and memory[M_LAPS] >= laps


@kernel
def _count_laps(state, leg, memory):
    angle = np.arctan2(state[1] - leg[L.POINT_Y], state[0] - leg[L.POINT_X])
    if not np.isnan(memory[M_PREVIOUS_ANGLE]):
        memory[M_LAPS] += abs(wrap_angle(angle - memory[M_PREVIOUS_ANGLE])) / (2.0 * np.pi)
    memory[M_PREVIOUS_ANGLE] = angle


@kernel
def horizontal_references(t, state, leg, memory, current, dt, ctrl, row):
    """(u_ref, r_ref) of the leg's horizontal mode; logs psi_ref, cross_track and the phase into ``row``."""
    x, y, psi = state[0], state[1], state[5]
    mode = int(leg[L.HORIZONTAL_MODE])
    speed = leg[L.SPEED]
    row[C_PHASE] = NO_PHASE
    if mode == L.H_VELOCITY:
        return speed, leg[L.YAW_RATE]
    if mode == L.H_HEADING:
        row[C_PSI_REF] = leg[L.HEADING]
        return speed, heading_hold(psi, leg[L.HEADING], ctrl)
    if mode == L.H_LINE:
        rate, psi_ref, cross, along, length, phase, integral = line_guidance(
            x, y, psi, leg[L.POINT_X], leg[L.POINT_Y], leg[L.END_X], leg[L.END_Y], speed, memory[M_PHASE],
            memory[M_INT_PATH], dt, ctrl)
        memory[M_PHASE], memory[M_INT_PATH] = phase, integral
        if along >= length:
            memory[M_ARRIVED] = 1.0
        row[C_PSI_REF], row[C_CROSS], row[C_PHASE] = psi_ref, cross, phase
        return speed, rate
    if mode == L.H_CIRCLE:
        rate, psi_ref, radial, phase, integral = circle_guidance(
            x, y, psi, leg[L.POINT_X], leg[L.POINT_Y], leg[L.RADIUS], leg[L.DIRECTION], speed, int(leg[L.CIRCLE_LAW]),
            current[0], current[1], memory[M_PHASE], memory[M_INT_PATH], dt, ctrl)
        memory[M_PHASE], memory[M_INT_PATH] = phase, integral
        if phase == PROXIMITY:
            memory[M_PROXIMITY_REACHED] = 1.0
        if memory[M_PROXIMITY_REACHED] == 1.0:
            _count_laps(state, leg, memory)
        row[C_PSI_REF], row[C_CROSS], row[C_PHASE] = psi_ref, radial, phase
        return speed, rate
    u_ref, rate, psi_ref, distance, phase, integral_x, integral_y = goto_guidance(
        x, y, psi, leg[L.POINT_X], leg[L.POINT_Y], speed, current[0], current[1], memory[M_PHASE],
        memory[M_INT_X], memory[M_INT_Y], dt, ctrl)
    memory[M_PHASE], memory[M_INT_X], memory[M_INT_Y] = phase, integral_x, integral_y
    if distance <= leg[L.TOLERANCE]:
        memory[M_ARRIVED] = 1.0
    row[C_PSI_REF], row[C_CROSS], row[C_PHASE] = psi_ref, distance, phase
    return u_ref, rate


@kernel
def vertical_thrust(state, leg, memory, dt, vehicle, ctrl, cphi, sphi, cth, sth, work, row, out):
    """Fore and aft thrust of the leg's vertical mode (out, 2); logs its references and V into ``row``."""
    nu = state[6:12]
    mode = int(leg[L.VERTICAL_MODE])
    z, theta = state[2], state[4]
    if mode == L.V_DEPTH:
        depth = leg[L.DEPTH] if not np.isnan(leg[L.DEPTH]) else memory[M_START_DEPTH]
        row[C_Z_REF], row[C_THETA_REF] = depth, leg[L.PITCH]
        if leg[L.DEPTH_CONTROLLER] == 1.0:
            row[C_VV] = backstepping_thrust(nu, cphi, sphi, cth, sth, z, depth, theta, leg[L.PITCH], vehicle, ctrl,
                                            work, out)
            return
        w_ref, memory[M_INT_Z] = depth_reference(z, depth, theta, memory[M_INT_Z], dt, ctrl)
        q_ref, memory[M_INT_THETA] = pitch_reference(theta, leg[L.PITCH], memory[M_INT_THETA], dt, ctrl)
    elif mode == L.V_VELOCITY:
        w_ref, q_ref = leg[L.W_REF], leg[L.Q_REF]
    else:  # heave or pitch: pitch held by its PI loop
        row[C_THETA_REF] = leg[L.PITCH]
        w_ref = leg[L.W_REF] if mode == L.V_HEAVE else np.nan
        q_ref, memory[M_INT_THETA] = pitch_reference(theta, leg[L.PITCH], memory[M_INT_THETA], dt, ctrl)
    row[C_W_REF], row[C_Q_REF] = w_ref, q_ref
    row[C_VV] = vertical_velocity_control(z, nu, cphi, sphi, cth, sth, 0.0 if mode == L.V_PITCH else w_ref, q_ref,
                                          mode != L.V_PITCH, vehicle, ctrl, work, out)


@kernel
def control_tick(t, state, leg, memory, current, dt, vehicle, ctrl, work, row, commands):
    """Thrust commands (4, before allocation) for one tick; fills the references of ``row``."""
    for i in range(C_U_REF, C_PHASE + 1):
        row[i] = np.nan
    cphi, sphi = np.cos(state[3]), np.sin(state[3])
    cth, sth = np.cos(state[4]), np.sin(state[4])
    pair = work[6]
    vertical_thrust(state, leg, memory, dt, vehicle, ctrl, cphi, sphi, cth, sth, work, row, pair)
    commands[2], commands[3] = pair[0], pair[1]
    u_ref, r_ref = horizontal_references(t, state, leg, memory, current, dt, ctrl, row)
    row[C_U_REF], row[C_R_REF] = u_ref, r_ref
    row[C_VH] = horizontal_velocity_control(state[2], state[6:12], cphi, sphi, cth, sth, u_ref, r_ref, vehicle, ctrl, work, pair)
    commands[0], commands[1] = pair[0], pair[1]


@kernel
def _apply_faults(t, fault_times, fault_thrusters, fault_values, next_fault, efficiency):
    while next_fault < fault_times.shape[0] and fault_times[next_fault] <= t + 1e-9:
        efficiency[int(fault_thrusters[next_fault])] = fault_values[next_fault]
        next_fault += 1
    return next_fault


@kernel
def _log_final_state(row, t, leg_index, leg, state):
    for i in range(LOG_WIDTH):
        row[i] = np.nan
    row[C_T], row[C_LEG] = t, leg_index
    row[C_HMODE], row[C_VMODE], row[C_PHASE] = leg[L.HORIZONTAL_MODE], leg[L.VERTICAL_MODE], NO_PHASE
    for i in range(12):
        row[C_X + i] = state[i]


@kernel
def fly_mission(state, legs, vehicle, plant, ctrl, thrust_scale, fault_times, fault_thrusters, fault_values,
                current_times, current_velocities, step, steps, max_time, pitch_limit, log, leg_times):
    """Fly every leg from ``state``; returns (rows, status, bad index, stop time).

    ``log`` has a row per tick up to max_time; ``leg_times`` (legs x 3) receives each leg's start,
    end and whether its end condition was met (NaN for legs never started). Status is COMPLETED
    (every leg ended by its condition), TIME_LIMIT, or an integrator code (non-finite, pitch).
    """
    period = step * steps
    ticks = int(np.floor(max_time / period + 1e-9))
    work = np.zeros((WORKSPACE_ROWS, STATE_SIZE))
    control_work = np.zeros((8, 6))
    memory = np.zeros(MEMORY_SIZE)
    current = np.zeros(3)
    commands = np.zeros(4)
    applied = np.zeros(4)
    saturated = np.zeros(4)
    next_state = np.empty(STATE_SIZE)
    fault_efficiency = np.ones(4)
    efficiency = np.ones(4)
    next_fault = 0
    leg_index = 0
    start_leg(0.0, state, memory)
    leg_times[0, 0] = 0.0
    for tick in range(ticks + 1):
        t = tick * period
        leg = legs[leg_index]
        while leg_is_over(t, state, leg, memory):
            leg_times[leg_index, 1], leg_times[leg_index, 2] = t, 1.0
            leg_index += 1
            if leg_index == legs.shape[0]:
                _log_final_state(log[tick], t, leg_index - 1, legs[leg_index - 1], state)
                return tick + 1, COMPLETED, -1, t
            start_leg(t, state, memory)
            leg_times[leg_index, 0] = t
            leg = legs[leg_index]
        current_at(t, current_times, current_velocities, current)
        row = log[tick]
        row[C_T], row[C_LEG] = t, leg_index
        row[C_HMODE], row[C_VMODE] = leg[L.HORIZONTAL_MODE], leg[L.VERTICAL_MODE]
        for i in range(12):
            row[C_X + i] = state[i]
        control_tick(t, state, leg, memory, current, period, vehicle, ctrl, control_work, row, commands)
        applied[0], applied[1] = allocate_pair(commands[0], commands[1], plant[MAX_FORCE])
        applied[2], applied[3] = allocate_pair(commands[2], commands[3], plant[MAX_FORCE + 2])
        next_fault = _apply_faults(t, fault_times, fault_thrusters, fault_values, next_fault, fault_efficiency)
        for k in range(4):
            efficiency[k] = thrust_scale * fault_efficiency[k]
            limit = plant[MAX_FORCE + k]
            delivered = state[12 + k] if plant[TIME_CONSTANT + k] > 0.0 else min(max(applied[k], -limit), limit)
            row[C_F + k] = efficiency[k] * delivered
            row[C_F_CMD + k] = commands[k]
        row[C_CURRENT], row[C_CURRENT + 1] = current[0], current[1]
        if tick == ticks:
            break
        status, index, k = advance_control_period(t, state, applied, efficiency, step, steps, current_times,
                                                  current_velocities, plant, pitch_limit, saturated, work,
                                                  next_state)
        if status != RUNNING:
            return tick + 1, status, index, t + k * step
    leg_times[leg_index, 1] = ticks * period
    return ticks + 1, TIME_LIMIT, -1, ticks * period


__all__ = ["LOG_COLUMNS", "fly_mission", "COMPLETED", "TIME_LIMIT", "FINISHED"]
