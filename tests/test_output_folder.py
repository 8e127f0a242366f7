"""The output folder: refused when unusable, locked while written, every file written atomically."""

from __future__ import annotations

import errno
import fcntl
import json
import os
import tomllib
from pathlib import Path

import pytest

from maresim.errors import InputError
from maresim.output_folder import LOCK_NAME, OutputFolder, WriteError, write_atomic

SHORT_MISSION = """\
name = "short"
vehicle = "mares"
seed = 1
max_time = 30.0

[start]
position = [0.0, 0.0, 0.0]
attitude_deg = [0.0, 0.0, 0.0]

[[legs]]
name = "dive"
vertical = { mode = "heave", w = 0.5, pitch_deg = 0.0 }
horizontal = { mode = "velocity", u = 0.0, r = 0.0 }
until = { depth = 1.5 }

[[legs]]
name = "hold"
vertical = { mode = "depth", depth = 1.5, pitch_deg = 0.0, controller = "pi" }
until = { time = 10.0 }
"""
#: The files a run of maresim writes (README's list of outputs), summary.json the last.
RUN_FILES = {"log.parquet", "log.csv", "summary.json", "plan.png", "depth_pitch.png", "speeds.png", "thrusts.png",
             "lyapunov.png", "path_error.png", "estimate.png"}


class HeldLock:
    """The folder's lock taken the way another process would: its own descriptor and flock."""

    def __init__(self, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        self.fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT)
        fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)

    def release(self) -> None:
        os.close(self.fd)


def _free(folder: Path) -> bool:
    """Whether the folder's lock can be taken now (by anyone)."""
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False
    finally:
        os.close(fd)


@pytest.fixture(scope="module")
def short_result():
    from maresim.mission.loading import mission_from_dict
    from maresim.flight.mission_run import fly

    return fly(mission_from_dict(tomllib.loads(SHORT_MISSION), source="short.toml", base_dir=Path.cwd()))


def test_a_folder_locked_by_another_process_is_refused_and_ours_is_released(tmp_path):
    """Catches two writers in one folder: while someone holds the flock, entering is refused with a
    one-line InputError; once released it is accepted, and the lock is held only inside the block."""
    folder = tmp_path / "out"
    held = HeldLock(folder)
    with pytest.raises(InputError) as refused:
        OutputFolder(folder).__enter__()
    assert str(refused.value) == f"{folder}: is being written by another maresim process"
    held.release()
    with OutputFolder(folder):
        assert not _free(folder)
    assert _free(folder)


def test_a_file_a_path_under_a_file_and_bad_names_are_refused_in_one_line(tmp_path):
    """Catches tracebacks (FileExistsError, NotADirectoryError, ValueError: embedded null byte, ENAMETOOLONG)
    where the user gets a one-line reason naming the folder."""
    a_file = tmp_path / "notes.txt"
    a_file.write_text("mine")
    cases = {
        a_file: f"output folder {a_file}: is a file, not a folder",
        a_file / "deeper" / "out": f"output folder {a_file}/deeper/out: lies under {a_file}, which is a file, "
                                   f"not a folder",
        tmp_path / "a\0b": f"output folder {tmp_path}/a\\0b: holds a NUL byte: a file name cannot",
    }
    for path, message in cases.items():
        with pytest.raises(InputError) as refused:
            OutputFolder(path).__enter__()
        assert str(refused.value) == message
    with pytest.raises(InputError, match=r"is 256 bytes long: at most 255 bytes$"):
        OutputFolder(tmp_path / ("\u00e9" * 128)).__enter__()  # 128 characters, 256 bytes of UTF-8
    assert a_file.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("call, code, message", [
    ("mkdir", errno.EROFS, "cannot be created: Read-only file system"),
    ("mkdir", errno.EACCES, "cannot be created: Permission denied"),
    ("open", errno.EROFS, "cannot be written: Read-only file system"),
])
def test_a_folder_that_cannot_be_created_or_written_is_refused(tmp_path, monkeypatch, call, code, message):
    """Root ignores permissions, so the OS's refusal is simulated: catches the raw OSError traceback."""
    real = getattr(os, call)

    def refuse(path, *args, **kwargs):
        if str(path).startswith(str(tmp_path / "out")):
            raise OSError(code, os.strerror(code), str(path))
        return real(path, *args, **kwargs)

    folder = tmp_path / "out"
    if call == "open":
        folder.mkdir()  # an existing folder on a read-only file system
    monkeypatch.setattr(os, call, refuse)
    with pytest.raises(InputError) as refused:
        OutputFolder(folder).__enter__()
    assert str(refused.value).startswith(f"output folder {folder}: {message}")
    assert "\n" not in str(refused.value)


def test_write_atomic_replaces_a_symlink_and_never_touches_its_target(tmp_path):
    """Catches writes that follow a symlink planted at the file's name and overwrite a file outside."""
    outside = tmp_path / "precious.txt"
    outside.write_text("keep me")
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "log.parquet").symlink_to(outside)
    write_atomic(folder / "log.parquet", lambda file: file.write(b"new"))
    assert not (folder / "log.parquet").is_symlink() and (folder / "log.parquet").read_bytes() == b"new"
    assert outside.read_text() == "keep me"


