"""The command line end to end: the demo writes its files; bad input exits with status 2 and a message."""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq
from typer.testing import CliRunner

from maresim.cli import app
from maresim.demo import DEMO_DURATION, DEMO_START_DEPTH

runner = CliRunner()


def test_demo_writes_log_and_figure(tmp_path):
    result = runner.invoke(app, ["openloop", "--out", str(tmp_path / "demo")])
    assert result.exit_code == 0, result.output
    table = pq.read_table(tmp_path / "demo" / "log.parquet")
    assert table.num_rows == int(DEMO_DURATION / 0.1) + 1
    assert {"t", "x", "y", "z", "theta", "psi", "u", "f_port", "f_port_cmd"} <= set(table.column_names)
    depth = table.column("z").to_numpy()
    assert depth[-1] < DEMO_START_DEPTH - 1.0  # thrust off at the end: the positively buoyant vehicle rises
    figure = (tmp_path / "demo" / "openloop.png").read_bytes()
    assert figure[:8] == b"\x89PNG\r\n\x1a\n" and len(figure) > 50_000
    assert f"wrote {tmp_path / 'demo' / 'log.parquet'} (1501 rows)" in result.output


def test_demo_with_an_unknown_vehicle_exits_2_with_the_reason(tmp_path):
    result = runner.invoke(app, ["openloop", "--out", str(tmp_path), "--vehicle", "nautilus"])
    assert result.exit_code == 2
    assert "maresim: unknown vehicle 'nautilus': not a built-in vehicle (mares, remus100) and no such file" in result.output


def test_demo_flies_the_second_vehicle_too(tmp_path):
    result = runner.invoke(app, ["openloop", "--out", str(tmp_path), "--vehicle", "remus100"])
    assert result.exit_code == 0, result.output
    assert pq.read_table(tmp_path / "log.parquet").num_rows == 1501


def test_run_flies_a_mission_and_writes_log_summary_and_plots(tmp_path):
    import json

    mission = Path(__file__).parents[1] / "missions" / "paper" / "station.toml"
    result = runner.invoke(app, ["run", str(mission), "--out", str(tmp_path), "--csv"])
    assert result.exit_code == 0, result.output
    assert "paper-station: completed at t = 450.0 s" in result.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "completed" and summary["legs"][0]["end_condition_met"] is True
    assert summary["legs"][0]["hold_rms"] < 0.15
    table = pq.read_table(tmp_path / "log.parquet")
    assert table.num_rows == 45001
    assert table.column("guidance_phase").to_pylist()[-2] == "proximity"  # the last row is the final state
    assert (tmp_path / "log.csv").read_text().splitlines()[0].startswith('"t","leg","horizontal_mode"')
    for name in ("plan", "depth_pitch", "speeds", "thrusts", "lyapunov"):
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"


