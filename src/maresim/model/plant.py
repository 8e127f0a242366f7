"""The plant: state layout, the right-hand side of eq. (4) with kinematics, and the RK4 step.

State vector (16): eta = [x y z phi theta psi] (0-5), v_r = [u v w p q r] relative to the water
(6-11), thrust state of port, starboard, fore, aft (12-15). Parameters travel as the packed vector
of :mod:`maresim.model.packed`. Between two plant steps the saturated
thrust command and the efficiencies are held constant (they change only at control ticks).

Waves (:mod:`maresim.model.waves`) enter as a water velocity that varies in space and time (the state stays the
velocity relative to the water, v_r = v - [J^T v_w; 0]) and through the fluid's acceleration (:func:`wave_forces`);
with no wave component every step is the calm plant's, operation for operation.
"""

from __future__ import annotations

import numpy as np
from ..compiled import inline_kernel, kernel

from .current import current_at
from .dynamics import coriolis_vector, damping_vector, restoring_vector, submerged_fraction
from .kinematics import PITCH_SLOT, ROLL_SLOT, YAW_SLOT, cos_sin, earth_to_body, pose_rate
from .packed import VehicleParams
from .state import STATE_NAMES, State  # noqa: F401  (STATE_NAMES re-exported)
from .thrusters import thrust_response
from .vehicle import GRAVITY
from .waves import refresh_sea, sea_velocity

STATE_SIZE = len(State)
STATE_DESCRIPTIONS = (
    "north position", "east position", "depth", "roll", "pitch", "yaw",
    "surge velocity", "sway velocity", "heave velocity", "roll rate", "pitch rate", "yaw rate",
    "port thrust", "starboard thrust", "fore thrust", "aft thrust",
)
#: Rows of the workspace that :func:`rk4_step` needs: four stages, a stage state and force scratch.
WORKSPACE_ROWS = 10


def initial_state(position=(0.0, 0.0, 0.0), attitude=(0.0, 0.0, 0.0), velocity=(0.0, 0.0, 0.0),
                  angular_rate=(0.0, 0.0, 0.0), thrust=(0.0, 0.0, 0.0, 0.0)) -> np.ndarray:
    """A state vector from its parts (attitude in radians, velocities relative to the water)."""
    return np.concatenate([position, attitude, velocity, angular_rate, thrust]).astype(float)


@inline_kernel
def state_derivative(t, state, saturated_thrust, efficiency, current_times, current_velocities, params, work, out):
    """out = d(state)/dt in calm water: eq. (4) solved for v_r_dot, the kinematics, and the thrust lag.

    ``params`` is the packed vehicle (:mod:`maresim.model.packed`); ``work`` a (>= 4, 16) scratch array;
    ``saturated_thrust`` and ``efficiency`` are (4,).
    """
    cphi, sphi = np.cos(state[State.PHI]), np.sin(state[State.PHI])
    cth, sth = np.cos(state[State.THETA]), np.sin(state[State.THETA])
    cpsi, spsi = np.cos(state[State.PSI]), np.sin(state[State.PSI])
    _derivative_at(t, state, saturated_thrust, efficiency, current_times, current_velocities, params, cphi, sphi,
                   cth, sth, cpsi, spsi, work, out)


@inline_kernel
def _derivative_at(t, state, saturated_thrust, efficiency, current_times, current_velocities, params, cphi, sphi,
                   cth, sth, cpsi, spsi, work, out):
    """:func:`state_derivative` from the attitude's cosines and sines."""
    current = work[0][12:15]
    current_at(t, current_times, current_velocities, current)
    pose_rate(cphi, sphi, cth, sth, cpsi, spsi, state[6:12], current, out[0:6])
    velocity_rate(state, saturated_thrust, efficiency, params, cphi, sphi, cth, sth, work, out)