def test_a_failed_write_keeps_the_old_file_whole_and_leaves_no_temporary(tmp_path):
    """Catches a disk-full traceback, a half-written file in place of the old one, and a stray temporary."""
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "summary.json").write_text("old")

    def half_then_full(file):
        file.write(b"half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    with pytest.raises(WriteError) as failed:
        write_atomic(folder / "summary.json", half_then_full)
    assert str(failed.value) == f"could not write {folder}/summary.json: No space left on device"
    assert (folder / "summary.json").read_text() == "old"
    assert sorted(p.name for p in folder.iterdir()) == ["summary.json"]

    def broken(file):
        raise ZeroDivisionError("a bug, not an I/O error")

    with pytest.raises(ZeroDivisionError):  # not disguised as a write error, and cleaned up all the same
        write_atomic(folder / "plan.png", broken)
    assert sorted(p.name for p in folder.iterdir()) == ["summary.json"]


def test_write_outputs_clears_the_previous_run_and_writes_the_summary_last(short_result, tmp_path, monkeypatch):
    """Catches a new log beside the previous run's plots or csv, a user's file removed, and a summary.json
    written before the other files (a killed run would then look complete)."""
    from maresim.flight.mission_run import write_outputs

    folder = tmp_path / "out"
    folder.mkdir()
    for name in RUN_FILES:
        (folder / name).write_text("previous run")
    (folder / "my_notes.md").write_text("the user's")
    (folder / ".maresim-0123456789abcdef.tmp").write_bytes(b"left by a killed run")
    order = []
    real_write = OutputFolder.write

    def recorded(self, name, write):
        order.append(name)
        return real_write(self, name, write)

    monkeypatch.setattr(OutputFolder, "write", recorded)
    written = write_outputs(short_result, folder, plots=False)
    flown = ["mission.toml", "vehicle.toml", "vehicle.gains.toml"]  # the mission as flown comes first
    assert order == [*flown, "summary.json"]  # the log's parts are written atomically by the log's writer
    assert [part.name for part in (folder / "log.parquet").iterdir()] == ["part-00000.parquet"]
    assert sorted(p.name for p in folder.iterdir()) == sorted([".maresim.lock", "log.parquet", "my_notes.md",
                                                               "summary.json", *flown])
    assert (folder / "my_notes.md").read_text() == "the user's"
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["complete"] is True and summary["files"] == [*flown, "log.parquet"]
    assert [p.name for p in written] == [*flown, "log.parquet", "summary.json"]


def test_a_run_that_fails_while_writing_leaves_no_summary(short_result, tmp_path):
    """Catches the previous run's summary.json surviving beside a new log when drawing the figures fails."""
    from maresim.flight.mission_run import write_outputs

    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps({"complete": True, "mission": "previous"}))

    def failing(result):
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    with pytest.raises(OSError):
        write_outputs(short_result, folder, render=failing)
    assert not (folder / "summary.json").exists()
    assert (folder / "log.parquet" / "part-00000.parquet").is_file()


def test_a_partial_run_says_it_is_not_complete(short_result, tmp_path):
    """A run stopped by the integrator (status failed) writes its partial log with complete = false."""
    import dataclasses

    from maresim.flight.mission_run import write_outputs

    failed = dataclasses.replace(short_result, status="failed")
    write_outputs(failed, tmp_path, plots=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["complete"] is False and summary["status"] == "failed"


def test_the_library_draws_the_figures_without_forking(short_result, tmp_path, monkeypatch):
    """Catches os.fork() in the library (a deadlock hazard in Dask workers, notebooks and threaded hosts):
    the figures are drawn in this process, every one of them."""
    from maresim.flight.mission_run import write_outputs

    def no_fork():
        raise AssertionError("the library forked")

    monkeypatch.setattr(os, "fork", no_fork)
    written = write_outputs(short_result, tmp_path)
    pngs = [path for path in written if path.suffix == ".png"]
    assert len(pngs) == 6 and all(path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for path in pngs)  # no positioning


def test_a_folder_moved_aside_by_a_killed_writer_is_removed_by_the_next_and_never_followed(tmp_path):
    """discard() renames a subfolder aside, then removes it; a process killed between the two leaves it under
    a temporary name, which the next writer removes, without following a symlink inside it to the file
    it names. Planted: leftovers removed as files only (the folder aside stayed, with the old run's parts)."""
    outside = tmp_path / "keep.txt"
    outside.write_text("mine")
    folder = tmp_path / "out"
    with OutputFolder(folder) as out:
        log = out.subfolder("log.parquet")
        (log / "part-00000.parquet").write_bytes(b"old")
        out.discard("log.parquet")
        assert not (folder / "log.parquet").exists()
        aside = folder / ".maresim-0123456789abcdef.tmp"  # as a kill after the rename leaves it
        aside.mkdir()
        (aside / "part-00000.parquet").write_bytes(b"old")
        (aside / "link").symlink_to(outside)
    with OutputFolder(folder):
        assert sorted(p.name for p in folder.iterdir()) == [LOCK_NAME]
    assert outside.read_text() == "mine"
