"""Tick logs made up for the tests of metrics and figures, in the loop's own layout."""

from __future__ import annotations

import numpy as np

from maresim.sim.closed_loop import LOG_CATEGORIES, LOG_COLUMNS
from maresim.sim.log import TickLog

#: Columns the loop leaves NaN when nothing sets them: the references, the path error, and everything
#: the positioning and the estimator write (a run without [positioning]).
NAN_UNLESS_SET = {"u_ref", "w_ref", "q_ref", "r_ref", "psi_ref", "z_ref", "theta_ref", "cross_track",
                  *LOG_COLUMNS[LOG_COLUMNS.index("x_est"):LOG_COLUMNS.index("fix_status")],
                  "fix_innovation", "fix_outlier"}


def tick_log(rows: int, values: dict) -> TickLog:
    """A log of ``rows`` rows with ``values`` (column name -> array or number) set; NaN or 0 elsewhere."""
    data = np.zeros((rows, len(LOG_COLUMNS)))
    for index, name in enumerate(LOG_COLUMNS):
        data[:, index] = values[name] if name in values else (np.nan if name in NAN_UNLESS_SET else 0.0)
    unknown = set(values) - set(LOG_COLUMNS)
    if unknown:
        raise KeyError(f"not log columns: {sorted(unknown)}")
    return TickLog(columns=LOG_COLUMNS, data=data, categories=LOG_CATEGORIES)