@inline_kernel
def velocity_rate(state, saturated_thrust, efficiency, params, cphi, sphi, cth, sth, work, out):
    """out[6:12] = v_r_dot, eq. (4) solved for it, and out[12:16] = the thrust lag, from the roll's and the
    pitch's cosines and sines: what :func:`state_derivative` computes besides the kinematics (it needs no
    current: the velocity is relative to the water). ``work`` rows 0-3 are its scratch (row 0's [12:15] is
    left alone)."""
    nu = state[6:12]
    forces = work[0]
    coriolis = work[1]
    damping = work[2]
    restoring = work[3]
    thrust_response(state[12:16], saturated_thrust, params, out[12:16], forces[6:10])
    coriolis_vector(nu, params, coriolis)
    damping_vector(nu, params, damping)
    restoring_vector(state[State.Z], cphi, sphi, cth, sth, params, restoring)
    for row in range(6):
        tau = 0.0
        for k in range(4):
            tau += params[VehicleParams.ALLOCATION + 4 * row + k] * efficiency[k] * forces[6 + k]
        forces[row] = tau - coriolis[row] - damping[row] - restoring[row]
    for row in range(6):
        acc = 0.0
        for col in range(6):
            acc += params[VehicleParams.MASS_INVERSE + 6 * row + col] * forces[col]
        out[6 + row] = acc


@inline_kernel
def sea_derivative(t, state, saturated_thrust, efficiency, current_times, current_velocities, sea, params, work, out):
    """:func:`state_derivative` in the waves sampled in ``sea`` (maresim.model.waves.SeaSample, refreshed by the
    caller): the wave velocity added to the current in the kinematics and :func:`wave_forces` to eq. (4).
    ``work`` rows 0-3 are its scratch (rows 1-3 [6:16] the waves')."""
    cphi, sphi = np.cos(state[State.PHI]), np.sin(state[State.PHI])
    cth, sth = np.cos(state[State.THETA]), np.sin(state[State.THETA])
    cpsi, spsi = np.cos(state[State.PSI]), np.sin(state[State.PSI])
    _derivative_at(t, state, saturated_thrust, efficiency, current_times, current_velocities, params, cphi, sphi,
                   cth, sth, cpsi, spsi, work, out)
    add_wave_terms(t, state, sea, params, cphi, sphi, cth, sth, cpsi, spsi, work, out)


@inline_kernel
def add_wave_terms(t, state, sea, params, cphi, sphi, cth, sth, cpsi, spsi, work, out):
    """The waves' part of :func:`sea_derivative`: the wave velocity (the expansion about ``sea``) added to the
    position's rate, and (M_RB + M_A)^-1 tau_w (:func:`wave_forces`) to v_r_dot; ``work`` rows 1-3 [6:16] its
    scratch."""
    velocity, acceleration, gradient, tau_w = work[1][6:9], work[1][9:12], work[2][6:15], work[3][6:12]
    sea_velocity(t, state[State.X], state[State.Y], state[State.Z], sea, velocity, acceleration, gradient)
    for j in range(3):
        out[j] += velocity[j]
    wave_forces(state, cphi, sphi, cth, sth, cpsi, spsi, out, velocity, acceleration, gradient, params, tau_w)
    for row in range(6):
        acc = 0.0
        for col in range(6):
            acc += params[VehicleParams.MASS_INVERSE + 6 * row + col] * tau_w[col]
        out[6 + row] += acc