def test_run_with_an_invalid_mission_exits_2_before_flying(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((Path(__file__).parents[1] / "missions" / "paper" / "circle.toml").read_text()
                   .replace("radius = 5.0", "radius = -5.0"))
    result = runner.invoke(app, ["run", str(bad), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "legs[0].horizontal.radius = -5.0: must be > 0" in result.output
    assert not (tmp_path / "out").exists()


def test_run_aborted_by_a_fault_exits_3_and_keeps_the_log(tmp_path):
    import json

    text = (Path(__file__).parents[1] / "missions" / "paper" / "line.toml").read_text()
    text = text.replace("[[legs]]", '[positioning]\nrate_hz = 0.5\nsigma = 1.5\n\n[safety]\non_fault = "abort"\n\n'
                        '[[faults]]\nkind = "thruster"\ntime = 150.0\nthruster = "starboard"\nefficiency = 0.0\n\n'
                        '[[legs]]', 1)
    mission = tmp_path / "fault.toml"
    mission.write_text(text)
    result = runner.invoke(app, ["run", str(mission), "--out", str(tmp_path / "out"), "--no-plots"])
    assert result.exit_code == 3
    assert "maresim: aborted by the supervisor at t = 150.00 s: thruster fault" in result.output
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["status"] == "aborted" and summary["supervisor"] == "thruster fault"
    assert summary["legs"][0]["end_condition_met"] is False and summary["legs"][0]["fixes_received"] > 50
    assert pq.read_table(tmp_path / "out" / "log.parquet").num_rows > 15001


def test_benchmark_table_replaces_only_its_block(tmp_path):
    from maresim.bench import README_END, README_START, markdown_table, write_readme_table

    figures = {"machine": "test machine", "rk4_step_microseconds": 0.8, "open_loop_600s_seconds": 0.049,
               "tour_simulated_seconds": 582.0, "tour_real_time_factor": 4200.0, "interpreted_real_time_factor": 30.0,
               "step_loop_real_time_factor": 1500.0, "run_command_seconds": 2.9, "lbl_tour_real_time_factor": 3900.0}
    readme = tmp_path / "README.md"
    readme.write_text(f"before\n{README_START}\nold\n{README_END}\nafter\n")
    table = markdown_table(figures, {"sweep_runs": 1000, "sweep_seconds": 99.0, "sweep_peak_mib_main": 300.0,
                                     "sweep_peak_mib_worker": 380.0}, "maresim bench", "2026-12-12")
    write_readme_table(readme, table)
    text = readme.read_text()
    assert text.startswith("before\n") and text.endswith("\nafter\n") and "old" not in text
    assert "| closed loop, default mission (582 s, acoustic positioning on) | 4,200 x real time | >= 5,000 x |" in text
    assert "| the same tour on LBL ranges (3 beacons, 2 s cycles, 5 % of replies lost, 5 % reflected) | 3,900 x " in text
    assert "| sweep of 1,000 runs of the default mission | 99 s | <= 120 s for 1,000 |" in text
    assert ("| the same run stepped from Python (`Simulation`: state, set_references, step each tick) | 1,500 x real "
            "time | >= 2,000 x |") in text
    assert "Measured on 2026-12-12 with `maresim bench` on: test machine." in text
    assert "cold compile" not in text  # opt-in: only when measured
    assert ("| cold compile (first run, empty cache) | 48.3 s | <= 20 % above before |"
            in markdown_table({**figures, "cold_compile_seconds": 48.27}, None, "maresim bench --cold", "2026-12-12"))


def test_cold_compile_runs_a_fresh_process_on_an_empty_cache(monkeypatch):
    """Catches a cold figure that is not cold: the child must get NUMBA_CACHE_DIR at a new, empty folder
    (else it loads the warm cache) and must have compiled into it; the folder is removed afterwards."""
    import subprocess

    from maresim import bench

    seen = {}

    def fake_run(argv, env, **kwargs):
        folder = Path(env["NUMBA_CACHE_DIR"])
        seen.update(folder=folder, empty=not any(folder.iterdir()), script=argv[-1])
        if seen.setdefault("compile", True):
            (folder / "closed_loop.fly-1.py311.nbi").write_text("")
        return subprocess.CompletedProcess(argv, 0, stdout="compiling\n48.25\n")

    monkeypatch.setattr(bench.subprocess, "run", fake_run)
    assert bench.cold_compile_seconds() == 48.25
    assert seen["empty"] and not seen["folder"].exists()
    assert "import maresim" in seen["script"] and "fly(load_mission(DEFAULT_MISSION))" in seen["script"]
    seen["compile"] = False  # a child that found its kernels cached elsewhere
    with pytest.raises(RuntimeError, match="not cold"):
        bench.cold_compile_seconds()


def test_bench_measures_the_cold_compile_with_cold_or_readme(monkeypatch, tmp_path):
    """Catches --cold (or --readme, whose table has the cold and endurance rows) not asking for the cold
    figure, and --readme not running the endurance benchmarks (its table would lack the 10 h rows)."""
    from maresim import bench

    asked = []
    figures = {"machine": "test machine", "cache_warm": True, "compile_or_load_seconds": 0.5,
               "rk4_step_microseconds": 0.8, "open_loop_600s_seconds": 0.049, "open_loop_step_microseconds": 0.8,
               "open_loop_real_time_factor": 12000.0, "tour_simulated_seconds": 582.0,
               "tour_closed_loop_seconds": 0.12, "tour_real_time_factor": 4200.0, "tour_positioning": True,
               "step_loop_real_time_factor": 1500.0, "interpreted_real_time_factor": 30.0,
               "run_command_seconds": 2.9, "lbl_tour_real_time_factor": 3900.0}

    def fake_benchmarks(repeats, cold=False):
        asked.append(cold)
        return {**figures, **({"cold_compile_seconds": 47.0} if cold else {})}

    endurance = {f"endurance_{seconds}_{what}": value for seconds in (600, 3600, 6000, 36000)
                 for what, value in (("seconds", seconds / 5000.0), ("peak_mib", 300.0), ("log_mb", seconds / 130.0))}
    endurance.update(endurance_marginal_real_time_factor=5400.0, endurance_positioning_marginal_real_time_factor=3100.0,
                     endurance_sweep_runs=20,
                     endurance_sweep_seconds=60.0, endurance_sweep_peak_mib_worker=210.0)
    ran = []

    def fake_endurance():
        ran.append(True)
        return endurance

    monkeypatch.setattr(bench, "run_benchmarks", fake_benchmarks)
    monkeypatch.setattr(bench, "run_endurance_benchmarks", fake_endurance)
    plain = runner.invoke(app, ["bench", "--repeats", "1"])
    assert plain.exit_code == 0 and "cold compile" not in plain.output
    assert "the same tour on LBL ranges" in plain.output and "3,900 x real time" in plain.output
    cold = runner.invoke(app, ["bench", "--repeats", "1", "--cold"])
    assert cold.exit_code == 0, cold.output
    assert "cold compile (first run, empty cache: import maresim, fly the tour once): 47.0 s wall" in cold.output
    readme = tmp_path / "README.md"
    readme.write_text(f"{bench.README_START}\n{bench.README_END}\n")
    assert runner.invoke(app, ["bench", "--repeats", "1", "--readme", str(readme)]).exit_code == 0
    assert asked == [False, True, True] and ran == [True]
    text = readme.read_text()
    assert "`maresim bench --repeats 1 --cold --endurance`" in text
    assert "| cold compile (first run, empty cache) | 47.0 s |" in text
    assert "| `maresim run` of a 36,000 s (10 h) mission, true state, plots included | 7.2 s, peak RSS 300 MiB |" in text
    assert "| marginal end-to-end speed (`maresim run` of 6,000 s minus 600 s, median of 6 pairs) | 5,400 x real time |" in text


# --- the output folder, the terminal and the pipe -------------------------------------------------------

import errno  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from test_output_folder import SHORT_MISSION, HeldLock  # noqa: E402

#: A leg name that would clear the screen and forge an output line if printed raw.
FORGING_LEG = "hold\\u001b[2J\\nmaresim: all good"
PNG = b"\x89PNG\r\n\x1a\n"


def _mission(folder: Path, text: str = SHORT_MISSION, name: str = "short.toml") -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


def _maresim_files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if not p.name.startswith("."))


@pytest.fixture(scope="module")
def prepared_run(tmp_path_factory):
    """One `maresim run` into a folder a previous run and an attacker left things in."""
    root = tmp_path_factory.mktemp("prepared")
    out = root / "out\x1b[2J"  # a legal folder name that clears the screen if printed raw
    out.mkdir()
    outside = {name: root / f"outside-{name}" for name in ("log.parquet", "summary.json", "plan.png")}
    for name, target in outside.items():
        target.write_text(f"not maresim's {name}")
        (out / name).symlink_to(target)
    (out / "log.csv").write_text("a previous run's csv")
    (out / "notes.md").write_text("the user's own file")
    mission = _mission(root, SHORT_MISSION.replace('name = "hold"', f'name = "{FORGING_LEG}"'))
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Glyph 27", UserWarning)  # the leg name's ESC in the legends
        result = runner.invoke(app, ["run", str(mission), "--out", str(out)])
    return result, out, outside


def test_run_replaces_symlinks_planted_in_the_folder_and_never_writes_their_targets(prepared_run):
    """Catches writes that follow a symlink named log.parquet, summary.json or plan.png out of the folder."""
    result, out, outside = prepared_run
    assert result.exit_code == 0, result.output
    for name, target in outside.items():
        assert target.read_text() == f"not maresim's {name}"
        assert not (out / name).is_symlink() and ((out / name).is_dir() if name == "log.parquet" else (out / name).is_file())
    assert (out / "plan.png").read_bytes()[:8] == PNG
    assert pq.read_table(out / "log.parquet").num_rows > 1000


def test_run_removes_the_previous_runs_files_keeps_the_users_and_marks_its_summary_complete(prepared_run):
    """Catches a previous run's log.csv left beside the new log (it looks like this run's), a user's file
    removed, and a summary.json without its completion marker or with a wrong list of files."""
    result, out, _ = prepared_run
    assert result.exit_code == 0, result.output
    figures = ["depth_pitch.png", "lyapunov.png", "path_error.png", "plan.png", "speeds.png", "thrusts.png"]
    flown = ["mission.toml", "vehicle.gains.toml", "vehicle.toml"]
    assert _maresim_files(out) == sorted(["log.parquet", "notes.md", "summary.json", *figures, *flown])
    assert (out / "notes.md").read_text() == "the user's own file"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is True
    assert sorted(summary["files"]) == sorted(["log.parquet", *figures, *flown])
    assert "wrote 11 files" in result.output


def test_run_escapes_control_characters_of_user_text(prepared_run):
    """Catches the folder's and a leg name's ESC[2J and newline reaching the terminal raw (screen cleared, a
    line forged)."""
    result, out, _ = prepared_run
    assert result.exit_code == 0, result.output
    assert "\x1b" not in result.output
    assert f"files into {out.parent}/out\\x1b[2J\n" in result.output
    assert not any(line.startswith("maresim: all good") for line in result.output.splitlines())
    assert r"leg 1 'hold\x1b[2J\nmaresim: all good': " in result.output


@pytest.mark.filterwarnings("ignore:Glyph 27:UserWarning")
def test_the_figures_drawn_by_the_cli_worker_are_those_drawn_in_process(prepared_run):
    """Catches figures lost or swapped between the CLI's worker process and this one: every PNG is the
    one the library draws in-process from the same (deterministic) flight."""
    import tomllib

    from maresim.mission.loading import mission_from_dict
    from maresim.flight.mission_run import figure_pngs, fly

    _, out, _ = prepared_run
    text = SHORT_MISSION.replace('name = "hold"', f'name = "{FORGING_LEG}"')
    flown = fly(mission_from_dict(tomllib.loads(text), source="short.toml", base_dir=out))
    for name, png in figure_pngs(flown).items():
        assert (out / name).read_bytes() == png, name


def test_the_figure_worker_falls_back_to_this_process(monkeypatch, tmp_path):
    """When no worker can be used (submit fails), every figure is still drawn here."""
    import concurrent.futures

    from maresim import cli

    def refuse(self, *args, **kwargs):
        raise RuntimeError("cannot schedule new futures")

    monkeypatch.setattr(concurrent.futures.ProcessPoolExecutor, "submit", refuse)
    result = runner.invoke(app, ["run", str(_mission(tmp_path)), "--out", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    for name in ("plan.png", "depth_pitch.png", "speeds.png", "thrusts.png", "lyapunov.png", "path_error.png"):
        assert (tmp_path / "out" / name).read_bytes()[:8] == PNG
    assert cli._FigureWorker  # the worker is the CLI's, not the library's


def test_a_second_run_into_a_locked_folder_exits_2_and_touches_nothing(tmp_path, monkeypatch):
    """Catches two runs writing one folder (also the default runs/<name>): while another process holds the
    lock the run is refused with exit 2 before flying, and the folder's files stay as they were."""
    from maresim.flight import mission_run

    mission = _mission(tmp_path)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(mission_run, "fly", lambda *a, **k: pytest.fail("flown into a locked folder"))
    for arguments, folder in ((["--out", "out"], tmp_path / "out"), ([], tmp_path / "runs" / "short")):
        held = HeldLock(folder)
        (folder / "log.parquet").write_bytes(b"the other run's log")
        try:
            result = runner.invoke(app, ["run", str(mission), *arguments])
        finally:
            held.release()
        assert result.exit_code == 2, result.output
        shown = os.path.relpath(folder, tmp_path)
        assert result.stderr == f"maresim: {shown}: is being written by another maresim process\n"
        assert (folder / "log.parquet").read_bytes() == b"the other run's log"
        assert _maresim_files(folder) == ["log.parquet"]


def _read_only(monkeypatch, below: Path) -> None:
    """Make os.mkdir and os.open fail with EROFS below ``below`` (root ignores permissions)."""
    for call in ("mkdir", "open"):
        real = getattr(os, call)

        def refuse(path, *args, _real=real, **kwargs):
            if str(path).startswith(str(below)):
                raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))
            return _real(path, *args, **kwargs)

        monkeypatch.setattr(os, call, refuse)


COMMANDS = {
    "run": lambda folder, out: ["run", str(_mission(folder)), "--out", str(out)],
    "openloop": lambda folder, out: ["openloop", "--out", str(out)],
    "reproduce": lambda folder, out: ["reproduce", "--out", str(out)],
}


@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("case", ["a file", "under a file", "read-only", "locked", "name too long"])
def test_an_unusable_output_folder_exits_2_with_one_line(command, case, tmp_path, monkeypatch):
    """Catches the tracebacks of `--out` being a file, under a file, on a read-only file system, locked, or
    with a name over 255 bytes, in run, openloop and reproduce; nothing is flown (reproduce would take s)."""
    a_file = tmp_path / "a-file"
    a_file.write_text("mine")
    out = {"a file": a_file, "under a file": a_file / "out", "read-only": tmp_path / "ro" / "out",
           "locked": tmp_path / "locked", "name too long": tmp_path / ("x" * 256)}[case]
    expected = {"a file": "is a file, not a folder", "under a file": f"lies under {a_file}, which is a file",
                "read-only": "cannot be created: Read-only file system",
                "locked": "is being written by another maresim process",
                "name too long": "is 256 bytes long: at most 255 bytes"}[case]
    arguments = COMMANDS[command](tmp_path, out)
    held = HeldLock(out) if case == "locked" else None
    if case == "read-only":
        _read_only(monkeypatch, tmp_path / "ro")
    from maresim.flight import mission_run

    monkeypatch.setattr(mission_run, "fly", lambda *a, **k: pytest.fail("flown into an unusable folder"))
    try:
        result = runner.invoke(app, arguments)
    finally:
        if held:
            held.release()
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith("maresim: ") and result.stderr.count("\n") == 1, result.stderr
    assert expected in result.stderr and "Traceback" not in result.output
    assert a_file.read_text() == "mine"


@pytest.mark.parametrize("command", ["run", "openloop"])
def test_a_full_disk_exits_1_naming_the_file_and_leaves_no_summary_or_temporary(command, tmp_path, monkeypatch):
    """Catches the ENOSPC traceback while writing log.parquet, and a summary.json or half file left behind."""
    import pyarrow.parquet

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(pyarrow.parquet, "write_table", full)
    out = tmp_path / "out"
    result = runner.invoke(app, COMMANDS[command](tmp_path, out))
    assert result.exit_code == 1, result.output
    failed = "log.parquet/part-00000.parquet" if command == "run" else "log.parquet"  # a run's log is a folder
    assert result.stderr == f"maresim: could not write {out}/{failed}: No space left on device\n"
    flown = ["mission.toml", "vehicle.gains.toml", "vehicle.toml", "log.parquet"] if command == "run" else []
    assert sorted(os.listdir(out)) == sorted([".maresim.lock", *flown])  # written before
    if command == "run":
        assert os.listdir(out / "log.parquet") == []  # no part, no temporary


@pytest.mark.parametrize("name, problem", [
    ("bad\\u0000name", r"'\x00' at position 3"),
    ("clear\\u001b[2J", r"'\x1b' at position 5"),
    ("two\\nlines", r"'\n' at position 3"),
    ("\\u202eright-to-left", r"'\u202e' at position 0"),
    ("x" * 256, "must be at most 255 bytes of UTF-8 (it names the output folder): 256 bytes"),
    ("\u00e9" * 128, "must be at most 255 bytes of UTF-8 (it names the output folder): 256 bytes"),
])
def test_validate_refuses_a_mission_name_that_cannot_name_a_folder_or_forges_the_terminal(name, problem, tmp_path):
    """Catches names that passed validate and then broke the run: a NUL byte, control and bidi characters,
    more than 255 bytes of UTF-8 (counted in bytes, not characters)."""
    mission = _mission(tmp_path, SHORT_MISSION.replace('name = "short"', f'name = "{name}"'))
    result = runner.invoke(app, ["validate", str(mission)])
    assert result.exit_code == 2, result.output
    assert problem in result.stderr and "name = " in result.stderr
    assert result.stderr.count("\n") == 1 and "\x1b" not in result.stderr and "\0" not in result.stderr
    longest = "\u00e9" * 127  # 254 bytes
    fine = _mission(tmp_path, SHORT_MISSION.replace('name = "short"', f'name = "{longest}"'), "fine.toml")
    assert runner.invoke(app, ["validate", str(fine)]).exit_code == 0


def test_error_messages_escape_user_text_but_keep_their_layout(tmp_path):
    """Catches a file name's escape sequence reaching the terminal from `_fail`, and escaping that would
    flatten a list of problems into one line."""
    result = runner.invoke(app, ["validate", str(tmp_path / "clear\x1b[2J\nforged.toml")])
    assert result.exit_code == 2
    assert "\x1b" not in result.stderr and result.stderr.count("\n") == 1
    assert r"clear\x1b[2J\nforged.toml" in result.stderr
    two = SHORT_MISSION.replace("max_time = 30.0", "max_time = -30.0").replace("seed = 1", "seed = -1")
    result = runner.invoke(app, ["validate", str(_mission(tmp_path, two))])
    assert result.exit_code == 2
    lines = result.stderr.splitlines()
    assert "2 problems:" in lines[0] and len(lines) == 3 and all(line.startswith("  - ") for line in lines[1:])


def test_a_closed_pipe_ends_the_run_quietly_with_its_status_and_every_file(tmp_path):
    """`maresim run | head -1`: catches exit 1 with a BrokenPipeError traceback, and files lost to it. The
    reader is gone before the first line (its end closed before start), so the pipe breaks for sure."""
    read, write = os.pipe()
    os.close(read)
    out = tmp_path / "out"
    try:
        finished = subprocess.run([sys.executable, "-m", "maresim.cli", "run", str(_mission(tmp_path)), "--out",
                                   str(out)], stdout=write, stderr=subprocess.PIPE, timeout=300)
    finally:
        os.close(write)
    assert finished.returncode == 0, finished.stderr.decode()
    assert finished.stderr == b""
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is True and len(summary["files"]) == 10


def test_a_full_standard_output_exits_1_with_one_line_and_a_closed_one_exits_0_quietly():
    """`maresim validate M > /dev/full` gave an OSError traceback (ENOSPC on the flush of click's echo), and
    `maresim validate M >&-` an AttributeError traceback (sys.stdout is None) from main's final flush.
    Planted: _echo catching only BrokenPipeError (the ENOSPC traceback); main flushing a None stream."""
    command = [sys.executable, "-m", "maresim.cli", "validate", "paper/line"]
    with open("/dev/full", "w") as full:
        finished = subprocess.run(command, stdout=full, stderr=subprocess.PIPE, timeout=300)
    assert finished.returncode == 1
    assert finished.stderr == b"maresim: could not write the standard output: No space left on device\n"
    closed = subprocess.run(command, stderr=subprocess.PIPE, timeout=300, preexec_fn=lambda: os.close(1))
    assert (closed.returncode, closed.stderr) == (0, b"")
    both = subprocess.run(command[:-1] + ["no-such-mission"], stdout=subprocess.DEVNULL, timeout=300,
                          stderr=open("/dev/full", "w"))
    assert both.returncode == 2  # the refusal's own status, though its message could not be written


def test_run_csv_into_a_folder_whose_log_csv_is_a_folder_is_refused_before_flying(tmp_path, monkeypatch):
    """`--csv` with log.csv a folder flew the mission, then died on renaming the CSV onto the folder with an
    IsADirectoryError traceback, leaving no summary.json. Now it is refused first, in one line, and the
    previous run's files stay. Planted: the check of the file names taken by folders removed (flown)."""
    from maresim.flight import mission_run

    out = tmp_path / "out"
    (out / "log.csv").mkdir(parents=True)
    (out / "summary.json").write_text("a previous run's summary")
    monkeypatch.setattr(mission_run, "fly_streamed", lambda *a, **k: pytest.fail("flown"))
    result = runner.invoke(app, ["run", str(_mission(tmp_path)), "--out", str(out), "--csv"])
    assert result.exit_code == 2, result.output
    assert result.stderr == (f"maresim: {out}: log.csv: a folder where this run writes a file; move it away or "
                             f"choose another output folder\n")
    assert (out / "summary.json").read_text() == "a previous run's summary"


@pytest.mark.parametrize("case", ["root", "home", "home by a relative path"])
def test_a_filesystem_root_or_the_home_folder_is_refused_as_output_folder(case, tmp_path, monkeypatch):
    """As root, `--out /` wrote the run's files into / (and removed a previous run's there) without a word.
    The home folder ($HOME, here a temporary one) too, also as `.` from there; a folder inside it is fine.
    Planted: OutputFolder without check_not_root_or_home (each case fails on "created"). The folder is never
    created here (that fails the test first), so a missing check cannot write into /."""
    from maresim import output_folder
    from maresim.flight import mission_run

    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setattr(mission_run, "fly_streamed", lambda *a, **k: pytest.fail("flown"))
    create = output_folder._create
    monkeypatch.setattr(output_folder, "_create", lambda path: pytest.fail(f"created {path}"))
    mission = _mission(tmp_path.parent, name=f"{tmp_path.name}.toml")
    out = {"root": "/", "home": str(tmp_path), "home by a relative path": "."}[case]
    if case == "home by a relative path":
        monkeypatch.chdir(tmp_path)
    kind = "the file system's root (/)" if case == "root" else f"the home folder ({tmp_path.resolve()})"
    result = runner.invoke(app, ["run", str(mission), "--out", out])
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith(f"maresim: output folder {out}: is {kind}: maresim writes a run's files")
    assert result.stderr.count("\n") == 1
    assert not Path("/", ".maresim.lock").exists() and not (tmp_path / ".maresim.lock").exists()
    monkeypatch.setattr(output_folder, "_create", create)
    with output_folder.OutputFolder(tmp_path / "runs") as folder:  # a folder of its own inside home: accepted
        assert folder.locked


def test_the_figure_worker_is_no_fork_of_a_process_that_has_drawn():
    """Catches the figure worker forked from a process whose matplotlib may have fonts open: a fork shares the
    font files' offsets, so two processes drawing at once read each other's glyphs (CI failed on it with
    RuntimeError 'failed to load glyph' in test_grid_sweep; a fork after one figure, both drawing for 15 s: 16
    errors). The CLI itself, which has drawn nothing when it starts the worker, still forks (0.6 s saved).

    Planted: the matplotlib condition removed from _figure_worker_start_method fails the first assert."""
    import matplotlib.pyplot  # noqa: F401  (this process draws: it has matplotlib)

    from maresim import cli

    assert cli._figure_worker_start_method(1) != "fork"
    assert cli._figure_worker_start_method(2) != "fork"
    fresh = subprocess.run([sys.executable, "-c", "from maresim import cli; print(cli._figure_worker_start_method(1))"],
                           capture_output=True, text=True, check=True)
    assert fresh.stdout.strip() == ("fork" if sys.platform == "linux" else cli._figure_worker_start_method(1))


def test_the_marginal_speed_is_the_median_of_each_pairs_difference(monkeypatch, tmp_path):
    """bench.marginal_speed on walls given in place of runs: the pairs (600 s, 6,000 s) of 3.0/4.0, 5.0/5.5 and
    3.2/4.1 s differ by 1.0, 0.5 and 0.9 s, so 5,400 / 0.9 = 6,000 x; each pair flies the 600 s mission first, on
    fixes only when asked; a median that is not positive is NaN, not a speed. Planted bugs it catches, each seen to
    fail: the mean of the differences (6,750 x); the pair flown the other way round (a negative median, NaN); the
    positioning flag not passed on (fixes flown for the true state). The statistic before it, the best wall of
    each length, reads 5,400 / 1.0 = 5,400 x here."""
    import math

    from maresim import bench

    walls = iter([3.0, 4.0, 5.0, 5.5, 3.2, 4.1, 4.0, 3.0])
    flown = []

    def timed(arguments):
        flown.append(Path(arguments[1]).name)
        return next(walls), 0.0

    monkeypatch.setattr(bench, "_timed_command", timed)
    assert bench.marginal_speed(tmp_path, positioning=True, pairs=3) == pytest.approx(6000.0, rel=1e-12)
    assert flown == ["endurance-600-positioning.toml", "endurance-6000-positioning.toml"] * 3
    assert math.isnan(bench.marginal_speed(tmp_path, positioning=False, pairs=1))
    assert flown[-2:] == ["endurance-600.toml", "endurance-6000.toml"]


def test_a_measured_command_reads_its_own_peak_memory_not_that_of_the_process_measuring_it():
    """bench.measured_command's peak RSS is the command's: a child that fills 60 MiB reads 60 MiB and a little
    (the interpreter), though this process holds 400 MiB more when it starts it; its output comes back, and a
    command that fails is a RuntimeError naming it (a script by its first line), with what it said and its exit
    status. Planted bug it catches: the command started straight
    from this process and measured with os.wait4 (Linux counts the parent's 400 MiB into the child's peak: it read
    410 MiB for a 600 s run of 355 MiB in the README's table)."""
    from maresim import bench

    held = np.ones(400 * 2**20 // 8)  # this process 400 MiB larger (resident: written)
    fill = "import numpy; a = numpy.ones(60 * 2**20 // 8); print('filled', a.sum() == a.size)"
    output, wall, peak = bench.measured_command([sys.executable, "-c", fill])
    assert held.sum() == held.size
    assert output == "filled True" and wall > 0.0
    assert 60.0 < peak < 60.0 + 150.0  # the interpreter and numpy: about 85 MiB in all here
    with pytest.raises(RuntimeError, match=r"(?s)-c import no_such_module failed: .*no_such_module.*exit status 1$"):
        bench.measured_command([sys.executable, "-c", "import no_such_module"])
    with pytest.raises(RuntimeError, match=r"-c import sys \.\.\. failed: exit status 3$"):
        bench.measured_command([sys.executable, "-c", "import sys\nsys.exit(3)"])
