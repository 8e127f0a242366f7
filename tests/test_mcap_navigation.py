"""The acoustic navigation of a run on LBL in the Foxglove export (maresim.report.mcap_export): the beacons, the
ranges received and the lines from the vehicle to the beacons, read back with the mcap library's reader.

The file is decoded as in tests/test_mcap_export.py (protobuf by mcap-protobuf-support, JSON by json). The
independent sources: the mission file read with tomllib (the beacons' names and places), the run's ranges table
(maresim.flight.ranges: one row per interrogation, its reception time and its figures) and the log's true state
(where the vehicle was at each reception). A 30 s line on three beacons interrogated at once (their replies arrive
in the order of their distances, not of the table's rows), with lost, rejected and still travelling replies.
"""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mcap.records import Chunk
from mcap.stream_reader import StreamReader
from typer.testing import CliRunner

import maresim
from maresim.cli import app
from maresim.flight import provenance, ranges as ranges_table, run_folder
from maresim.report import mcap_export
from maresim.report.mcap_export import write_mcap

from test_mcap_export import LBL_TOPICS, check_layout_channels, ned_to_enu, points3, read_mcap

runner = CliRunner()

#: Beacon names a CSV reader takes for something else unless told ("NA" is pandas' NaN), a number ("7") among them.
MISSION = """
name = "mcap-lbl"
vehicle = "mares"
seed = 3
max_time = 30.0

[start]
position = [-20.0, 0.0, 5.0]
attitude_deg = [0.0, 0.0, 20.0]
velocity = [1.0, 0.0, 0.0]

[origin]
latitude = 41.1855
longitude = -8.7034

[current]
velocity = [0.0, 0.2, 0.0]

[positioning]
kind = "lbl"
ping_period = 1.0
schedule = "simultaneous"
range_sigma = 0.3
dropout = 0.15
multipath = { probability = 0.15, extra_path = [10.0, 30.0] }
beacons = [
  { name = "NA", position = [-40.0, -20.0, 30.0], turnaround = 0.02 },
  { name = "7", position = [120.0, -25.0, 28.0] },
  { name = "C", position = [40.0, 120.0, 32.0] },
]

[[legs]]
name = "line"
vertical = { mode = "depth", depth = 5.0 }
horizontal = { mode = "line", start = [-20.0, 0.0], end = [100.0, 60.0], u = 1.0 }
"""
NAVIGATION = ["/navigation/beacons", "/navigation/ranges", "/navigation/range_lines"]


def ns(seconds) -> np.ndarray:
    return np.rint(np.asarray(seconds, float) * 1e9).astype(np.int64)


@pytest.fixture(scope="module")
def lbl(tmp_path_factory):
    """The mission flown (2.4 s of CPU), saved as a run folder, exported from it, and read back."""
    folder = tmp_path_factory.mktemp("mcap-lbl") / "run"
    mission_file = folder.parent / "mission.toml"
    mission_file.write_text(MISSION)
    result = maresim.fly(maresim.load_mission(mission_file))
    result.save(folder, plots=False)
    path = write_mcap(folder)
    table = result.ranges
    assert {"accepted", "rejected", "lost", "travelling"} <= set(table.status)  # every kind of range is flown
    received = table[table.t_receive.notna()].sort_values("t_receive", kind="stable")
    assert (np.diff(table.t_receive.dropna()) < 0).any()  # the table's rows are not in the order of reception
    return {"folder": folder, "path": path, "result": result, "log": result.log, "ranges": table,
            "received": received, "read": read_mcap(path), "mission": tomllib.loads(MISSION)}