@inline_kernel
def wave_forces(state, cphi, sphi, cth, sth, cpsi, spsi, pose_rate_out, velocity, acceleration, gradient, params, out):
    """out = tau_w, the generalised force of the waves' acceleration on eq. (4) written in v_r:

    (M_RB + M_A) v_r_dot = [the calm right-hand side at v_r] + tau_w,
    tau_w = M_F [a_b; 0] - M_RB [c_b; 0] - M_A [c_b - a_b - w x v_c; 0],

    a_b = J^T dv_w/dt (the water's acceleration of linear theory at the CB), c_b = J^T (dv_w/dt + grad(v_w)
    eta_dot(1:3)) (the rate of change of the water velocity along the vehicle's path), v_c = J^T v_w, w the body
    rates, M_F = [m_f I, -m_f S(r_b); m_f S(r_b), 0] the displaced water's mass at the CB (m_f = B / g, with the
    submerged fraction). The first term is the Froude-Krylov force (the wave's pressure gradient on the displaced
    volume), the last the added-mass reaction to the acceleration relative to the water's (Morison's inertia
    term); M_RB [c_b; 0] is what v_dot = v_r_dot + [c_b - w x v_c; 0] and C_RB independent of the linear velocity
    (Fossen 2021, eq. 3.63) leave of the rigid body's inertia. A vehicle held still (eta_dot = 0) is pushed by
    (m_f + A) a_b, Fossen 2021's (M_RB + M_A) on the fluid's body-frame acceleration for m = m_f, the Froude-Krylov
    and added-mass force of a small body (kL small; the field is taken at the CB, no moment from its gradient
    along the hull). Restoring terms are unchanged (g(eta) of the still water)."""
    path0, path1, path2 = acceleration[0], acceleration[1], acceleration[2]
    for l in range(3):
        path0 += gradient[l] * pose_rate_out[l]
        path1 += gradient[3 + l] * pose_rate_out[l]
        path2 += gradient[6 + l] * pose_rate_out[l]
    a0, a1, a2 = earth_to_body(cphi, sphi, cth, sth, cpsi, spsi, acceleration[0], acceleration[1], acceleration[2])
    c0, c1, c2 = earth_to_body(cphi, sphi, cth, sth, cpsi, spsi, path0, path1, path2)
    v0, v1, v2 = earth_to_body(cphi, sphi, cth, sth, cpsi, spsi, velocity[0], velocity[1], velocity[2])
    p, q, r = state[State.P], state[State.Q], state[State.R]
    y0 = c0 - a0 - (q * v2 - r * v1)
    y1 = c1 - a1 - (r * v0 - p * v2)
    y2 = c2 - a2 - (p * v1 - q * v0)
    mass = params[VehicleParams.MASS]
    fluid = (params[VehicleParams.BUOYANCY] * submerged_fraction(state[State.Z], params[VehicleParams.DIAMETER])
             / GRAVITY)
    gx, gy, gz = (params[VehicleParams.CENTER_OF_GRAVITY], params[VehicleParams.CENTER_OF_GRAVITY + 1],
                  params[VehicleParams.CENTER_OF_GRAVITY + 2])
    bx, by, bz = (params[VehicleParams.CENTER_OF_BUOYANCY], params[VehicleParams.CENTER_OF_BUOYANCY + 1],
                  params[VehicleParams.CENTER_OF_BUOYANCY + 2])
    out[0] = fluid * a0 - mass * c0
    out[1] = fluid * a1 - mass * c1
    out[2] = fluid * a2 - mass * c2
    out[3] = fluid * (by * a2 - bz * a1) - mass * (gy * c2 - gz * c1)
    out[4] = fluid * (bz * a0 - bx * a2) - mass * (gz * c0 - gx * c2)
    out[5] = fluid * (bx * a1 - by * a0) - mass * (gx * c1 - gy * c0)
    for row in range(6):
        out[row] -= (params[VehicleParams.ADDED_MASS + 6 * row] * y0 + params[VehicleParams.ADDED_MASS + 6 * row + 1] * y1
                     + params[VehicleParams.ADDED_MASS + 6 * row + 2] * y2)


@inline_kernel
def _stage(state, rate, factor, stage):
    """stage = state + factor * rate (an RK4 stage's state)."""
    for i in range(STATE_SIZE):
        stage[i] = state[i] + factor * rate[i]


