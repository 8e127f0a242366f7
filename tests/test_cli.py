"""The command line end to end: the demo writes its files; bad input exits with status 2 and a message."""

from __future__ import annotations

import pyarrow.parquet as pq
from typer.testing import CliRunner

from maresim.cli import app
from maresim.demo import DEMO_DURATION, DEMO_START_DEPTH

runner = CliRunner()


def test_demo_writes_log_and_figure(tmp_path):
    result = runner.invoke(app, ["demo", "--out", str(tmp_path / "demo")])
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
    result = runner.invoke(app, ["demo", "--out", str(tmp_path), "--vehicle", "nautilus"])
    assert result.exit_code == 2
    assert "maresim: unknown vehicle 'nautilus': not a built-in vehicle (mares, remus100) and no such file" in result.output


def test_demo_flies_the_second_vehicle_too(tmp_path):
    result = runner.invoke(app, ["demo", "--out", str(tmp_path), "--vehicle", "remus100"])
    assert result.exit_code == 0, result.output
    assert pq.read_table(tmp_path / "log.parquet").num_rows == 1501