def test_the_beacons_are_the_missions_once_at_the_start(lbl):
    """/navigation/beacons: one foxglove.SceneUpdate at the first tick, an entity beacon-<index> per beacon of the
    mission file, in its order, in world: a sphere at (y, x, -z) of the beacon's position, exactly, and its name as
    a label above it and as metadata. Planted: the beacon's x and y not swapped; its depth not negated; the labels
    left out; the update at the first range's reception instead of the first tick."""
    read, beacons = lbl["read"], lbl["mission"]["positioning"]["beacons"]
    assert read["channels"]["/navigation/beacons"][1].name == "foxglove.SceneUpdate"
    (log_time, _, update), = read["messages"]["/navigation/beacons"]
    assert log_time == 0
    assert [e.id for e in update.entities] == [f"beacon-{k}" for k in range(len(beacons))]
    assert {e.frame_id for e in update.entities} == {"world"}
    where = ned_to_enu(*np.array([b["position"] for b in beacons]).T)
    spheres = [e.spheres[0].pose.position for e in update.entities]
    assert np.array_equal(points3(spheres), where)
    assert [e.texts[0].text for e in update.entities] == [b["name"] for b in beacons]
    assert [e.metadata[0].value for e in update.entities] == [b["name"] for b in beacons]
    labels = points3([e.texts[0].pose.position for e in update.entities])
    assert np.array_equal(labels[:, :2], where[:, :2]) and np.all(labels[:, 2] > where[:, 2])  # above the beacon


def test_each_range_received_is_a_message_at_its_reception(lbl):
    """/navigation/ranges holds one JSON message per row of the ranges table whose reply arrived (t_receive not
    NaN: accepted and rejected; no lost or travelling one), each at log time round(t_receive * 1e9) with
    t = t_receive and the row's beacon, t_emit, range, true_range, predicted, innovation and status bit for bit.
    Planted: the messages stamped at the emission (t_emit); the rejected ranges left out (64 messages of 75)."""
    read, received = lbl["read"], lbl["received"]
    assert set(received.status) == {"accepted", "rejected"}
    messages = read["messages"]["/navigation/ranges"]
    assert read["counts"]["/navigation/ranges"] == len(messages) == len(received)
    assert [t for t, _, _ in messages] == ns(received.t_receive).tolist()
    got = [m for _, _, m in messages]
    assert [m["t"] for m in got] == received.t_receive.tolist()
    for name in ("beacon", "status"):
        assert [m[name] for m in got] == received[name].tolist(), name
    for name in ("t_emit", "range", "true_range", "predicted", "innovation"):
        assert np.array_equal([m[name] for m in got], received[name].to_numpy()), name
    schema = json.loads(read["channels"]["/navigation/ranges"][1].data)
    assert schema["properties"]["range"]["description"] == "unit: m" and schema["required"][0] == "t"


def test_a_line_joins_the_true_vehicle_to_the_beacon_at_each_reception(lbl):
    """/navigation/range_lines: at each reception, a line in world from the vehicle's true position then (the log's
    true track, linear between ticks, as the loop solves the reply) to the beacon's place in the mission file,
    entity range-<beacon index> (the next range to the beacon replaces it) with a lifetime, coloured by status, one
    colour per status. Measured: 3.6e-15 m from the log's track. Planted: the line from the vehicle at the
    interrogation (x_emit: up to 0.19 m off); to the beacon of the next index; one colour for all."""
    read, log, received = lbl["read"], lbl["log"], lbl["received"]
    beacons = lbl["mission"]["positioning"]["beacons"]
    updates = read["messages"]["/navigation/range_lines"]
    assert [t for t, _, _ in updates] == ns(received.t_receive).tolist()
    entities = [u.entities[0] for _, _, u in updates]
    lines = np.array([points3(e.lines[0].points) for e in entities])  # (ranges, 2 ends, 3)
    track = np.column_stack([np.interp(received.t_receive, log.t, log[axis]) for axis in ("x", "y", "z")])
    assert np.max(np.abs(lines[:, 0] - ned_to_enu(*track.T))) < 1e-9
    index = {b["name"]: k for k, b in enumerate(beacons)}
    where = ned_to_enu(*np.array([b["position"] for b in beacons]).T)
    assert np.array_equal(lines[:, 1], where[[index[name] for name in received.beacon]])
    assert [e.id for e in entities] == [f"range-{index[name]}" for name in received.beacon]
    assert {e.frame_id for e in entities} == {"world"}
    assert all(e.lifetime.seconds + e.lifetime.nanos > 0 for e in entities)
    assert [e.metadata[1].value for e in entities] == received.status.tolist()
    colours = {status: {(e.lines[0].color.r, e.lines[0].color.g, e.lines[0].color.b)
                        for e, st in zip(entities, received.status) if st == status}
               for status in ("accepted", "rejected")}
    assert all(len(c) == 1 for c in colours.values()) and colours["accepted"] != colours["rejected"]


