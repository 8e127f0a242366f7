"""``maresim serve MISSION --imc plant|vehicle``: the command end to end (the clients of test_imc_plant and
test_imc_vehicle in another process) writes the run folder as maresim run does, with serve.json; a mission without
thrust legs in plant mode, an unknown mode and a latency in vehicle mode exit 2 with the reason."""

from __future__ import annotations

import json
import re
import threading

import pyarrow.parquet as pq
from typer.testing import CliRunner

from maresim.cli import app
from test_imc_plant import ORIGIN, run_client

runner = CliRunner()

MISSION = f"""
name = "plant"
seed = 1
max_time = 0.5
[origin]
latitude = {ORIGIN[0]}
longitude = {ORIGIN[1]}
[start]
position = [0.0, 0.0, 5.0]
attitude_deg = [0.0, 0.0, 0.0]
[[legs]]
name = "dune"
vertical = {{ mode = "external", control = "thrust" }}
horizontal = {{ mode = "external", control = "thrust" }}
"""


def serve_with_client(monkeypatch, arguments: list[str], client):
    """``maresim serve ARGUMENTS --port 0 --no-plots`` in a thread, ``client(port)`` run once the command has
    printed the port the OS chose; the command's result once it has ended."""
    import maresim.cli as cli

    printed = threading.Event()
    lines: list[str] = []
    echo = cli._echo

    def watched(text, *, err=False):  # the port the OS chose, as the command prints it
        lines.append(text)
        if "udp://" in text:
            printed.set()
        echo(text, err=err)

    monkeypatch.setattr(cli, "_echo", watched)
    out: dict = {}
    thread = threading.Thread(target=lambda: out.setdefault("result", runner.invoke(
        app, ["serve", *arguments, "--port", "0", "--no-plots"])))
    thread.start()
    assert printed.wait(120), lines
    client(int(re.search(r"udp://127\.0\.0\.1:(\d+)", lines[-1]).group(1)))
    thread.join(60)
    return out["result"]


def test_serve_flies_a_client_to_the_end_and_writes_the_run_folder(tmp_path, monkeypatch):
    """The client sends a set of four thrusts per state to the port the command printed; the mission (0.5 s) ends
    at max_time with the 51st set (the tick at t = 0.5 s), and the folder holds log.parquet with a row per tick
    (51), summary.json (complete) and serve.json (ended "done", 51 sets). Planted bug it caught: the result
    taken before the serve (the run of t = 0 alone, complete false)."""
    mission = tmp_path / "plant.toml"
    mission.write_text(MISSION)
    result = serve_with_client(monkeypatch, [str(mission), "--imc", "plant", "--out", str(tmp_path / "run"),
                                             "--wait", "60"], lambda port: run_client(port, "roundtrip", 51))
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["complete"] is True and summary["status"] == "time_limit"
    rows = sum(pq.read_metadata(part).num_rows for part in (tmp_path / "run" / "log.parquet").glob("*.parquet"))
    assert rows == 51
    record = json.loads((tmp_path / "run" / "serve.json").read_text())
    assert record["ended"] == "done" and record["codec"]["sets"] == 51 and record["imc"]["version"]


def test_serve_vehicle_flies_a_console_and_writes_the_run_folder(tmp_path, monkeypatch):
    """--imc vehicle: test_imc_vehicle's console holds setpoints for 40 triggers (2 s: 200 ticks) and stops; the
    serve ends idle, the folder holds the log of the 200 ticks flown, summary.json (incomplete) and serve.json (mode
    vehicle, 3 setpoints), and the command says what it consumed. Planted bug it caught: the CLI's --imc not passed
    on to serve_imc (plant mode served: the console's setpoints ignored)."""
    from pathlib import Path

    mission = tmp_path / "vehicle.toml"
    mission.write_text(MISSION.replace("max_time = 0.5", "max_time = 60.0"))
    console = str(Path(__file__).with_name("test_imc_vehicle.py"))
    result = serve_with_client(monkeypatch, [str(mission), "--imc", "vehicle", "--out", str(tmp_path / "run"),
                                             "--wait", "60", "--idle", "1"],
                               lambda port: run_client(port, "setpoints", 40, script=console))
    assert result.exit_code == 0, result.output
    assert "IMC messages, 0 plans" in result.output
    rows = sum(pq.read_metadata(part).num_rows for part in (tmp_path / "run" / "log.parquet").glob("*.parquet"))
    assert rows == 200
    record = json.loads((tmp_path / "run" / "serve.json").read_text())
    assert record["ended"] == "idle" and record["imc"]["mode"] == "vehicle" and record["vehicle"]["setpoints"] == 3
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["complete"] is False


def test_serve_refuses_a_mission_without_thrust_legs_an_unknown_mode_and_a_vehicle_latency(tmp_path):
    """Exit 2 with the reason. Planted bugs it caught: serve_imc's check of the modes removed (an
    unknown mode served as vehicle: exit 0 after the wait); vehicle mode's refusal of --latency removed (a latency
    silently not applied: its commands are legs, not the link's references)."""
    mission = tmp_path / "velocity.toml"
    mission.write_text(MISSION.replace(', control = "thrust"', ""))
    result = runner.invoke(app, ["serve", str(mission), "--imc", "plant", "--port", "0", "--out", str(tmp_path / "a")])
    assert result.exit_code == 2
    assert 'no leg has an external part with control = "thrust"' in result.output
    thrust = tmp_path / "thrust.toml"
    thrust.write_text(MISSION)
    result = runner.invoke(app, ["serve", str(thrust), "--imc", "dune", "--port", "0", "--out", str(tmp_path / "b"),
                                 "--wait", "1", "--no-plots"])
    assert result.exit_code == 2
    assert "must be one of plant, vehicle" in result.output
    result = runner.invoke(app, ["serve", str(thrust), "--imc", "vehicle", "--port", "0", "--out", str(tmp_path / "c"),
                                 "--wait", "1", "--no-plots", "--latency", "0.1"])
    assert result.exit_code == 2
    assert "latency = 0.1: vehicle mode takes none" in result.output
