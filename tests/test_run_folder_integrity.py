"""A run's folder holds one run, whole, and says which (issue 19, item 8): never two runs' files at once,
never an input replaced, never another kind's folder, and a log read or exported only as it was written.

The independent sources: the mission files' text (their seeds), the bytes of the files as first written,
the file system's identity of a folder (a symlink, a bind mount), and the same flight flown again.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

import maresim
from maresim.cli import app
from maresim.errors import InputError
from maresim.flight.log_parts import RUN_METADATA, DamagedLogError, StoredLog, part_files
from maresim.flight.provenance import PARQUET_KEY

from forked_cli import CliServer

ROOT = Path(__file__).resolve().parents[1]
SWEEP_SHORT = ROOT / "tests" / "data" / "sweep_short_station.toml"
runner = CliRunner()

#: A two-leg mission of 700 s (three log parts of CHUNK_SECONDS = 300 s), on the true state; SEED is replaced.
MISSION = """\
# the user's own comment, which an expanded "as flown" copy would not keep
name = "integrity"
vehicle = "mares"
seed = SEED
max_time = 700.0

[start]
position = [0.0, 0.0, 0.0]
attitude_deg = [0.0, 0.0, 0.0]

[current]
velocity = [0.1, 0.15, 0.0]

[[legs]]
name = "dive"
vertical = { mode = "heave", w = 0.5, pitch_deg = 0.0 }
horizontal = { mode = "velocity", u = 0.5, r = 0.0 }
until = { depth = 1.5 }

