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
    result = runner.invoke(app, ["run", str(mission), "--out", str(tmp_path / "out")])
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
               "run_command_seconds": 2.9}
    readme = tmp_path / "README.md"
    readme.write_text(f"before\n{README_START}\nold\n{README_END}\nafter\n")
    table = markdown_table(figures, {"sweep_runs": 1000, "sweep_seconds": 99.0, "sweep_peak_mib_main": 300.0,
                                     "sweep_peak_mib_worker": 380.0}, "maresim bench", "2026-12-12")
    write_readme_table(readme, table)
    text = readme.read_text()
    assert text.startswith("before\n") and text.endswith("\nafter\n") and "old" not in text
    assert "| closed loop, default mission (582 s, acoustic positioning on) | 4,200 x real time | >= 5,000 x |" in text
    assert "| sweep of 1,000 runs of the default mission | 99 s | <= 120 s for 1,000 |" in text
    assert "Measured on 2026-12-12 with `maresim bench` on: test machine." in text