def test_the_export_of_a_folder_is_that_of_the_flight(lbl, tmp_path):
    """The run folder's export (beacons from its mission.toml, ranges from its ranges.csv) is byte for byte that of
    the flight's result in memory. Planted: ranges.csv read with pandas' default NA values (the beacon "NA" is
    NaN: refused as not a beacon of the mission)."""
    again = write_mcap(lbl["result"], tmp_path / "from_result.mcap")
    assert again.read_bytes() == lbl["path"].read_bytes()


def test_the_ranges_are_written_with_the_part_of_the_log_they_fall_in(lbl, tmp_path, monkeypatch):
    """With parts of 997 rows (9.97 s) the navigation topics hold the same messages at the same times as in one
    part, and the ranges are written with the part their reception falls in: no chunk of the file reaches back in
    time more than a part before the end of the chunk before it (a player reading the file in order meets each
    range among the ticks of its time, give or take a part). Measured: 8.1 s back at most (a part's 9.97 s is the
    bound by construction: a part's ranges follow its ticks). Planted: each part
    writing the ranges from the first again (duplicates); every range written after the last part (a chunk
    reaching back 27 s); the part's end taken from its first tick (each range a part late)."""
    monkeypatch.setattr(mcap_export, "EXPORT_ROWS", part := 997)
    path = write_mcap(lbl["result"], tmp_path / "parts.mcap")
    read = read_mcap(path, NAVIGATION)
    for topic in NAVIGATION:
        assert [(t, str(m)) for t, _, m in read["messages"][topic]] == [
            (t, str(m)) for t, _, m in lbl["read"]["messages"][topic]], topic
    with open(path, "rb") as file:
        chunks = [(record.message_start_time, record.message_end_time) for record in
                  StreamReader(file, emit_chunks=True).records if isinstance(record, Chunk)]
    assert len(chunks) > 3
    reach = max(previous_end - start for (_, previous_end), (start, _) in zip(chunks, chunks[1:]))
    period = float(np.median(np.diff(lbl["log"].t)))
    assert reach <= part * period * 1e9, reach / 1e9


def test_a_run_without_lbl_has_no_navigation_topics(tmp_path):
    """The mission on position fixes instead of LBL: its file has exactly the topics of a run on fixes before
    LBL was exported (no beacons, ranges or range lines; its file is byte for byte the one the export wrote before
    them). Planted: an empty /navigation/beacons update written at the start of a run without LBL."""
    data = tomllib.loads(MISSION)
    data["positioning"] = {"rate_hz": 1.0, "sigma": 1.0}
    data["max_time"] = 10.0
    result = maresim.fly(maresim.load_mission(data))
    assert result.ranges is None
    read = read_mcap(write_mcap(result, tmp_path / "fixes.mcap"), ["/vehicle/pose"])
    assert set(read["channels"]) == {
        "/tf", "/vehicle/pose", "/vehicle/location", "/vehicle/state", "/control/references", "/control/thrusts",
        "/control/modes", "/navigation/estimate", "/navigation/estimate_pose", "/navigation/fix",
        "/navigation/fix_markers", "/mission/plan", "/vehicle/body"}
    assert read["counts"]["/vehicle/pose"] == len(result.log)


