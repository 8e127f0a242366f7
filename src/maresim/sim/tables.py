"""The shapes of a run's tables: the columns of the tick log and the rows of the estimator's latency
history. Plain Python, so that sizing a run at validation does not load the compiled loop."""

from __future__ import annotations

from ..layout import Layout
from ..navigation.registry import COVARIANCE_CAPACITY, STATE_CAPACITY

#: The log's columns, in order: one row per controller tick (SI units, radians; README "The main job").
LOG_COLUMNS = (
    "t", "leg", "horizontal_mode", "vertical_mode",
    "x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
    "u_ref", "w_ref", "q_ref", "r_ref", "psi_ref", "z_ref", "theta_ref",
    "cross_track", "guidance_phase", "V_vertical", "V_horizontal",
    "f_port", "f_starboard", "f_fore", "f_aft",
    "f_port_cmd", "f_starboard_cmd", "f_fore_cmd", "f_aft_cmd",
    "current_x", "current_y",
    "x_est", "y_est", "vx_est", "vy_est", "current_x_est", "current_y_est", "sigma_x", "sigma_y",
    "fix_x", "fix_y", "fix_status", "fix_innovation", "fix_outlier", "supervisor",
)
LOG_WIDTH = len(LOG_COLUMNS)

#: Columns of a row of the estimator's latency history (stored block by block: closed_loop.new_run):
#: the true position at the tick, the estimator's state and covariance (row-major) before it, and the water
#: velocity it was predicted with. The estimator's blocks are as large as the largest estimator's.
HISTORY = Layout("history", H_TRUTH=2, H_STATE=STATE_CAPACITY, H_COVARIANCE=COVARIANCE_CAPACITY, H_INPUT=2)
HISTORY_WIDTH = HISTORY.size
