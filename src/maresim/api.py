"""maresim's Python API: load a mission, fly it with a seed and gains of your choice, read the flight as
pandas, and save it as ``maresim run`` does (docs/api.md).

It wraps :mod:`maresim.mission.loading` (the same validation and errors), :func:`maresim.flight.mission_run.fly`
and :class:`maresim.flight.simulation.Simulation`; nothing here prints, forks or exits.
"""

from __future__ import annotations

import dataclasses
import functools
import numbers
import os
import sys
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import InputError, SimulationError, describe_value
from .mission.loading import LoadedMission, mission_from_dict, overridden
from .mission.loading import load_mission as _load_file
from .missions import resolve_mission
from .output_folder import OutputFolder
from .flight import mission_run
from .sim.log_units import LOG_UNITS
from .flight.log_parts import StoredLog, column_names
from .flight.simulation import Simulation as _Simulation
from .sim.log import TickLog

if TYPE_CHECKING:
    import pandas as pd

    from .sim.legs import LegInfo

#: How a mission given as a dict is named in messages.
DICT_SOURCE = "mission (dict)"


def load_mission(mission: str | os.PathLike[str] | Mapping[str, Any]) -> LoadedMission:
    """A validated mission from a mission file's path (or a shipped mission's name, ``"paper/line"``:
    ``maresim missions`` lists them), or from a dict with the file's structure (relative vehicle paths then
    from the working directory). Bad input raises :class:`~maresim.errors.InputError` listing every
    problem, as ``maresim validate`` does."""
    if isinstance(mission, (str, os.PathLike)):
        return _load_file(resolve_mission(mission))
    if isinstance(mission, Mapping):
        return mission_from_dict(dict(mission), source=DICT_SOURCE, base_dir=None)
    raise InputError([f"mission = {describe_value(mission)}: must be the path of a mission file or a dict with "
                      f"its structure"])


def fly(mission: LoadedMission | str | os.PathLike[str] | Mapping[str, Any], *, seed: int | None = None,
        gains: Mapping[str, Any] | None = None) -> FlightResult:
    """Fly ``mission`` (loaded, or as :func:`load_mission` takes it) and return the flight.

    ``seed`` replaces the mission's seed (as ``maresim run --seed``); ``gains`` ({section: {key:
    value}}, the gains file's structure) is layered over the mission's ``[gains]``; the result is
    validated again (InputError naming e.g. ``gains.line.K_pd``). A run the integrator stops raises
    :class:`~maresim.errors.SimulationError` whose ``partial`` is the :class:`FlightResult` up to then.
    """
    return _flight(lambda: mission_run.fly(_prepared(mission, seed, gains, "fly()")))


def run(mission: LoadedMission | str | os.PathLike[str] | Mapping[str, Any], out: str | os.PathLike[str] | OutputFolder,
        *, seed: int | None = None, gains: Mapping[str, Any] | None = None, csv: bool = False,
        plots: bool = True) -> FlightResult:
    """Fly ``mission`` into the folder ``out`` as ``maresim run`` does, a chunk at a time: the log is written
    as it is flown (``log.parquet``, a folder of parts), so memory does not grow with the mission, and a
    killed run leaves what it flew. The result's log is read from the folder when asked
    (:meth:`FlightResult.read_log`, :meth:`FlightResult.log_chunks`). ``seed`` and ``gains`` as for :func:`fly`;
    a run the integrator stops raises SimulationError after writing what was flown."""
    target = _checked_folder("out", out, "run()")
    loaded = _prepared(mission, seed, gains, "run()")
    return _flight(lambda: mission_run.fly_to_folder(loaded, target, csv=csv, plots=plots)[0])


def _checked_folder(name: str, folder, caller: str) -> OutputFolder | Path:
    """``folder`` as an OutputFolder or a Path; InputError for anything but those, a str or an os.PathLike."""
    if isinstance(folder, OutputFolder):
        return folder
    if not isinstance(folder, (str, os.PathLike)):
        raise InputError([f"{name} = {describe_value(folder)}: must be a folder's path (a str or a pathlib.Path) "
                          f"or an OutputFolder"], source=caller)
    return Path(folder)


