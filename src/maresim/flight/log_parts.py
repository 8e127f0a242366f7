"""The tick log on disk, written as it is flown: ``log.parquet`` is a folder of Parquet parts.

A streamed run hands the log over a chunk of rows at a time (:func:`maresim.flight.mission_run.fly_streamed`);
each chunk becomes one part, ``part-00000.parquet``, ``part-00001.parquet`` ..., written atomically (a
temporary name, then a rename) by a thread beside the flight, so that a part is whole or absent and a
run killed at any moment leaves a readable log of every chunk written before. pyarrow, pandas, Dask and
DuckDB read the folder as one table (``pq.read_table("log.parquet")``); :class:`StoredLog` reads it a column
or a leg at a time.

Every part carries its run's id in its key-value metadata (``RUN_METADATA``), and the writer records each
part as it writes it: name, rows, bytes and SHA-256 (hashed in the writer thread as the bytes go out).
summary.json holds that record (:meth:`LogPartWriter.record`) with the run's id, and every read checks the
folder against it (:func:`check_log`): a part missing, an extra or foreign one (another run's id), one
resized or of other rows is refused (:class:`DamagedLogError`) before a row is returned; a read of whole
parts (:meth:`StoredLog.chunks`, hence a copy) checks their SHA-256 too. A log without summary (a run
killed while flying) is checked as far as it can be: parts numbered from 0 without a hole, one run's id.

The Parquet settings (:func:`parquet_options`) were chosen by measurement, on a one-hour log and a 110-column
ten-hour one, against pyarrow's defaults (snappy, a dictionary for every column, statistics for every
column): a dictionary for every float column made every write 2.5 to 3 times slower (each column fills a
dictionary, then falls back to plain encoding), so only the categorical columns have one; statistics are
kept for ``t`` alone (time filters still skip parts: 27 ms against 190 ms without); the float columns are
BYTE_STREAM_SPLIT-encoded and LZ4-compressed, 40 % smaller than LZ4 alone for 10 % more time. The ten-hour
log wrote in 3.1 s instead of 15.0 s, and took 1.21 GB instead of 2.18 GB. zstd (level 1) was 2 % smaller
and 20 % slower; no compression 30 % faster and 2.5 times larger. Every field is non-nullable
(TickLog.to_arrow: a tick log has no nulls), so that no definition levels are written: a part of the
51-column log of 30,000 rows encoded in 0.33 us a row instead of 0.50, the same size within 0.2 %.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterable, Iterator, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..output_folder import (RECORD_BYTES, RECORD_NAME, RECORD_SHA256, TEMP_PREFIX, TEMP_SUFFIX, WriteError,
                             check_recorded, write_recorded)
from ..sim.closed_loop import LOG_CATEGORIES, LOG_COLUMNS
from ..sim.log import TickLog
from .run_folder import LOG_RECORD_KEY, SUMMARY_NAME

#: The name of part k of a log folder.
PART_NAME = "part-{:05d}.parquet"
_PART = re.compile(r"part-(\d{5,})\.parquet")
#: The key of a part's key-value metadata holding its run's id.
RUN_METADATA = "maresim.run"
#: The keys of the log's record (LogPartWriter.record, in summary.json) and of a part's record in it.
RECORD_RUN, RECORD_ROWS, RECORD_PARTS = "run", "rows", "parts"


class DamagedLogError(InputError):
    """A log folder differs from its record (a part missing, extra, foreign, resized, changed), or holds
    another run than the one read: no row of it is returned."""


def parquet_options(columns: Iterable[str], categorical: Iterable[str]) -> dict:
    """pyarrow.parquet.write_table's settings of a part (see the module docstring)."""
    categorical = [name for name in columns if name in set(categorical)]
    return dict(compression="lz4", use_dictionary=categorical, write_statistics=["t"],
                column_encoding={name: "BYTE_STREAM_SPLIT" for name in columns if name not in categorical})
#: Chunks handed to the writer thread and not yet written, at most (bounds the memory they hold).
PENDING_PARTS = 2


