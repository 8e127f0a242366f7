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

from .control.gains import Gains, load_gains as _load_gains_file, override_gains
from .errors import InputError, SimulationError, describe_value
from .mission.loading import GainsInput, LoadedMission, VehicleInput, load_mission, overridden
from .model.vehicle import Vehicle
from .model.vehicle_file import GAINS_SUFFIX, builtin_vehicles, gains_path_for, load_vehicle, resolve_vehicle_path
from .output_folder import OutputFolder
from .flight import mission_run
from .sim.log_units import LOG_UNITS
from .flight.log_parts import StoredLog, column_names
from .flight.simulation import Simulation as _Simulation
from .sensing.lbl import LblPositioning
from .sim.log import TickLog
from .trials.comparison import Comparison, compare
from .trials.identification import Identification, identify

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

    from .sim.legs import LegInfo

#: What fly(), run() and Simulation() take as a mission.
MissionInput = LoadedMission | str | os.PathLike[str] | Mapping[str, Any]


def load_gains(vehicle: str | os.PathLike[str] = "mares", overrides: Mapping[str, Any] | None = None) -> Gains:
    """The controller gains of a vehicle: a built-in's name or a vehicle file's path (its
    ``<vehicle>.gains.toml`` beside it), or the path of a gains file itself; ``overrides`` ({section: {key:
    value}}) checked like the file (InputError naming ``gains.<section>.<key>``). For ``fly(..., gains=)``."""
    name = os.fspath(vehicle)
    if name.endswith(GAINS_SUFFIX):
        path = Path(name)
    else:
        path = gains_path_for(resolve_vehicle_path(name if name in builtin_vehicles() else Path(name)))
    gains = _load_gains_file(path)
    return override_gains(gains, overrides) if overrides else gains


def fly(mission: MissionInput, *, vehicle: VehicleInput | None = None, plant: VehicleInput | None = None,
        seed: int | None = None, gains: GainsInput | None = None) -> FlightResult:
    """Fly ``mission`` (loaded, or as :func:`load_mission` takes it) and return the flight.

    ``vehicle`` replaces the mission's vehicle (the controllers' model, and the water's unless ``plant``
    says otherwise) and ``plant`` its ``[plant]`` vehicle: a :class:`~maresim.model.vehicle.Vehicle`
    (:func:`load_vehicle`), a built-in's name or a vehicle file's path. ``seed`` replaces the mission's seed
    (as ``maresim run --seed``); ``gains`` is overrides ({section: {key: value}}, the gains file's
    structure) layered over the mission's ``[gains]``, or a :class:`~maresim.control.gains.Gains`
    (:func:`load_gains`) replacing the vehicle's gains file; the result is validated again (InputError
    naming e.g. ``gains.line.K_pd``). A run the integrator stops raises
    :class:`~maresim.errors.SimulationError` whose ``partial`` is the :class:`FlightResult` up to then.
    """
    loaded = _prepared(mission, "fly()", vehicle=vehicle, plant=plant, seed=seed, gains=gains)
    return _flight(lambda: mission_run.fly(loaded))


def run(mission: MissionInput, out: str | os.PathLike[str] | OutputFolder, *, vehicle: VehicleInput | None = None,
        plant: VehicleInput | None = None, seed: int | None = None, gains: GainsInput | None = None,
        csv: bool = False, plots: bool = True) -> FlightResult:
    """Fly ``mission`` into the folder ``out`` as ``maresim run`` does, a chunk at a time: the log is written
    as it is flown (``log.parquet``, a folder of parts), so memory does not grow with the mission, and a
    killed run leaves what it flew. The result's log is read from the folder when asked
    (:meth:`FlightResult.read_log`, :meth:`FlightResult.log_chunks`). ``vehicle``, ``plant``, ``seed`` and
    ``gains`` as for :func:`fly`; ``plots=False`` draws no figures (``maresim run --no-plots``: every other
    file the same). A run the integrator stops raises SimulationError after writing what was flown."""
    loaded = _prepared(mission, "run()", vehicle=vehicle, plant=plant, seed=seed, gains=gains)
    target = _checked_folder("out", out, "run()")
    return _flight(lambda: mission_run.fly_to_folder(loaded, target, csv=csv, plots=plots)[0])


def _saved_table(path: Path) -> pd.DataFrame | None:
    """A run folder's ranges.csv or usbl_fixes.csv as its table (None for a run without LBL or USBL, which writes
    none)."""
    import pandas as pd

    return pd.read_csv(path) if path.exists() else None