def test_the_layout_shows_the_navigation_of_a_run_on_lbl(lbl):
    """Every topic of the shipped layout's 3D panel and every plotted field is a channel (and a field of its JSON
    schema) of the LBL run's export, which has them all but the fix markers (no fixes; tests/test_mcap_export.py
    checks them on a run with fixes); the 3D panel shows the beacons and the range lines, a plot
    the ranges' innovations. Planted: a plot of /navigation/range.innovation (misspelt topic); the range lines
    left out of the 3D panel."""
    channels = lbl["read"]["channels"]
    assert LBL_TOPICS <= set(channels)
    # an LBL run has no fixes and no USBL
    topics, plotted = check_layout_channels(channels, skipped={"/navigation/fix_markers", "/navigation/usbl_scene"})
    assert {"/navigation/beacons", "/navigation/range_lines"} <= topics
    assert "/navigation/ranges.innovation" in plotted


def test_the_export_reads_the_ranges_by_the_names_the_flight_writes():
    """The files and columns the export reads are those the flight layer declares (the report, a layer below, cannot
    import them): ranges.csv, mission.toml and the columns of the ranges table. Planted: a column misspelt
    (``innovations``); the ranges file named ``range.csv``."""
    assert (mcap_export.RANGES_FILE, mcap_export.MISSION_FILE) == (run_folder.RANGES_NAME, provenance.FLOWN_MISSION)
    read = {*mcap_export.RANGE_CHANNEL[1], *mcap_export.RANGE_RECEPTION, *mcap_export.RANGE_LABEL_COLUMNS}
    assert read <= set(ranges_table.RANGE_COLUMNS), read - set(ranges_table.RANGE_COLUMNS)


def _copy_run(lbl, folder: Path) -> Path:
    return Path(shutil.copytree(lbl["folder"], folder, ignore=shutil.ignore_patterns("log.mcap", ".maresim.lock")))


@pytest.mark.parametrize("case", ["unknown beacon", "no column", "no mission", "received without time"])
def test_a_damaged_ranges_file_is_refused_naming_the_folder_file_and_row(lbl, tmp_path, case):
    """maresim export of a folder whose ranges.csv names a beacon its mission.toml does not have, lacks a column,
    has a range received without its reception's time, or whose mission.toml is gone: exit 2, one line naming the
    folder, the file, the row and the value at fault; no log.mcap. Planted: the beacon names not checked (a
    KeyError when the line is drawn); the reception's time not checked (a line at NaN)."""
    folder = _copy_run(lbl, tmp_path / "run")
    table = pd.read_csv(folder / "ranges.csv", dtype={"beacon": str}, keep_default_na=False, na_values=[""])
    expected = {"unknown beacon": "ranges.csv row 4: beacon 'Z' is not one of NA, 7, C",
                "no column": "ranges.csv has no column predicted: not the ranges table of a maresim run",
                "no mission": "has no mission.toml, the mission as flown, which places the beacons of its ranges.csv",
                "received without time": "ranges.csv row 1: a range received (accepted) without its reception's "
                                         "time and position (t_receive, x_receive, y_receive, z_receive)"}[case]
    if case == "unknown beacon":
        table.loc[3, "beacon"] = "Z"
    elif case == "no column":
        table = table.drop(columns="predicted")
    elif case == "received without time":
        assert table.status[0] == "accepted"
        table.loc[0, "t_receive"] = np.nan
    else:
        (folder / "mission.toml").unlink()
    table.to_csv(folder / "ranges.csv", index=False)
    result = runner.invoke(app, ["export", str(folder), "--format", "mcap"])
    assert result.exit_code == 2, result.output
    assert result.output.strip() == f"maresim: run folder {folder}: {expected}", result.output
    assert not (folder / "log.mcap").exists()