def part_files(folder: Path) -> list[Path]:
    """The parts of the log folder ``folder``, in order."""
    found = [(int(match.group(1)), path) for path in folder.iterdir() if (match := _PART.fullmatch(path.name))]
    return [path for _, path in sorted(found)]


class LogPartWriter:
    """Writes each chunk handed to :meth:`append` as the next part of the log folder ``folder``, in a
    thread beside the caller; ``csv`` (a path) also appends the rows to a CSV file, renamed into place by
    :meth:`close`. A failed write raises its WriteError at the next call, and nothing is written after it
    (the parts before it stay, a run of whole parts from the first; the CSV file is discarded).
    ``metadata`` goes into every part's key-value metadata, with ``run`` (the run's id) under RUN_METADATA;
    ``folder`` must hold no part (the caller clears a previous run's log before this one writes anything)."""

    def __init__(self, folder: Path, metadata: Mapping[str, str] | None = None, *, run: str,
                 csv: Path | None = None) -> None:
        self.folder = folder
        if part_files(folder):
            raise ValueError(f"{folder} already holds parts of a log")
        self.run = run
        self.metadata = {**(metadata or {}), RUN_METADATA: run}
        self.parts = 0
        self.rows = 0
        self.records: list[dict] = []  # each part written, in order (appended by the writer thread)
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="maresim-log")
        self._pending: list[Future] = []
        self._csv_path = csv
        self._csv_temporary = None if csv is None else csv.with_name(f"{TEMP_PREFIX}{csv.name}{TEMP_SUFFIX}")
        self._csv = None
        self._failed = False

    def append(self, log: TickLog, *, copy: bool = True) -> None:
        """Queue ``log``'s rows as the next part. They are copied (the caller may reuse its buffer), unless
        ``copy`` is False: the caller hands the array over and never changes it (fly_streamed's chunks)."""
        if len(log) == 0:
            return
        if copy and (log.data.shape[0] == 1 or log.data.strides[0] == log.data.itemsize):
            log = TickLog(log.columns, np.array(log.data), log.categories)  # its columns are contiguous: Arrow
            # would wrap them, views of the caller's buffer
        table = log.to_arrow()
        table = table.replace_schema_metadata({**(table.schema.metadata or {}), **self.metadata})
        path = self.folder / PART_NAME.format(self.parts)
        self.parts += 1
        self.rows += len(log)
        while len(self._pending) >= PENDING_PARTS:
            self._pending.pop(0).result()
        self._pending.append(self._pool.submit(self._write, path, table, log.categories))

    def _write(self, path: Path, table, categories) -> None:
        import pyarrow.parquet as pq

        if self._failed:  # a part failed before this one: a later part would leave a hole in the log
            return
        try:
            options = parquet_options(table.column_names, categories)
            record = write_recorded(path, lambda target: pq.write_table(table, target, **options))
            self.records.append({RECORD_NAME: record[RECORD_NAME], RECORD_ROWS: table.num_rows,
                                 RECORD_BYTES: record[RECORD_BYTES], RECORD_SHA256: record[RECORD_SHA256]})
            if self._csv_path is not None:
                self._write_csv(table, categories)
        except BaseException:
            self._failed = True
            raise

    def _write_csv(self, table, categories) -> None:
        import pyarrow as pa
        import pyarrow.csv as pcsv

        schema = pa.schema([(f.name, pa.string() if f.name in categories else f.type) for f in table.schema])
        table = table.cast(schema)
        try:
            if self._csv is None:  # a temporary name that the folder's next writer removes if this one is killed
                self._csv = pcsv.CSVWriter(str(self._csv_temporary), schema)
            self._csv.write_table(table)
        except OSError as exc:
            raise WriteError(self._csv_path, str(exc), exc.errno) from None

    def close(self) -> None:
        """Wait for every part queued; then the CSV file is renamed into place (removed if a write failed).
        Safe to call twice."""
        try:
            while self._pending:
                self._pending.pop(0).result()
        finally:
            self._pool.shutdown(wait=True)
            if self._csv is not None:
                csv, self._csv = self._csv, None
                try:
                    csv.close()
                except OSError:
                    self._failed = True
            if self._csv_temporary is not None and self._csv_temporary.exists():
                if self._failed:
                    self._csv_temporary.unlink()
                else:
                    self._csv_temporary.replace(self._csv_path)

    def record(self) -> dict:
        """The record of the log written (after :meth:`close`), as summary.json holds it: the run's id, the
        rows in all and each part's name, rows, bytes and SHA-256."""
        return {RECORD_RUN: self.run, RECORD_ROWS: sum(part[RECORD_ROWS] for part in self.records),
                RECORD_PARTS: list(self.records)}

    def __enter__(self) -> LogPartWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def _part_run(metadata) -> str | None:
    value = (metadata.metadata or {}).get(RUN_METADATA.encode())
    return value.decode("utf-8", "replace") if value is not None else None


