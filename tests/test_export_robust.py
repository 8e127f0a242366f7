"""maresim export part by part, and its failures as one line: an empty or foreign log, a full disk.

The export reads a run folder's log a part at a time (EXPORT_ROWS rows), so its memory does not grow with the
mission; the file is the same whatever the part size. A write that fails (ENOSPC) is a WriteError naming
log.mcap, with nothing printed by foxglove-sdk, the previous file kept and no temporary left.
"""

from __future__ import annotations

import errno
import io
import os
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

import maresim
from maresim import output_folder
from maresim.cli import app
from maresim.envs.mares_env import open_water
from maresim.report import mcap_export
from maresim.report.mcap_export import MCAP_NAME, write_mcap

from test_mcap_export import read_mcap

runner = CliRunner()
#: A part size that divides neither the log nor its parts evenly.
SMALL_PART = 997


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    """60 s on acoustic fixes (0.5 Hz), flown in memory and saved as a run folder."""
    folder = tmp_path_factory.mktemp("export") / "run"
    result = maresim.fly(open_water("references", max_time=60.0, positioning=True))
    result.save(folder, plots=False)  # the export reads the log and summary.json, never a figure
    return {"result": result, "folder": folder, "rows": len(pd.read_parquet(folder / "log.parquet"))}


@pytest.fixture(scope="module")
def saved_messages(saved, tmp_path_factory):
    """The messages of the export of a copy of the saved folder (in one part), which two tests compare others
    against: exported and decoded once."""
    return _messages(write_mcap(_copy(saved, tmp_path_factory.mktemp("export-whole") / "whole")))


def _copy(saved, where: Path) -> Path:
    return Path(shutil.copytree(saved["folder"], where))


def _messages(path: Path) -> dict:
    read = read_mcap(path)
    return {topic: [(time, str(message)) for time, _, message in messages] for topic, messages in
            read["messages"].items()}


def test_the_export_reads_the_log_a_part_at_a_time_and_writes_the_same_file(saved, saved_messages, tmp_path,
                                                                          monkeypatch):
    """With parts of 997 rows, no part handed to the writer is longer, they cover every row of log.parquet
    once, and every topic holds the same messages as the export in one part; a flight's result, sliced, too.
    Planted: parts() yielding the whole log at once (a part of 6,001 rows); the fix markers' ids counted
    from each part's first row (fix-0 twice: the messages differ)."""
    monkeypatch.setattr(mcap_export, "EXPORT_ROWS", SMALL_PART)
    sizes = []
    original = mcap_export.McapWriter.write_ticks

    def spy(self, run, times):
        sizes.append(len(run))
        return original(self, run, times)

    monkeypatch.setattr(mcap_export.McapWriter, "write_ticks", spy)
    parted = write_mcap(_copy(saved, tmp_path / "parted"))
    assert max(sizes) <= SMALL_PART and sum(sizes) == saved["rows"] and len(sizes) > 1
    expected = saved_messages  # the export of the folder in one part
    assert _messages(parted) == expected
    sizes.clear()
    sliced = write_mcap(saved["result"], tmp_path / "sliced.mcap")
    assert max(sizes) <= SMALL_PART and sum(sizes) == saved["rows"]
    assert _messages(sliced) == expected


def test_a_run_streamed_to_its_folder_is_exported_from_its_parts_as_the_folder_is(saved_messages, tmp_path,
                                                                               monkeypatch):
    """``maresim run --mcap`` exports the streamed run's result, whose log is its log.parquet: the file holds
    the messages of the folder's export, and the log reaches the writer part by part, never read whole (a
    spy on StoredLog.read: only the PLAN_COLUMNS). Planted: the result's log read whole (StoredLog.read of
    every column: the spy fails)."""
    from maresim.flight.log_parts import StoredLog

    streamed = maresim.run(open_water("references", max_time=60.0, positioning=True), tmp_path / "streamed",
                           plots=False)
    asked = []
    read = StoredLog.read

    def spy(self, columns=None, **kwargs):
        asked.append(None if columns is None else list(columns))
        return read(self, columns, **kwargs)

    monkeypatch.setattr(StoredLog, "read", spy)
    exported = write_mcap(streamed.run, tmp_path / "streamed.mcap")
    assert asked == [list(mcap_export.PLAN_COLUMNS)]
    assert _messages(exported) == saved_messages


