"""The controllers block: the active leg's vertical and horizontal modes (maresim.control.vertical_modes, the
guidance registry) and the velocity controllers of eq. (12) give the four thrust commands, before allocation;
after an abort, the supervisor's safe action instead. The tick's references, path error, guidance phase and
Lyapunov functions are logged."""

from __future__ import annotations

import numpy as np

from ..compiled import inline_kernel, kernel
from ..control.leg_blocks import External, LegRow, Memory
from ..control.velocity import horizontal_velocity_control, vertical_velocity_control
from ..control.vertical_modes import THRUST_SET, TRACK_HEAVE_AND_PITCH, vertical_thrust
from ..control.vertical_position import pitch_reference
from ..guidance import NO_PHASE
from ..guidance.registry import horizontal_references
from ..model.kinematics import PITCH_SLOT, ROLL_SLOT, cos_sin
from ..model.state import State
from .block import Block
from .leg_sequence import LegSequenceState
from .settings import Settings
from .supervisor import SAFE, SupervisorState
from .tables import Column


@inline_kernel
def control_tick(t, state, leg, leg_data, memory, current, dt, vehicle, ctrl, work, row, commands, external, memo):
    """Thrust commands (4, before allocation) for one tick from the leg's vertical and horizontal modes
    (or the caller's thrusts for an external part with ``control = "thrust"``); fills the references of
    ``row``. ``leg_data`` is the mission's leg data table (the legs' variable parts); ``memo`` the attitude memo
    (maresim.model.kinematics.cos_sin)."""
    for i in range(Column.U_REF, Column.GUIDANCE_PHASE + 1):
        row[i] = np.nan
    cphi, sphi = cos_sin(memo, ROLL_SLOT, state[State.PHI])
    cth, sth = cos_sin(memo, PITCH_SLOT, state[State.THETA])
    pair = work[6]
    if leg[LegRow.VERTICAL_THRUST] == 1.0:
        commands[2], commands[3] = external[External.THRUST + 2], external[External.THRUST + 3]
        row[Column.V_VERTICAL] = np.nan
    else:
        z_ref, theta_ref, w_ref, q_ref, track, v = vertical_thrust(int(leg[LegRow.VERTICAL_MODE]), state, leg, memory,
                                                                   dt, vehicle, ctrl, cphi, sphi, cth, sth, work, pair,
                                                                   external)
        if track != THRUST_SET:  # the mode's references to the vertical velocity controller of eq. (12)
            heave = track == TRACK_HEAVE_AND_PITCH
            v = vertical_velocity_control(state[State.Z], state[6:12], cphi, sphi, cth, sth, w_ref if heave else 0.0,
                                          q_ref,
                                          heave, vehicle, ctrl, work, pair)
        row[Column.Z_REF], row[Column.THETA_REF], row[Column.W_REF], row[Column.Q_REF] = z_ref, theta_ref, w_ref, q_ref
        row[Column.V_VERTICAL] = v
        commands[2], commands[3] = pair[0], pair[1]
    if leg[LegRow.HORIZONTAL_THRUST] == 1.0:
        commands[0], commands[1] = external[External.THRUST], external[External.THRUST + 1]
        row[Column.GUIDANCE_PHASE], row[Column.V_HORIZONTAL] = NO_PHASE, np.nan
        return
    u_ref, r_ref, psi_ref, path_error, phase = horizontal_references(int(leg[LegRow.HORIZONTAL_MODE]), state, leg,
                                                                     leg_data, memory, current, dt, ctrl, external)
    row[Column.U_REF], row[Column.R_REF], row[Column.PSI_REF] = u_ref, r_ref, psi_ref
    row[Column.CROSS_TRACK] = path_error
    row[Column.GUIDANCE_PHASE] = phase
    row[Column.V_HORIZONTAL] = horizontal_velocity_control(state[State.Z], state[6:12], cphi, sphi, cth, sth, u_ref,
                                                           r_ref,
                                                      vehicle, ctrl, work, pair)
    commands[0], commands[1] = pair[0], pair[1]


@kernel
def safe_commands(nav, settings, memory, period, vehicle, ctrl, work, commands):
    """The safe action after an abort: all thrust off, or surface at 0.3 m/s with what still works."""
    for k in range(4):
        commands[k] = 0.0
    if settings[Settings.SAFE_SURFACE] == 1.0:
        cphi, sphi = np.cos(nav[State.PHI]), np.sin(nav[State.PHI])
        cth, sth = np.cos(nav[State.THETA]), np.sin(nav[State.THETA])
        pair = work[6]
        q_ref, memory[Memory.INT_THETA] = pitch_reference(nav[State.THETA], 0.0, memory[Memory.INT_THETA], period, ctrl)
        vertical_velocity_control(nav[State.Z], nav[6:12], cphi, sphi, cth, sth, -0.3, q_ref, True, vehicle, ctrl, work,
                                  pair)
        commands[2], commands[3] = pair[0], pair[1]
        horizontal_velocity_control(nav[State.Z], nav[6:12], cphi, sphi, cth, sth, 0.0, 0.0, vehicle, ctrl, work, pair)
        commands[0], commands[1] = pair[0], pair[1]


@inline_kernel
def tick(t, row, nav, legs, leg_data, memory, nav_current, period, vehicle, ctrl, settings, control_work, commands,
         external, attitude_memo, supervisor, leg_sequence):
    if supervisor[SupervisorState.VERDICT] == SAFE:
        control_tick(t, nav, legs[int(leg_sequence[LegSequenceState.LEG])], leg_data, memory, nav_current, period,
                     vehicle, ctrl, control_work, row, commands, external, attitude_memo)
    else:
        for i in range(Column.U_REF, Column.V_HORIZONTAL + 1):
            row[i] = np.nan
        row[Column.GUIDANCE_PHASE] = NO_PHASE
        safe_commands(nav, settings, memory, period, vehicle, ctrl, control_work, commands)


BLOCK = Block(name="controllers", description="the leg's modes and the velocity controllers of eq. (12) (or the "
              "safe action): thrust commands", tick=tick,
              columns=tuple(field for field in Column if Column.U_REF <= field <= Column.V_HORIZONTAL))