@inline_kernel
def _combine(state, h, k1, k2, k3, k4, saturated_thrust, params, out):
    """out = state + h/6 (k1 + 2 k2 + 2 k3 + k4); thrusters without lag at their saturated command."""
    sixth = h / 6.0
    for i in range(STATE_SIZE):
        out[i] = state[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    for k in range(4):
        if params[VehicleParams.TIME_CONSTANT + k] <= 0.0:
            out[12 + k] = saturated_thrust[k]


@inline_kernel
def rk4_step(t, h, state, saturated_thrust, efficiency, current_times, current_velocities, waves, sea, params, work,
             out, memo):
    """Classical fourth-order Runge-Kutta step of length h from (t, state) into ``out``.

    ``work`` is a (WORKSPACE_ROWS, 16) scratch array; ``waves`` the wave table (none: calm water) and ``sea`` its
    sample (maresim.model.waves.SEA_SIZE); ``memo`` an attitude memo (maresim.model.kinematics.cos_sin; the calm
    step's first stage reads its angles through it). Thrusters without lag are set to their saturated command at
    the end of the step, so the state always holds the thrust in effect. In waves the step is :func:`rk4_step_in_waves`'s
    (a call: the calm step's code is what it was, operation for operation). Inlined into its callers: a call
    would take a reference count on each of its arrays every step, two more with the waves' (8 % of a calm step).
    The four stages are one loop over one inlined copy of the derivative (rows 4-7 of ``work`` are k1-k4), the
    same operations in the same order as four copies: the closed loop's code per tick outgrew the instruction
    cache, and a quarter of the plant's machine code is that much less to fetch (and to compile).
    """
    if waves.shape[0] > 0:
        rk4_step_in_waves(t, h, state, saturated_thrust, efficiency, current_times, current_velocities, waves, sea,
                          params, work, out)
        return
    stage = work[8]
    scratch = work[0:4]
    for k in range(4):  # a loop, not four copies of the derivative: a quarter of the machine code to fetch
        if k == 0:  # the attitude at the step's start: the memo's when the tick's blocks read the same angles
            at, stage_t = state, t
            cphi, sphi = cos_sin(memo, ROLL_SLOT, state[State.PHI])
            cth, sth = cos_sin(memo, PITCH_SLOT, state[State.THETA])
            cpsi, spsi = cos_sin(memo, YAW_SLOT, state[State.PSI])
        else:
            _stage(state, work[3 + k], h if k == 3 else 0.5 * h, stage)
            at, stage_t = stage, t + h if k == 3 else t + 0.5 * h
            cphi, sphi = np.cos(stage[State.PHI]), np.sin(stage[State.PHI])
            cth, sth = np.cos(stage[State.THETA]), np.sin(stage[State.THETA])
            cpsi, spsi = np.cos(stage[State.PSI]), np.sin(stage[State.PSI])
        _derivative_at(stage_t, at, saturated_thrust, efficiency, current_times, current_velocities, params, cphi, sphi,
                       cth, sth, cpsi, spsi, scratch, work[4 + k])
    _combine(state, h, work[4], work[5], work[6], work[7], saturated_thrust, params, out)


@kernel
def rk4_step_in_waves(t, h, state, saturated_thrust, efficiency, current_times, current_velocities, waves, sea,
                      params, work, out):
    """:func:`rk4_step` in the sea of ``waves``: the sea sampled again at the step's start when old
    (maresim.model.waves.refresh_sea), each stage's derivative :func:`sea_derivative`."""
    refresh_sea(t, state[State.X], state[State.Y], state[State.Z], waves, sea)
    stage = work[8]
    scratch = work[0:4]
    for k in range(4):  # as rk4_step's: one copy of the derivative
        if k > 0:
            _stage(state, work[3 + k], h if k == 3 else 0.5 * h, stage)
        sea_derivative(t if k == 0 else (t + h if k == 3 else t + 0.5 * h), state if k == 0 else stage,
                       saturated_thrust, efficiency, current_times, current_velocities, sea, params, scratch,
                       work[4 + k])
    _combine(state, h, work[4], work[5], work[6], work[7], saturated_thrust, params, out)
