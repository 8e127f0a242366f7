"""The tick log: one row per controller tick, SI units and radians.

Columns are float64; a categorical column (a mode, a guidance phase) holds integer codes whose labels
are given in ``categories`` and written as strings to Parquet and CSV.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import BinaryIO

import numpy as np


@dataclasses.dataclass(frozen=True, slots=True)
class TickLog:
    """Named float columns over a (rows x columns) array; ``log["u"]`` gives one column.

    ``categories`` maps a column name to the labels of its codes (code k means ``labels[k]``).
    """

    columns: tuple[str, ...]
    data: np.ndarray
    categories: dict[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.data.ndim != 2 or self.data.shape[1] != len(self.columns):
            raise ValueError(f"log data of shape {self.data.shape} does not match {len(self.columns)} columns")
        unknown = set(self.categories) - set(self.columns)
        if unknown:
            raise ValueError(f"categories name columns the log does not have: {sorted(unknown)}")

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(f"no column {name!r} in the log; columns: {', '.join(self.columns)}") from None

    def __len__(self) -> int:
        return self.data.shape[0]

    @property
    def t(self) -> np.ndarray:
        return self["t"]

    def chunks(self, rows: int) -> Iterator[TickLog]:
        """The log ``rows`` rows at a time (views), in order; a log of no rows gives none."""
        for start in range(0, len(self), rows):
            yield TickLog(self.columns, self.data[start:start + rows], self.categories)

    def labels(self, name: str) -> np.ndarray:
        """A categorical column as an array of its labels (strings)."""
        return np.asarray(self.categories[name], dtype=object)[self[name].astype(np.int64)]

    def to_arrow(self):
        """The log as an Arrow table: float64 columns, categorical ones as dictionary arrays of their labels,
        every field declared non-nullable (a tick log has no nulls; NaN is a value): Parquet then writes
        no definition levels, which took a third of the time of writing a part (0.50 against 0.33 us a row
        of the 51 columns).

        Built from buffers: pyarrow's converters import pandas (half a second of a command's start-up). A
        float column that is contiguous (one log row, or a column-major log) is wrapped, not copied: the
        table is then a view of ``data``."""
        import pyarrow as pa

        rows = len(self)
        arrays = []
        for i, name in enumerate(self.columns):
            if name in self.categories:
                codes = pa.Array.from_buffers(pa.int32(), rows, [None, pa.py_buffer(
                    np.ascontiguousarray(self.data[:, i], dtype=np.int32))])
                arrays.append(pa.DictionaryArray.from_arrays(codes, _labels(self.categories[name])))
            else:
                arrays.append(pa.Array.from_buffers(pa.float64(), rows, [None, pa.py_buffer(
                    np.ascontiguousarray(self.data[:, i]))]))
        return pa.Table.from_arrays(arrays, schema=pa.schema(
            [pa.field(name, array.type, nullable=False) for name, array in zip(self.columns, arrays)]))

    def write_parquet(self, target: Path | BinaryIO, metadata: Mapping[str, str] | None = None) -> None:
        """Write the log as Parquet to a path or an open binary file (see maresim.output_folder), with
        ``metadata`` as the file's key-value metadata."""
        import pyarrow.parquet as pq

        table = self.to_arrow()
        if metadata:
            table = table.replace_schema_metadata({**(table.schema.metadata or {}), **metadata})
        pq.write_table(table, target)

    def write_csv(self, target: Path | BinaryIO) -> None:
        """Write the log as CSV (categories as their labels) to a path or an open binary file."""
        import pyarrow as pa
        import pyarrow.csv as pcsv

        table = self.to_arrow()
        schema = pa.schema([(f.name, pa.string() if f.name in self.categories else f.type) for f in table.schema])
        pcsv.write_csv(table.cast(schema), target)


def _labels(labels: tuple[str, ...]):
    """An Arrow string array of ``labels``, built from its buffers (see TickLog.to_arrow)."""
    import pyarrow as pa

    encoded = [label.encode("utf-8") for label in labels]
    offsets = np.cumsum([0, *map(len, encoded)], dtype=np.int32)
    return pa.Array.from_buffers(pa.string(), len(labels), [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded))])
