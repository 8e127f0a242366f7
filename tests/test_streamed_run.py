"""Runs streamed to their folder a chunk at a time (issue 12): the log on disk, a killed run, the log's rate.

The independent source is the same mission flown in memory (``fly``: one compiled call, the whole log in one
buffer), whose rows the streamed folder must hold bit for bit, and the mission file's text.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from maresim.bench import ENDURANCE_MISSION
from maresim.errors import InputError
from maresim.flight.log_parts import StoredLog, part_files
from maresim.flight.mission_run import CHUNK_SECONDS, fly, fly_to_folder, summary_of
from maresim.mission.loading import load_mission, overridden

ROOT = Path(__file__).resolve().parents[1]
TOUR = ROOT / "src" / "maresim" / "missions" / "default.toml"

def _long(tmp_path: Path, max_time: float, log: str = "", name: str = "long.toml") -> Path:
    """The benchmarks' endurance mission (a line, a circle, then a hold to max_time, on the true state:
    nothing drawn at random, so max_time changes no row) of ``max_time`` seconds, with the TOML ``log``
    appended (a ``[log]`` table)."""
    path = tmp_path / name
    path.write_text(ENDURANCE_MISSION.format(max_time=max_time) + log)
    return path


def _frame(table) -> dict[str, np.ndarray]:
    return {name: (np.asarray(table.column(name).to_pylist(), dtype=object)
                   if str(table.column(name).type).startswith("dictionary") else table.column(name).to_numpy())
            for name in table.column_names}


def _assert_same_rows(stored, flown) -> None:
    """Every column of the Arrow table ``stored`` equals the TickLog ``flown`` (labels for categories)."""
    assert stored.num_rows == len(flown)
    frame = _frame(stored)
    for name in flown.columns:
        expected = flown.labels(name) if name in flown.categories else flown[name]
        if name in flown.categories:
            assert list(frame[name]) == list(expected), name
        else:
            np.testing.assert_array_equal(frame[name], expected, err_msg=name)


def test_a_streamed_run_writes_the_log_and_summary_of_the_run_flown_in_memory(tmp_path):
    """The tour streamed to its folder (a part per CHUNK_SECONDS of mission) holds the rows of the tour flown
    in memory, bit for bit, and the same summary. Planted and caught: each chunk's last row dropped (as an
    Run.LOG_BASE one tick late would)."""
    loaded = load_mission(TOUR)
    flown = fly(loaded)
    result, written = fly_to_folder(loaded, tmp_path / "run", plots=False)
    parts = part_files(tmp_path / "run" / "log.parquet")
    ticks_per_part = round(CHUNK_SECONDS / loaded.gains.loop.control_period)
    assert len(parts) == -(-len(flown.log) // ticks_per_part)
    assert [pq.read_metadata(part).num_rows for part in parts[:-1]] == [ticks_per_part] * (len(parts) - 1)
    _assert_same_rows(pq.read_table(tmp_path / "run" / "log.parquet"), flown.log)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    expected = json.loads(json.dumps(summary_of(flown)))
    assert {key: summary[key] for key in expected} == expected
    assert isinstance(result.log, StoredLog) and len(result.log) == len(flown.log)
    np.testing.assert_array_equal(result.log["z"], flown.log["z"])


def test_a_stored_log_reads_a_leg_or_a_window_alone(tmp_path):
    """StoredLog.read of one leg, and of a time window, gives those rows of the log flown in memory and no
    other; chunks() gives every row once, in order. Planted and caught: the leg filter on the index + 1."""
    loaded = load_mission(TOUR)
    flown = fly(loaded)
    result, _ = fly_to_folder(loaded, tmp_path / "run", plots=False)
    leg = result.log.read(["z", "x"], legs=[3])
    mask = flown.log["leg"] == 3
    assert mask.any()
    np.testing.assert_array_equal(leg["z"], flown.log["z"][mask])
    assert leg.columns == ("t", "z", "x")
    window = result.log.read(["psi"], start=100.0, end=200.0)
    inside = (flown.log.t >= 100.0) & (flown.log.t <= 200.0)
    np.testing.assert_array_equal(window["psi"], flown.log["psi"][inside])
    np.testing.assert_array_equal(np.concatenate([chunk["t"] for chunk in result.log.chunks(["t"])]), flown.log.t)
    np.testing.assert_array_equal(result.log.labels("guidance_phase"), flown.log.labels("guidance_phase"))


def _processes_naming(text: str) -> list[int]:
    """The processes whose command line holds ``text``."""
    found = []
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and text in (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode():
                found.append(int(entry.name))
        except OSError:
            continue
    return found


def test_a_killed_run_leaves_a_readable_log_of_every_chunk_written(tmp_path):
    """`maresim run --csv` of a 10-hour mission, killed (SIGKILL) once three parts are on disk, leaves
    log.parquet readable (pyarrow reads the folder) with whole parts only: as many rows as parts times the
    chunk's ticks, and they are the first rows of the same mission flown in memory. No summary.json is
    left, no process of the run survives it, and the next run into the folder succeeds and leaves no
    temporary file of the killed one. Guards against: the log held until the end of the run (no part
    appears while it flies), a part left half-written (the rows would not be whole parts); planted and
    caught: the figure worker outliving the run (a fork holding the folder's lock: the next run was
    refused), the CSV's temporary file named so that no later run removes it."""
    mission = _long(tmp_path, 36000.0)
    out = tmp_path / "run"
    process = subprocess.Popen([sys.executable, "-m", "maresim.cli", "run", str(mission), "--out", str(out), "--csv"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 600.0
    try:
        while time.monotonic() < deadline and process.poll() is None:
            if (out / "log.parquet").is_dir() and len(part_files(out / "log.parquet")) >= 3:
                break
            time.sleep(0.002)
        assert process.poll() is None, "the run ended before it could be killed"
        os.kill(process.pid, signal.SIGKILL)
    finally:
        process.wait()
    deadline = time.monotonic() + 10.0
    while _processes_naming(str(out)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _processes_naming(str(out)) == []
    assert not (out / "summary.json").exists()
    table = pq.read_table(out / "log.parquet")
    parts = part_files(out / "log.parquet")
    ticks_per_part = round(CHUNK_SECONDS / 0.01)
    assert len(parts) >= 3 and table.num_rows == len(parts) * ticks_per_part
    duration = table.column("t")[-1].as_py()
    flown = fly(load_mission(_long(tmp_path, duration, name="prefix.toml")))
    _assert_same_rows(table, flown.log)
    assert [p.name for p in out.iterdir() if p.name.endswith(".tmp")]  # the CSV being written when killed
    rerun = subprocess.run([sys.executable, "-m", "maresim.cli", "run", str(_long(tmp_path, 30.0, name="short.toml")),
                            "--out", str(out), "--no-plots"], capture_output=True, text=True)
    assert rerun.returncode == 0, rerun.stderr
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == [".maresim.lock"]


def test_the_log_keeps_its_rate_and_the_summary_every_tick(tmp_path):
    """With [log] rate_hz = 100/7 Hz the log holds every 7th tick of the full-rate flight (from t = 0, across
    chunks of 30,000 ticks, not a multiple of 7) and its last row, in memory and streamed alike, and the
    summary is that of the full-rate flight (computed on every tick). Planted and caught: the summary
    computed on the kept rows, the kept rows counted from each chunk's start, the last row dropped."""
    every_tick = fly(load_mission(_long(tmp_path, 700.57)))
    loaded = load_mission(_long(tmp_path, 700.57, log=f"\n[log]\nrate_hz = {100.0 / 7.0!r}\n", name="ten.toml"))
    kept = np.append(np.arange(0, len(every_tick.log), 7), len(every_tick.log) - 1)
    assert len(every_tick.log) - 1 not in kept[:-1]  # the last row is not a multiple of 7 ticks
    assert round(CHUNK_SECONDS / 0.01) % 7 != 0 and len(every_tick.log) > 2 * round(CHUNK_SECONDS / 0.01)
    in_memory = fly(loaded)
    np.testing.assert_array_equal(in_memory.log.data, every_tick.log.data[kept])
    result, _ = fly_to_folder(loaded, tmp_path / "run", plots=False)
    np.testing.assert_array_equal(result.log.load().data, every_tick.log.data[kept])
    full = json.loads(json.dumps(summary_of(every_tick)))["legs"]
    assert json.loads(json.dumps(summary_of(in_memory)))["legs"] == full
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["legs"] == full


@pytest.mark.parametrize("rate, allowed", [(7.0, "must divide the control rate of 100 Hz"),
                                           (200.0, "must be in (0, 100] Hz"), (0.0, "must be > 0")])
def test_a_log_rate_the_loop_cannot_keep_is_refused_with_its_key(tmp_path, rate, allowed):
    """A rate that is not the control rate over a whole number, above it, or not positive, is refused
    naming log.rate_hz, the value and the rule."""
    with pytest.raises(InputError) as caught:
        load_mission(_long(tmp_path, 100.0, log=f"\n[log]\nrate_hz = {rate!r}\n"))
    message = str(caught.value)
    assert "log.rate_hz" in message and repr(rate) in message and allowed in message, message


def test_the_api_runs_into_a_folder_and_reads_the_log_lazily(tmp_path):
    """maresim.run writes what `maresim run` writes; its result's read_log and log_chunks give the rows of the
    same mission flown in memory (maresim.fly), a leg or a part at a time. Planted and caught: read_log's
    columns without t, log_chunks skipping the last part."""
    import maresim

    flown = maresim.fly(TOUR)
    streamed = maresim.run(TOUR, tmp_path / "run", plots=False)
    assert streamed.summary["legs"] == flown.summary["legs"]
    leg = streamed.read_log(["z", "guidance_phase"], legs=[2])
    expected = flown.log[flown.log.leg == 2]
    assert list(leg.columns) == ["t", "z", "guidance_phase"]
    np.testing.assert_array_equal(leg.z.to_numpy(), expected.z.to_numpy())
    assert list(leg.guidance_phase.astype(str)) == list(expected.guidance_phase.astype(str))
    np.testing.assert_array_equal(flown.read_log(["z"], legs=[2]).z.to_numpy(), expected.z.to_numpy())
    chunks = list(streamed.log_chunks(["y"]))
    assert len(chunks) == len(part_files(tmp_path / "run" / "log.parquet"))
    np.testing.assert_array_equal(np.concatenate([chunk.y.to_numpy() for chunk in chunks]), flown.log.y.to_numpy())


def test_the_csv_log_of_a_streamed_run_is_the_parquet_log(tmp_path):
    """With csv, log.csv holds one header and every row of every part, in order (its t and its labels equal
    the Parquet log's), and no temporary file is left. Planted and caught: a header written per part, the
    last part's rows not written before the rename."""
    import pyarrow.csv as pcsv

    loaded = load_mission(TOUR)
    fly_to_folder(loaded, tmp_path / "run", csv=True, plots=False)
    stored = pq.read_table(tmp_path / "run" / "log.parquet")
    assert len(part_files(tmp_path / "run" / "log.parquet")) > 1
    written = pcsv.read_csv(tmp_path / "run" / "log.csv")
    assert written.num_rows == stored.num_rows and written.column_names == stored.column_names
    np.testing.assert_array_equal(written.column("t").to_numpy(), stored.column("t").to_numpy())
    assert written.column("guidance_phase").to_pylist() == stored.column("guidance_phase").cast("string").to_pylist()
    assert sorted(p.name for p in (tmp_path / "run").iterdir() if p.name.startswith(".")) == [".maresim.lock"]


def test_a_write_that_fails_mid_run_leaves_whole_parts_from_the_first_and_no_csv(tmp_path, monkeypatch):
    """The third part failing (a full disk) raises WriteError naming it; the two parts before it stay, no
    later part is written (a hole in the log would read as one table with minutes missing), and neither
    summary.json nor log.csv nor a temporary is left. Planted and caught: the writer going on after a
    failed part (parts 0, 1, 3 ... were left), the CSV renamed into place after a failure."""
    import errno

    from maresim.output_folder import WriteError

    real = pq.write_table
    calls = []

    def third_fails(*args, **kwargs):
        calls.append(1)
        if len(calls) == 3:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(*args, **kwargs)

    monkeypatch.setattr(pq, "write_table", third_fails)
    with pytest.raises(WriteError) as caught:
        fly_to_folder(load_mission(_long(tmp_path, 1800.0)), tmp_path / "run", csv=True, plots=False)
    assert "part-00002.parquet" in str(caught.value)
    assert [p.name for p in part_files(tmp_path / "run" / "log.parquet")] == ["part-00000.parquet",
                                                                               "part-00001.parquet"]
    assert pq.read_table(tmp_path / "run" / "log.parquet").num_rows == 2 * round(CHUNK_SECONDS / 0.01)
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == sorted(
        [".maresim.lock", "log.parquet", "mission.toml", "vehicle.toml", "vehicle.gains.toml"])


def test_a_streamed_result_saves_elsewhere_and_never_onto_its_own_log(tmp_path):
    """save() of maresim.run's result into another folder writes the same parts and summary; into its own
    folder it is refused, and the log there is left whole. Planted and caught: saving a StoredLog read as
    an in-memory log (AttributeError), the parts deleted before they were read (an empty log with
    complete: true)."""
    import maresim

    streamed = maresim.run(TOUR, tmp_path / "run", plots=False)
    streamed.save(tmp_path / "copy")
    parts = [p.name for p in part_files(tmp_path / "run" / "log.parquet")]
    assert parts == [p.name for p in part_files(tmp_path / "copy" / "log.parquet")]
    for part in parts:  # the same rows and the same provenance: the same bytes
        assert (tmp_path / "copy" / "log.parquet" / part).read_bytes() == (
            tmp_path / "run" / "log.parquet" / part).read_bytes(), part
    assert json.loads((tmp_path / "copy" / "summary.json").read_text())["legs"] == streamed.summary["legs"]
    with pytest.raises(InputError, match="already written there"):
        streamed.save(tmp_path / "run")
    assert [p.name for p in part_files(tmp_path / "run" / "log.parquet")] == parts


def test_a_column_or_a_leg_the_log_lacks_is_refused_by_name(tmp_path):
    """read_log of a column the log does not have is a KeyError naming it, streamed or in memory (it was
    pyarrow's schema dump, and tuple.index's message); a leg the mission does not have (the tour has 6) is
    an InputError naming it and the legs there are (it was an empty frame)."""
    import maresim

    for result in (maresim.run(TOUR, tmp_path / "run", plots=False), maresim.fly(TOUR)):
        with pytest.raises(KeyError, match="no column 'nope' in the log; columns: t, leg"):
            result.read_log(["z", "nope"])
        for legs in ([99], [-1], [2.0], [True]):
            with pytest.raises(InputError, match=r"is not a leg of the mission \(its legs are 0 to 5\)"):
                result.read_log(["z"], legs=legs)
        assert len(result.read_log(["z"], legs=[5])) > 0
        assert len(result.read_log(["z"], legs=[np.int64(5)])) > 0  # a leg index as numpy gives it
