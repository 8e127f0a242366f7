"""Sea trials: a vehicle's own logs read as maresim's channels (issue 21, section 1; docs/trials.md).

``maresim.trials.read(path, columns=None)`` reads maresim's run folders and logs, any CSV or Parquet file
(named as maresim's log, or through a column map: :mod:`.column_map`) and LSTS IMC logs (:mod:`.imc`), and
returns a :class:`Trial`. :func:`design_trials` (:mod:`.design`) writes the manoeuvre missions worth flying to
identify a vehicle. Comparing trials with the model and identifying its coefficients come next.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..flight.run_folder import CSV_NAME, LOG_NAME
from .column_map import ColumnMap, load_column_map
from .design import TrialDesign, design_trials
from .imc import is_imc, read_imc
from .tabular import is_table, read_table
from .trial import Trial, TrialSource


def read(path: str | os.PathLike[str], columns: str | os.PathLike[str] | Mapping[str, Any] | ColumnMap | None = None,
         *, name: str | None = None) -> Trial:
    """The trial logged at ``path``: a run folder or log of maresim's, a CSV or Parquet file, or an IMC log
    (``.lsf``, ``.lsf.gz``). ``columns`` is a column map (a TOML file, a dict of its structure, or a
    ColumnMap): required for a table not named as maresim's log, and for an IMC log's thrusters. ``name``
    defaults to the file's (a run folder's name; an IMC log's folder for ``Data.lsf``). Bad input raises
    InputError, one line naming the file, the column, the value and what was expected."""
    path = Path(path)
    if not path.exists():
        raise InputError(["does not exist"], source=str(path))
    column_map = columns if isinstance(columns, ColumnMap) or columns is None else load_column_map(columns)
    if is_imc(path):
        if column_map is not None and column_map.columns:
            raise InputError([f"{column_map.origin} has a [columns] table; an IMC log's channels are its messages "
                              f"(docs/trials.md): expected only [imc]"], source=str(path))
        data, source = read_imc(path, None if column_map is None else column_map.imc)
        source = dataclasses.replace(source, column_map=None if column_map is None else column_map.origin)
    elif is_table(path):
        data, source = read_table(path, column_map)
    else:
        raise InputError([f"unknown kind of log {path.name!r}; expected a run folder, a log folder, a .csv or "
                          f".parquet file, or an IMC log (.lsf, .lsf.gz)"], source=str(path))
    return Trial(name or _default_name(path), data, source)


def _default_name(path: Path) -> str:
    if path.is_dir() and path.name != LOG_NAME:
        return path.resolve().name
    if path.name in (LOG_NAME, CSV_NAME):  # a run's log: the run folder's name
        return path.resolve().parent.name
    stem = path.name.split(".")[0]
    return path.resolve().parent.name if stem == "Data" and is_imc(path) else stem


__all__ = ["ColumnMap", "Trial", "TrialDesign", "TrialSource", "design_trials", "load_column_map", "read"]