def open_run(folder: str | os.PathLike[str]) -> FlightResult:
    """The run written into ``folder`` (by ``maresim run``, :func:`run` or :meth:`FlightResult.save`) as a
    FlightResult: its summary and status from ``summary.json``, its mission as flown from ``mission.toml``
    (with the vehicle and gains files beside it), its log read from ``log.parquet`` when asked
    (:meth:`FlightResult.read_log`), its figures drawn from that log (:meth:`FlightResult.plot`). A folder
    without ``summary.json`` (a run killed or failed while writing) is refused with an InputError; its log
    parts stay readable (``pandas.read_parquet(folder / "log.parquet")``)."""
    import json

    from .flight.provenance import FLOWN_MISSION
    from .model.packed import max_force, pack_vehicle

    root = Path(folder)
    summary_path, log_path = root / mission_run.SUMMARY_NAME, root / mission_run.LOG_NAME
    missing = [path.name for path in (summary_path, root / FLOWN_MISSION, log_path) if not path.exists()]
    if missing:
        raise InputError([f"no {', '.join(missing)} here: not the folder of a run written whole (a run killed or "
                          f"failed while writing has no summary.json; its log parts are readable with "
                          f"pandas.read_parquet)"], source=str(root))
    try:
        saved = json.loads(summary_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError([f"{summary_path.name}: cannot be read as JSON: {exc}"], source=str(root)) from None
    loaded = load_mission(root / FLOWN_MISSION)
    planned = mission_run.planned_legs(loaded)
    try:
        legs = [dataclasses.replace(planned[entry["index"]], start_time=float(entry["start_time"]),
                                    end_time=float(entry["end_time"]),
                                    end_condition_met=bool(entry["end_condition_met"])) for entry in saved["legs"]]
        result = mission_run.MissionResult(
            loaded, StoredLog(log_path, run=saved[mission_run.LOG_RECORD_KEY]["run"],
                              record=saved[mission_run.LOG_RECORD_KEY]), legs, saved["status"], saved.get("message"), tuple(saved["current"]),
            max_force(pack_vehicle(loaded.plant_vehicle)), None, _SavedFigures(saved["legs"]), float(saved["duration"]),
            saved["supervisor"], _saved_table(root / mission_run.RANGES_NAME),
            _saved_table(root / mission_run.USBL_FIXES_NAME))
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise InputError([f"{summary_path.name}: not the summary of a run of its mission.toml ({exc!r})"],
                         source=str(root)) from None
    return FlightResult(result, saved={key: value for key, value in saved.items()
                                       if key not in ("complete", "files", mission_run.LOG_RECORD_KEY)})


class _SavedFigures:
    """The legs' figures of a run reopened from its folder: those of its summary.json."""

    def __init__(self, figures: list[dict]) -> None:
        self._figures = figures

    def figures(self, legs, ranges=None) -> list[dict]:
        return self._figures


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


def _prepared(mission: MissionInput, caller: str, *, vehicle: VehicleInput | None = None,
              plant: VehicleInput | None = None, seed: int | None = None,
              gains: GainsInput | None = None) -> LoadedMission:
    """``mission`` loaded, with the vehicle, plant, seed and gains of ``caller`` applied and validated."""
    if isinstance(mission, LoadedMission):
        loaded = mission
        if vehicle is None and plant is None and gains is None and seed is None:
            return loaded
        named = loaded.path if loaded.path is not None else f"mission {loaded.mission.name!r}"
        return overridden(loaded, seed=seed, gains=gains, vehicle=vehicle, plant=plant,
                          source=f"{named} with the overrides of {caller}")
    loaded = load_mission(mission, vehicle=vehicle, plant=plant, gains=gains)
    if seed is not None:
        named = loaded.path if loaded.path is not None else f"mission {loaded.mission.name!r}"
        loaded = overridden(loaded, seed=seed, source=f"{named} with the overrides of {caller}")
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
    :func:`fly` returns. ``mission``, ``vehicle``, ``plant``, ``seed`` and ``gains`` as :func:`fly` takes them."""

    def __init__(self, mission: MissionInput, *, vehicle: VehicleInput | None = None,
                 plant: VehicleInput | None = None, seed: int | None = None, gains: GainsInput | None = None) -> None:
        super().__init__(_prepared(mission, "Simulation()", vehicle=vehicle, plant=plant, seed=seed, gains=gains))

    def result(self) -> FlightResult:
        """The flight so far (status "running" before the end), as fly() returns it."""
        return _flight(super().result)


#: At most this many legs are listed by repr() and _repr_html_() of a FlightResult (and the figures of each).
SHOWN_LEGS, SHOWN_FIGURES = 12, 3


@dataclasses.dataclass(frozen=True, eq=False, repr=False)
class FlightResult:
    """One flight: its log as a DataFrame, its summary, how it ended; ``run`` is the runner's result
    (``saved``: the summary.json of a run reopened from its folder, :func:`open_run`)."""

    run: mission_run.MissionResult
    saved: dict[str, Any] | None = None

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

    @property
    def ranges(self) -> pd.DataFrame | None:
        """The LBL ranges, one row per interrogation (the columns of ranges.csv: docs/missions.md, "The ranges");
        None for a run without LBL. A reopened run's are read from its ranges.csv."""
        return self.run.ranges

    @property
    def usbl_fixes(self) -> pd.DataFrame | None:
        """The USBL fixes, one row per interrogation (the columns of usbl_fixes.csv: docs/missions.md, "The USBL
        fixes"); None for a run without USBL. A reopened run's are read from its usbl_fixes.csv."""
        return self.run.usbl_fixes

    @functools.cached_property
    def log(self) -> pd.DataFrame:
        """One row per control tick (or per ``[log] rate_hz``), the columns of log.parquet; categorical columns
        as pandas categoricals with their labels; ``attrs["units"]`` maps every column to its unit. A run
        streamed to a folder (:func:`run`) is read whole: for a long one, :meth:`read_log` or :meth:`log_chunks`."""
        log = self.run.log
        return _table_frame(log, None) if isinstance(log, StoredLog) else _frame(log)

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
        if isinstance(log, StoredLog):
            return _table_frame(log, columns, legs=legs, start=start, end=end)
        return _frame(_InMemory(log).read(columns, legs=legs, start=start, end=end))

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
        """summary.json's contents but ``complete``, ``files`` and ``log``, which describe a written folder."""
        from .flight.provenance import provenance

        if self.saved is not None:
            return self.saved
        return {**mission_run.summary_of(self.run), "provenance": provenance(self.run.mission)}

    def plot(self, name: str | None = None) -> dict[str, Figure] | Figure:
        """The run's figures (those ``maresim run`` writes) as matplotlib Figures, drawn in memory and saved
        nowhere: all of them by name (``"plan"``, ``"depth_pitch"``, ...), or the one named (with or without
        ``.png``). A run reopened from its folder draws them from its log (at the log's rate)."""
        from .report.mission_figures import mission_figure

        names = {_figure_key(full): full for full in self._figure_names()}
        if name is not None and _figure_key(name) not in names:
            raise InputError([f"name = {name!r}: no such figure; the figures are {', '.join(names)}"],
                             source="plot")
        inputs = mission_run.figure_inputs(self._drawable())
        if name is not None:
            return mission_figure(names[_figure_key(name)], **inputs)
        return {key: mission_figure(full, **inputs) for key, full in names.items()}

    def _figure_names(self) -> tuple[str, ...]:
        """The figures this run writes (the estimate's only when it flew on [positioning])."""
        from .report.mission_figures import figure_names_for

        positioning = self.mission.mission.positioning
        return figure_names_for(positioning is not None, isinstance(positioning, LblPositioning))

    def _drawable(self) -> mission_run.MissionResult:
        """The run with what its figures are drawn from (a reopened run's: its stored log, summarised)."""
        if self.run.figure_log is not None:
            return self.run
        from .report.figure_log import FigureLog

        figure_log = FigureLog(legs=mission_run.planned_legs(self.run.mission))
        for chunk in self.run.log.chunks():
            figure_log.add(chunk)
        drawn = figure_log.summary()
        return dataclasses.replace(self.run, figure_log=drawn)

    def _leg_lines(self) -> list[tuple[LegInfo, dict[str, Any]]]:
        """The legs shown, with their figures: at most SHOWN_FIGURES of those their modes report, the horizontal
        mode's first (the path), then the vertical mode's and the rest, in the summary's order."""
        from .mission.loading import EVERY_LEG_ENTRIES, MODE_FIGURES

        shown = []
        for leg, entry in list(zip(self.legs, self.summary["legs"]))[:SHOWN_LEGS]:
            path = [figure for part, modes, figures in MODE_FIGURES if part == "horizontal"
                    and leg.horizontal_mode in modes for figure in figures]
            order = [*path, *(key for key in entry if key not in path)]
            figures = {key: entry[key] for key in order if key in entry and key not in EVERY_LEG_ENTRIES
                       and isinstance(entry[key], (int, float)) and not isinstance(entry[key], bool)}
            shown.append((leg, dict(list(figures.items())[:SHOWN_FIGURES])))
        return shown

    def _headline(self) -> str:
        mission = self.mission
        ended = f"{self.status} at t = {self.run.duration:.1f} s"
        return (f"{mission.mission.name} ({mission.vehicle.name}, seed {mission.mission.seed}): {ended}"
                + (f": {self.message}" if self.message else ""))

    def __repr__(self) -> str:
        """A few lines: the mission and how it ended, each leg with its times and figures, the figures drawn."""
        lines = [f"FlightResult {self._headline()}"]
        for leg, figures in self._leg_lines():
            met = "met" if leg.end_condition_met else "not met"
            shown = "".join(f", {key} {value:.4g}" for key, value in figures.items())
            lines.append(f"  leg {leg.index} {leg.name!r} {leg.vertical_mode}/{leg.horizontal_mode}: "
                         f"{leg.start_time:.1f}-{leg.end_time:.1f} s, {met}{shown}")
        if len(self.legs) > SHOWN_LEGS:
            lines.append(f"  ... and {len(self.legs) - SHOWN_LEGS} more legs (r.legs, r.summary)")
        lines.append(f"  figures: {', '.join(map(_figure_key, self._figure_names()))} (r.plot(name))")
        return "\n".join(lines)

    def _repr_html_(self) -> str:
        """The same as repr(), as an HTML table (Jupyter shows it)."""
        from html import escape

        rows = "".join(
            "<tr>" + "".join(f"<td>{escape(str(cell))}</td>" for cell in (
                leg.index, leg.name, f"{leg.vertical_mode}/{leg.horizontal_mode}", f"{leg.start_time:.1f}",
                f"{leg.end_time:.1f}", "yes" if leg.end_condition_met else "no",
                ", ".join(f"{key} {value:.4g}" for key, value in figures.items()))) + "</tr>"
            for leg, figures in self._leg_lines())
        more = (f"<p>... and {len(self.legs) - SHOWN_LEGS} more legs (r.legs, r.summary)</p>"
                if len(self.legs) > SHOWN_LEGS else "")
        head = "".join(f"<th>{name}</th>" for name in ("leg", "name", "modes", "start (s)", "end (s)", "end met",
                                                        "figures"))
        return (f"<p><b>FlightResult</b> {escape(self._headline())}</p><table><tr>{head}</tr>{rows}</table>{more}"
                f"<p>figures: {escape(', '.join(map(_figure_key, self._figure_names())))} (r.plot(name))</p>")


    def save(self, folder: str | os.PathLike[str] | OutputFolder, *, csv: bool = False,
             plots: bool = True) -> list[Path]:
        """Write into ``folder`` what ``maresim run`` writes (log.parquet, the figures, summary.json last;
        log.csv with ``csv``; no figures without ``plots``, as ``maresim run --no-plots``, nor for a failed
        run, as the command); return the files written."""
        target = _checked_folder("folder", folder, "save")
        plots = plots and self.status != "failed"
        return mission_run.write_outputs(self._drawable() if plots else self.run, target, csv=csv, plots=plots)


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


def _figure_key(name: str) -> str:
    """A figure's name without its file's ``.png``."""
    return name.removesuffix(".png")


def _table_frame(log: StoredLog, columns: list[str] | None, **rows) -> pd.DataFrame:
    """Columns of a stored log as a DataFrame (as :func:`_frame` makes), straight from the pyarrow Table read:
    each float column is the array pyarrow read (no 2-D copy, no consolidation), each categorical the codes of
    its labels among the log's categories."""
    import pandas as pd
    import pyarrow as pa

    table = log.table(columns, **rows)
    if table is None:
        return _frame(log.read(columns, **rows))
    frame = {}
    for name in table.column_names:
        column = table.column(name)
        if name in log.categories:
            labels = log.categories[name]
            column = column.combine_chunks() if column.num_chunks else pa.array([], pa.string())
            if not pa.types.is_dictionary(column.type):
                column = column.dictionary_encode()
            lookup = np.array([labels.index(label) for label in column.dictionary.to_pylist()], dtype=np.int64)
            codes = lookup[column.indices.to_numpy(zero_copy_only=False)] if len(column) else np.empty(0, np.int64)
            frame[name] = pd.Categorical.from_codes(codes, categories=list(labels))
        else:
            values = column.to_numpy()  # one part's column is pyarrow's own memory, read-only: the frame's is not
            frame[name] = values if values.flags.writeable else values.copy()
    result = pd.DataFrame(frame, copy=False)
    result.attrs["units"] = {name: LOG_UNITS[name] for name in table.column_names}
    return result


def _frame(log) -> pd.DataFrame:
    """A TickLog as a DataFrame: categorical columns as pandas categoricals, units in ``attrs["units"]``."""
    import pandas as pd

    columns = {name: (pd.Categorical.from_codes(log[name].astype("int64"), categories=list(log.categories[name]))
                      if name in log.categories else log[name]) for name in log.columns}
    frame = pd.DataFrame(columns)
    frame.attrs["units"] = {name: LOG_UNITS[name] for name in log.columns}
    return frame


__all__ = ["FlightResult", "Gains", "Simulation", "Vehicle", "fly", "load_gains", "load_mission", "load_vehicle",
           "open_run", "run",
           "Comparison", "compare", "Identification", "identify"]