def _checked_columns(columns, caller: str) -> list | None:
    """``columns`` of read_log and log_chunks as a list: None, or an iterable of names other than a string
    (whose letters would be read as column names); a name the log lacks is KeyError later, as documented."""
    if columns is None:
        return None
    if isinstance(columns, (str, bytes)) or not isinstance(columns, Iterable):
        raise InputError([f"columns = {describe_value(columns)}: must be a list of column names (e.g. [\"z\"]) "
                          f"or None for all"], source=caller)
    return list(columns)


def _checked_time(name: str, value) -> float | None:
    """``start`` or ``end`` of read_log: None, or a real number of seconds, +-inf included (no bound); NaN (it
    would select no row) and an int past a float's range are refused."""
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) or value != value or (
            isinstance(value, numbers.Integral) and not abs(value) <= sys.float_info.max):
        raise InputError([f"{name} = {describe_value(value)}: must be a number of seconds (mission time) or None"],
                         source="read_log")
    return float(value)


def _prepared(mission, seed: int | None, gains: Mapping[str, Any] | None, caller: str) -> LoadedMission:
    """``mission`` loaded, with the seed and gains overrides of ``caller`` applied and validated."""
    loaded = mission if isinstance(mission, LoadedMission) else load_mission(mission)
    if seed is not None or gains is not None:
        named = loaded.path if loaded.path is not None else f"mission {loaded.mission.name!r}"
        loaded = overridden(loaded, seed=seed, gains=gains, source=f"{named} with the overrides of {caller}")
    return loaded


def _flight(run) -> FlightResult:
    """The FlightResult of ``run()``; a SimulationError's partial result becomes one too."""
    try:
        return FlightResult(run())
    except SimulationError as exc:
        if isinstance(exc.partial, mission_run.MissionResult):
            exc.partial = FlightResult(exc.partial)
        raise


class Simulation(_Simulation):
    """A mission flown a control period at a time (docs/api.md): ``step()``, ``state``, ``done``,
    ``set_references`` and ``set_thrust`` for its external legs, and ``result()``, a FlightResult as
    :func:`fly` returns. ``mission``, ``seed`` and ``gains`` as :func:`fly` takes them."""

    def __init__(self, mission: LoadedMission | str | os.PathLike[str] | Mapping[str, Any], *,
                 seed: int | None = None, gains: Mapping[str, Any] | None = None) -> None:
        super().__init__(_prepared(mission, seed, gains, "Simulation()"))

    def result(self) -> FlightResult:
        """The flight so far (status "running" before the end), as fly() returns it."""
        return _flight(super().result)