def check_log(path: Path, run: str | None, record: Mapping | None, seen: dict | None = None) -> dict:
    """Check the log folder ``path`` against ``record`` (LogPartWriter.record; None for a run killed before
    its summary) and ``run`` (the id every part must carry; None: the parts' own, one for all): raise
    DamagedLogError listing what differs. Footers are read once per file (``seen``, returned updated:
    name -> the file's identity and size as checked), so that checking again before every read costs a
    listing and a stat per part."""
    import pyarrow.parquet as pq

    path = Path(path)
    seen = dict(seen or {})
    if not path.exists():
        raise DamagedLogError(["does not exist (removed, or being replaced by another run's log)"],
                              source=f"log {path}")
    if not path.is_dir():  # one Parquet file (a log saved by an older maresim): nothing recorded to check
        return seen
    where = f"log {path}"
    files = part_files(path)
    for file in files:  # the footers: rows and run of each part
        try:
            status = file.stat()
            identity = (status.st_dev, status.st_ino, status.st_size, status.st_mtime_ns)
            if seen.get(file.name, (None,))[0] != identity:
                metadata = pq.read_metadata(file)
                seen[file.name] = (identity, metadata.num_rows, _part_run(metadata))
        except Exception as exc:  # OSError, or pyarrow's own errors for a damaged file
            raise DamagedLogError([f"{file.name} cannot be read: {exc}"], source=where) from None
    names = [file.name for file in files]
    runs = {seen[name][2] for name in names}
    problems = []
    if run is not None:
        problems += [f"{name} is of another run ({seen[name][2]}) than {run}: the folder was written again, or the "
                     f"part comes from elsewhere" for name in names if seen[name][2] != run]
    elif len(runs) > 1:
        problems.append(f"its parts are of {len(runs)} different runs ({', '.join(sorted(map(str, runs)))})")
    if record is not None:
        problems += check_recorded(path, record[RECORD_PARTS], hashes=False)
        rows = {part[RECORD_NAME]: part[RECORD_ROWS] for part in record[RECORD_PARTS]}
        if sum(rows.values()) != record[RECORD_ROWS]:
            problems.append(f"its parts' records add up to {sum(rows.values())} rows, not the {record[RECORD_ROWS]} "
                            f"recorded")
        problems += [f"{name} holds {seen[name][1]} rows, recorded as {rows[name]}" for name in names
                     if name in rows and seen[name][1] != rows[name]]
    else:
        problems += [f"{entry.name} is not a part of the log" for entry in sorted(path.iterdir(), key=lambda e: e.name)
                     if not entry.name.startswith(".") and not _PART.fullmatch(entry.name)]
        if names != [PART_NAME.format(k) for k in range(len(names))]:
            problems.append(f"its parts are {', '.join(names)}: not numbered from 0 without a hole")
    if problems:
        raise DamagedLogError(list(dict.fromkeys(problems)), source=where)
    return seen