@pytest.mark.parametrize("case", ["no part", "no rows", "a column missing"])
def test_a_log_that_is_empty_or_not_maresims_is_refused_in_one_line(saved, tmp_path, case):
    """An empty log.parquet/ folder (a run killed before its first part) raised KeyError: 't'; a part with no
    rows or without a column the export reads, KeyError too. Planted: the check of the parts removed ("no part"
    fails: the KeyError traceback, exit 1)."""
    folder = _copy(saved, tmp_path / "run")
    log = folder / "log.parquet"
    parts = sorted(log.iterdir())
    table = pq.read_table(parts[0])
    for part in parts:
        part.unlink()
    if case == "no rows":
        pq.write_table(table.slice(0, 0), parts[0])
    elif case == "a column missing":
        pq.write_table(table.drop(["z_ref"]), parts[0])
    _record_as_it_is(folder)  # the record agrees with the damaged log: the checks of its content are reached
    expected = {"no part": "log.parquet is a folder with no part", "no rows": "log.parquet holds no rows",
                "a column missing": "log.parquet has no column z_ref"}[case]
    result = runner.invoke(app, ["export", str(folder)])
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith(f"maresim: run folder {folder}: {expected}") and result.stderr.count("\n") == 1
    assert not (folder / MCAP_NAME).exists()


def _record_as_it_is(folder: Path) -> None:
    """Rewrite summary.json's record of log.parquet (its "log": parts by name, rows, bytes, SHA-256, and the
    rows in all) to what the folder holds now, computed here from the files with pyarrow and hashlib."""
    import hashlib
    import json

    summary = json.loads((folder / "summary.json").read_text())
    parts = [{"name": path.name, "rows": pq.ParquetFile(path).metadata.num_rows, "bytes": path.stat().st_size,
              "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
             for path in sorted((folder / "log.parquet").glob("*.parquet"))]
    summary["log"] = {**summary["log"], "rows": sum(part["rows"] for part in parts), "parts": parts}
    (folder / "summary.json").write_text(json.dumps(summary))


class _Disk(io.RawIOBase):
    """A file on a disk with ``room`` bytes left: a write past it raises ENOSPC, as the kernel's would."""

    def __init__(self, file, room: int) -> None:
        self.file, self.room = file, room

    def writable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def write(self, data) -> int:
        if len(data) > self.room:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.room -= len(data)
        return self.file.write(data)

    def seek(self, *args) -> int:
        return self.file.seek(*args)

    def tell(self) -> int:
        return self.file.tell()

    def close(self) -> None:
        self.file.close()
        super().close()


def test_a_full_disk_while_log_mcap_is_written_exits_1_in_one_line(saved, tmp_path, monkeypatch):
    """The disk fills 200 kB into log.mcap: exit 1, one line naming the file and the OS's reason, nothing of
    foxglove-sdk's ("error logging message: McapError" a message, 390,000 lines of them for a short run), the
    previous log.mcap kept and no temporary file. Planted: foxglove-sdk given the file itself instead of the
    _Sink (a raw RuntimeError FoxgloveError traceback)."""
    folder = _copy(saved, tmp_path / "run")
    write_mcap(folder)
    before = (folder / MCAP_NAME).read_bytes()
    fdopen = os.fdopen
    monkeypatch.setattr(output_folder.os, "fdopen", lambda fd, mode: _Disk(fdopen(fd, mode), 200_000))
    result = runner.invoke(app, ["export", str(folder)])
    assert result.exit_code == 1, result.output
    assert result.stderr == f"maresim: could not write {folder / MCAP_NAME}: No space left on device\n"
    assert result.stdout == ""
    assert (folder / MCAP_NAME).read_bytes() == before
    assert sorted(p.name for p in folder.iterdir() if p.name.startswith(".")) == [".maresim.lock"]


def test_a_full_tmpfs_while_log_mcap_is_written_exits_1_in_one_line(saved, tmp_path):
    """The same on a real file system that fills: a 1 MiB tmpfs (skipped where it cannot be mounted). Planted:
    write_atomic letting the OSError through (its traceback)."""
    mount = tmp_path / "disk"
    mount.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)],
                                           capture_output=True).returncode != 0:
        pytest.skip("a tmpfs cannot be mounted here")
    try:
        folder = mount / "run"
        folder.mkdir()
        shutil.copy(saved["folder"] / "summary.json", folder)
        shutil.copytree(saved["folder"] / "log.parquet", folder / "log.parquet")
        result = runner.invoke(app, ["export", str(folder)])
        assert result.exit_code == 1, result.output
        assert result.stderr == f"maresim: could not write {folder / MCAP_NAME}: No space left on device\n"
        assert sorted(p.name for p in folder.iterdir()) == [".maresim.lock", "log.parquet", "summary.json"]
    finally:
        subprocess.run(["umount", str(mount)], check=False)
