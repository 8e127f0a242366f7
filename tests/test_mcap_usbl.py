"""The USBL navigation of a run in the Foxglove export (maresim.report.mcap_export with maresim.report.mcap_usbl):
each fix the transceiver solved, the transceiver's place and the fix's error ellipse, read back with the mcap
library's reader (as tests/test_mcap_export.py does).

The independent sources: the mission file read with tomllib (the transceiver's start and velocity), the run's USBL
fixes table (maresim.flight.usbl_fixes: one row per interrogation, what the transceiver measured and computed), and
the closed form of a 2-D normal's probability ellipse (scipy's chi-square quantile). A 40 s line tracked from a
boat under way, with lost, reflected and still travelling replies.
"""

from __future__ import annotations

import math
import shutil
import tomllib

import numpy as np
import pytest
from scipy.stats import chi2
from typer.testing import CliRunner

import maresim
from maresim.cli import app
from maresim.flight import run_folder, usbl_fixes
from maresim.report import mcap_usbl
from maresim.report.mcap_export import write_mcap

from test_mcap_export import check_layout_channels, ned_to_enu, points3, read_mcap

runner = CliRunner()

MISSION = """
name = "mcap-usbl"
vehicle = "mares"
seed = 5
max_time = 40.0

[start]
position = [-20.0, 0.0, 8.0]
attitude_deg = [0.0, 0.0, 20.0]
velocity = [1.0, 0.0, 0.0]

[current]
velocity = [0.0, 0.2, 0.0]

[positioning]
kind = "usbl"
transceiver = { position = [40.0, 60.0, 1.0], velocity = [0.0, -1.5] }
ping_period = 1.0
range_sigma = 0.3
bearing_sigma_deg = 2.0
elevation_sigma_deg = 1.0
delay = 0.8
dropout = 0.15
multipath = { probability = 0.2, extra_path = [5.0, 20.0] }

[[legs]]
name = "line"
vertical = { mode = "depth", depth = 8.0 }
horizontal = { mode = "line", start = [-20.0, 0.0], end = [100.0, 40.0], u = 1.0 }
"""
TOPICS = ["/navigation/usbl", "/navigation/usbl_scene"]


def ns(seconds) -> list[int]:
    return np.rint(np.asarray(seconds, float) * 1e9).astype(np.int64).tolist()


@pytest.fixture(scope="module")
def usbl(tmp_path_factory):
    """The mission flown, saved as a run folder, exported from it, and read back."""
    folder = tmp_path_factory.mktemp("mcap-usbl") / "run"
    mission_file = folder.parent / "mission.toml"
    mission_file.write_text(MISSION)
    result = maresim.fly(maresim.load_mission(mission_file))
    result.save(folder, plots=False)
    path = write_mcap(folder)
    table = result.usbl_fixes
    assert {"accepted", "lost", "travelling"} <= set(table.status) and table.reflected.any()  # every kind flown
    solved = table[table.fix_x.notna()].sort_values("t_receive", kind="stable")
    return {"folder": folder, "path": path, "result": result, "table": table, "solved": solved,
            "read": read_mcap(path), "mission": tomllib.loads(MISSION)}


def test_each_solved_fix_is_a_message_at_its_computation(usbl):
    """/navigation/usbl holds one JSON message per row of the fixes table with a fix (fix_x not NaN: no lost reply,
    one still travelling to the head has none), at log time round(t_receive * 1e9), with t = t_receive and the
    row's figures bit for bit. Planted: the messages stamped at the interrogation (t_emit); the reflected flag
    written as a number."""
    read, solved = usbl["read"], usbl["solved"]
    messages = read["messages"]["/navigation/usbl"]
    assert len(messages) == len(solved) > 20
    assert [t for t, _, _ in messages] == ns(solved.t_receive)
    got = [m for _, _, m in messages]
    assert [m["t"] for m in got] == solved.t_receive.tolist()
    assert [m["status"] for m in got] == solved.status.tolist()
    assert all(isinstance(m["reflected"], bool) for m in got)  # a JSON boolean, not 1.0
    assert [m["reflected"] for m in got] == solved.reflected.tolist() and any(m["reflected"] for m in got)
    for name in ("t_emit", "range", "bearing_deg", "elevation_deg", "fix_x", "fix_y", "fix_z", "var_x", "cov_xy",
                 "var_y"):
        assert np.array_equal([m[name] for m in got], solved[name].to_numpy()), name


def test_the_transceiver_is_where_the_mission_puts_the_boat_at_each_fix(usbl):
    """The usbl-transceiver sphere of each update is at the mission file's transceiver position plus its velocity
    times the fix's computation time, in world (ENU: y, x, -z). Measured: 1e-14 m. Planted: the head placed at
    the interrogation (t_emit: 1.5 m/s times the round trip off); its east and north not swapped."""
    read, solved, mission = usbl["read"], usbl["solved"], usbl["mission"]["positioning"]["transceiver"]
    updates = [u for _, _, u in read["messages"]["/navigation/usbl_scene"]]
    heads = points3([next(e for e in u.entities if e.id == "usbl-transceiver").spheres[0].pose.position
                     for u in updates])
    t = solved.t_receive.to_numpy()
    x0, y0, z0 = mission["position"]
    vx, vy = mission["velocity"]
    assert np.max(np.abs(heads - ned_to_enu(x0 + vx * t, y0 + vy * t, np.full_like(t, z0)))) < 1e-9


