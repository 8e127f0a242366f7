"""The Foxglove export (maresim.report.mcap_export), read back with the mcap library's own reader.

The file is decoded with ``mcap.reader.make_reader``: foxglove-sdk writes its well-known schemas as
protobuf (decoded with mcap-protobuf-support's DecoderFactory) and maresim's channels as JSON (decoded
here with json). Every expectation comes from an independent source: the run's log.parquet, the mission
file read with tomllib, scipy's rotations, the frame conversion written again below.
"""

from __future__ import annotations

import json
import shutil
import math
import tomllib
from collections import defaultdict
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

import maresim
from maresim.cli import app
from maresim.errors import InputError
from maresim.report import mcap_export
from maresim.report.mcap_export import MCAP_NAME, enu_orientation, foxglove_layout, write_mcap

import plan_from_toml

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()

#: Every geometry, a leg without one, a start off the origin with a heading, and fixes accepted,
#: rejected (outliers) and lost (dropout).
MISSION = """
name = "mcap-export"
vehicle = "mares"
seed = 4
max_time = 260.0

[start]
position = [2.0, -3.0, 1.0]
attitude_deg = [0.0, 0.0, 30.0]

[current]
velocity = [0.1, 0.15, 0.0]

[positioning]
rate_hz = 1.0
sigma = 1.0
dropout = 0.2
outlier_probability = 0.1
outlier_size = [20.0, 60.0]

[[legs]]
name = "line"
vertical = { mode = "depth", depth = 3.0 }
horizontal = { mode = "line", start = [0.0, 10.0], end = [40.0, 10.0], u = 0.8 }
until = { arrived = true }

[[legs]]
name = "circle"
vertical = { mode = "depth", depth = 5.0 }
horizontal = { mode = "circle", center = [50.0, 25.0], radius = 6.0, direction = "cw", u = 0.6, law = "feedforward" }
until = { laps = 1 }

[[legs]]
name = "goto"
vertical = { mode = "pitch", pitch_deg = 0.0 }
horizontal = { mode = "goto", target = [30.0, 5.0], u = 0.6, tolerance = 3.0 }
until = { time = 40.0 }

[[legs]]
name = "surface"
vertical = { mode = "heave", w = -0.3, pitch_deg = 0.0 }
until = { depth = 0.5 }
"""
PER_TICK = ("/tf", "/vehicle/pose", "/navigation/estimate_pose", "/vehicle/state", "/control/references",
            "/control/thrusts", "/control/modes", "/navigation/estimate")


# --- written independently of the module ------------------------------------------------------------

def ned_to_enu(north, east, down) -> np.ndarray:
    """ENU (east, north, up) of NED points, written here again."""
    return np.column_stack([east, north, -np.asarray(down)])


def expected_rotation(phi, theta, psi) -> Rotation:
    """base_link (FLU) in world (ENU) from the NED zyx Euler angles: roll phi, pitch -theta, yaw pi/2 - psi
    (REP 103's conversion), by scipy."""
    return Rotation.from_euler("ZYX", np.column_stack([np.pi / 2 - np.asarray(psi), -np.asarray(theta), phi]))


class JsonDecoderFactory(McapDecoderFactory):
    def decoder_for(self, message_encoding, schema):
        return json.loads if message_encoding == "json" else None


def read_mcap(path: Path, topics: list[str] | None = None) -> dict:
    """{topic: [(log_time, publish_time, decoded message)]}, the channels' encodings, schemas and metadata;
    the messages of ``topics`` only when given (decoding every tick of a file is most of the time taken)."""
    messages = defaultdict(list)
    with open(path, "rb") as file:
        reader = make_reader(file, decoder_factories=[ProtobufDecoderFactory(), JsonDecoderFactory()])
        summary = reader.get_summary()
        for _, channel, message, decoded in reader.iter_decoded_messages(topics, log_time_order=True):
            messages[channel.topic].append((message.log_time, message.publish_time, decoded))
        metadata = {record.name: record.metadata for record in reader.iter_metadata()}
    channels = {channel.topic: (channel.message_encoding, summary.schemas[channel.schema_id])
                for channel in summary.channels.values()}
    counts = {summary.channels[i].topic: n for i, n in summary.statistics.channel_message_counts.items()}
    return {"messages": dict(messages), "channels": channels, "counts": counts, "metadata": metadata}


def decoded(read: dict, topic: str) -> list:
    return [message for _, _, message in read["messages"][topic]]


def positions(poses) -> np.ndarray:
    return points3([p.position for p in poses])


def points3(points) -> np.ndarray:
    return np.array([[p.x, p.y, p.z] for p in points])


def rotations(quaternions) -> Rotation:
    return Rotation.from_quat([[q.x, q.y, q.z, q.w] for q in quaternions])


def angle_between(a: Rotation, b: Rotation) -> np.ndarray:
    """The angle of a^-1 b (rad): zero when a and b are the same rotation, whatever the quaternions' signs."""
    return (a.inv() * b).magnitude()


# --- fixtures ---------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """The mission flown and saved (log.parquet, summary.json), exported from the folder, and read back."""
    folder = tmp_path_factory.mktemp("mcap") / "run"
    mission_file = folder.parent / "mission.toml"
    mission_file.write_text(MISSION)
    result = maresim.fly(maresim.load_mission(mission_file))
    assert result.status == "completed"
    result.save(folder, plots=False)  # the export reads the log and summary.json, never a figure
    path = write_mcap(folder)
    log = pd.read_parquet(folder / "log.parquet")
    statuses = set(log.fix_status.astype(str))
    assert {"accepted", "rejected", "lost"} <= statuses, statuses  # the mission shows every kind of fix
    return {"folder": folder, "path": path, "result": result, "log": log, "read": read_mcap(path),
            "mission": tomllib.loads(MISSION)}


# --- frames -----------------------------------------------------------------------------------------

