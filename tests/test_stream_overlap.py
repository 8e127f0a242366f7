"""What a streamed run hands to other threads (maresim.flight.mission_run.fly_streamed takes each chunk in a
thread while the loop flies the next; LogPartWriter writes parts in another): nothing they hold is changed
afterwards, and their errors reach the caller.

The independent source is the same mission flown in memory (``fly``: one compiled call, its whole log in one
buffer) and the rows appended to the writer as they were when appended.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from maresim.bench import ENDURANCE_MISSION
from maresim.flight.log_parts import LogPartWriter, part_files
from maresim.flight.mission_run import fly, fly_streamed
from maresim.mission.loading import load_mission
from maresim.sim.log import TickLog


def _mission(tmp_path: Path, max_time: float) -> Path:
    path = tmp_path / "endurance.toml"
    path.write_text(ENDURANCE_MISSION.format(max_time=max_time))
    return path


def test_the_chunks_a_sink_keeps_stay_the_rows_flown(tmp_path):
    """A log_sink that keeps every chunk it is given (no copy) holds, at the end of a run of four chunks,
    the rows of the same mission flown in memory, bit for bit: no chunk is a view of the loop's buffer,
    which the next chunk overwrites. Planted and caught: the chunk handed to the thread without its copy
    (``TickLog(chunk.columns, chunk.data, ...)``): the kept rows were later chunks'."""
    loaded = load_mission(_mission(tmp_path, 1000.0))
    kept: list[TickLog] = []
    fly_streamed(loaded, log_sink=kept.append, figures=False)
    assert len(kept) == 4
    np.testing.assert_array_equal(np.concatenate([chunk.data for chunk in kept]), fly(loaded).log.data)


def test_an_error_of_the_sink_reaches_the_caller(tmp_path):
    """log_sink failing on the second chunk raises its error from fly_streamed, and no chunk after the
    failing one reaches the sink more than the two that may be in flight. Planted and caught: the
    futures of the chunk thread never read (the error was lost and the run ended as if written)."""
    loaded = load_mission(_mission(tmp_path, 1800.0))
    calls = []

    class Full(OSError):
        pass

    def sink(chunk: TickLog) -> None:
        calls.append(len(chunk))
        if len(calls) == 2:
            raise Full("the disk is full")

    with pytest.raises(Full, match="the disk is full"):
        fly_streamed(loaded, log_sink=sink, figures=False)
    assert 2 <= len(calls) <= 4  # the failing chunk, and at most PENDING_CHUNKS after it


def test_a_run_interrupted_after_its_chunks_still_hands_every_chunk_flown_to_the_sink(tmp_path, monkeypatch):
    """The loop interrupted (KeyboardInterrupt, as Ctrl-C) right after its third chunk, with a slow sink so that
    chunks still wait for the thread: the interrupt reaches the caller, and the sink has received all three
    chunks, the rows of the same mission flown in memory. Planted and caught: the pool shut down with its
    waiting chunks cancelled (the sink had two chunks of three)."""
    from maresim.flight.simulation import Simulation

    loaded = load_mission(_mission(tmp_path, 1800.0))
    whole = fly(loaded).log.data
    real_chunks = Simulation.chunks

    def interrupted(self):
        for count, item in enumerate(real_chunks(self), 1):
            yield item
            if count == 3:
                raise KeyboardInterrupt

    monkeypatch.setattr(Simulation, "chunks", interrupted)
    kept: list[TickLog] = []

    def slow_sink(chunk: TickLog) -> None:
        threading.Event().wait(0.3)
        kept.append(chunk)

    with pytest.raises(KeyboardInterrupt):
        fly_streamed(loaded, log_sink=slow_sink, figures=False)
    assert len(kept) == 3
    rows = np.concatenate([chunk.data for chunk in kept])
    np.testing.assert_array_equal(rows, whole[:len(rows)])


@pytest.mark.parametrize("order", ["F", "C1"])
def test_rows_appended_are_written_as_they_were_when_appended(tmp_path, monkeypatch, order):
    """LogPartWriter.append copies what it is given: rows whose columns are contiguous (a column-major
    array, which Arrow would wrap without a copy, or a single column) changed by the caller after append,
    while the part waits to be written, are written as they were. Planted and caught: the copy made only
    for one row or one column (the old test): the column-major part was written with the changed values."""
    rows = 1000
    columns = ("t", "x") if order == "F" else ("t",)
    data = np.arange(rows * len(columns), dtype=float).reshape(rows, len(columns))
    data = np.asfortranarray(data) if order == "F" else data
    expected = data.copy()
    real = pq.write_table
    release = threading.Event()

    def held(*args, **kwargs):
        assert release.wait(60.0)
        return real(*args, **kwargs)

    monkeypatch.setattr(pq, "write_table", held)
    folder = tmp_path / "log.parquet"
    folder.mkdir()
    writer = LogPartWriter(folder, run="r")
    writer.append(TickLog(columns, data))
    data[:] = -1.0  # the caller reuses its buffer while the part is still queued
    release.set()
    writer.close()
    table = pq.read_table(part_files(folder)[0])
    np.testing.assert_array_equal(np.column_stack([table.column(name).to_numpy() for name in columns]), expected)
