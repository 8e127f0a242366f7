"""The legs of a mission as a float table the compiled loop reads: one row per leg, NaN where unset."""

from __future__ import annotations

from ..guidance.circle import CIRCLE_LAWS  # noqa: F401  (the leg table's codes of the circle laws)
from ..mission.schema import HORIZONTAL_MODES, VERTICAL_MODES

# Mode codes: positions in the mission format's mode tuples.
V_VELOCITY, V_HEAVE, V_DEPTH, V_PITCH = (VERTICAL_MODES.index(m) for m in ("velocity", "heave", "depth", "pitch"))
H_VELOCITY, H_HEADING, H_LINE, H_CIRCLE, H_GOTO = (
    HORIZONTAL_MODES.index(m) for m in ("velocity", "heading", "line", "circle", "goto")
)
DEPTH_CONTROLLERS = ("pi", "backstepping")
CIRCLE_DIRECTIONS = {"ccw": 1.0, "cw": -1.0}

# Columns of a leg row.
VERTICAL_MODE = 0
DEPTH_CONTROLLER = 1  # 0 PI (controller 2), 1 backstepping (controller 1)
HORIZONTAL_MODE = 2
CIRCLE_LAW = 3  # 0 paper, 1 feedforward
W_REF = 4  # m/s
Q_REF = 5  # rad/s
DEPTH = 6  # m; NaN: hold the depth at the start of the leg
PITCH = 7  # rad
SPEED = 8  # u or u_ref, m/s
YAW_RATE = 9  # r_ref, rad/s (velocity mode)
HEADING = 10  # rad
POINT_X, POINT_Y = 11, 12  # line start, circle centre, go-to target
END_X, END_Y = 13, 14  # line end
RADIUS = 15
DIRECTION = 16  # +1 ccw, -1 cw
TOLERANCE = 17  # go-to arrival distance
UNTIL_TIME = 18  # s since the leg began
UNTIL_DEPTH = 19  # m
UNTIL_ARRIVED = 20  # 1 when set
UNTIL_LAPS = 21
LEG_WIDTH = 22