@dataclasses.dataclass(frozen=True, eq=False)
class FlightResult:
    """One flight: its log as a DataFrame, its summary, how it ended; ``run`` is the runner's result."""

    run: mission_run.MissionResult

    @property
    def mission(self) -> LoadedMission:
        """The mission as flown (seed and gains included)."""
        return self.run.mission

    @property
    def status(self) -> str:
        """``completed``, ``time_limit``, ``aborted`` (by the supervisor), ``failed`` (a SimulationError's
        partial), or ``running`` (a Simulation's result before its end)."""
        return self.run.status

    @property
    def message(self) -> str | None:
        """Why an aborted run ended, else None."""
        return self.run.message

    @property
    def legs(self) -> list[LegInfo]:
        """The legs flown, in order, with their times and whether their end condition was met."""
        return self.run.legs

    @functools.cached_property
    def log(self) -> pd.DataFrame:
        """One row per control tick (or per ``[log] rate_hz``), the columns of log.parquet; categorical columns
        as pandas categoricals with their labels; ``attrs["units"]`` maps every column to its unit. A run
        streamed to a folder (:func:`run`) is read whole: for a long one, :meth:`read_log` or :meth:`log_chunks`."""
        log = self.run.log
        return _frame(log.load() if isinstance(log, StoredLog) else log)

    def read_log(self, columns: list[str] | None = None, *, legs: list[int] | None = None,
                 start: float | None = None, end: float | None = None) -> pd.DataFrame:
        """Some of the log as a DataFrame (as :attr:`log`): ``columns`` (``t`` always), the rows of ``legs``
        (indices) and of ``start <= t <= end`` (s). Of a run streamed to a folder, only those are read. A leg
        the mission does not have is refused (InputError), as is a column the log does not have (KeyError)."""
        columns = _checked_columns(columns, "read_log")
        start, end = _checked_time("start", start), _checked_time("end", end)
        count = len(self.mission.mission.legs)
        if legs is not None and (isinstance(legs, (str, bytes)) or not isinstance(legs, Iterable)):
            raise InputError([f"legs = {describe_value(legs)}: must be a list of leg indices (0 to {count - 1})"],
                             source="read_log")
        legs = None if legs is None else list(legs)
        unknown = [leg for leg in (legs or ()) if isinstance(leg, (bool, np.bool_))
                   or not isinstance(leg, numbers.Integral) or not 0 <= leg < count]
        if unknown:
            raise InputError([f"legs = {list(legs)!r}: {unknown[0]!r} is not a leg of the mission (its legs are "
                              f"0 to {count - 1})"], source="read_log")
        log = self.run.log
        if not isinstance(log, StoredLog):
            log = _InMemory(log)
        return _frame(log.read(columns, legs=legs, start=start, end=end))

    def log_chunks(self, columns: list[str] | None = None) -> Iterator[pd.DataFrame]:
        """The log a part at a time (a run streamed to a folder: a part per five minutes of mission), as
        DataFrames."""
        columns = _checked_columns(columns, "log_chunks")
        log = self.run.log
        if not isinstance(log, StoredLog):
            yield self.log if columns is None else self.read_log(columns)
            return
        for chunk in log.chunks(columns):
            yield _frame(chunk)

    @functools.cached_property
    def summary(self) -> dict[str, Any]:
        """summary.json's contents but ``complete`` and ``files``, which describe a written folder."""
        from .flight.provenance import provenance

        return {**mission_run.summary_of(self.run), "provenance": provenance(self.run.mission)}

    def save(self, folder: str | os.PathLike[str] | OutputFolder, *, csv: bool = False) -> list[Path]:
        """Write into ``folder`` what ``maresim run`` writes (log.parquet, the figures, summary.json last;
        log.csv with ``csv``; no figures for a failed run, as the command); return the files written."""
        target = _checked_folder("folder", folder, "save")
        return mission_run.write_outputs(self.run, target, csv=csv, plots=self.status != "failed")


class _InMemory:
    """A log held whole, read as a StoredLog is (FlightResult.read_log)."""

    def __init__(self, log) -> None:
        self.log = log

    def read(self, columns=None, *, legs=None, start=None, end=None):
        log = self.log
        keep = np.ones(len(log), dtype=bool)
        if legs is not None:
            keep &= np.isin(log["leg"], [float(leg) for leg in legs])
        if start is not None:
            keep &= log.t >= start
        if end is not None:
            keep &= log.t <= end
        names = column_names(columns, log.columns)
        indices = [log.columns.index(name) for name in names]
        return TickLog(tuple(names), log.data[keep][:, indices],
                       {name: labels for name, labels in log.categories.items() if name in names})


def _frame(log) -> pd.DataFrame:
    """A TickLog as a DataFrame: categorical columns as pandas categoricals, units in ``attrs["units"]``."""
    import pandas as pd

    columns = {name: (pd.Categorical.from_codes(log[name].astype("int64"), categories=list(log.categories[name]))
                      if name in log.categories else log[name]) for name in log.columns}
    frame = pd.DataFrame(columns)
    frame.attrs["units"] = {name: LOG_UNITS[name] for name in log.columns}
    return frame


__all__ = ["FlightResult", "Simulation", "fly", "load_mission", "run"]