def test_the_orientation_is_the_enu_flu_attitude_of_rep_103():
    """The quaternion composition q_EN * q_NB * q_DL against scipy's ENU Euler closed form, and against
    the body axes mapped by hand (nose, starboard and keel in NED, then NED -> ENU, FRD -> FLU), on 2,000
    random attitudes. Measured: 9.3e-16 rad, 6.7e-16 on the axes, 8.9e-16 on the norm. Planted: q_DL left
    out (the body frame FRD: off by pi); q_EN as the swap (1, 1, 0) without the z flip."""
    rng = np.random.default_rng(7)
    n = 2000
    phi, psi = rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi, np.pi, n)
    theta = rng.uniform(-1.5, 1.5, n)
    w, x, y, z = enu_orientation(phi, theta, psi).T
    got = Rotation.from_quat(np.column_stack([x, y, z, w]))
    assert np.max(angle_between(got, expected_rotation(phi, theta, psi))) < 3e-15
    ned_from_frd = Rotation.from_euler("ZYX", np.column_stack([psi, theta, phi])).as_matrix()
    to_enu = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    frd_axes_in_enu = np.einsum("ij,njk->nik", to_enu, ned_from_frd)  # columns: nose, starboard, keel
    flu_axes_in_enu = got.as_matrix()  # columns: nose, left, up
    assert np.max(np.abs(flu_axes_in_enu - frd_axes_in_enu * np.array([1.0, -1.0, -1.0]))) < 2e-15
    assert np.max(np.abs(np.sum(np.square(np.column_stack([w, x, y, z])), axis=1) - 1.0)) < 3e-15


# --- ticks and poses --------------------------------------------------------------------------------

def test_every_tick_is_written_once_on_every_per_tick_channel_at_its_mission_time(flown):
    """Each per-tick channel has one message per row of log.parquet, in order, with log time and publish
    time round(t * 1e9) ns; the stamped messages carry the same time in their header. Planted: a tick
    dropped (the loop starting at row 1), time in ms, the stamp's nanoseconds left out."""
    read, log = flown["read"], flown["log"]
    expected = np.rint(log.t.to_numpy() * 1e9).astype(np.int64)
    assert np.all(np.diff(expected) > 0)
    for topic in PER_TICK:
        times = np.array([(log_time, publish) for log_time, publish, _ in read["messages"][topic]], dtype=np.int64)
        assert read["counts"][topic] == len(log) == len(times), topic
        assert np.all(np.diff(times[:, 0]) > 0), topic
        assert np.array_equal(times[:, 0], expected) and np.array_equal(times[:, 1], expected), topic
    for topic in ("/vehicle/pose", "/navigation/estimate_pose"):
        stamps = np.array([m.timestamp.seconds * 1_000_000_000 + m.timestamp.nanos for m in decoded(read, topic)])
        assert np.array_equal(stamps, expected), topic
    tf_stamps = [m.transforms[0].timestamp.seconds * 1_000_000_000 + m.transforms[0].timestamp.nanos
                 for m in decoded(read, "/tf")]
    assert np.array_equal(tf_stamps, expected)
    for topic in ("/vehicle/state", "/control/modes"):
        assert [m["t"] for m in decoded(read, topic)] == log.t.tolist(), topic


def test_the_pose_and_the_transform_are_the_log_in_enu(flown):
    """/vehicle/pose and /tf (world -> base_link) against log.parquet converted here: position (y, x, -z)
    within 1e-9 m, orientation within 1e-9 rad of the REP 103 attitude (the brief's bound). Measured: 0 m
    (the doubles are copied) and 6.7e-16 rad here, 1.4e-15 rad on the tour. Planted: x and y not swapped (65 m off), z not negated (10 m), yaw psi
    instead of pi/2 - psi (3.1 rad)."""
    read, log = flown["read"], flown["log"]
    truth = ned_to_enu(log.x, log.y, log.z)
    attitude = expected_rotation(log.phi, log.theta, log.psi)
    poses = [m.pose for m in decoded(read, "/vehicle/pose")]
    assert {m.frame_id for m in decoded(read, "/vehicle/pose")} == {"world"}
    assert np.max(np.abs(positions(poses) - truth)) < 1e-9
    assert np.max(angle_between(rotations([p.orientation for p in poses]), attitude)) < 1e-9
    transforms = [m.transforms for m in decoded(read, "/tf")]
    assert {(t[0].parent_frame_id, t[0].child_frame_id, len(t)) for t in transforms} == {("world", "base_link", 1)}
    translation = np.array([[t[0].translation.x, t[0].translation.y, t[0].translation.z] for t in transforms])
    assert np.max(np.abs(translation - truth)) < 1e-9
    assert np.max(angle_between(rotations([t[0].rotation for t in transforms]), attitude)) < 1e-9
    # the conversion is not the identity on this run: a missed swap or flip is far outside the tolerance
    assert np.max(np.abs(log.x - log.y)) > 10.0 and np.max(log.z) > 4.0


def test_the_json_channels_carry_the_log_columns_as_logged(flown):
    """Every JSON channel's fields equal log.parquet's columns bit for bit (NaN as null, the categorical
    columns as their labels, the leg as an integer). Planted: the float text cut to 10 digits, the
    labels' codes written in place of the labels, NaN written as 0."""
    read, log = flown["read"], flown["log"]
    for topic, columns in {**mcap_export.TICK_CHANNELS, "/navigation/estimate": mcap_export.ESTIMATE_CHANNEL[1]}.items():
        messages = decoded(read, topic)
        encoding, schema = read["channels"][topic]
        assert encoding == "json" and schema.encoding == "jsonschema", topic
        assert json.loads(schema.data)["required"] == ["t", *columns]
        for name in columns:
            got = [m[name] for m in messages]
            if isinstance(log[name].dtype, pd.CategoricalDtype):
                assert got == log[name].astype(str).tolist(), name
            else:
                want = log[name].to_numpy()
                assert [v is None for v in got] == np.isnan(want).tolist(), name
                assert np.array_equal(np.array([np.nan if v is None else v for v in got]), want, equal_nan=True), name
    assert {type(m["leg"]) for m in decoded(read, "/control/modes")} == {int}


