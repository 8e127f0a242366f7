"""A run's USBL fixes as a table (``MissionResult.usbl_fixes``, ``usbl_fixes.csv``): one row per interrogation
made, read from the run's USBL ping table (maresim.sim.tables.UsblPing, written by maresim.sim.usbl)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..sensing.usbl import UsblPositioning
from ..sim.tables import RANGE_STATUSES, UsblPing

#: The columns of the USBL fixes table, in order (docs/missions.md, "The USBL fixes").
USBL_FIX_COLUMNS = ("t_emit", "t_reply", "t_receive", "t_arrival", "status", "reflected", "range", "bearing_deg",
                    "elevation_deg", "fix_x", "fix_y", "fix_z", "x_true", "y_true", "z_true", "var_x", "cov_xy",
                    "var_y", "innovation", "x_transceiver", "y_transceiver", "z_transceiver")


def usbl_fixes_frame(pings: np.ndarray, made: int, positioning: UsblPositioning, period: float) -> pd.DataFrame:
    """The first ``made`` rows of the USBL ping table ``pings`` as the USBL fixes table (``period`` the control
    period, s).

    ``t_reply`` is when the vehicle's reply left it, and ``x_true`` ... its true position then (what the fix
    describes); ``t_receive`` when the reply reached the transceiver, ``x_transceiver`` ... where that was;
    ``t_arrival`` the control tick the fix reached the vehicle at; ``range``, ``bearing_deg``, ``elevation_deg``
    what the transceiver measured, ``fix_x`` ... the fix it computed and ``var_x``, ``cov_xy``, ``var_y`` the
    horizontal covariance it gave it (m^2); ``innovation`` the estimator's (normalised). NaN where there is none
    (a lost reply, one beyond range, one still travelling)."""
    rows = pings[:made]
    solved = ~np.isnan(rows[:, UsblPing.RANGE])
    received = np.where(solved, rows[:, UsblPing.RECEIVE_TIME], np.nan)
    transceiver = positioning.transceiver
    labels = np.array(RANGE_STATUSES, dtype=object)
    return pd.DataFrame({
        "t_emit": rows[:, UsblPing.EMIT_TIME], "t_reply": np.where(solved, rows[:, UsblPing.REPLY_LEAVES], np.nan),
        "t_receive": received, "t_arrival": np.where(solved, rows[:, UsblPing.ARRIVAL_TICK] * period, np.nan),
        "status": labels[rows[:, UsblPing.STATUS].astype(int)], "reflected": rows[:, UsblPing.REFLECTED] == 1.0,
        "range": rows[:, UsblPing.RANGE], "bearing_deg": np.degrees(rows[:, UsblPing.BEARING]),
        "elevation_deg": np.degrees(rows[:, UsblPing.ELEVATION]),
        **{f"fix_{axis}": np.where(solved, rows[:, UsblPing.FIX + i], np.nan) for i, axis in enumerate("xyz")},
        **{f"{axis}_true": np.where(solved, rows[:, UsblPing.REPLY_TRUE + i], np.nan)
           for i, axis in enumerate("xyz")},
        **{name: np.where(solved, rows[:, UsblPing.FIX_COVARIANCE + i], np.nan)
           for i, name in enumerate(("var_x", "cov_xy", "var_y"))},
        "innovation": rows[:, UsblPing.INNOVATION],
        "x_transceiver": transceiver.position[0] + received * transceiver.velocity[0],
        "y_transceiver": transceiver.position[1] + received * transceiver.velocity[1],
        "z_transceiver": np.where(solved, transceiver.position[2], np.nan),
    }, columns=list(USBL_FIX_COLUMNS))
