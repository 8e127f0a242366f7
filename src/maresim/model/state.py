"""The plant's state vector, by name: ``state[State.PSI]`` is the yaw (plain Python, so that the log's columns
are known without loading the compiled plant)."""

from __future__ import annotations

from ..layout import Fields


class State(Fields):
    """The plant's state (16): eta = [x y z phi theta psi] (NED position, m, and Euler angles, rad), v_r =
    [u v w p q r] relative to the water (body axes, m/s and rad/s), then the thrust of each thruster (N, its
    first-order lag), in the order port, starboard, fore, aft."""

    X = 1
    Y = 1
    Z = 1
    PHI = 1
    THETA = 1
    PSI = 1
    U = 1
    V = 1
    W = 1
    P = 1
    Q = 1
    R = 1
    THRUST_PORT = 1
    THRUST_STARBOARD = 1
    THRUST_FORE = 1
    THRUST_AFT = 1


#: The state's names, in order (``x`` ... ``thrust_aft``).
STATE_NAMES = tuple(field.name.lower() for field in State)
#: The pose and velocity through the water (the first 12 slots; the log's true state).
POSE_AND_VELOCITY = STATE_NAMES[:State.R + 1]
#: Their slots in the state vector, and those of the thrusts after them.
POSE_AND_VELOCITY_SLOTS = slice(int(State.X), int(State.R) + 1)
THRUST_SLOTS = slice(int(State.THRUST_PORT), int(State.THRUST_AFT) + 1)