def test_the_estimate_and_the_fixes_are_where_the_log_puts_them(flown):
    """/navigation/estimate_pose is (y_est, x_est, -z) with the vehicle's attitude; /navigation/fix has
    exactly the ticks whose fix_status is not "none" (accepted, rejected and lost), with their status; a
    marker is drawn at each fix that has a position, coloured by its status. Planted: fix_x/fix_y not
    swapped, rejected fixes dropped, all markers one colour, the estimate pose without the attitude
    (identity orientation)."""
    read, log = flown["read"], flown["log"]
    poses = [m.pose for m in decoded(read, "/navigation/estimate_pose")]
    assert np.max(np.abs(positions(poses) - ned_to_enu(log.x_est, log.y_est, log.z))) < 1e-9
    attitude = expected_rotation(log.phi, log.theta, log.psi)
    assert np.max(angle_between(rotations([p.orientation for p in poses]), attitude)) < 1e-9
    fix_rows = log[log.fix_status.astype(str) != "none"]
    fixes = read["messages"]["/navigation/fix"]
    assert [t for t, _, _ in fixes] == np.rint(fix_rows.t.to_numpy() * 1e9).astype(np.int64).tolist()
    assert [m["fix_status"] for _, _, m in fixes] == fix_rows.fix_status.astype(str).tolist()
    placed = fix_rows[np.isfinite(fix_rows.fix_x)]
    assert set(placed.fix_status.astype(str)) == {"accepted", "rejected"}  # a lost fix has no position
    updates = read["messages"]["/navigation/fix_markers"]
    assert [t for t, _, _ in updates] == np.rint(placed.t.to_numpy() * 1e9).astype(np.int64).tolist()
    spheres = [u.entities[0].spheres[0] for _, _, u in updates]
    assert np.max(np.abs(positions([s.pose for s in spheres]) - ned_to_enu(placed.fix_x, placed.fix_y, placed.z))) < 1e-9
    colours = {status: {(s.color.r, s.color.g, s.color.b) for s, st in zip(spheres, placed.fix_status.astype(str))
                        if st == status} for status in ("accepted", "rejected")}
    assert all(len(c) == 1 for c in colours.values()) and colours["accepted"] != colours["rejected"]
    assert [u.entities[0].metadata[0].value for _, _, u in updates] == placed.fix_status.astype(str).tolist()


# --- the plan ---------------------------------------------------------------------------------------

def test_the_plan_draws_each_legs_geometry_from_the_mission(flown):
    """/mission/plan, one SceneUpdate at the first tick, has an entity per leg with geometry, checked
    against the mission file: the line's ends, the circle's points at its radius from its centre in its
    direction (cw: negative signed area in ENU), the goto target and its tolerance circle; drawn at the
    leg's depth (z = -depth, the mission's depth for depth legs). Planted: the centre as (y, x), the
    direction ignored, a leg left out, the depth not negated."""
    read, mission = flown["read"], flown["mission"]
    (log_time, _, update), = read["messages"]["/mission/plan"]
    assert log_time == 0
    entities = {e.id: e for e in update.entities}
    legs = mission["legs"]
    assert sorted(entities) == ["leg-0", "leg-1", "leg-2"]  # the surfacing leg has no geometry
    line = legs[0]["horizontal"]
    points = points3(entities["leg-0"].lines[0].points)
    assert np.max(np.abs(points - ned_to_enu(*np.array([line["start"], line["end"]]).T, [3.0, 3.0]))) < 1e-9
    circle = legs[1]["horizontal"]
    points = points3(entities["leg-1"].lines[0].points)
    center = ned_to_enu([circle["center"][0]], [circle["center"][1]], [5.0])[0]
    assert len(points) > 36 and np.max(np.abs(np.hypot(*(points[:, :2] - center[:2]).T) - circle["radius"])) < 1e-9
    assert np.max(np.abs(points[:, 2] + 5.0)) < 1e-12 and np.allclose(points[0], points[-1], atol=1e-9)
    east, north = points[:, 0] - center[0], points[:, 1] - center[1]
    signed_area = 0.5 * np.sum(east[:-1] * north[1:] - east[1:] * north[:-1])
    # cw on the map; a 72-gon holds sin(2 pi / 72) / (2 pi / 72) = 0.99873 of the disc
    assert signed_area == pytest.approx(-math.pi * circle["radius"] ** 2, rel=4e-3)
    goto = legs[2]["horizontal"]
    target = entities["leg-2"].spheres[0].pose.position
    assert (target.x, target.y) == (goto["target"][1], goto["target"][0])
    ring = points3(entities["leg-2"].lines[0].points)
    assert np.max(np.abs(np.hypot(ring[:, 0] - target.x, ring[:, 1] - target.y) - goto["tolerance"])) < 1e-9
    assert {e.frame_id for e in update.entities} == {"world"}
    assert [e.texts[0].text for e in update.entities] == ["0: line", "1: circle", "2: goto"]


def test_summary_json_holds_the_geometry_an_export_from_the_folder_draws(flown):
    """The run folder's summary.json has one "geometry" entry per leg, equal to the mission's; the export
    from the folder and from the result in memory are the same file. Planted: the geometry of the
    summary taken from the wrong leg; the labels of the folder's log read as codes."""
    summary = json.loads((flown["folder"] / "summary.json").read_text())
    line, circle, goto, _ = (leg.get("horizontal", {}) for leg in flown["mission"]["legs"])
    assert summary["geometry"] == [{"start": line["start"], "end": line["end"]},
                                   {"center": circle["center"], "radius": circle["radius"], "direction": "cw"},
                                   {"target": goto["target"], "tolerance": goto["tolerance"]}, {}]
    again = write_mcap(flown["result"], flown["folder"].parent / "from_result.mcap")
    assert again.read_bytes() == flown["path"].read_bytes()