def column_names(asked: Iterable[str] | None, columns: tuple[str, ...]) -> list[str]:
    """The columns ``asked`` of a log of ``columns``, ``t`` first (all of them for None); a column the log
    does not have is refused (KeyError naming it and listing the log's)."""
    names = list(columns if asked is None else dict.fromkeys(["t", *asked]))
    unknown = [name for name in names if name not in columns]
    if unknown:
        raise KeyError(f"no column {', '.join(map(repr, unknown))} in the log; columns: {', '.join(columns)}")
    return names


class StoredLog:
    """A run's log read from its ``log.parquet`` (a folder of parts, or one file) when asked: a column
    (``log["z"]``), some columns over some legs or times (:meth:`read`), or part by part (:meth:`chunks`),
    never all of it unless asked (:meth:`load`). Categorical columns come back as the codes of
    ``categories``, as in a TickLog.

    The log is bound to one run: ``run`` and ``record`` (the writer's), or by default those of the
    summary.json beside it (none for a run killed before its summary: then the parts' own run); every read
    checks the folder against them first (check_log), and a whole part read (chunks) against its SHA-256."""

    def __init__(self, path: Path, *, run: str | None = None, record: Mapping | None = None) -> None:
        import pyarrow.parquet as pq

        self.path = Path(path)
        if run is None and record is None:
            run, record = recorded_log(self.path)
        self.record = record
        self._seen = check_log(self.path, run, record)
        self.run = run if run is not None else next((part_run for _, _, part_run in self._seen.values()), None)
        first = self._files()[:1]  # a run killed before its first part has none: the loop's columns, no rows
        self.columns = tuple(pq.read_schema(first[0]).names) if first else LOG_COLUMNS
        self.categories = {name: labels for name, labels in LOG_CATEGORIES.items() if name in self.columns}

    @functools.cached_property
    def dataset(self):
        """The log as a pyarrow dataset (made when first read: importing pyarrow.dataset imports pandas)."""
        import pyarrow.dataset as ds

        return ds.dataset(self.path, format="parquet")

    def _files(self) -> list[Path]:
        return part_files(self.path) if self.path.is_dir() else [self.path]

    def verify(self) -> None:
        """Check the folder against the run this log is bound to (check_log); DamagedLogError if it differs.
        Every read calls it first."""
        self._seen = check_log(self.path, self.run, self.record, self._seen)

    def __len__(self) -> int:
        self.verify()
        if self.path.is_dir():  # the rows of each part, as verify() read them from its footer
            return sum(self._seen[path.name][1] for path in self._files())
        import pyarrow.parquet as pq

        return pq.read_metadata(self.path).num_rows

    def __getitem__(self, name: str) -> np.ndarray:
        return self.read([name])[name]

    @property
    def t(self) -> np.ndarray:
        return self["t"]

    def labels(self, name: str) -> np.ndarray:
        """A categorical column as an array of its labels (strings)."""
        return np.asarray(self.categories[name], dtype=object)[self[name].astype(np.int64)]

    def read(self, columns: Iterable[str] | None = None, *, legs: Iterable[int] | None = None,
             start: float | None = None, end: float | None = None) -> TickLog:
        """The rows of ``legs`` (indices) and of ``start <= t <= end`` (s), of ``columns`` (default all,
        ``t`` always included), as a TickLog."""
        table = self.table(columns, legs=legs, start=start, end=end)
        return self._tick_log(table, None if table is not None else self._names(columns))

    def table(self, columns: Iterable[str] | None = None, *, legs: Iterable[int] | None = None,
              start: float | None = None, end: float | None = None):
        """The rows and columns :meth:`read` reads, as the pyarrow Table read (categorical columns as their
        labels, dictionary-encoded), or None when the folder has no part yet. No copy beyond pyarrow's read:
        a DataFrame is made from it column by column (maresim.api reads the log so)."""
        import pyarrow.dataset as ds

        names = self._names(columns)
        self.verify()
        if not self._files():
            return None
        condition = None
        for term in ((ds.field("leg").isin([float(leg) for leg in legs]) if legs is not None else None),
                     (ds.field("t") >= start if start is not None else None),
                     (ds.field("t") <= end if end is not None else None)):
            if term is not None:
                condition = term if condition is None else condition & term
        table = self.dataset.to_table(columns=names, filter=condition)
        self.verify()  # nothing changed while it was read
        return table

    def chunks(self, columns: Iterable[str] | None = None) -> Iterator[TickLog]:
        """The log part by part (a TickLog each), in time order; each part is checked against its recorded
        SHA-256 (when the log has a record) before its rows are given."""
        import hashlib

        import pyarrow as pa
        import pyarrow.parquet as pq

        names = self._names(columns)
        self.verify()
        hashes = {part[RECORD_NAME]: part[RECORD_SHA256] for part in self.record[RECORD_PARTS]} if self.record else {}
        for path in self._files():
            data = path.read_bytes()
            if path.name in hashes and hashlib.sha256(data).hexdigest() != hashes[path.name]:
                raise DamagedLogError([f"{path.name} has changed since it was written (its SHA-256 differs from "
                                       f"the record)"], source=f"log {self.path}")
            self.verify()
            yield self._tick_log(pq.read_table(pa.BufferReader(data), columns=names))

    def _names(self, columns: Iterable[str] | None) -> list[str]:
        return column_names(columns, self.columns)

    def load(self) -> TickLog:
        """The whole log in memory."""
        return self.read()

    def _tick_log(self, table, names: list[str] | None = None) -> TickLog:
        import pyarrow as pa

        if table is None:  # no part: no rows of ``names``
            return TickLog(tuple(names), np.empty((0, len(names))),
                           {name: self.categories[name] for name in names if name in self.categories})
        data = np.empty((table.num_rows, table.num_columns))
        for i, name in enumerate(table.column_names):
            column = table.column(name)
            if name in self.categories:
                column = column.combine_chunks() if column.num_chunks else pa.array([], pa.string())
                if pa.types.is_dictionary(column.type):
                    lookup = np.array([self.categories[name].index(label) for label in column.dictionary.to_pylist()],
                                      dtype=float)
                    data[:, i] = lookup[column.indices.to_numpy(zero_copy_only=False)] if len(column) else []
                else:
                    data[:, i] = [self.categories[name].index(label) for label in column.to_pylist()]
            else:
                data[:, i] = column.to_numpy()
        categories = {name: self.categories[name] for name in table.column_names if name in self.categories}
        return TickLog(columns=tuple(table.column_names), data=data, categories=categories)


