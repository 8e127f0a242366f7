"""The plant: state layout, the right-hand side of eq. (4) with kinematics, and the RK4 step.

State vector (16): eta = [x y z phi theta psi] (0-5), v_r = [u v w p q r] relative to the water
(6-11), thrust state of port, starboard, fore, aft (12-15). Parameters travel as the packed vector
of :mod:`maresim.model.packed`. Between two plant steps the saturated
thrust command and the efficiencies are held constant (they change only at control ticks).
"""

from __future__ import annotations

import numpy as np
from ..compiled import inline_kernel, kernel

from .current import current_at
from .dynamics import coriolis_vector, damping_vector, restoring_vector
from .kinematics import pose_rate
from .packed import VehicleParams
from .state import STATE_NAMES, State  # noqa: F401  (STATE_NAMES re-exported)
from .thrusters import thrust_response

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
def state_derivative(t, state, saturated_thrust, efficiency, current_times, current_velocities, params,
                     work, out):
    """out = d(state)/dt: eq. (4) solved for v_r_dot, the kinematics, and the thrust lag.

    ``params`` is the packed vehicle (:mod:`maresim.model.packed`); ``work`` a (>= 4, 16) scratch array;
    ``saturated_thrust`` and ``efficiency`` are (4,).
    """
    current = work[0][12:15]
    cphi, sphi = np.cos(state[State.PHI]), np.sin(state[State.PHI])
    cth, sth = np.cos(state[State.THETA]), np.sin(state[State.THETA])
    cpsi, spsi = np.cos(state[State.PSI]), np.sin(state[State.PSI])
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


@kernel
def rk4_step(t, h, state, saturated_thrust, efficiency, current_times, current_velocities, params, work, out):
    """Classical fourth-order Runge-Kutta step of length h from (t, state) into ``out``.

    ``work`` is a (WORKSPACE_ROWS, 16) scratch array. Thrusters without lag are set to their
    saturated command at the end of the step, so the state always holds the thrust in effect.
    """
    k1, k2, k3, k4, stage = work[4], work[5], work[6], work[7], work[8]
    scratch = work[0:4]
    state_derivative(t, state, saturated_thrust, efficiency, current_times, current_velocities, params, scratch, k1)
    for i in range(STATE_SIZE):
        stage[i] = state[i] + 0.5 * h * k1[i]
    state_derivative(t + 0.5 * h, stage, saturated_thrust, efficiency, current_times, current_velocities, params,
                     scratch, k2)
    for i in range(STATE_SIZE):
        stage[i] = state[i] + 0.5 * h * k2[i]
    state_derivative(t + 0.5 * h, stage, saturated_thrust, efficiency, current_times, current_velocities, params,
                     scratch, k3)
    for i in range(STATE_SIZE):
        stage[i] = state[i] + h * k3[i]
    state_derivative(t + h, stage, saturated_thrust, efficiency, current_times, current_velocities, params,
                     scratch, k4)
    sixth = h / 6.0
    for i in range(STATE_SIZE):
        out[i] = state[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    for k in range(4):
        if params[VehicleParams.TIME_CONSTANT + k] <= 0.0:
            out[12 + k] = saturated_thrust[k]