[[legs]]
name = "hold"
vertical = { mode = "depth", depth = 1.5, pitch_deg = 0.0, controller = "pi" }
horizontal = { mode = "heading", u = 0.5, heading_deg = 30.0 }
"""


def _mission(folder: Path, seed: int = 1, name: str = "mission.toml") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(MISSION.replace("SEED", str(seed)))
    return path


def _seeds_and_runs(folder: Path) -> tuple[set, set]:
    """The seeds and the run ids the files of a run folder carry: mission.toml's seed (its text), each log
    part's (its metadata) and summary.json's."""
    seeds, runs = set(), set()
    try:
        seeds.add(("mission.toml", tomllib.loads((folder / "mission.toml").read_text())["seed"]))
    except FileNotFoundError:
        pass
    log = folder / "log.parquet"
    for part in (part_files(log) if log.is_dir() else []):
        try:
            metadata = pq.read_metadata(part).metadata
        except FileNotFoundError:  # removed since it was listed
            continue
        seeds.add(("part", json.loads(metadata[PARQUET_KEY.encode()])["seed"]))
        runs.add(("part", metadata[RUN_METADATA.encode()].decode()))
    try:
        summary = json.loads((folder / "summary.json").read_text())
    except FileNotFoundError:
        return seeds, runs
    seeds.add(("summary", summary["provenance"]["seed"]))
    runs.add(("summary", summary["log"]["run"]))
    return seeds, runs


def _one_run(folder: Path) -> None:
    """The folder holds the files of one run at most: one seed, one run id, whatever carries them."""
    seeds, runs = _seeds_and_runs(folder)
    assert len({seed for _, seed in seeds}) <= 1, f"two runs' files in {folder}: {sorted(seeds)}"
    assert len({run for _, run in runs}) <= 1, f"two runs' files in {folder}: {sorted(runs)}"


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """A whole run of MISSION (seed 1) streamed into its folder: (the folder, the result, the mission file)."""
    folder = tmp_path_factory.mktemp("flown")
    mission = _mission(folder / "input")
    result = maresim.run(mission, folder / "run", plots=False)
    assert len(part_files(folder / "run" / "log.parquet")) == 3
    return folder / "run", result, mission


def _copy(run: Path, where: Path) -> Path:
    shutil.copytree(run, where, ignore=shutil.ignore_patterns(".maresim*"))
    return where


# --- save() onto its own folder ---------------------------------------------------------------------


def test_save_onto_its_own_folder_by_another_path_is_refused_and_the_log_stays_whole(flown, tmp_path):
    """save() of a streamed result into its own folder reached through a symlink, or a bind mount of it
    (where the system allows mounting), is refused; the parts and summary.json are left byte for byte.
    Planted: the paths compared as strings after resolve() (a bind mount is another path: the log was
    emptied, then summary.json said complete with no row)."""
    run, result, _ = flown
    before = {path.name: path.read_bytes() for path in [*part_files(run / "log.parquet"), run / "summary.json"]}
    aliases = [tmp_path / "symlink"]
    aliases[0].symlink_to(run)
    mount = tmp_path / "mount"
    mount.mkdir()
    mounted = subprocess.run(["mount", "--bind", str(run), str(mount)], capture_output=True).returncode == 0
    if mounted:
        aliases.append(mount)
    try:
        for alias in aliases:
            with pytest.raises(InputError, match="already written there"):
                result.save(alias)
    finally:
        if mounted:
            subprocess.run(["umount", str(mount)], check=True)
    assert {path.name: path.read_bytes() for path in [*part_files(run / "log.parquet"), run / "summary.json"]} == before
    if not mounted:
        pytest.skip("the symlink was checked; bind mounts are not allowed here")


# --- inputs are never replaced ----------------------------------------------------------------------


def test_a_run_never_replaces_the_mission_file_it_flies(tmp_path):
    """`maresim run DIR/mission.toml --out DIR` exits 2 naming the file, and leaves the user's file (its
    comment) byte for byte and the folder without a run; the same through a symlink to that folder.
    Planted: no check of the inputs (the file was replaced by the expanded mission, its comment gone)."""
    mission = _mission(tmp_path / "dir")
    text = mission.read_bytes()
    (tmp_path / "alias").symlink_to(tmp_path / "dir")
    for out in (tmp_path / "dir", tmp_path / "alias"):
        result = runner.invoke(app, ["run", str(mission), "--out", str(out)])
        assert result.exit_code == 2, result.output
        assert "mission.toml is the mission file this run reads" in result.output
        assert mission.read_bytes() == text
        assert sorted(p.name for p in (tmp_path / "dir").iterdir() if not p.name.startswith(".")) == ["mission.toml"]


# --- never two runs in a folder ---------------------------------------------------------------------


def test_the_folder_holds_one_run_after_every_step_of_a_run_replacing_another(flown, tmp_path, monkeypatch):
    """A run of seed 2 into a folder holding the whole run of seed 1: after every file operation of it
    (each rename of a file into place, each removal, each folder moved aside), the folder's files carry
    one seed (mission.toml's text, the parts' metadata, summary.json) and one run id. Planted: the old
    log's parts removed by the log writer, after the new mission.toml was written (seed 2 beside seed 1's
    rows); the log folder skipped when clearing."""
    import maresim.output_folder as output_folder

    run, _, _ = flown
    folder = _copy(run, tmp_path / "run")
    checked = []

    def checking(function):
        def call(*args, **kwargs):
            value = function(*args, **kwargs)
            _one_run(folder)
            checked.append(function.__name__)
            return value
        return call

    monkeypatch.setattr(os, "replace", checking(os.replace))
    monkeypatch.setattr(os, "rename", checking(os.rename))
    monkeypatch.setattr(os, "unlink", checking(os.unlink))
    monkeypatch.setattr(output_folder.shutil, "rmtree", checking(shutil.rmtree))
    maresim.run(_mission(tmp_path / "input", seed=2), folder, plots=False)
    monkeypatch.undo()
    assert {"replace", "rename", "unlink"} <= set(checked) and len(checked) > 10
    seeds, runs = _seeds_and_runs(folder)
    assert seeds == {("mission.toml", 2), ("part", 2), ("summary", 2)}
    assert len({run for _, run in runs}) == 1 and {kind for kind, _ in runs} == {"part", "summary"}


@pytest.fixture(scope="module")
def cli_server(flown):
    """`maresim` processes forked from a server that has loaded the kernels MISSION flies (forked_cli.py)."""
    server = CliServer.start(flown[2])
    yield server
    server.close()


def test_a_run_killed_in_its_first_milliseconds_leaves_one_run(flown, cli_server, tmp_path):
    """`maresim run --seed 2` into a folder holding the whole run of seed 1, SIGKILLed at random times
    (seeded) within 40 ms of its first change to the folder (summary.json gone): after each kill the
    folder's files carry one seed and one run id, and the next run into it is whole. Planted: the old
    log's parts left in place by clear_run (the new run's files beside them: caught). Not caught, and not
    claimed: the old log removed just after the new mission.toml is written, a window of microseconds that
    none of the 8 kills hits (checked on this file and on its version before forked_cli.py). Each run is a
    process forked from a warm server (forked_cli.py): it starts in milliseconds instead of 1-2 s of CPU."""
    run, _, mission = flown
    folder = tmp_path / "run"
    chance = random.Random(19)
    for attempt in range(8):
        if folder.exists():
            shutil.rmtree(folder)
        _copy(run, folder)
        process = cli_server.popen("run", str(mission), "--seed", "2", "--out", str(folder))
        try:
            deadline = time.monotonic() + 300.0
            while (folder / "summary.json").exists() and process.poll() is None and time.monotonic() < deadline:
                time.sleep(0.0005)
            time.sleep(chance.uniform(0.0, 0.04))
            assert process.poll() is None, "the run ended before it was killed: nothing was tested"
            process.send_signal(signal.SIGKILL)
        finally:
            process.wait()
        assert process.returncode == -signal.SIGKILL
        _one_run(folder)
    code, _, stderr = cli_server.run("run", str(mission), "--seed", "3", "--out", str(folder))
    assert code == 0, stderr
    seeds, _ = _seeds_and_runs(folder)
    assert {seed for _, seed in seeds} == {3} and len(seeds) == 3  # mission.toml, the parts, the summary


# --- a folder's kind ---------------------------------------------------------------------------------


def test_a_sweep_into_a_runs_folder_and_a_run_into_a_sweeps_are_refused(flown, tmp_path):
    """`maresim sweep --out RUN_FOLDER` and `maresim run --out SWEEP_FOLDER` exit 2 naming the other kind,
    and leave every file of the folder as it was (mission.toml included). Planted: no kind claimed (each
    replaced the other's mission.toml and exited 0)."""
    run, _, mission = flown
    run_folder = _copy(run, tmp_path / "run")
    maresim.run(mission, run_folder, plots=False)  # a run's folder as maresim writes it (its kind recorded)
    sweep_folder = tmp_path / "sweep"
    made = runner.invoke(app, ["sweep", str(SWEEP_SHORT), "--runs", "2", "--jobs", "1", "--out", str(sweep_folder),
                               "--no-plots"])
    assert made.exit_code == 0, made.output

    def snapshot(folder: Path) -> dict[str, bytes]:
        return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}

    for command, folder, held in ((["sweep", str(SWEEP_SHORT), "--runs", "2"], run_folder, "run"),
                                  (["run", str(SWEEP_SHORT)], sweep_folder, "sweep")):
        before = snapshot(folder)
        result = runner.invoke(app, [*command, "--out", str(folder)])
        assert result.exit_code == 2, result.output
        assert f"holds a {held}" in result.output
        assert snapshot(folder) == before