def recorded_log(path: Path) -> tuple[str | None, dict | None]:
    """The run's id and the log's record in the summary.json beside the log ``path`` ((None, None) when there
    is none: a run killed before it); a summary without a record (an older maresim's) is refused."""
    import json

    summary_path = Path(path).parent / SUMMARY_NAME
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None, None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise DamagedLogError([f"cannot be read as JSON: {exc}"], source=str(summary_path)) from None
    record = summary.get(LOG_RECORD_KEY) if isinstance(summary, dict) else None
    if not (isinstance(record, dict) and isinstance(record.get(RECORD_PARTS), list)
            and all(isinstance(part, dict) and {RECORD_NAME, RECORD_ROWS, RECORD_BYTES, RECORD_SHA256} <= set(part)
                    for part in record[RECORD_PARTS]) and isinstance(record.get(RECORD_RUN), str)
            and isinstance(record.get(RECORD_ROWS), int)):
        raise DamagedLogError([f"has no record of the log ({LOG_RECORD_KEY!r}: its run, rows and parts): written "
                               f"by an older maresim, or damaged; fly the run again"], source=str(summary_path))
    return record[RECORD_RUN], record


__all__ = ["DamagedLogError", "LogPartWriter", "PART_NAME", "RECORD_PARTS", "RECORD_ROWS", "RECORD_RUN", "RUN_METADATA", "StoredLog",
           "check_log", "column_names", "parquet_options", "part_files", "recorded_log"]
