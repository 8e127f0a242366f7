"""A run's LBL ranges as a table (``MissionResult.ranges``, ``ranges.csv``): one row per interrogation made, read
from the run's ping table (maresim.sim.tables.Ping, written by maresim.sim.ranging)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..sim.tables import RANGE_STATUSES, Ping

#: The columns of the ranges table, in order (docs/missions.md, "The ranges").
RANGE_COLUMNS = ("beacon", "t_emit", "t_receive", "range", "true_range", "predicted", "innovation", "status",
                 "x_emit", "y_emit", "z_emit", "x_receive", "y_receive", "z_receive")


def ranges_frame(pings: np.ndarray, made: int, positioning) -> pd.DataFrame:
    """The first ``made`` rows of the ping table ``pings`` as the ranges table of an LBL ``positioning``.

    ``true_range`` is half the vehicle's true path to the beacon and back, (|p(t_e) - b| + |p(t_r) - b|) / 2 (the
    range an instrument without error would measure in water of a constant, known sound speed); ``range`` what the
    vehicle measured; ``predicted`` and ``innovation`` (normalised) the estimator's; NaN where there is none (a lost
    reply, one beyond range, one still travelling)."""
    rows = pings[:made]
    beacons = np.array([beacon.position for beacon in positioning.beacons], dtype=float).reshape(-1, 3)
    index = rows[:, Ping.BEACON].astype(int)
    emitted = rows[:, Ping.EMIT_TRUE:Ping.EMIT_TRUE + 3]
    received = np.where(np.isnan(rows[:, [Ping.RECEIVE_TIME]]), np.nan, rows[:, Ping.RECEIVE_TRUE:Ping.RECEIVE_TRUE + 3])
    where = beacons[index]
    true_range = 0.5 * (np.linalg.norm(emitted - where, axis=1) + np.linalg.norm(received - where, axis=1))
    names = np.array([beacon.name for beacon in positioning.beacons], dtype=object)
    labels = np.array(RANGE_STATUSES, dtype=object)
    return pd.DataFrame({
        "beacon": names[index], "t_emit": rows[:, Ping.EMIT_TIME], "t_receive": rows[:, Ping.RECEIVE_TIME],
        "range": rows[:, Ping.RANGE], "true_range": true_range, "predicted": rows[:, Ping.PREDICTED],
        "innovation": rows[:, Ping.INNOVATION], "status": labels[rows[:, Ping.STATUS].astype(int)],
        "x_emit": emitted[:, 0], "y_emit": emitted[:, 1], "z_emit": emitted[:, 2],
        "x_receive": received[:, 0], "y_receive": received[:, 1], "z_receive": received[:, 2],
    }, columns=list(RANGE_COLUMNS))