def test_each_fix_is_drawn_as_its_95_percent_ellipse_at_its_depth(usbl):
    """The usbl-fix entity's first line is the closed outline of d^T P^-1 d = c^2 about the fix, with P the row's
    (var_x, cov_xy, var_y) and c^2 the chi-square quantile of 2 degrees of freedom at 0.95 (scipy), at the fix's
    depth, coloured by status; its second line joins the head to the fix. Every outline point on the ellipse to
    1e-9 and its area pi c^2 sqrt(det P) to 0.5 % (48 points: 0.29 % short, measured). Planted: the outline
    not turned by P's eigenvectors (cov_xy ignored); c = 2 (the 2-sigma ellipse, 86 %); x and y swapped in P."""
    read, solved = usbl["read"], usbl["solved"]
    entities = [next(e for e in u.entities if e.id == "usbl-fix") for _, _, u in read["messages"]["/navigation/usbl_scene"]]
    c2 = chi2.ppf(0.95, 2)
    areas = []
    for entity, row in zip(entities, solved.itertuples()):
        ring = points3(entity.lines[0].points)
        north, east, depth = ring[:, 1] - row.fix_x, ring[:, 0] - row.fix_y, -ring[:, 2]
        assert np.allclose(depth, row.fix_z, atol=0, rtol=0) and np.allclose(ring[0], ring[-1])
        inverse = np.linalg.inv(np.array([[row.var_x, row.cov_xy], [row.cov_xy, row.var_y]]))
        d = np.stack([north, east])
        assert np.max(np.abs(np.einsum("ik,ij,jk->k", d, inverse, d) / c2 - 1.0)) < 1e-9
        shoelace = 0.5 * abs(np.dot(north[:-1], east[1:]) - np.dot(east[:-1], north[1:]))
        areas.append(shoelace / (math.pi * c2 * math.sqrt(row.var_x * row.var_y - row.cov_xy ** 2)))
        path = points3(entity.lines[1].points)
        assert np.allclose(path[1], ned_to_enu(row.fix_x, row.fix_y, row.fix_z), rtol=0, atol=1e-12)
        assert entity.metadata[0].value == row.status
    assert 0.995 < min(areas) and max(areas) <= 1.0
    assert np.max(np.abs(solved.cov_xy)) > 0.1 * np.min(solved.var_x)  # the ellipses are turned


def test_the_export_of_a_folder_is_that_of_the_flight_and_the_layout_shows_usbl(usbl, tmp_path):
    """The run folder's export (fixes from its usbl_fixes.csv) is byte for byte that of the flight's result in
    memory, and the shipped layout's 3D panel shows /navigation/usbl_scene, a channel of this export. Planted:
    the folder's usbl_fixes.csv not read (its export without the USBL topics)."""
    again = write_mcap(usbl["result"], tmp_path / "from_result.mcap")
    assert again.read_bytes() == usbl["path"].read_bytes()
    topics, _ = check_layout_channels(usbl["read"]["channels"],
                                      skipped={"/navigation/beacons", "/navigation/range_lines", "/navigation/ranges"})
    assert "/navigation/usbl_scene" in topics


def test_the_export_reads_the_fixes_by_the_names_the_flight_writes():
    """The file and columns the export reads are those the flight layer declares (the report, a layer below,
    cannot import them). Planted: a column misspelt (``var_xy``); the file named ``usbl.csv``."""
    assert mcap_usbl.USBL_FIXES_FILE == run_folder.USBL_FIXES_NAME
    read = {*mcap_usbl.USBL_CHANNEL[1], *mcap_usbl.USBL_RECEPTION}
    assert read <= set(usbl_fixes.USBL_FIX_COLUMNS), read - set(usbl_fixes.USBL_FIX_COLUMNS)


def test_a_damaged_fixes_file_is_refused_naming_the_folder_file_and_row(usbl, tmp_path):
    """maresim export of a folder whose usbl_fixes.csv has a status no run writes, or a solved fix without the
    transceiver's place: exit 2, one line naming the folder, the file and the row. Planted: the status check
    left out (the export writes a fix of status "maybe")."""
    for case, column, value in (("status", "status", "maybe"), ("place", "x_transceiver", "")):
        folder = shutil.copytree(usbl["folder"], tmp_path / case,
                                 ignore=shutil.ignore_patterns("log.mcap", ".maresim.lock"))
        table = usbl["table"].copy()
        row = int(np.flatnonzero(table.fix_x.notna())[2])
        table[column] = table[column].astype(object)
        table.loc[row, column] = value
        table.to_csv(folder / "usbl_fixes.csv", index=False)
        outcome = runner.invoke(app, ["export", str(folder)])
        assert outcome.exit_code == 2, outcome.output
        lines = outcome.output.strip().splitlines()
        assert len(lines) == 1 and "usbl_fixes.csv" in lines[0] and f"row {row + 1}" in lines[0], lines
        assert str(folder) in lines[0], lines