def test_the_file_records_its_conventions(flown):
    """The MCAP metadata names the frames and the time base; the well-known channels use foxglove's
    protobuf schemas. Planted: the metadata record left out; the status taken from the wrong key."""
    read = flown["read"]
    meta = read["metadata"]["maresim"]
    assert meta["mission"] == "mcap-export" and meta["complete"] == "true" and meta["status"] == "completed"
    assert "ENU" in meta["world_frame"] and "FLU" in meta["body_frame"] and "epoch of 0" in meta["time"]
    for topic, schema in {"/tf": "foxglove.FrameTransforms", "/vehicle/pose": "foxglove.PoseInFrame",
                          "/mission/plan": "foxglove.SceneUpdate"}.items():
        encoding, record = read["channels"][topic]
        assert (encoding, record.name, record.encoding) == ("protobuf", schema, "protobuf"), topic


def test_a_run_on_the_true_state_has_no_estimate_channels(tmp_path):
    """Without positioning the log's estimate is NaN: no estimate channels, and no fixes. Planted: the
    estimate channels always written (poses of NaN)."""
    data = tomllib.loads(MISSION)
    del data["positioning"]
    data["legs"] = data["legs"][:1]
    data["max_time"] = 5.0
    result = maresim.fly(maresim.load_mission(data))
    read = read_mcap(write_mcap(result, tmp_path / "x.mcap"))
    assert read["counts"]["/vehicle/pose"] == len(result.log)
    assert "/navigation/estimate_pose" not in read["channels"] and "/navigation/estimate" not in read["channels"]
    assert read["counts"].get("/navigation/fix", 0) == 0
    assert "/vehicle/location" not in read["channels"]  # no [origin]: no place on the Earth


# --- paths, the hull and the map --------------------------------------------------------------------

#: A waypoints leg and a rows leg, on a mission placed on the Earth.
PATHS_MISSION = """
name = "mcap-paths"
vehicle = "mares"
seed = 2
max_time = 400.0

[start]
position = [0.0, 0.0, 2.0]
attitude_deg = [0.0, 0.0, 0.0]
velocity = [0.8, 0.0, 0.0]

[origin]
latitude = 41.1855
longitude = -8.7034

[[legs]]
name = "transit"
vertical = { mode = "depth", depth = 2.0 }
horizontal = { mode = "waypoints", points = [[0.0, 0.0], [30.0, 0.0], [30.0, 30.0]], u = 0.8 }
until = { arrived = true }

[[legs]]
name = "survey"
vertical = { mode = "depth", depth = 3.0 }
horizontal = { mode = "rows", origin = [40.0, 30.0], heading_deg = 0.0, length = 20.0, spacing = 12.0, count = 2, u = 0.8 }
until = { arrived = true }
"""


