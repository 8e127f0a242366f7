"""The legs of a mission as a float table the compiled loop reads: one row per leg, NaN where unset."""

from __future__ import annotations

from ..guidance.circle import CIRCLE_LAWS  # noqa: F401  (the leg table's codes of the circle laws)
from ..layout import Layout
from ..mission.schema import HORIZONTAL_MODES, VERTICAL_MODES

# Mode codes: positions in the mission format's mode tuples.
V_VELOCITY, V_HEAVE, V_DEPTH, V_PITCH, V_EXTERNAL = (
    VERTICAL_MODES.index(m) for m in ("velocity", "heave", "depth", "pitch", "external")
)
H_VELOCITY, H_HEADING, H_LINE, H_CIRCLE, H_GOTO, H_EXTERNAL = (
    HORIZONTAL_MODES.index(m) for m in ("velocity", "heading", "line", "circle", "goto", "external")
)
DEPTH_CONTROLLERS = ("pi", "backstepping")
CIRCLE_DIRECTIONS = {"ccw": 1.0, "cw": -1.0}

#: A row of the leg table: one leg, NaN where the leg sets nothing.
LEG = Layout(
    "leg",
    VERTICAL_MODE=1,
    DEPTH_CONTROLLER=1,  # 0 PI (controller 2), 1 backstepping (controller 1)
    HORIZONTAL_MODE=1,
    CIRCLE_LAW=1,  # a position in CIRCLE_LAWS
    W_REF=1,  # m/s
    Q_REF=1,  # rad/s
    DEPTH=1,  # m; NaN: hold the depth at the start of the leg
    PITCH=1,  # rad
    SPEED=1,  # u or u_ref, m/s
    YAW_RATE=1,  # r_ref, rad/s (velocity mode)
    HEADING=1,  # rad
    POINT_X=1, POINT_Y=1,  # line start, circle centre, go-to target
    END_X=1, END_Y=1,  # line end
    RADIUS=1,
    DIRECTION=1,  # +1 ccw, -1 cw
    TOLERANCE=1,  # go-to arrival distance
    UNTIL_TIME=1,  # s since the leg began
    UNTIL_DEPTH=1,  # m
    UNTIL_ARRIVED=1,  # 1 when set
    UNTIL_LAPS=1,
    VERTICAL_THRUST=1,  # 1: an external vertical part sets the fore and aft thrusts itself
    HORIZONTAL_THRUST=1,  # 1: an external horizontal part sets the port and starboard thrusts itself
)
globals().update(LEG.offsets)  # VERTICAL_MODE, ...: the column offsets, as constants the kernels compile in
LEG_WIDTH = LEG.size
