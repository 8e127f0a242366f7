"""The tick log: one row per controller tick, numeric columns, SI units and radians."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np


@dataclasses.dataclass(frozen=True, slots=True)
class TickLog:
    """Named float columns over a (rows x columns) array; ``log["u"]`` gives one column."""

    columns: tuple[str, ...]
    data: np.ndarray

    def __post_init__(self) -> None:
        if self.data.ndim != 2 or self.data.shape[1] != len(self.columns):
            raise ValueError(f"log data of shape {self.data.shape} does not match {len(self.columns)} columns")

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

    def to_arrow(self):
        import pyarrow as pa

        return pa.table({name: self.data[:, i] for i, name in enumerate(self.columns)})

    def write_parquet(self, path: Path) -> Path:
        import pyarrow.parquet as pq

        pq.write_table(self.to_arrow(), path)
        return path

    def write_csv(self, path: Path) -> Path:
        np.savetxt(path, self.data, delimiter=",", header=",".join(self.columns), comments="")
        return path