def test_a_sweep_into_a_run_folder_of_an_older_maresim_is_refused(flown, tmp_path):
    """A run folder without a recorded kind (its lock file empty, as an older maresim left it) is told by
    its summary.json and log.parquet: the sweep is refused. Planted: the kind read from the lock alone."""
    run, _, _ = flown
    folder = _copy(run, tmp_path / "old")
    result = runner.invoke(app, ["sweep", str(SWEEP_SHORT), "--runs", "2", "--out", str(folder)])
    assert result.exit_code == 2, result.output
    assert "holds a run (summary.json and log.parquet)" in result.output
    assert not (folder / "sweep.plan.json").exists()


# --- a sweep's run replayed ------------------------------------------------------------------------


def _same_rows(a, b) -> bool:
    """Whether two Arrow tables hold the same columns and rows, bit for bit (NaN equal to NaN)."""
    if a.column_names != b.column_names or a.num_rows != b.num_rows:
        return False
    for name in a.column_names:
        x, y = a.column(name), b.column(name)
        if str(x.type).startswith("dictionary"):
            if x.to_pylist() != y.to_pylist():
                return False
        elif not np.array_equal(x.to_numpy().view(np.uint64), y.to_numpy().view(np.uint64)):
            return False
    return True


def test_a_sweep_run_folder_with_dispersed_plant_coefficients_replays_bit_for_bit(tmp_path):
    """`maresim run --sweep-run 1` of a sweep dispersing plant coefficients and the current, then `maresim run
    FOLDER/mission.toml`: the same rows, bit for bit, and different rows from the undispersed mission (the
    dispersion did change the flight); summary.json records the values drawn. Planted: the dispersed plant
    not written (plant.toml absent: the replay flew the file's plant)."""
    dispersion = tmp_path / "plant.dispersion.toml"
    dispersion.write_text('[parameters]\n'
                          '"plant.damping.quadratic.X_uu" = { distribution = "uniform", low = 0.5, high = 0.7 }\n'
                          '"plant.rigid_body.mass" = { distribution = "uniform", low = 1.05, high = 1.1 }\n'
                          '"current.speed" = { distribution = "uniform", low = 0.0, high = 0.3 }\n')
    first = runner.invoke(app, ["run", str(SWEEP_SHORT), "--sweep-run", "1", "--runs", "4", "--seed", "5",
                                "--disperse", str(dispersion), "--out", str(tmp_path / "swept"), "--csv",
                                "--no-plots"])
    assert first.exit_code == 0, first.output
    replay = runner.invoke(app, ["run", str(tmp_path / "swept" / "mission.toml"), "--out", str(tmp_path / "replay"),
                                 "--no-plots"])
    assert replay.exit_code == 0, replay.output
    nominal = runner.invoke(app, ["run", str(SWEEP_SHORT), "--out", str(tmp_path / "nominal"), "--no-plots"])
    assert nominal.exit_code == 0, nominal.output
    swept, replayed, undispersed = (pq.read_table(tmp_path / name / "log.parquet")
                                    for name in ("swept", "replay", "nominal"))
    assert _same_rows(swept, replayed)
    assert swept.num_rows == undispersed.num_rows and not _same_rows(swept, undispersed)
    drawn = json.loads((tmp_path / "swept" / "summary.json").read_text())["dispersed"]
    assert set(drawn) == {"plant.damping.quadratic.X_uu", "plant.rigid_body.mass", "current.speed"}
    assert 0.5 <= drawn["plant.damping.quadratic.X_uu"] < 0.7 and 1.05 <= drawn["plant.rigid_body.mass"] < 1.1
    base = tomllib.loads((ROOT / "src" / "maresim" / "model" / "data" / "mares.toml").read_text())
    plant = tomllib.loads((tmp_path / "swept" / "plant.toml").read_text())
    # the factor applied to the shipped file's value (an independent product)
    assert plant["rigid_body"]["mass"] == base["rigid_body"]["mass"] * drawn["plant.rigid_body.mass"]


