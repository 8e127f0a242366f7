"""The unit of every column of the tick log (maresim.sim.tables.LOG_COLUMNS, MEASURED_COLUMNS and WAVE_COLUMNS), SI and radians.

``""`` marks a column without a unit: a leg index, a flag, or a categorical column (its labels are in
maresim.sim.closed_loop.LOG_CATEGORIES); ``"1"`` a dimensionless number. The Lyapunov functions are
1/2 e^T e over errors of mixed units (m/s and rad/s, or m and rad for backstepping): ``"mixed"``.
"""

from __future__ import annotations

from .tables import MEASURED_COLUMNS, STATE_COLUMNS, WAVE_COLUMNS

_COLUMNS_BY_UNIT = {
    "s": ("t",),
    "m": ("x", "y", "z", "z_ref", "cross_track", "x_est", "y_est", "sigma_x", "sigma_y", "fix_x", "fix_y"),
    "rad": ("phi", "theta", "psi", "psi_ref", "theta_ref"),
    "m/s": ("u", "v", "w", "u_ref", "w_ref", "current_x", "current_y", "vx_est", "vy_est", "current_x_est",
            "current_y_est", *WAVE_COLUMNS),
    "rad/s": ("p", "q", "r", "q_ref", "r_ref"),
    "N": ("f_port", "f_starboard", "f_fore", "f_aft", "f_port_cmd", "f_starboard_cmd", "f_fore_cmd", "f_aft_cmd"),
    "mixed": ("V_vertical", "V_horizontal"),
    "1": ("fix_innovation",),
    "": ("leg", "horizontal_mode", "vertical_mode", "guidance_phase", "fix_status", "fix_outlier", "supervisor"),
}
#: Column name -> unit; a measured column (MEASURED_COLUMNS, logged with noisy [sensors]) has its state's unit.
LOG_UNITS: dict[str, str] = {name: unit for unit, names in _COLUMNS_BY_UNIT.items() for name in names}
LOG_UNITS.update({measured: LOG_UNITS[name] for name, measured in zip(STATE_COLUMNS, MEASURED_COLUMNS)})


def units_of(columns: tuple[str, ...]) -> dict[str, str]:
    """The units of a log of ``columns``, in LOG_UNITS' order (a run's provenance lists its own columns)."""
    return {name: unit for name, unit in LOG_UNITS.items() if name in columns}
