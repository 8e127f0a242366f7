"""Trials from tables: maresim's own run folders and logs (read by maresim.flight.log_parts.StoredLog, the one
reader of a run's log), and any CSV or Parquet file, named as maresim's log or through a column map."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError, describe_value
from ..flight.run_folder import LOG_NAME
from ..sim.log_units import LOG_UNITS
from .column_map import ColumnMap
from .trial import TrialSource, checked_time, with_units

#: The cells of a CSV that mean "not sampled at this time" (pandas' wider default, "n/a", "NULL", "None" ...,
#: would hide a logger's error text as a missing sample).
NOT_SAMPLED = ["", "nan", "NaN", "NAN"]
#: Suffixes read as CSV and as Parquet.
CSV_SUFFIXES, PARQUET_SUFFIXES = (".csv",), (".parquet", ".pq")


def is_table(path: Path) -> bool:
    """Whether ``path`` is read here: a run folder, a log folder of parts, a CSV or Parquet file."""
    return path.is_dir() or path.suffix.lower() in CSV_SUFFIXES + PARQUET_SUFFIXES


def read_table(path: Path, column_map: ColumnMap | None) -> tuple[pd.DataFrame, TrialSource]:
    """The table at ``path`` as a trial's data and source: through ``column_map`` when given (its channels,
    ``t`` first), else every column, each of which must be one of maresim's log columns."""
    raw, form, rows = _raw_table(path)
    where = str(path)
    if column_map is not None:
        if column_map.imc is not None and not column_map.columns:
            raise InputError([f"{column_map.origin} has only an [imc] table; expected [columns] for a {form} file"],
                             source=where)
        data, columns = _mapped(raw, column_map, where, rows)
    else:
        data, columns = _named(raw, where, rows)
    source = TrialSource(where, form, columns, column_map=None if column_map is None else column_map.origin)
    return with_units(data), source


def _raw_table(path: Path) -> tuple[pd.DataFrame, str, str]:
    """The table as read (no conversion), its format and how its rows are counted in errors."""
    from ..flight.log_parts import RUN_METADATA, StoredLog, part_files

    if path.is_dir():
        if (path / LOG_NAME).exists():
            return _stored(StoredLog(path / LOG_NAME)), "maresim run", "row"
        if part_files(path):
            return _stored(StoredLog(path)), "maresim log", "row"
        raise InputError([f"a folder without {LOG_NAME} or log parts; expected a run folder, a log folder, or a CSV, "
                          f"Parquet or IMC (Data.lsf, Data.lsf.gz) file"], source=str(path))
    if not path.exists():
        raise InputError(["does not exist"], source=str(path))
    suffix = path.suffix.lower()
    try:
        if suffix in CSV_SUFFIXES:
            return pd.read_csv(path, keep_default_na=False, na_values=NOT_SAMPLED), "csv", "line"
        import pyarrow.parquet as pq

        if RUN_METADATA.encode() in (pq.read_schema(path).metadata or {}):
            return _stored(StoredLog(path)), "maresim log", "row"
        return pd.read_parquet(path), "parquet", "row"
    except InputError:
        raise
    except Exception as exc:  # pandas' and pyarrow's own errors for a damaged or foreign file
        raise InputError([f"cannot be read as {suffix.lstrip('.').upper()}: {exc}"], source=str(path)) from None


def _stored(log) -> pd.DataFrame:
    table = log.table()
    return pd.DataFrame({name: [] for name in log.columns}) if table is None else table.to_pandas()


def _mapped(raw: pd.DataFrame, column_map: ColumnMap, where: str, rows: str) -> tuple[pd.DataFrame, dict]:
    if "t" not in column_map.columns:
        raise InputError([f"{column_map.origin} maps no column to t; expected t = \"the log's time column\" (s, "
                          f"or with its unit)"], source=where)
    names = ["t", *(name for name in column_map.columns if name != "t")]
    data = {}
    for name in names:
        entry = column_map.columns[name]
        if entry.column not in raw.columns:
            raise InputError([f"column {entry.column!r} ({name} in {column_map.origin}) is not in the log; expected "
                              f"one of {_listed(raw.columns)}"], source=where)
        values = _numbers(raw[entry.column], entry.column, name, where, rows)
        if name == "t":  # checked as the log has it, in its own unit
            checked_time(values, where, entry.column, rows, entry.unit if entry.scale == 1.0 else "")
        data[name] = values * entry.factor
    return pd.DataFrame(data), {name: column_map.columns[name].describe() for name in names}


def _named(raw: pd.DataFrame, where: str, rows: str) -> tuple[pd.DataFrame, dict]:
    from ..sim.closed_loop import LOG_CATEGORIES

    if "t" not in raw.columns:
        raise InputError([f"no column 't' (the time, s) among {_listed(raw.columns)}; expected maresim's log columns, "
                          f"or a column map (columns=) naming the log's own"], source=where)
    unknown = [name for name in raw.columns if name not in LOG_UNITS]
    if unknown:
        raise InputError([f"column {unknown[0]!r} is not one of maresim's log columns; expected maresim's names "
                          f"(docs/trials.md), or a column map (columns=) naming the log's own"], source=where)
    data = {}
    for name in raw.columns:
        if name in LOG_CATEGORIES:
            data[name] = _labels(raw[name], name, LOG_CATEGORIES[name], where, rows)
        else:
            data[name] = _numbers(raw[name], name, name, where, rows)
    checked_time(data["t"], where, "t", rows)
    return pd.DataFrame(data), {name: name for name in raw.columns}


def _numbers(column: pd.Series, label: str, name: str, where: str, rows: str) -> np.ndarray:
    """A column's values as floats, NaN where it is empty; a value that is not a number is refused."""
    values = pd.to_numeric(column, errors="coerce")
    bad = np.flatnonzero(values.isna().to_numpy() & column.notna().to_numpy())
    if bad.size:
        k = int(bad[0])
        raise InputError([f"column {label!r} ({name}): {rows} {k + (2 if rows == 'line' else 0)} = "
                          f"{describe_value(column.iloc[k])} is not a number; expected numbers (an empty cell where "
                          f"the sensor did not sample)"], source=where)
    return values.to_numpy(dtype=float)


def _labels(column: pd.Series, name: str, labels: tuple[str, ...], where: str, rows: str) -> pd.Categorical:
    """A categorical column as a pandas Categorical of all its labels; a label maresim does not have is refused."""
    text = column.astype(object)
    bad = np.flatnonzero(column.notna().to_numpy() & ~text.isin(labels).to_numpy())
    if bad.size:
        k = int(bad[0])
        raise InputError([f"column {name!r}: {rows} {k + (2 if rows == 'line' else 0)} = "
                          f"{describe_value(text.iloc[k])}; expected one of {', '.join(labels)}"], source=where)
    return pd.Categorical(text, categories=list(labels))


def _listed(columns, most: int = 12) -> str:
    names = [str(name) for name in columns]
    return ", ".join(names[:most]) + (f" ... ({len(names)} in all)" if len(names) > most else "")