# --- the log's record -------------------------------------------------------------------------------


def _damage(folder: Path, case: str, other: Path) -> None:
    log = folder / "log.parquet"
    if case == "missing middle part":
        (log / "part-00001.parquet").unlink()
    elif case == "extra part":
        shutil.copy(log / "part-00002.parquet", log / "part-00003.parquet")
    elif case == "foreign part":
        shutil.copy(other / "log.parquet" / "part-00001.parquet", log / "part-00001.parquet")
    elif case == "changed byte":
        path = log / "part-00001.parquet"
        data = bytearray(path.read_bytes())
        data[len(data) // 2] ^= 0xFF
        path.write_bytes(bytes(data))


DAMAGES = ["missing middle part", "extra part", "foreign part", "changed byte"]


@pytest.fixture(scope="module")
def other_run(tmp_path_factory):
    """A whole run of MISSION with seed 2 (its parts are another run's)."""
    folder = tmp_path_factory.mktemp("other")
    maresim.run(_mission(folder / "input", seed=2), folder / "run", plots=False)
    return folder / "run"


@pytest.mark.parametrize("case", DAMAGES)
def test_a_damaged_log_is_refused_by_export_and_by_reading(flown, other_run, tmp_path, case):
    """A run folder whose log lost its middle part, gained an extra one, holds another run's part under a
    recorded name, or a part with one byte changed: `maresim export` exits 2 naming the log and writes
    nothing; StoredLog refuses to read it (DamagedLogError: open, or the whole-part read of chunks() for the
    changed byte, which the cheap checks of sizes and footers cannot see). Planted: no record checked
    (export exited 0 with the damaged rows)."""
    pytest.importorskip("foxglove")
    run, _, _ = flown
    folder = _copy(run, tmp_path / "run")
    _damage(folder, case, other_run)
    result = runner.invoke(app, ["export", str(folder)])
    assert result.exit_code == 2, result.output
    assert "log.parquet" in result.output and not (folder / "log.mcap").exists()
    with pytest.raises(DamagedLogError):
        log = StoredLog(folder / "log.parquet")
        for _ in log.chunks(["z"]):
            pass


def test_the_record_lists_every_part_with_its_rows_bytes_and_hash(flown):
    """summary.json's log record: each part's name, rows (its Parquet footer), bytes (its size) and SHA-256
    (of the file's bytes), the rows in all, and the run id every part carries. Planted: the hash taken
    before the last write of the part (a truncated digest)."""
    import hashlib

    run, _, _ = flown
    record = json.loads((run / "summary.json").read_text())["log"]
    parts = part_files(run / "log.parquet")
    assert [part["name"] for part in record["parts"]] == [p.name for p in parts]
    for part, path in zip(record["parts"], parts):
        assert part["rows"] == pq.read_metadata(path).num_rows
        assert part["bytes"] == path.stat().st_size
        assert part["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
        assert pq.read_metadata(path).metadata[RUN_METADATA.encode()].decode() == record["run"]
    assert record["rows"] == pq.read_table(run / "log.parquet").num_rows


# --- a streamed result is bound to its run ----------------------------------------------------------


def test_a_streamed_result_reads_only_its_own_run(flown, tmp_path):
    """maresim.run's result, after a second run (another seed) into its folder: read_log, log_chunks and
    save() elsewhere refuse (DamagedLogError naming the other run) instead of giving or copying the other
    flight's rows, and the other folder gets no summary.json. Planted: StoredLog reading whatever parts
    are there (the second run's rows came back)."""
    _, _, mission = flown
    first = maresim.run(mission, tmp_path / "run", plots=False)
    rows = first.read_log(["z"])
    maresim.run(_mission(tmp_path / "input", seed=2), tmp_path / "run", plots=False)
    with pytest.raises(DamagedLogError, match="another run"):
        first.read_log(["z"])
    with pytest.raises(DamagedLogError, match="another run"):
        next(first.log_chunks(["z"]))
    with pytest.raises(DamagedLogError, match="another run"):
        first.save(tmp_path / "copy")
    assert not (tmp_path / "copy" / "summary.json").exists()
    assert len(rows) > 0


# --- a result of a run still flying ------------------------------------------------------------------


def test_a_result_saved_mid_run_says_incomplete_and_is_not_exported(flown, tmp_path):
    """Simulation.result().save() before the end writes complete: false with status running, and
    `maresim export` of that folder exits 2; the same run saved at its end says complete: true. Planted:
    complete = (status != "failed") (true for a run still flying)."""
    pytest.importorskip("foxglove")
    _, _, mission = flown
    simulation = maresim.Simulation(mission)
    simulation.step(1000)
    simulation.result().save(tmp_path / "mid", plots=False)
    summary = json.loads((tmp_path / "mid" / "summary.json").read_text())
    assert summary["status"] == "running" and summary["complete"] is False
    result = runner.invoke(app, ["export", str(tmp_path / "mid")])
    assert result.exit_code == 2 and "still flying" in result.output, result.output
    simulation.run()
    simulation.result().save(tmp_path / "end", plots=False)
    assert json.loads((tmp_path / "end" / "summary.json").read_text())["complete"] is True


def test_the_export_reads_the_names_the_run_writes():
    """maresim.report.mcap_export (below the flight layer) restates the run folder's names; they must be the
    flight's. Planted: the record's key renamed on one side only (every export refused)."""
    from maresim.flight import mission_run
    from maresim.report import mcap_export

    assert (mcap_export.LOG_FILE, mcap_export.SUMMARY_FILE, mcap_export.LOG_RECORD, mcap_export.RUNNING_STATUS) == (
        mission_run.LOG_NAME, mission_run.SUMMARY_NAME, mission_run.LOG_RECORD_KEY, mission_run.RUNNING_STATUS)