@pytest.fixture(scope="module")
def flown_paths(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mcap-paths") / "run"
    result = maresim.fly(maresim.load_mission(tomllib.loads(PATHS_MISSION)))
    assert result.status == "completed"
    result.save(folder, plots=False)
    path = write_mcap(folder)
    return {"read": read_mcap(path), "log": pd.read_parquet(folder / "log.parquet"),
            "mission": tomllib.loads(PATHS_MISSION), "folder": folder, "result": result}


def test_the_plan_draws_waypoints_and_rows_legs(flown_paths):
    """/mission/plan has an entity for the waypoints leg through the mission's points and for the rows
    leg along its rows, written here from the mission file: row 0 from the origin 20 m north, the half
    circle of diameter 12 m beyond its end, row 1 back 12 m to the east (starboard of north); at the
    legs' depths. The export before this test drew neither (run against it: no entity). Planted: the rows
    stepped to port; the waypoints' outline as (y, x)."""
    read, mission = flown_paths["read"], flown_paths["mission"]
    (_, _, update), = read["messages"]["/mission/plan"]
    entities = {e.id: e for e in update.entities}
    assert sorted(entities) == ["leg-0", "leg-1"]
    points = np.array(mission["legs"][0]["horizontal"]["points"])
    path = points3(entities["leg-0"].lines[0].points)
    assert np.max(np.abs(path - ned_to_enu(points[:, 0], points[:, 1], np.full(len(points), 2.0)))) < 1e-9
    assert len(entities["leg-0"].spheres) == len(points)
    rows = points3(entities["leg-1"].lines[0].points)
    north, east = rows[:, 1], rows[:, 0]
    corners = [(40.0, 30.0), (60.0, 30.0), (60.0, 42.0), (40.0, 42.0)]  # (north, east): row 0, then row 1 back
    assert (north[0], east[0]) == corners[0] and (north[1], east[1]) == corners[1]
    assert np.allclose((north[-2:], east[-2:]), np.array(corners[2:]).T, atol=1e-9)
    turn = slice(2, len(rows) - 2)
    assert len(rows) - 4 >= 3
    assert np.allclose(np.hypot(north[turn] - 60.0, east[turn] - 36.0), 6.0, atol=1e-9) and np.all(north[turn] > 60.0)
    assert np.all(rows[:, 2] == -3.0)
    assert [e.texts[0].text for e in update.entities] == ["0: transit", "1: survey"]


def _sample_parts() -> dict:
    """A mission record of every registered horizontal mode (as a leg's ``horizontal`` table)."""
    return {
        "velocity": {"u": 0.5, "r": 0.0},
        "heading": {"u": 0.5, "heading_deg": 45.0},
        "line": {"start": [0.0, 0.0], "end": [30.0, 10.0], "u": 0.6},
        "circle": {"center": [5.0, -5.0], "radius": 8.0, "direction": "cw", "u": 0.6},
        "goto": {"target": [10.0, 20.0], "u": 0.6, "tolerance": 3.0},
        "external": {},
        "los": {"start": [0.0, 0.0], "end": [-20.0, 40.0], "u": 0.6},
        "waypoints": {"points": [[0.0, 0.0], [30.0, 0.0], [30.0, 30.0]], "u": 0.6},
        "rows": {"origin": [0.0, 0.0], "heading_deg": 30.0, "length": 40.0, "spacing": 12.0, "count": 3, "u": 0.6},
    }


@pytest.mark.parametrize("name", sorted(_sample_parts()))
def test_every_horizontal_mode_is_drawn_in_both_plans_or_in_neither(name):
    """Every registered horizontal mode (the list above must name them all) declares its plan: a mode with a
    geometry draws every element of its one PlanGeometry in /mission/plan (a line strip per polyline and per
    circle, a sphere per point, an arrow per direction arrow, a text per label beside the leg's name) and on
    plan.png (a dashed or dotted line per polyline, a circle patch per circle, an arrow patch per arrow, an
    annotation per label); the outline lies on the path as the mode's own path error measures it (0 on a
    line, circle or path; a goto's ring at its tolerance around its target); a mode with NO_PLAN is drawn in
    neither. Planted: the circles left out of the export's lines; the labels left out of plan.png; the rows
    mode's plan without its labels (its figure then has no annotation)."""
    import pydantic
    from matplotlib.patches import Circle, FancyArrowPatch

    from maresim.control.plan_geometry import NO_PLAN
    from maresim.guidance.registry import BY_NAME, HORIZONTAL_MODES
    from maresim.report.mission_figures import plan_figure
    from maresim.sim.legs import LegInfo
    from maresim.sim.log import TickLog

    assert sorted(_sample_parts()) == sorted(HORIZONTAL_MODES)
    mode = BY_NAME[name]
    part = pydantic.TypeAdapter(mode.record).validate_python({"mode": name, **_sample_parts()[name]})
    geometry = mode.geometry(part) if mode.geometry is not None else {}
    primitives = mcap_export.plan_primitives(name, geometry, 4.0)
    leg = LegInfo(index=0, name=name, vertical_mode="depth", horizontal_mode=name, geometry=geometry, until={},
                  start_time=0.0, end_time=1.0, end_condition_met=True)
    empty = TickLog(columns=("t", "leg", "x", "y", "x_est", "y_est"), data=np.zeros((0, 6)))
    axis = plan_figure(empty, [leg], current=(0.0, 0.0, 0.0), title=name).axes[0]
    drawn = [line for line in axis.lines if not line.get_label().startswith("0: ")]  # beside the leg's path
    if mode.geometry is None:
        assert mode.plan is NO_PLAN and primitives is None
        assert not drawn and not axis.patches and not axis.texts
        return
    plan = mode.plan(geometry)
    assert len(primitives["lines"]) == len(plan.polylines) + len(plan.circles) >= 1
    assert len(primitives["targets"]) == len(plan.points) and len(primitives["arrows"]) == len(plan.arrows)
    assert [text for _, text in primitives["labels"]] == [label.text for label in plan.labels]
    assert sum(line.get_linestyle() == "--" for line in drawn) == len(plan.polylines)
    assert len(drawn) == len(plan.polylines) + len({point.kind for point in plan.points})  # a marker line a kind
    assert sum(isinstance(patch, Circle) for patch in axis.patches) == len(plan.circles)
    assert sum(isinstance(patch, FancyArrowPatch) for patch in axis.patches) == len(plan.arrows)
    assert sorted(text.get_text() for text in axis.texts) == sorted(label.text for label in plan.labels)
    assert (name == "rows") == bool(plan.labels)  # the rows are numbered; nothing else has a label yet
    for line in primitives["lines"]:
        line = np.asarray(line)
        assert np.all(line[:, 2] == -4.0)
        error = mode.path_error(line[:, 1], line[:, 0], geometry)  # ENU (east, north) back to (north, east)
        expected = geometry["tolerance"] if "hold" in mode.metrics else 0.0
        assert np.max(np.abs(error - expected)) < 1e-9
    if "hold" in mode.metrics:
        target, = primitives["targets"]
        assert (target[1], target[0]) == tuple(_sample_parts()[name]["target"])


def _yaw(orientation) -> float:
    """The ENU yaw (from east towards north) of a pose turned about z only."""
    assert abs(orientation.x) < 1e-12 and abs(orientation.y) < 1e-12
    return 2.0 * math.atan2(orientation.z, orientation.w)


def _signed_area(points: np.ndarray, centre) -> float:
    east, north = points[:, 0] - centre[0], points[:, 1] - centre[1]
    return 0.5 * float(np.sum(east[:-1] * north[1:] - east[1:] * north[:-1]))


@pytest.mark.parametrize("path", plan_from_toml.shipped_mission_files(),
                         ids=lambda path: path.relative_to(plan_from_toml.SHIPPED).as_posix())
def test_every_shipped_missions_plan_is_exported_as_its_file_gives_it(path, tmp_path):
    """Each shipped mission, flown (logged at 10 Hz, which changes no leg) and exported: /mission/plan has an
    entity exactly for each leg whose horizontal mode flies a planned path or point, labelled with its index
    and name, with the coordinates of the mission file read here with tomllib ([defaults] merged as
    docs/missions.md says; written in plan_from_toml.py): a line's ends and an arrow along it; a circle's ring
    at its radius about its centre, closed, in its direction (signed area), its centre marked and its arrow
    heading west at its northern point when ccw; a goto target and the ring of its tolerance (2 m by default);
    a waypoints path through its points, each marked; a rows path through each row's ends in the order flown
    with the half circles between, each row's first point labelled "row k"; a depth leg drawn at -depth.
    Planted: the rows legs dropped from the export's plan; the waypoints drawn as (east, north); the circle's
    ring drawn against its direction; the goto's default tolerance taken as 1 m."""
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    data["log"] = {"rate_hz": 10.0}
    result = maresim.fly(maresim.load_mission(data))
    assert result.status == "completed" and len(result.legs) == len(data["legs"])  # every leg flown
    plan = read_mcap(write_mcap(result, tmp_path / "plan.mcap"), topics=["/mission/plan"])  # the one topic looked at
    (log_time, _, update), = plan["messages"]["/mission/plan"]
    assert log_time == 0
    entities = {entity.id: entity for entity in update.entities}
    legs = plan_from_toml.mission_legs(path)
    expected = {index: plan_from_toml.expected_plan(leg.get("horizontal")) for index, leg in enumerate(legs)}
    assert sorted(entities) == sorted(f"leg-{index}" for index, plan in expected.items() if plan is not None)
    for index, plan in expected.items():
        if plan is None:
            continue
        leg, entity = legs[index], entities[f"leg-{index}"]
        lines = [points3(line.points) for line in entity.lines]
        spheres = positions([sphere.pose for sphere in entity.spheres])
        depth = -lines[0][0, 2]
        assert all(np.all(line[:, 2] == -depth) for line in lines) and np.all(spheres[:, 2] == -depth)
        if leg["vertical"]["mode"] == "depth":
            assert depth == leg["vertical"]["depth"]
        texts = [(text.text, (text.pose.position.x, text.pose.position.y)) for text in entity.texts]
        assert texts[0][0] == f"{index}: {leg['name']}"
        def enu(points) -> np.ndarray:
            points = np.asarray(points, float).reshape(-1, 2)
            return ned_to_enu(points[:, 0], points[:, 1], np.full(len(points), depth))
        if plan["rows"] is not None:
            path_ne = lines[0][:, [1, 0]]
            firsts = plan_from_toml.check_rows_path(path_ne, leg["horizontal"])
            assert len(lines) == 1 and np.max(np.abs(spheres - lines[0])) < 1e-9  # every point of the path marked
            assert texts[1:] == [(f"row {k}", (path_ne[i, 1], path_ne[i, 0])) for k, i in enumerate(firsts)]
            continue
        assert len(lines) == len(plan["paths"]) + len(plan["circles"])
        for drawn, points in zip(lines, plan["paths"]):
            assert drawn.shape == (len(points), 3) and np.max(np.abs(drawn - enu(points))) < 1e-9
        for drawn, (centre, radius, direction) in zip(lines[len(plan["paths"]):], plan["circles"]):
            (centre_enu,) = enu(centre)
            assert len(drawn) > 36 and np.allclose(drawn[0], drawn[-1], atol=1e-9)
            assert np.max(np.abs(np.hypot(*(drawn[:, :2] - centre_enu[:2]).T) - radius)) < 1e-9
            if direction is not None:  # a 72-gon holds 0.99873 of the disc
                sign = 1.0 if direction == "ccw" else -1.0
                assert _signed_area(drawn, centre_enu) == pytest.approx(sign * math.pi * radius ** 2, rel=4e-3)
        assert np.max(np.abs(spheres - enu(plan["points"]))) < 1e-9 and len(spheres) == len(plan["points"])
        arrows = [(np.array([a.pose.position.x, a.pose.position.y]), _yaw(a.pose.orientation)) for a in entity.arrows]
        for (start, end) in (points for points in plan["paths"] if len(points) == 2):
            (tail, heading), = arrows
            course = math.atan2(end[0] - start[0], end[1] - start[1])  # ENU yaw of the line
            assert abs(math.remainder(heading - course, 2.0 * math.pi)) < 1e-9
            across = -(tail[0] - start[1]) * math.sin(course) + (tail[1] - start[0]) * math.cos(course)
            assert abs(across) < 1e-9  # on the line
        for centre, radius, direction in (circle for circle in plan["circles"] if circle[2] is not None):
            (tail, heading), = arrows
            assert tail[1] > centre[0] and abs(math.remainder(heading - (math.pi if direction == "ccw" else 0.0),
                                                              2.0 * math.pi)) < 1e-9


def test_the_vehicle_has_a_body_of_its_length_and_diameter(flown_paths):
    """/vehicle/body: one SceneUpdate at the first tick, an entity in base_link that follows it (frame
    locked, no lifetime): an ellipsoid of the vehicle file's length along x (forward) and diameter across,
    centred on the body origin, and an arrow from its bow pointing forward. Planted: the hull along y; the
    arrow at the stern; the entity in world (it would not move with the vehicle)."""
    vehicle = tomllib.loads((ROOT / "src/maresim/model/data/mares.toml").read_text())["vehicle"]
    (log_time, _, update), = flown_paths["read"]["messages"]["/vehicle/body"]
    assert log_time == 0
    entity, = update.entities
    assert entity.frame_id == "base_link" and entity.frame_locked
    assert entity.lifetime.ToNanoseconds() == 0 if hasattr(entity.lifetime, "ToNanoseconds") else True
    hull, = entity.spheres
    assert (hull.size.x, hull.size.y, hull.size.z) == (vehicle["length"], vehicle["diameter"], vehicle["diameter"])
    assert (hull.pose.position.x, hull.pose.position.y, hull.pose.position.z) == (0.0, 0.0, 0.0)
    bow, = entity.arrows
    assert bow.pose.position.x == pytest.approx(vehicle["length"] / 2) and bow.pose.orientation.w == 1.0


@pytest.mark.parametrize(("latitude", "metres_per_degree"), [(0.0, (110_574.0, 111_320.0)),
                                                             (45.0, (111_132.0, 78_847.0)),
                                                             (60.0, (111_412.0, 55_800.0))])
def test_geodetic_positions_take_the_lengths_of_a_degree_on_wgs84(latitude, metres_per_degree):
    """100 m north and 100 m east of an origin move the latitude and longitude by 100 m over the length
    of a degree of latitude and of longitude on WGS 84 at that latitude (the published table: 110.574 km
    and 111.320 km at the equator, 111.132 and 78.847 km at 45 deg, 111.412 and 55.800 km at 60 deg).
    Longitudes wrap at 180 deg. Planted: the latitude from a sphere of 6,371 km (111.195 km a degree)."""
    origin = {"latitude": latitude, "longitude": 179.9995}
    lat, lon = mcap_export.geodetic(origin, np.array([100.0, 0.0]), np.array([0.0, 100.0]))
    assert (lat[0] - latitude) * metres_per_degree[0] == pytest.approx(100.0, rel=2e-4)
    assert lat[1] == latitude
    east = (lon[1] - 179.9995 + 180.0) % 360.0 - 180.0
    assert east * metres_per_degree[1] == pytest.approx(100.0, rel=2e-3)
    assert lon[0] == 179.9995 and -180.0 <= lon[1] < -179.99  # 100 m east of 179.9995 is past the antimeridian


def test_a_mission_with_an_origin_has_the_vehicles_place_on_the_map(flown_paths):
    """With [origin], /vehicle/location holds one foxglove.LocationFix per tick at its mission time: the
    true position of log.parquet as latitude and longitude (geodetic of the mission's origin) and the
    altitude -z. Planted: the estimate's position; x and y swapped; the altitude +z."""
    read, log, mission = flown_paths["read"], flown_paths["log"], flown_paths["mission"]
    assert read["counts"]["/vehicle/location"] == len(log)
    assert read["channels"]["/vehicle/location"][1].name == "foxglove.LocationFix"
    fixes = read["messages"]["/vehicle/location"]
    times = np.array([log_time for log_time, _, _ in fixes])
    assert np.array_equal(times, np.rint(log.t.to_numpy() * 1e9).astype(np.int64))
    lat, lon = mcap_export.geodetic(mission["origin"], log.x.to_numpy(), log.y.to_numpy())
    got = np.array([[fix.latitude, fix.longitude, fix.altitude] for _, _, fix in fixes])
    assert np.max(np.abs(got[:, 0] - lat)) < 1e-12 and np.max(np.abs(got[:, 1] - lon)) < 1e-12
    assert np.array_equal(got[:, 2], -log.z.to_numpy())
    # the track spans 30 m north: about 30 / 111,000 deg of latitude (the mission is at 41 deg N)
    assert (got[:, 0].max() - got[:, 0].min()) * 111_050.0 == pytest.approx(log.x.max() - log.x.min(), rel=1e-2)
    summary = json.loads((flown_paths["folder"] / "summary.json").read_text())
    assert summary["origin"] == mission["origin"]


def test_an_origin_outside_the_earth_is_refused_naming_the_key_and_value():
    """[origin] latitude in [-90, 90] and longitude in [-180, 180] deg; a value outside is refused with
    the key, the value and the range. Planted: the latitude checked against the longitude's range."""
    for key, value, allowed in (("latitude", 91.5, "[-90, 90] deg"), ("longitude", -180.5, "[-180, 180] deg"),
                                ("latitude", -90.01, "[-90, 90] deg")):
        data = tomllib.loads(PATHS_MISSION)
        data["origin"][key] = value
        with pytest.raises(InputError) as error:
            maresim.load_mission(data)
        assert f"origin.{key} = {value!r}: must be in {allowed}" in str(error.value)
    data = tomllib.loads(PATHS_MISSION)
    data["origin"] = {"latitude": 90.0, "longitude": 180.0}  # the bounds themselves are places
    assert maresim.load_mission(data).mission.origin.latitude == 90.0
    data["origin"] = {"latitude": 10.0}
    with pytest.raises(InputError, match="origin.longitude"):
        maresim.load_mission(data)


# --- refusals and atomic writes --------------------------------------------------------------------

def _copy_run(flown, folder: Path) -> Path:
    folder.mkdir()
    shutil.copytree(flown["folder"] / "log.parquet", folder / "log.parquet")  # a folder of parts
    (folder / "summary.json").write_bytes((flown["folder"] / "summary.json").read_bytes())
    return folder


@pytest.mark.parametrize("case", ["missing", "no summary", "not json", "not complete", "no geometry", "no log"])
def test_an_incomplete_run_folder_is_refused_naming_it_and_nothing_is_written(flown, tmp_path, case):
    """Each way a folder is not a whole run gives exit 2 and one message naming the folder and what is
    missing; no log.mcap and no temporary file is left. Planted: a folder without summary.json exported
    from its log alone."""
    folder = tmp_path / "run"
    if case != "missing":
        _copy_run(flown, folder)
    summary = json.loads((flown["folder"] / "summary.json").read_text())
    if case == "no summary":
        (folder / "summary.json").unlink()
    elif case == "not json":
        (folder / "summary.json").write_text('{"legs": [')
    elif case == "not complete":
        (folder / "summary.json").write_text(json.dumps({"legs": summary["legs"]}))
    elif case == "no geometry":
        del summary["geometry"]
        (folder / "summary.json").write_text(json.dumps(summary))
    elif case == "no log":
        shutil.rmtree(folder / "log.parquet")
    expected = {"missing": "does not exist or is not a folder", "no summary": "has no summary.json",
                "not json": "summary.json cannot be read as JSON", "not complete": "summary.json is not a complete run summary: it has no complete, files",
                "no geometry": 'summary.json has no "geometry" list', "no log": "has no log.parquet"}[case]
    result = runner.invoke(app, ["export", str(folder), "--format", "mcap"])
    assert result.exit_code == 2, result.output
    assert result.output.startswith(f"maresim: run folder {folder}: {expected}"), result.output
    assert len(result.output.strip().splitlines()) == 1
    if folder.exists():
        assert sorted(p.name for p in folder.iterdir() if p.name != ".maresim.lock") == sorted(
            name for name in ("log.parquet", "summary.json") if (folder / name).exists())


def test_an_unknown_format_is_refused_with_the_allowed_ones(flown, tmp_path):
    """--format csv: exit 2, naming the format and the formats allowed; nothing written. Planted: an
    unknown format falling through to MCAP."""
    folder = _copy_run(flown, tmp_path / "run")
    result = runner.invoke(app, ["export", str(folder), "--format", "csv"])
    assert result.exit_code == 2
    assert result.output.strip() == "maresim: --format 'csv': unknown format; allowed: mcap"
    assert not (folder / MCAP_NAME).exists()


def test_a_failed_export_keeps_the_previous_file_and_leaves_no_half_file(flown, tmp_path, monkeypatch):
    """An export that fails half-way (here: after the plan and a third of the ticks) leaves the previous
    log.mcap as it was and no temporary file. Planted: writing straight onto log.mcap (the half file
    stays under the name)."""
    folder = _copy_run(flown, tmp_path / "run")
    write_mcap(folder)
    before = (folder / MCAP_NAME).read_bytes()
    original = mcap_export.McapWriter.write_plan

    def broken(self):
        original(self)
        for k in range(len(self.run) // 3):
            self.pose.log(self.m.PoseInFrame(frame_id="world"), log_time=int(self.times[k]))
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(mcap_export.McapWriter, "write_plan", broken)
    result = runner.invoke(app, ["export", str(folder)])
    assert result.exit_code == 1
    assert result.output.strip() == f"maresim: could not write {folder / MCAP_NAME}: No space left on device"
    assert (folder / MCAP_NAME).read_bytes() == before
    assert sorted(p.name for p in folder.iterdir()) == [".maresim.lock", MCAP_NAME, "log.parquet", "summary.json"]


# --- the command line -------------------------------------------------------------------------------

def test_export_writes_log_mcap_into_the_run_folder(flown, tmp_path):
    """maresim export RUN_DIR --format mcap writes RUN_DIR/log.mcap with a pose per row of the log.
    Planted: the command writing into the working directory."""
    folder = _copy_run(flown, tmp_path / "run")
    result = runner.invoke(app, ["export", str(folder), "--format", "mcap"])
    assert result.exit_code == 0, result.output
    assert result.output.startswith(f"wrote {folder / MCAP_NAME} (")
    assert (folder / MCAP_NAME).read_bytes() == flown["path"].read_bytes()


def test_run_with_mcap_writes_it_beside_the_log_and_a_run_without_removes_a_stale_one(tmp_path):
    """maresim run --mcap writes log.mcap beside log.parquet (a pose per row); a later run into the
    folder without --mcap removes it, so a log.mcap never describes another run. Planted: --mcap
    ignored; the stale file kept."""
    mission = tmp_path / "m.toml"
    data = MISSION.replace("max_time = 260.0", "max_time = 20.0")
    mission.write_text(data)
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", str(mission), "--out", str(out), "--mcap"])
    assert result.exit_code == 0, result.output
    rows = len(pd.read_parquet(out / "log.parquet"))
    assert rows == 2001 and read_mcap(out / MCAP_NAME)["counts"]["/vehicle/pose"] == rows
    assert "wrote 13 files" in result.output  # the 3 of the mission as flown, the log, 7 figures, the summary, log.mcap
    result = runner.invoke(app, ["run", str(mission), "--out", str(out), "--no-plots"])
    assert result.exit_code == 0, result.output
    assert not (out / MCAP_NAME).exists()


# --- the layout -------------------------------------------------------------------------------------

def test_the_layout_ships_in_the_package():
    """docs/foxglove_layout.json is the layout file of the package (what an installed maresim has:
    shipped_layout()), and pyproject.toml's package data takes it into the wheel. Planted: the package
    data without it; docs/ holding a copy of an older layout."""
    import fnmatch

    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    patterns = pyproject["tool"]["setuptools"]["package-data"]["maresim"]
    shipped = mcap_export.shipped_layout()
    inside = shipped.resolve().relative_to((ROOT / "src" / "maresim").resolve()).as_posix()
    assert any(fnmatch.fnmatch(inside, pattern) for pattern in patterns), (inside, patterns)
    assert (ROOT / "docs" / "foxglove_layout.json").resolve() == shipped.resolve()
    assert shipped.read_text() == foxglove_layout()


#: The topics of a run on LBL only (tests/test_mcap_navigation.py checks the layout's against an LBL run's export).
LBL_TOPICS = {"/navigation/beacons", "/navigation/ranges", "/navigation/range_lines"}
USBL_TOPICS = {"/navigation/usbl", "/navigation/usbl_scene"}


def layout_panels() -> list[dict]:
    """The panels of docs/foxglove_layout.json, which must be foxglove_layout()."""
    text = (ROOT / "docs" / "foxglove_layout.json").read_text()
    assert text == foxglove_layout()
    panels, stack = [], [json.loads(text)["content"]]
    while stack:
        node = stack.pop()
        if node.get("type") == "panel":
            panels.append(node)
        stack.extend(item["content"] for item in node.get("items", []))
    return panels


def check_layout_channels(channels: dict, skipped: set[str] = frozenset()) -> tuple[set[str], list[str]]:
    """Every topic of the layout's 3D panel and every plotted field is a channel (and a field of its JSON
    schema) of an exported file with ``channels``, but those of ``skipped``; returns (3D topics, plotted paths)."""
    panels = layout_panels()
    three_d = [p for p in panels if p["panelType"] == "ThreeDee"]
    assert len(three_d) == 1 and three_d[0]["config"]["fixedFrame"] == "world"
    topics = set(three_d[0]["config"]["topics"])
    assert topics - skipped <= set(channels)
    plotted = [series["value"] for p in panels if p["panelType"] == "Plot" for series in p["config"]["paths"]]
    for path in plotted:
        topic, field = path.split(".", 1)
        if topic in skipped:
            continue
        encoding, schema = channels[topic]
        assert encoding == "json" and field in json.loads(schema.data)["properties"], path
    return topics, plotted


def test_the_shipped_layout_shows_channels_the_export_writes(flown):
    """docs/foxglove_layout.json is foxglove_layout(); its 3D panel is on the world frame and every topic
    and plotted field it names is a channel (and a field of its JSON schema) of an exported file (the LBL
    ones: tests/test_mcap_navigation.py). Planted: a plot of /control/thrust.f_port (misspelt topic), the 3D
    panel on base_link."""
    _, plotted = check_layout_channels(flown["read"]["channels"], skipped=LBL_TOPICS | USBL_TOPICS)
    assert len(plotted) >= 10 and any(".z_ref" in path for path in plotted) and any("f_port" in path for path in plotted)
