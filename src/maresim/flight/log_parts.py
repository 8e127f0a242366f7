"""The tick log on disk, written as it is flown: ``log.parquet`` is a folder of Parquet parts.

A streamed run hands the log over a chunk of rows at a time (:func:`maresim.flight.mission_run.fly_streamed`);
each chunk becomes one part, ``part-00000.parquet``, ``part-00001.parquet`` ..., written atomically (a
temporary name, then a rename) by a thread beside the flight, so that a part is whole or absent and a
run killed at any moment leaves a readable log of every chunk written before. pyarrow, pandas, Dask and
DuckDB read the folder as one table (``pq.read_table("log.parquet")``); :class:`StoredLog` reads it a column
or a leg at a time.

The Parquet settings (:func:`parquet_options`) were chosen by measurement, on a one-hour log and a 110-column
ten-hour one, against pyarrow's defaults (snappy, a dictionary for every column, statistics for every
column): a dictionary for every float column made every write 2.5 to 3 times slower (each column fills a
dictionary, then falls back to plain encoding), so only the categorical columns have one; statistics are
kept for ``t`` alone (time filters still skip parts: 27 ms against 190 ms without); the float columns are
BYTE_STREAM_SPLIT-encoded and LZ4-compressed, 40 % smaller than LZ4 alone for 10 % more time. The ten-hour
log wrote in 3.1 s instead of 15.0 s, and took 1.21 GB instead of 2.18 GB. zstd (level 1) was 2 % smaller
and 20 % slower; no compression 30 % faster and 2.5 times larger.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterable, Iterator, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np

from ..output_folder import TEMP_PREFIX, TEMP_SUFFIX, WriteError, write_atomic
from ..sim.closed_loop import LOG_CATEGORIES, LOG_COLUMNS
from ..sim.log import TickLog

#: The name of part k of a log folder.
PART_NAME = "part-{:05d}.parquet"
_PART = re.compile(r"part-(\d{5,})\.parquet")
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
    ``metadata`` goes into every part's key-value metadata."""

    def __init__(self, folder: Path, metadata: Mapping[str, str] | None = None, *, csv: Path | None = None) -> None:
        self.folder = folder
        for stale in part_files(folder):  # a previous run's parts: never mixed with this one's
            stale.unlink()
        self.metadata = dict(metadata or {})
        self.parts = 0
        self.rows = 0
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="maresim-log")
        self._pending: list[Future] = []
        self._csv_path = csv
        self._csv_temporary = None if csv is None else csv.with_name(f"{TEMP_PREFIX}{csv.name}{TEMP_SUFFIX}")
        self._csv = None
        self._failed = False

    def append(self, log: TickLog) -> None:
        """Queue ``log``'s rows as the next part (they are copied: the caller may reuse its buffer)."""
        if len(log) == 0:
            return
        if log.data.shape[0] == 1 or log.data.shape[1] == 1:  # a column of it would be a view of the caller's buffer
            log = TickLog(log.columns, np.array(log.data), log.categories)
        table = log.to_arrow()
        if self.metadata:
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
            write_atomic(path, lambda target: pq.write_table(table, target, **options))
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

    def __enter__(self) -> LogPartWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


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
    ``categories``, as in a TickLog."""

    def __init__(self, path: Path) -> None:
        import pyarrow.parquet as pq

        self.path = Path(path)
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

    def __len__(self) -> int:
        import pyarrow.parquet as pq

        return sum(pq.read_metadata(path).num_rows for path in self._files())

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
        if not self._files():
            return None
        condition = None
        for term in ((ds.field("leg").isin([float(leg) for leg in legs]) if legs is not None else None),
                     (ds.field("t") >= start if start is not None else None),
                     (ds.field("t") <= end if end is not None else None)):
            if term is not None:
                condition = term if condition is None else condition & term
        return self.dataset.to_table(columns=names, filter=condition)

    def chunks(self, columns: Iterable[str] | None = None) -> Iterator[TickLog]:
        """The log part by part (a TickLog each), in time order."""
        import pyarrow.parquet as pq

        names = self._names(columns)
        for path in self._files():
            yield self._tick_log(pq.read_table(path, columns=names))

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


__all__ = ["LogPartWriter", "PART_NAME", "StoredLog", "column_names", "parquet_options", "part_files"]
