"""The shapes of a run's tables: the columns of the tick log and the rows of the estimator's latency
history. Plain Python, so that sizing a run at validation does not load the compiled loop."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ..layout import Layout
from ..navigation.registry import COVARIANCE_CAPACITY, STATE_CAPACITY

if TYPE_CHECKING:
    from ..sensing.records import Sensors

#: The plant's pose (NED) and velocity through the water, in the plant's order: the true state's columns.
STATE_COLUMNS = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
#: The log's columns, in order: one row per controller tick (SI units, radians; README "The main job").
LOG_COLUMNS = (
    "t", "leg", "horizontal_mode", "vertical_mode",
    *STATE_COLUMNS,
    "u_ref", "w_ref", "q_ref", "r_ref", "psi_ref", "z_ref", "theta_ref",
    "cross_track", "guidance_phase", "V_vertical", "V_horizontal",
    "f_port", "f_starboard", "f_fore", "f_aft",
    "f_port_cmd", "f_starboard_cmd", "f_fore_cmd", "f_aft_cmd",
    "current_x", "current_y",
    "x_est", "y_est", "vx_est", "vy_est", "current_x_est", "current_y_est", "sigma_x", "sigma_y",
    "fix_x", "fix_y", "fix_status", "fix_innovation", "fix_outlier", "supervisor",
)
LOG_WIDTH = len(LOG_COLUMNS)
#: The navigation state the controllers read each tick, one column per column of STATE_COLUMNS (``z_meas`` is
#: the depth they read): x, y the estimate with [positioning] (else the truth), depth, attitude and rates with
#: the noise and bias of [sensors], u, v, w the estimator's model with [positioning] (else the truth). The log
#: has them after LOG_COLUMNS only when [sensors] adds noise or bias (log_columns).
MEASURED_COLUMNS = tuple(f"{name}_meas" for name in STATE_COLUMNS)
MEASURED_WIDTH = len(MEASURED_COLUMNS)


def logs_measured(sensors: Sensors) -> bool:
    """Whether the log of a mission with these ``[sensors]`` has MEASURED_COLUMNS: when depth, attitude or
    rates add noise or bias. Otherwise the controllers read the true depth, attitude and rates, and the log
    stays as it was (the golden logs): without [positioning] every column would repeat the truth, and with it
    the x, y read are the log's x_est, y_est (their u, v, w, the estimator's model's, are in Simulation.state)."""
    return not sensors.instruments_exact


def log_columns(sensors: Sensors) -> tuple[str, ...]:
    """The columns of the log of a mission with these ``[sensors]`` (see logs_measured)."""
    return LOG_COLUMNS + MEASURED_COLUMNS if logs_measured(sensors) else LOG_COLUMNS

#: Columns of a row of the estimator's latency history (stored block by block: closed_loop.new_run):
#: the true position at the tick, the estimator's state and covariance (row-major) before it, and the water
#: velocity it was predicted with. The estimator's blocks are as large as the largest estimator's.
HISTORY = Layout("history", H_TRUTH=2, H_STATE=STATE_CAPACITY, H_COVARIANCE=COVARIANCE_CAPACITY, H_INPUT=2)
HISTORY_WIDTH = HISTORY.size
