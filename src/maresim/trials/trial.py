"""A trial: a vehicle's own log as maresim's channels, on the log's own time base, and where it came from."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from ..errors import InputError, describe_value
from ..sim.log_units import LOG_UNITS


@dataclasses.dataclass(frozen=True)
class TrialSource:
    """Where a trial came from: the file read, its format (``maresim run``, ``maresim log``, ``csv``,
    ``parquet``, ``imc``), and for each channel what it was read from (the log's column with its unit and
    scale, or the IMC message and field); ``time_origin`` is the log's time (s) at the trial's t = 0 (0 when
    the log's own times are kept: IMC logs count from their first message, UNIX time)."""

    path: str
    format: str
    columns: dict[str, str]
    time_origin: float = 0.0
    column_map: str | None = None


@dataclasses.dataclass(frozen=True, eq=False)
class Trial:
    """A vehicle's log read by :func:`maresim.trials.read`. ``data`` is a pandas DataFrame, one row per time
    of the log (column ``t``, s, never decreasing), with maresim's log column names in SI units and radians
    (``data.attrs["units"]``); a channel is NaN at the times its sensor did not sample (each keeps its own
    rate: nothing is resampled or filled)."""

    name: str
    data: pd.DataFrame
    source: TrialSource

    @property
    def channels(self) -> tuple[str, ...]:
        """The trial's channels besides ``t``."""
        return tuple(name for name in self.data.columns if name != "t")

    def samples(self, channel: str) -> pd.DataFrame:
        """The times ``channel`` was sampled and its values there (its NaN rows dropped), as ``t`` and it."""
        values = self.data[channel]
        kept = values.notna().to_numpy()
        return pd.DataFrame({"t": self.data["t"].to_numpy()[kept], channel: values.to_numpy()[kept]})


def checked_time(t: np.ndarray, where: str, column: str, rows: str = "row", unit: str = "s") -> None:
    """Refuse a time column (``column`` of the log ``where``, its values ``t`` in ``unit``) with a missing value
    or one that goes backwards, naming the row (``rows`` ``line`` counts a CSV's lines, header 1) and the
    values."""
    first = 2 if rows == "line" else 0
    unit = f" {unit}" if unit else ""
    if len(t) == 0:
        raise InputError([f"column {column!r} (t): no rows; expected at least one sample"], source=where)
    missing = np.flatnonzero(~np.isfinite(t))
    if missing.size:
        k = int(missing[0])
        raise InputError([f"column {column!r} (t): {rows} {k + first} = {describe_value(float(t[k]))}; expected a "
                          f"finite time at every row"], source=where)
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = int(back[0]) + 1
        raise InputError([f"column {column!r} (t): {rows} {k + first} = {float(t[k])!r}{unit} comes before "
                          f"{rows} {k - 1 + first} = {float(t[k - 1])!r}{unit}; expected times that never go "
                          f"backwards"], source=where)


def with_units(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with each column's unit in ``attrs["units"]`` (maresim.sim.log_units.LOG_UNITS)."""
    frame.attrs["units"] = {name: LOG_UNITS[name] for name in frame.columns}
    return frame
