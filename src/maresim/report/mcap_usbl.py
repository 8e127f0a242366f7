"""The USBL fixes of a run as the Foxglove export (maresim.report.mcap_export) draws them: the fixes the transceiver
solved, read from the run's USBL fixes table, and each fix's error ellipse.

A run on USBL (``[positioning] kind = "usbl"``) writes, per fix solved (a row of its USBL fixes table with a fix:
the reply reached the transceiver, whatever the estimator then made of it), at the fix's computation (``t_receive``,
the reply's reception at the head):

- ``/navigation/usbl`` (JSON): the row's figures (NED, m; degrees; the covariance in m^2);
- ``/navigation/usbl_scene`` (SceneUpdate): entity ``usbl-transceiver``, a sphere where the head was then, and
  entity ``usbl-fix``, the fix's ellipse of USBL_ELLIPSE_PROBABILITY in the horizontal plane at the fix's depth
  with a line from the head to the fix, coloured by the fix's status. Each replaces the previous one's.

The ellipse of a fix with horizontal covariance P (``var_x``, ``cov_xy``, ``var_y``) is the set
``d^T P^-1 d = c^2`` with ``c^2 = -2 ln(1 - p)``, the chi-square quantile of 2 degrees of freedom at ``p``
(p = 0.95: c = 2.448): its axes are P's eigenvectors, of half-lengths c sqrt(eigenvalue).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import InputError

#: The USBL fixes file of a run folder (maresim.flight.run_folder.USBL_FIXES_NAME).
USBL_FIXES_FILE = "usbl_fixes.csv"
#: Written at each fix solved: columns of the run's USBL fixes table (maresim.flight.usbl_fixes.USBL_FIX_COLUMNS),
#: ``t`` the fix's computation (the reply's reception at the transceiver).
USBL_CHANNEL = ("/navigation/usbl", ("t_emit", "t_reply", "t_arrival", "status", "reflected", "range",
                                     "bearing_deg", "elevation_deg", "fix_x", "fix_y", "fix_z", "var_x", "cov_xy",
                                     "var_y", "innovation"))
USBL_SCENE_TOPIC = "/navigation/usbl_scene"
#: The columns a fix is placed by: its computation's time and where the transceiver then was (NED, m).
USBL_RECEPTION = ("t_receive", "x_transceiver", "y_transceiver", "z_transceiver")
#: The table's columns of booleans (its one column of labels is ``status``).
USBL_BOOLEAN_COLUMNS = ("reflected",)
USBL_UNITS = {"t_emit": "s", "t_reply": "s", "t_arrival": "s", "range": "m", "bearing_deg": "deg",
              "elevation_deg": "deg", "fix_x": "m", "fix_y": "m", "fix_z": "m", "var_x": "m^2", "cov_xy": "m^2",
              "var_y": "m^2"}
#: The probability the drawn ellipse holds (the fix's own covariance taken as the truth), its outline's points,
#: the transceiver's sphere's diameter (m), the colour of the transceiver, the thickness of the lines (m).
USBL_ELLIPSE_PROBABILITY, ELLIPSE_POINTS, TRANSCEIVER_SIZE = 0.95, 48, 2.0
TRANSCEIVER_COLOR, USBL_LINE_THICKNESS = (0.2, 0.9, 0.9, 1.0), 0.1


def ellipse_scale(probability: float = USBL_ELLIPSE_PROBABILITY) -> float:
    """c of the ellipse d^T P^-1 d = c^2 that holds ``probability`` of a 2-D normal: sqrt(-2 ln(1 - p))."""
    return math.sqrt(-2.0 * math.log1p(-probability))


def ellipse_outline(centre: Sequence[float], covariance: Sequence[float], scale: float,
                    points: int = ELLIPSE_POINTS) -> np.ndarray:
    """The closed outline (points + 1, 2) in NED (x, y) of d^T P^-1 d = scale^2 about ``centre``, with P from
    ``covariance`` = (var_x, cov_xy, var_y)."""
    var_x, cov_xy, var_y = covariance
    values, vectors = np.linalg.eigh(np.array([[var_x, cov_xy], [cov_xy, var_y]], float))
    angles = np.linspace(0.0, 2.0 * math.pi, points + 1)
    unit = np.stack([np.cos(angles), np.sin(angles)])  # the unit circle, scaled onto the axes and turned
    return np.asarray(centre, float)[:2] + (vectors @ (scale * np.sqrt(np.maximum(values, 0.0))[:, None] * unit)).T


def solved_fixes(table, source: str, name: str) -> dict[str, np.ndarray]:
    """The fixes of a run's USBL fixes ``table`` (a DataFrame, or usbl_fixes.csv read back) that the transceiver
    solved (``fix_x`` not NaN), in the order of their computation: the columns of USBL_CHANNEL and USBL_RECEPTION
    as numpy arrays (labels as objects), ``t`` the computation's time. InputError (``source``, the table's
    ``name``) for a table without those columns, a status not of RANGE_STATUSES, or a fix without its time or
    the transceiver's place."""
    from ..sim.tables import RANGE_STATUSES

    def refuse(problem: str) -> InputError:
        return InputError([f"{name} {problem}"], source=source)

    wanted = (*USBL_CHANNEL[1], *USBL_RECEPTION)
    missing = [column for column in wanted if column not in table.columns]
    if missing:
        raise refuse(f"has no column {', '.join(missing)}: not the USBL fixes table of a maresim run")
    status = table["status"].astype(str).to_numpy(dtype=object)
    unknown = np.flatnonzero(~np.isin(status, np.asarray(RANGE_STATUSES, dtype=object)))
    if unknown.size:
        raise refuse(f"row {int(unknown[0]) + 1}: status {status[unknown[0]]!r} is not one of "
                     f"{', '.join(RANGE_STATUSES)}")
    solved = np.flatnonzero(np.isfinite(table["fix_x"].to_numpy(dtype=float)))

    def column(key: str) -> np.ndarray:
        if key == "status":  # the table's one column of labels, read above
            return status[solved]
        values = table[key].to_numpy()[solved]
        if key in USBL_BOOLEAN_COLUMNS:
            return np.array([str(value).lower() == "true" for value in values], dtype=bool)
        return values.astype(float)

    columns = {key: column(key) for key in wanted}
    unplaced = solved[~np.all([np.isfinite(columns[key]) for key in USBL_RECEPTION], axis=0)]
    if unplaced.size:
        raise refuse(f"row {int(unplaced[0]) + 1}: a fix without its computation's time and the transceiver's "
                     f"position ({', '.join(USBL_RECEPTION)})")
    order = np.argsort(columns["t_receive"], kind="stable")
    return {"t": columns["t_receive"][order], **{key: values[order] for key, values in columns.items()}}
