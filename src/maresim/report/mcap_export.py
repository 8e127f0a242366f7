"""A run's log as an MCAP file for Foxglove: the vehicle in 3D, the planned legs, the estimate, the fixes
and the LBL beacons and ranges, and the references, thrusts and modes as plottable channels.

``write_mcap(run, path)`` reads a run (a run folder holding ``log.parquet`` and ``summary.json``, or the
result of a flight: an object with ``log`` and ``legs``) and writes ``log.mcap`` with foxglove-sdk's
MCAP writer (``pip install "maresim[mcap]"``). The report knows no physics: this module converts
frames and copies the log, nothing else. docs/foxglove.md lists the channels.

Frames
    maresim's earth frame is NED (x north, y east, z down) and its body frame FRD (x forward, y to
    starboard, z down); Foxglove's 3D panel, like ROS (REP 103), expects ENU and FLU. The file's
    ``world`` frame is ENU with the same origin as the mission's NED frame, ``base_link`` is the body
    frame FLU at the body origin (the centre of buoyancy)::

        ENU x = NED y (east),  ENU y = NED x (north),  ENU z = -NED z (up: -depth)
        FLU x = FRD x,         FLU y = -FRD y (left),  FLU z = -FRD z (up)

    Both are rotations by pi: NED -> ENU about the axis (1, 1, 0)/sqrt(2) (quaternion q_EN = (w, x, y,
    z) = (0, 1/sqrt 2, 1/sqrt 2, 0)), FLU -> FRD about x (q_DL = (0, 1, 0, 0)). With q_NB the attitude
    of the log, zyx Euler ``R = Rz(psi) Ry(theta) Rx(phi)`` (FRD to NED, docs/conventions.md), the
    orientation of ``base_link`` in ``world`` is the composition (Hamilton products, right to left: FLU
    to FRD, FRD to NED, NED to ENU)::

        q_world_base_link = q_EN * q_NB * q_DL

    which is the ENU/FLU attitude with roll = phi, pitch = -theta, yaw = pi/2 - psi (heading north,
    psi = 0, is ENU yaw pi/2). Planned geometry, estimate and fixes take the same position map.

Time
    Every message is stamped with mission time: log time (and publish time, and the ``timestamp`` of a
    stamped message) = round(t * 1e9) ns from an epoch of 0, so Foxglove shows the run as starting at
    1970-01-01 00:00:00 UTC and its elapsed time is mission time.

Places
    With the mission's ``[origin]`` (the latitude and longitude of the NED origin), every true position
    is also given as latitude and longitude on the WGS 84 ellipsoid (``geodetic``), for a map:
    latitude = lat0 + north / M(lat0), longitude = lon0 + east / (N(lat) cos lat), with M and N the
    meridian and prime-vertical radii of curvature, the latter at the point's own latitude, so that
    a metre north or east of the log is a metre on the map wherever the vehicle is.

Channels (docs/foxglove.md): per tick ``/tf`` (FrameTransforms, world -> base_link), ``/vehicle/pose``
(PoseInFrame), ``/vehicle/location`` (LocationFix, with an ``[origin]``) and JSON channels of log columns;
per fix ``/navigation/fix`` and ``/navigation/fix_markers``; once, at the first tick, ``/mission/plan``
(SceneUpdate: each leg's plan geometry, as its mode declares it) and ``/vehicle/body`` (SceneUpdate: the hull).
A run on LBL (``[positioning] kind = "lbl"``) adds, once, ``/navigation/beacons`` (SceneUpdate: the beacons and
their names), and per range received (a row of its ranges table whose reply reached the vehicle), at its reception
time, ``/navigation/ranges`` (JSON) and ``/navigation/range_lines`` (SceneUpdate: the vehicle to the beacon).
A run on USBL (``kind = "usbl"``) adds, per fix the transceiver solved, at its computation, ``/navigation/usbl``
(JSON) and ``/navigation/usbl_scene`` (SceneUpdate: the transceiver, the fix's ellipse, the line from the head to
the fix; maresim.report.mcap_usbl).
"""

from __future__ import annotations

import contextlib
import errno
import json
import logging
import math
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..guidance.registry import leg_plan
from ..output_folder import OutputFolder, check_recorded, using, write_atomic
from .mcap_usbl import (
    ELLIPSE_POINTS, TRANSCEIVER_COLOR, TRANSCEIVER_SIZE, USBL_BOOLEAN_COLUMNS, USBL_CHANNEL, USBL_FIXES_FILE, USBL_LINE_THICKNESS,
    USBL_RECEPTION, USBL_SCENE_TOPIC, USBL_UNITS, ellipse_outline, ellipse_scale, solved_fixes,
)

#: The file an export writes into a run folder.
MCAP_NAME = "log.mcap"
#: The files of a run folder an export reads, summary.json's record of the log and the status of a run still
#: flying (the names of maresim.flight.mission_run and log_parts).
LOG_FILE, SUMMARY_FILE, LOG_RECORD, RUNNING_STATUS = "log.parquet", "summary.json", "log", "running"
#: Those it reads for a run on LBL: its ranges table and the mission as flown, which places the beacons (the names
#: of maresim.flight.run_folder and provenance).
RANGES_FILE, MISSION_FILE = "ranges.csv", "mission.toml"
#: Foxglove frame ids.
WORLD_FRAME, BODY_FRAME = "world", "base_link"
#: The formats of ``maresim export --format``.
FORMATS = ("mcap",)
#: Rows of the log converted and written at a time (a run folder's log is read part by part, a flight's
#: result sliced): the export's memory does not grow with the mission (30,000 rows: a part of a run folder,
#: five minutes at 100 Hz).
EXPORT_ROWS = 30_000

#: JSON channels written every tick: topic -> log columns (values as logged: NED, FRD, SI, radians).
TICK_CHANNELS: dict[str, tuple[str, ...]] = {
    "/vehicle/state": ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r",
                       "current_x", "current_y"),
    "/control/references": ("u_ref", "w_ref", "q_ref", "r_ref", "psi_ref", "z_ref", "theta_ref",
                            "cross_track", "V_vertical", "V_horizontal"),
    "/control/thrusts": ("f_port", "f_starboard", "f_fore", "f_aft",
                         "f_port_cmd", "f_starboard_cmd", "f_fore_cmd", "f_aft_cmd"),
    "/control/modes": ("leg", "horizontal_mode", "vertical_mode", "guidance_phase", "supervisor"),
}
#: Written every tick when the run flew on acoustic fixes (its x_est is not all NaN).
ESTIMATE_CHANNEL = ("/navigation/estimate",
                    ("x_est", "y_est", "vx_est", "vy_est", "current_x_est", "current_y_est", "sigma_x", "sigma_y"))
#: Written at each tick a fix arrived or was lost (fix_status not "none").
FIX_CHANNEL = ("/navigation/fix", ("fix_x", "fix_y", "fix_status", "fix_innovation", "fix_outlier"))
#: Written at each reception of an LBL range, in the order of reception: columns of the run's ranges table
#: (maresim.flight.ranges.RANGE_COLUMNS; docs/missions.md, "The ranges"), ``t`` its reception time.
RANGE_CHANNEL = ("/navigation/ranges", ("beacon", "t_emit", "range", "true_range", "predicted", "innovation", "status"))
#: The columns of the ranges table a range is placed by: its reception's time and the vehicle's true position then.
RANGE_RECEPTION = ("t_receive", "x_receive", "y_receive", "z_receive")
#: The units of the numbers of RANGE_CHANNEL (the innovation, normalised, has none).
RANGE_UNITS = {"t_emit": "s", "range": "m", "true_range": "m", "predicted": "m"}
POSE_TOPIC, TF_TOPIC, ESTIMATE_POSE_TOPIC = "/vehicle/pose", "/tf", "/navigation/estimate_pose"
PLAN_TOPIC, FIX_MARKERS_TOPIC = "/mission/plan", "/navigation/fix_markers"
BODY_TOPIC, LOCATION_TOPIC = "/vehicle/body", "/vehicle/location"
BEACONS_TOPIC, RANGE_LINES_TOPIC = "/navigation/beacons", "/navigation/range_lines"
#: The Foxglove layout shipped in the package (docs/foxglove_layout.json is this file).
LAYOUT_FILE = "foxglove_layout.json"
#: WGS 84: the semi-major axis (m) and the first eccentricity squared.
WGS84_A, WGS84_E2 = 6_378_137.0, 6.694379990141e-3
#: The columns a run folder's log is read whole for, before the parts: the run's time span, whether it flew on
#: fixes, and the depth each leg's geometry is drawn at (McapWriter.leg_depth).
PLAN_COLUMNS = ("t", "leg", "z_ref", "z", "x_est")
#: Columns written as their labels (strings), and those written as integers or booleans.
LABEL_COLUMNS = ("horizontal_mode", "vertical_mode", "guidance_phase", "fix_status", "supervisor")
#: The ranges table's columns of labels (a beacon's name, a range's status).
RANGE_LABEL_COLUMNS = ("beacon", "status")
INTEGER_COLUMNS, BOOLEAN_COLUMNS = ("leg",), ("fix_outlier", *USBL_BOOLEAN_COLUMNS)
#: Colours (r, g, b, a) of the plan, of the hull, of the beacons and of the fixes and ranges by status.
PLAN_COLOR, BEACON_COLOR = (0.2, 0.5, 1.0, 1.0), (0.9, 0.3, 0.9, 1.0)
HULL_COLOR, BOW_COLOR = (1.0, 0.85, 0.1, 1.0), (1.0, 0.3, 0.1, 1.0)
FIX_COLORS = {"accepted": (0.1, 0.8, 0.2, 0.9), "rejected": (0.9, 0.1, 0.1, 0.9), "reset": (1.0, 0.6, 0.0, 0.9),
              "unused": (0.6, 0.6, 0.6, 0.9)}
#: Diameter of a fix marker, of a plan's marked point (a goto target, a circle's centre, a waypoint) and of a
#: beacon (m); a range line's thickness (m).
FIX_MARKER_SIZE, TARGET_SIZE, BEACON_SIZE, RANGE_LINE_THICKNESS = 0.6, 1.0, 1.5, 0.1
#: How long a range's line stays drawn after its reception (s), unless the next range to its beacon replaces it.
RANGE_LINE_LIFETIME = 2.0
#: A plan's direction arrow: the shaft's diameter (m; the head 2.5 times it) and the head's share of its length.
ARROW_DIAMETER, ARROW_HEAD = 0.3, 0.3
#: Font sizes (pixels) of a leg's name and of its plan's own labels (a row's number).
LEG_LABEL_SIZE, NOTE_LABEL_SIZE = 14.0, 11.0

_SQRT_HALF = math.sqrt(0.5)
#: NED -> ENU (rotation by pi about (1, 1, 0)/sqrt 2) and FLU -> FRD (by pi about x), as (w, x, y, z).
Q_ENU_FROM_NED = np.array([0.0, _SQRT_HALF, _SQRT_HALF, 0.0])
Q_FRD_FROM_FLU = np.array([0.0, 1.0, 0.0, 0.0])


# --- frames ---------------------------------------------------------------------------------------

def enu_position(x, y, z) -> np.ndarray:
    """NED positions (north, east, down) as ENU (east, north, up): columns of an (n, 3) array."""
    return np.column_stack([np.asarray(y, float), np.asarray(x, float), -np.asarray(z, float)])


def quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The Hamilton product a * b of quaternions (w, x, y, z), row by row (either may be one quaternion)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, float), -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def ned_attitude_quaternion(phi, theta, psi) -> np.ndarray:
    """q_NB (w, x, y, z) of the zyx Euler rotation Rz(psi) Ry(theta) Rx(phi): FRD body to NED."""
    h = 0.5
    cr, sr = np.cos(h * np.asarray(phi, float)), np.sin(h * np.asarray(phi, float))
    cp, sp = np.cos(h * np.asarray(theta, float)), np.sin(h * np.asarray(theta, float))
    cy, sy = np.cos(h * np.asarray(psi, float)), np.sin(h * np.asarray(psi, float))
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], axis=-1)


def enu_orientation(phi, theta, psi) -> np.ndarray:
    """The orientation of base_link (FLU) in world (ENU): q_EN * q_NB * q_DL, (n, 4) as (w, x, y, z)."""
    return quaternion_product(quaternion_product(Q_ENU_FROM_NED, ned_attitude_quaternion(phi, theta, psi)),
                              Q_FRD_FROM_FLU)


# --- reading a run --------------------------------------------------------------------------------

class ExportedRun:
    """What an export reads: the log's columns (labels for categorical ones) and the legs' geometry.

    ``columns`` are the whole run's: every column (a flight's result in memory), or those of PLAN_COLUMNS (a run
    folder, or a result streamed to one, whose ``batches`` reads every column part by part); :meth:`parts` gives every column EXPORT_ROWS rows at a time.
    A run on LBL has its ``beacons`` and its ``ranges`` received (:func:`_received_ranges`), a run on USBL its
    ``usbl_fixes`` solved (:func:`maresim.report.mcap_usbl.solved_fixes`); the parts have none."""

    def __init__(self, columns: Mapping[str, np.ndarray], legs: Sequence[Mapping[str, Any]],
                 metadata: Mapping[str, str], hull: Mapping[str, float],
                 origin: Mapping[str, float] | None = None,
                 batches: Callable[[], Iterator[dict]] | None = None,
                 beacons: Sequence[tuple[str, tuple[float, float, float]]] | None = None,
                 ranges: Mapping[str, np.ndarray] | None = None,
                 usbl_fixes: Mapping[str, np.ndarray] | None = None) -> None:
        self.columns = columns
        self.legs = legs  # each: index, name, horizontal_mode, geometry
        self.metadata = metadata
        self.hull = hull  # the vehicle's length and diameter (m)
        self.origin = origin  # the mission's [origin] (latitude, longitude; deg), or None
        self.batches = batches  # a run folder's: the log's columns part by part, in time order
        self.beacons = beacons  # LBL: each beacon's name and position (NED, m), in [positioning] beacons' order
        self.ranges = ranges  # LBL: the ranges received, in the order of their reception
        self.usbl_fixes = usbl_fixes  # USBL: the fixes solved (mcap_usbl.solved_fixes), in the order of computation

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.columns["t"])

    def parts(self) -> Iterator[tuple[int, ExportedRun]]:
        """(first row, the rows from there as a ExportedRun of every column): EXPORT_ROWS rows at most a part (a run
        streamed to its folder and exported as a result, ``maresim run --mcap``: a part of its log.parquet)."""
        first = 0
        if self.batches is None:  # the whole log is in memory: slices of it
            for first in range(0, len(self), EXPORT_ROWS):
                yield first, ExportedRun({name: values[first:first + EXPORT_ROWS] for name, values in self.columns.items()},
                                  self.legs, self.metadata, self.hull, self.origin)
            return
        for columns in self.batches():
            part = ExportedRun(columns, self.legs, self.metadata, self.hull, self.origin)
            yield first, part
            first += len(part)


def _refuse(source: Path, problem: str) -> InputError:
    return InputError([problem], source=f"run folder {os.fspath(source)}")


def read_run(folder: str | os.PathLike) -> ExportedRun:
    """A run folder's log and legs; InputError naming the folder and what is missing or incomplete."""
    folder = Path(folder)
    if not folder.is_dir():
        raise _refuse(folder, "does not exist or is not a folder: give the folder `maresim run --out` wrote")
    summary_path, log_path = folder / SUMMARY_FILE, folder / LOG_FILE
    if not summary_path.is_file():
        raise _refuse(folder, f"has no {SUMMARY_FILE}: the run was killed or failed while writing, "
                              "or this is not a run folder")
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise _refuse(folder, f"{SUMMARY_FILE} cannot be read as JSON: {exc}") from None
    missing = [key for key in ("legs", "complete", "files") if not isinstance(summary, dict) or key not in summary]
    if missing:
        raise _refuse(folder, f"{SUMMARY_FILE} is not a complete run summary: it has no {', '.join(missing)}")
    if LOG_FILE not in summary["files"] or not (log_path.is_file() or log_path.is_dir()):  # a folder of parts
        raise _refuse(folder, f"has no {LOG_FILE} listed in {SUMMARY_FILE} and present beside it")
    legs, geometry = summary["legs"], summary.get("geometry")
    if not isinstance(legs, list) or not all(isinstance(leg, dict) and {"index", "name", "horizontal_mode"} <= set(leg)
                                             for leg in legs):
        raise _refuse(folder, f"{SUMMARY_FILE} is not a complete run summary: its legs lack index, name or "
                              "horizontal_mode")
    if (not isinstance(geometry, list) or len(geometry) != len(legs)
            or not all(isinstance(shape, dict) for shape in geometry)):
        raise _refuse(folder, f"{SUMMARY_FILE} has no \"geometry\" list (one entry per leg): it was written "
                              "by an older maresim; fly the run again")
    if summary.get("status") == RUNNING_STATUS:
        raise _refuse(folder, f"{SUMMARY_FILE} is of a run still flying (status {RUNNING_STATUS!r}: a Simulation's "
                              "result saved mid-run); export the run once it has ended")
    record = summary.get(LOG_RECORD)
    if not (isinstance(record, dict) and isinstance(record.get("parts"), list) and isinstance(record.get("rows"), int)):
        raise _refuse(folder, f"{SUMMARY_FILE} has no record of the log's parts ({LOG_RECORD!r}): it was written "
                              "by an older maresim, or damaged; fly the run again")
    if log_path.is_dir():
        damaged = check_recorded(log_path, record["parts"], hashes=True)
        if damaged:
            raise _refuse(folder, f"{LOG_FILE} differs from the record in {SUMMARY_FILE}: " + "; ".join(damaged))
    hull, origin = summary.get("hull"), summary.get("origin")
    if not (isinstance(hull, dict) and all(isinstance(hull.get(key), (int, float)) and hull[key] > 0
                                           for key in ("length", "diameter"))):
        raise _refuse(folder, f"{SUMMARY_FILE} has no \"hull\" (the vehicle's length and diameter): it was "
                              "written by an older maresim; fly the run again")
    if origin is not None and not (isinstance(origin, dict) and all(
            isinstance(origin.get(key), (int, float)) for key in ("latitude", "longitude"))):
        raise _refuse(folder, f"{SUMMARY_FILE}: \"origin\" = {origin!r} is not a latitude and a longitude")
    import pyarrow.parquet as pq

    files = sorted(log_path.glob("*.parquet")) if log_path.is_dir() else [log_path]  # the parts' names sort in order
    if not files:
        raise _refuse(folder, f"{LOG_FILE} is a folder with no part (no .parquet file): the run was killed before "
                              "its first part was written; fly it again")
    try:
        names = pq.read_schema(files[0]).names
        missing = [name for name in _needed_columns() if name not in names]
        if missing:
            raise _refuse(folder, f"{LOG_FILE} has no column {', '.join(missing)}: not the log of a maresim run")
        table = pq.read_table(log_path, columns=[name for name in PLAN_COLUMNS if name in names])
    except InputError:
        raise
    except Exception as exc:  # pyarrow raises its own errors for a damaged file
        raise _refuse(folder, f"{LOG_FILE} cannot be read: {exc}") from None
    if not table.num_rows:
        raise _refuse(folder, f"{LOG_FILE} holds no rows: the run was killed before its first part was written")
    if table.num_rows != record["rows"]:
        raise _refuse(folder, f"{LOG_FILE} holds {table.num_rows} rows, recorded as {record['rows']} in {SUMMARY_FILE}")

    def batches() -> Iterator[dict]:
        for path in files:
            try:
                yield from map(_arrow_columns, pq.ParquetFile(path).iter_batches(batch_size=EXPORT_ROWS))
            except OSError as exc:  # pyarrow's errors of a damaged or vanished part are OSErrors too
                raise _refuse(folder, f"{LOG_FILE} cannot be read: {exc}") from None

    legs = [{"index": leg["index"], "name": leg["name"], "horizontal_mode": leg["horizontal_mode"],
             "geometry": shape} for leg, shape in zip(legs, geometry)]
    beacons = ranges = usbl = None
    if RANGES_FILE in summary["files"]:  # a run on LBL
        beacons, ranges = _folder_ranges(folder)
    if USBL_FIXES_FILE in summary["files"]:  # a run on USBL
        usbl = _folder_usbl_fixes(folder)
    return ExportedRun(_arrow_columns(table), legs,
                _metadata(summary.get("mission"), summary.get("status"), summary.get("complete")),
                hull=hull, origin=origin, batches=batches, beacons=beacons, ranges=ranges, usbl_fixes=usbl)


def _folder_usbl_fixes(folder: Path) -> dict[str, np.ndarray]:
    """The fixes solved of a run folder on USBL (its usbl_fixes.csv); InputError naming the folder and the file."""
    import pandas as pd

    try:
        table = pd.read_csv(folder / USBL_FIXES_FILE, dtype={"status": str}, keep_default_na=False, na_values=[""])
    except (OSError, UnicodeDecodeError, ValueError) as exc:  # pandas' parser errors are ValueErrors
        raise _refuse(folder, f"{USBL_FIXES_FILE} cannot be read: {exc}") from None
    return solved_fixes(table, f"run folder {os.fspath(folder)}", USBL_FIXES_FILE)


def _folder_ranges(folder: Path) -> tuple[list[tuple[str, tuple[float, float, float]]], dict[str, np.ndarray]]:
    """The beacons (from the folder's mission as flown) and the ranges received (its ranges.csv) of a run folder
    on LBL; InputError naming the folder and the file missing or at fault."""
    from ..mission.loading import load_mission

    if not (folder / MISSION_FILE).is_file():
        raise _refuse(folder, f"has no {MISSION_FILE}, the mission as flown, which places the beacons of its "
                              f"{RANGES_FILE}")
    try:
        positioning = load_mission(folder / MISSION_FILE).mission.positioning
    except InputError as exc:
        raise _refuse(folder, f"{MISSION_FILE} (the mission as flown, which places the beacons of its {RANGES_FILE}) "
                              f"is not a valid mission: {exc}") from None
    if not getattr(positioning, "beacons", None):
        raise _refuse(folder, f"has a {RANGES_FILE} but its {MISSION_FILE} has no beacons ([positioning] kind = "
                              f"\"lbl\")")
    import pandas as pd

    try:  # labels as written (a beacon named "7" or "NA" stays a name); an empty field is NaN
        table = pd.read_csv(folder / RANGES_FILE, dtype={name: str for name in RANGE_LABEL_COLUMNS},
                            keep_default_na=False, na_values=[""])
    except (OSError, UnicodeDecodeError, ValueError) as exc:  # pandas' parser errors are ValueErrors
        raise _refuse(folder, f"{RANGES_FILE} cannot be read: {exc}") from None
    beacons = _beacons(positioning)
    return beacons, _received_ranges(table, [name for name, _ in beacons], f"run folder {os.fspath(folder)}",
                                    RANGES_FILE)


def _beacons(positioning) -> list[tuple[str, tuple[float, float, float]]]:
    """The beacons of an LBL ``[positioning]`` (maresim.sensing.lbl.LblPositioning): (name, NED position)."""
    return [(str(beacon.name), tuple(float(v) for v in beacon.position)) for beacon in positioning.beacons]


def _received_ranges(table, beacon_names: Sequence[str], source: str, name: str) -> dict[str, np.ndarray]:
    """The ranges of a run's ranges ``table`` (maresim.flight.ranges: one row per interrogation; a DataFrame, or
    ranges.csv read back) whose reply reached the vehicle (status one of RANGES_RECEIVED), in the order of their
    reception: the columns of RANGE_CHANNEL and RANGE_RECEPTION as numpy arrays (labels as objects), and ``t``
    the reception time. InputError (``source``, the table's ``name``) for a table without those columns, a status
    not of RANGE_STATUSES, a beacon not of ``beacon_names``, or a range received without its time or place."""
    from ..sim.tables import RANGE_STATUSES, RANGES_RECEIVED

    def refuse(problem: str) -> InputError:
        return InputError([f"{name} {problem}"], source=source)

    wanted = (*RANGE_CHANNEL[1], *RANGE_RECEPTION)
    missing = [column for column in wanted if column not in table.columns]
    if missing:
        raise refuse(f"has no column {', '.join(missing)}: not the ranges table of a maresim run")
    labels = {column: table[column].astype(str).to_numpy(dtype=object) for column in RANGE_LABEL_COLUMNS}
    for column, allowed in (("status", RANGE_STATUSES), ("beacon", beacon_names)):
        unknown = np.flatnonzero(~np.isin(labels[column], np.asarray(allowed, dtype=object)))
        if unknown.size:
            raise refuse(f"row {int(unknown[0]) + 1}: {column} {labels[column][unknown[0]]!r} is not one of "
                         f"{', '.join(map(str, allowed))}")
    received = np.flatnonzero(np.isin(labels["status"], RANGES_RECEIVED))
    columns = {column: (labels[column] if column in labels else table[column].to_numpy(dtype=float))[received]
               for column in wanted}
    unplaced = received[~np.all([np.isfinite(columns[column]) for column in RANGE_RECEPTION], axis=0)]
    if unplaced.size:
        raise refuse(f"row {int(unplaced[0]) + 1}: a range received ({labels['status'][unplaced[0]]}) without its "
                     f"reception's time and position ({', '.join(RANGE_RECEPTION)})")
    order = np.argsort(columns["t_receive"], kind="stable")
    return {"t": columns["t_receive"][order], **{column: values[order] for column, values in columns.items()}}


def _needed_columns() -> tuple[str, ...]:
    """The log columns every export reads: time, pose, leg, and those of the per-tick JSON channels."""
    return tuple(dict.fromkeys(("t", "leg", "x", "y", "z", "phi", "theta", "psi",
                                *(name for columns in TICK_CHANNELS.values() for name in columns))))


def _arrow_columns(table) -> dict[str, np.ndarray]:
    """An Arrow table's (or record batch's) columns as numpy: labels (objects) for LABEL_COLUMNS, else floats."""
    columns = {}
    for name in table.column_names:
        column = table.column(name)
        if name in LABEL_COLUMNS:
            columns[name] = np.asarray(column.cast("string").to_pylist(), dtype=object)
        else:
            columns[name] = column.to_numpy().astype(float)
    return columns


def _metadata(mission, status, complete) -> dict[str, str]:
    return {"mission": str(mission), "status": str(status), "complete": json.dumps(complete),
            "world_frame": f"{WORLD_FRAME}: ENU (x east, y north, z up) = (NED y, NED x, -NED z)",
            "body_frame": f"{BODY_FRAME}: FLU (forward, left, up) = (FRD x, -FRD y, -FRD z)",
            "time": "log_time = round(t * 1e9) ns of mission time, from an epoch of 0"}


def leg_entries(legs) -> list[dict]:
    """The legs (LegInfo) as an ExportedRun holds them: index, name, horizontal mode, geometry (plain JSON)."""
    return [{"index": leg.index, "name": leg.name, "horizontal_mode": leg.horizontal_mode,
             "geometry": json.loads(json.dumps(dict(leg.geometry)))} for leg in legs]


def run_of_result(result) -> ExportedRun:
    """A flight's result (maresim.fly's FlightResult or the flight layer's MissionResult) as a ExportedRun."""
    log = result.log
    columns, batches = {}, None
    if callable(getattr(log, "read", None)):  # a StoredLog (a run streamed to its folder): read part by part
        columns = tick_columns(log.read([name for name in PLAN_COLUMNS if name in log.columns]))
        batches = lambda: (tick_columns(chunk) for chunk in log.chunks())  # noqa: E731
    elif hasattr(log, "categories"):  # a TickLog
        columns = tick_columns(log)
    else:  # a pandas DataFrame with categorical columns
        for name in log.columns:
            values = log[name]
            columns[name] = (values.astype(str).to_numpy(dtype=object) if name in LABEL_COLUMNS
                             else values.to_numpy(dtype=float))
    legs = leg_entries(result.legs)
    status = getattr(result, "status", None)
    loaded = result.mission
    origin = loaded.mission.origin
    beacons = ranges = usbl = None
    if getattr(result, "ranges", None) is not None:  # a run on LBL
        beacons = _beacons(loaded.mission.positioning)
        ranges = _received_ranges(result.ranges, [name for name, _ in beacons], "the flight's result", "ranges")
    if getattr(result, "usbl_fixes", None) is not None:  # a run on USBL
        usbl = solved_fixes(result.usbl_fixes, "the flight's result", "usbl_fixes")
    return ExportedRun(columns, legs, _metadata(_mission_name(result), status, status != "failed"),
                hull={"length": loaded.vehicle.vehicle.length, "diameter": loaded.vehicle.vehicle.diameter},
                origin=None if origin is None else {"latitude": origin.latitude, "longitude": origin.longitude},
                batches=batches, beacons=beacons, ranges=ranges, usbl_fixes=usbl)


def tick_columns(log) -> dict[str, np.ndarray]:
    """A TickLog's columns: labels (objects) for categorical ones, else floats."""
    return {name: log.labels(name) if name in log.categories else np.asarray(log[name], float)
            for name in log.columns}


def _mission_name(result) -> str:
    loaded = getattr(result, "mission", None)
    return getattr(getattr(loaded, "mission", None), "name", "")


# --- messages -------------------------------------------------------------------------------------

def _tokens(name: str, values):
    """A column as an Arrow array of JSON tokens: a label as a JSON string, NaN or inf as null, a float
    in its shortest exact form (it reads back as the same double), the leg index as an integer and
    fix_outlier as a boolean."""
    import pyarrow as pa
    import pyarrow.compute as pc

    if name in LABEL_COLUMNS or name in RANGE_LABEL_COLUMNS:
        labels = np.asarray(values, dtype=object).astype(str)
        known, codes = np.unique(labels, return_inverse=True)
        return pc.take(pa.array([json.dumps(str(label)) for label in known]), pa.array(codes.ravel()))
    numbers = pa.array(np.asarray(values, float))
    if name in INTEGER_COLUMNS:
        text = pc.cast(pc.cast(pc.if_else(pc.is_finite(numbers), numbers, 0.0), pa.int64()), pa.string())
    elif name in BOOLEAN_COLUMNS:
        text = pc.if_else(pc.not_equal(numbers, 0.0), "true", "false")
    else:
        text = pc.cast(numbers, pa.string())
    return pc.if_else(pc.is_finite(numbers), text, "null")


def json_messages(run: ExportedRun | Mapping[str, np.ndarray], columns: Sequence[str],
                  rows: np.ndarray | slice | None = None) -> list[bytes]:
    """The JSON message of each row of ``run`` (a log, or the ranges received) (all, or those of ``rows``):
    ``{"t": t, column: value, ...}``, assembled column by column in Arrow."""
    import pyarrow as pa
    import pyarrow.compute as pc

    pieces = []
    for i, name in enumerate(("t", *columns)):
        values = run[name] if rows is None else np.asarray(run[name])[rows]
        pieces += [("{" if i == 0 else ",") + json.dumps(name) + ":", _tokens(name, values)]
    if not len(pieces[1]):
        return []
    return pc.cast(pc.binary_join_element_wise(*pieces, "}", ""), pa.binary()).to_pylist()


def _json_schema(topic: str, columns: Sequence[str], units: Mapping[str, str] | None = None,
                 time: str = "mission time") -> dict:
    """The JSON schema of a channel of log columns (or of the ranges table's, with their ``units``), titled
    ``maresim`` + the topic (``maresim.control.thrusts``), each property described by its unit
    (maresim.sim.log_units), ``t`` by ``time``."""
    from ..sim.log_units import LOG_UNITS

    units = LOG_UNITS if units is None else units

    def kind(name: str) -> dict:
        if name in LABEL_COLUMNS or name in RANGE_LABEL_COLUMNS:
            return {"type": "string"}
        if name in INTEGER_COLUMNS:
            return {"type": "integer"}
        if name in BOOLEAN_COLUMNS:
            return {"type": ["boolean", "null"]}
        return {"type": ["number", "null"], "description": f"unit: {units.get(name) or '1'}"}

    return {"title": "maresim" + topic.replace("/", "."), "type": "object",
            "properties": {"t": {"type": "number", "description": f"{time}, unit: s"},
                           **{name: kind(name) for name in columns}},
            "required": ["t", *columns]}


class McapWriter:
    """The channels of one export, bound to a fresh foxglove Context (nothing leaks into the global one); the live
    view (maresim.link.live) publishes through one too."""

    def __init__(self, run: ExportedRun) -> None:
        import foxglove
        from foxglove import channels as fc
        from foxglove import messages as fm

        self.m = fm
        self.run = run
        self.context = foxglove.Context()
        self.times = np.rint(np.asarray(run["t"], float) * 1e9).astype(np.int64)
        self.estimated = bool(np.any(np.isfinite(run["x_est"]))) if "x_est" in run.columns else False
        json_channels = dict(TICK_CHANNELS)
        if self.estimated:
            json_channels[ESTIMATE_CHANNEL[0]] = ESTIMATE_CHANNEL[1]
        self.tick_json = {topic: (foxglove.Channel(topic, schema=_json_schema(topic, columns), context=self.context),
                                  columns) for topic, columns in json_channels.items()}
        self.fix_json = foxglove.Channel(FIX_CHANNEL[0], schema=_json_schema(*FIX_CHANNEL), context=self.context)
        self.tf = fc.FrameTransformsChannel(TF_TOPIC, context=self.context)
        self.pose = fc.PoseInFrameChannel(POSE_TOPIC, context=self.context)
        self.estimate_pose = fc.PoseInFrameChannel(ESTIMATE_POSE_TOPIC, context=self.context) if self.estimated else None
        self.plan = fc.SceneUpdateChannel(PLAN_TOPIC, context=self.context)
        self.body = fc.SceneUpdateChannel(BODY_TOPIC, context=self.context)
        self.location = (fc.LocationFixChannel(LOCATION_TOPIC, context=self.context) if run.origin is not None
                         else None)
        self.fix_markers = fc.SceneUpdateChannel(FIX_MARKERS_TOPIC, context=self.context)
        ranged = run.beacons is not None  # a run on LBL
        self.beacon_markers = fc.SceneUpdateChannel(BEACONS_TOPIC, context=self.context) if ranged else None
        self.range_json = (foxglove.Channel(RANGE_CHANNEL[0], schema=_json_schema(
            *RANGE_CHANNEL, units=RANGE_UNITS, time="the reply's reception (mission time)"), context=self.context)
            if ranged else None)
        self.range_lines = fc.SceneUpdateChannel(RANGE_LINES_TOPIC, context=self.context) if ranged else None
        self.ranges_written = 0  # the ranges received written so far (they are written with the part they fall in)
        if ranged:  # each beacon's index by its name and its position in world; each range's log time (ns)
            self.beacon_index = {name: k for k, (name, _) in enumerate(run.beacons)}
            self.beacon_at = enu_position(*np.transpose([position for _, position in run.beacons]))
            self.range_times = np.rint(run.ranges["t"] * 1e9).astype(np.int64)
        usbl = run.usbl_fixes is not None  # a run on USBL: each fix's log time (ns), the ellipse's c
        self.usbl_json = (foxglove.Channel(USBL_CHANNEL[0], schema=_json_schema(
            *USBL_CHANNEL, units=USBL_UNITS, time="the fix's computation at the transceiver (mission time)"),
            context=self.context) if usbl else None)
        self.usbl_scene = fc.SceneUpdateChannel(USBL_SCENE_TOPIC, context=self.context) if usbl else None
        self.usbl_times = np.rint(run.usbl_fixes["t"] * 1e9).astype(np.int64) if usbl else np.zeros(0, np.int64)
        self.usbl_written, self.usbl_scale = 0, ellipse_scale()

    def stamp(self, ns: int):
        return self.m.Timestamp(int(ns // 1_000_000_000), int(ns % 1_000_000_000))

    def point(self, p) -> Any:
        return self.m.Point3(x=float(p[0]), y=float(p[1]), z=float(p[2]))

    def pose_of(self, p, q=(1.0, 0.0, 0.0, 0.0)) -> Any:
        m = self.m
        return m.Pose(position=m.Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                      orientation=m.Quaternion(w=float(q[0]), x=float(q[1]), y=float(q[2]), z=float(q[3])))

    def color(self, rgba) -> Any:
        return self.m.Color(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])

    def write(self, check: Callable[[], None] = lambda: None) -> None:
        """The plan, then the log a part at a time (its ticks, then its fixes); ``check()`` after each part
        raises what went wrong underneath (a full disk) before the next is built."""
        if not len(self.run):
            return
        self.write_plan()
        self.write_body()
        self.write_beacons()
        for first, part in self.run.parts():
            self.write_ticks(part, self.times[first:first + len(part)])
            self.write_fixes(part, first)
            self.write_ranges(int(self.times[first + len(part) - 1]))
            self.write_usbl_fixes(int(self.times[first + len(part) - 1]))
            check()
        self.write_ranges(None)
        self.write_usbl_fixes(None)

    def write_ticks(self, run: ExportedRun, times: np.ndarray) -> None:
        """Every per-tick message of ``run`` (a part of the log; ``times`` its log times, ns)."""
        m = self.m
        positions = enu_position(run["x"], run["y"], run["z"])
        if self.location is not None:
            latitudes, longitudes = (values.tolist() for values in geodetic(run.origin, run["x"], run["y"]))
            altitudes = (-np.asarray(run["z"], float)).tolist()
        orientations = enu_orientation(run["phi"], run["theta"], run["psi"])
        estimates = enu_position(run["x_est"], run["y_est"], run["z"]) if self.estimated else None
        messages = [(channel, json_messages(run, columns)) for channel, columns in self.tick_json.values()]
        # each tick's stamp, translation and rotation are built once and shared by /tf and the poses
        for k, ns in enumerate(times.tolist()):
            stamp = self.stamp(ns)
            (x, y, z), (qw, qx, qy, qz) = positions[k].tolist(), orientations[k].tolist()
            translation, rotation = m.Vector3(x=x, y=y, z=z), m.Quaternion(w=qw, x=qx, y=qy, z=qz)
            self.tf.log(m.FrameTransforms(transforms=[m.FrameTransform(
                timestamp=stamp, parent_frame_id=WORLD_FRAME, child_frame_id=BODY_FRAME,
                translation=translation, rotation=rotation)]), log_time=ns)
            self.pose.log(m.PoseInFrame(timestamp=stamp, frame_id=WORLD_FRAME,
                                        pose=m.Pose(position=translation, orientation=rotation)), log_time=ns)
            if estimates is not None:
                ex, ey, ez = estimates[k].tolist()
                self.estimate_pose.log(m.PoseInFrame(timestamp=stamp, frame_id=WORLD_FRAME, pose=m.Pose(
                    position=m.Vector3(x=ex, y=ey, z=ez), orientation=rotation)), log_time=ns)
            if self.location is not None:
                self.location.log(m.LocationFix(timestamp=stamp, frame_id=BODY_FRAME, latitude=latitudes[k],
                                                longitude=longitudes[k], altitude=altitudes[k]), log_time=ns)
            for channel, texts in messages:
                channel.log(texts[k], log_time=ns)

    def write_fixes(self, run: ExportedRun, first: int) -> None:
        """The fixes of ``run``, the part of the log from row ``first``."""
        m = self.m
        if "fix_status" not in run.columns:
            return
        status = run["fix_status"]
        ticks = np.flatnonzero(status != "none")
        where = enu_position(run["fix_x"], run["fix_y"], run["z"])
        for k, text in zip(ticks.tolist(), json_messages(run, FIX_CHANNEL[1], ticks)):
            ns = int(self.times[first + k])
            self.fix_json.log(text, log_time=ns)
            if np.all(np.isfinite(where[k])):
                rgba = FIX_COLORS.get(str(status[k]), FIX_COLORS["reset"])
                size = m.Vector3(x=FIX_MARKER_SIZE, y=FIX_MARKER_SIZE, z=FIX_MARKER_SIZE)
                entity = m.SceneEntity(
                    timestamp=self.stamp(ns), frame_id=WORLD_FRAME, id=f"fix-{first + k}",
                    metadata=[m.KeyValuePair(key="status", value=str(status[k]))],
                    spheres=[m.SpherePrimitive(pose=self.pose_of(where[k]), size=size, color=self.color(rgba))])
                self.fix_markers.log(m.SceneUpdate(entities=[entity]), log_time=ns)

    def write_beacons(self) -> None:
        """/navigation/beacons: one SceneUpdate at the first tick, an entity ``beacon-<index>`` per beacon of an
        LBL run (in [positioning] beacons' order), in world: a sphere at the beacon and its name above it."""
        if self.beacon_markers is None:
            return
        m, ns = self.m, int(self.times[0])
        size = m.Vector3(x=BEACON_SIZE, y=BEACON_SIZE, z=BEACON_SIZE)
        entities = []
        for index, ((name, _), where) in enumerate(zip(self.run.beacons, self.beacon_at)):
            entities.append(m.SceneEntity(
                timestamp=self.stamp(ns), frame_id=WORLD_FRAME, id=f"beacon-{index}",
                metadata=[m.KeyValuePair(key="name", value=name)],
                spheres=[m.SpherePrimitive(pose=self.pose_of(where), size=size, color=self.color(BEACON_COLOR))],
                texts=[self.text(where, name, LEG_LABEL_SIZE)]))
        self.beacon_markers.log(m.SceneUpdate(entities=entities), log_time=ns)

    def write_ranges(self, until: int | None) -> None:
        """The ranges received up to log time ``until`` (ns; None: all that are left) not yet written, each at its
        reception: its /navigation/ranges message and, on /navigation/range_lines, a line from the vehicle's true
        position then to the beacon, coloured by its status (entity ``range-<beacon index>``: it replaces the
        previous range's to that beacon and is removed after RANGE_LINE_LIFETIME)."""
        if self.range_json is None or self.ranges_written == len(self.range_times):
            return
        m, ranges, times = self.m, self.run.ranges, self.range_times
        end = len(times) if until is None else int(np.searchsorted(times, until, side="right"))
        rows = slice(self.ranges_written, end)
        vehicle = enu_position(*(ranges[name][rows] for name in RANGE_RECEPTION[1:]))
        shown = round(RANGE_LINE_LIFETIME * 1e9)
        lifetime = m.Duration(sec=shown // 1_000_000_000, nsec=shown % 1_000_000_000)
        for k, text in enumerate(json_messages(ranges, RANGE_CHANNEL[1], rows), start=rows.start):
            ns, name, status = int(times[k]), str(ranges["beacon"][k]), str(ranges["status"][k])
            beacon = self.beacon_index[name]
            self.range_json.log(text, log_time=ns)
            line = m.LinePrimitive(type=m.LinePrimitiveLineType.LineStrip, thickness=RANGE_LINE_THICKNESS,
                                   points=[self.point(vehicle[k - rows.start]), self.point(self.beacon_at[beacon])],
                                   color=self.color(FIX_COLORS.get(status, FIX_COLORS["reset"])))
            self.range_lines.log(m.SceneUpdate(entities=[m.SceneEntity(
                timestamp=self.stamp(ns), frame_id=WORLD_FRAME, id=f"range-{beacon}", lifetime=lifetime,
                metadata=[m.KeyValuePair(key="beacon", value=name), m.KeyValuePair(key="status", value=status)],
                lines=[line])]), log_time=ns)
        self.ranges_written = end

    def write_usbl_fixes(self, until: int | None) -> None:
        """The USBL fixes computed up to log time ``until`` (ns; None: all that are left) not yet written, each at
        its computation: its /navigation/usbl message and, on /navigation/usbl_scene, the transceiver's sphere
        (entity ``usbl-transceiver``) and the fix's ellipse at its depth with the line from the head to the fix,
        coloured by its status (entity ``usbl-fix``); each replaces the previous fix's."""
        if self.usbl_json is None or self.usbl_written == len(self.usbl_times):
            return
        m, fixes, times = self.m, self.run.usbl_fixes, self.usbl_times
        end = len(times) if until is None else int(np.searchsorted(times, until, side="right"))
        rows = slice(self.usbl_written, end)
        heads = enu_position(*(fixes[name][rows] for name in USBL_RECEPTION[1:]))
        at = enu_position(fixes["fix_x"][rows], fixes["fix_y"][rows], fixes["fix_z"][rows])
        size = m.Vector3(x=TRANSCEIVER_SIZE, y=TRANSCEIVER_SIZE, z=TRANSCEIVER_SIZE)
        for k, text in enumerate(json_messages(fixes, USBL_CHANNEL[1], rows), start=rows.start):
            ns, status, i = int(times[k]), str(fixes["status"][k]), k - rows.start
            outline = ellipse_outline((fixes["fix_x"][k], fixes["fix_y"][k]),
                                      (fixes["var_x"][k], fixes["cov_xy"][k], fixes["var_y"][k]), self.usbl_scale)
            ring = enu_position(outline[:, 0], outline[:, 1], np.full(ELLIPSE_POINTS + 1, fixes["fix_z"][k]))
            colour = self.color(FIX_COLORS.get(status, FIX_COLORS["reset"]))

            def line(points) -> Any:
                return m.LinePrimitive(type=m.LinePrimitiveLineType.LineStrip, thickness=USBL_LINE_THICKNESS,
                                       points=[self.point(p) for p in points], color=colour)

            self.usbl_json.log(text, log_time=ns)
            self.usbl_scene.log(m.SceneUpdate(entities=[
                m.SceneEntity(timestamp=self.stamp(ns), frame_id=WORLD_FRAME, id="usbl-transceiver",
                              spheres=[m.SpherePrimitive(pose=self.pose_of(heads[i]), size=size,
                                                         color=self.color(TRANSCEIVER_COLOR))]),
                m.SceneEntity(timestamp=self.stamp(ns), frame_id=WORLD_FRAME, id="usbl-fix",
                              metadata=[m.KeyValuePair(key="status", value=status)],
                              lines=[line(ring), line((heads[i], at[i]))])]), log_time=ns)
        self.usbl_written = end

    def write_plan(self) -> None:
        """/mission/plan: one SceneUpdate at the first tick, an entity per leg with a plan (plan_primitives), at
        the leg's depth: its lines, its marked points as spheres, its direction arrows, its name and labels."""
        m = self.m
        entities = []
        for leg in self.run.legs:
            primitives = plan_primitives(leg["horizontal_mode"], leg["geometry"], self.leg_depth(leg["index"]))
            if primitives is None:
                continue
            lines = [m.LinePrimitive(type=m.LinePrimitiveLineType.LineStrip, thickness=0.15,
                                     points=[self.point(p) for p in points], color=self.color(PLAN_COLOR))
                     for points in primitives["lines"]]
            spheres = [m.SpherePrimitive(pose=self.pose_of(p), size=m.Vector3(x=TARGET_SIZE, y=TARGET_SIZE,
                                                                              z=TARGET_SIZE),
                                         color=self.color(PLAN_COLOR)) for p in primitives["targets"]]
            arrows = [self.arrow(tail, head) for tail, head in primitives["arrows"]]
            texts = [self.text(primitives["label_at"], f"{leg['index']}: {leg['name']}", LEG_LABEL_SIZE)]
            texts += [self.text(where, text, NOTE_LABEL_SIZE) for where, text in primitives["labels"]]
            entities.append(m.SceneEntity(
                timestamp=self.stamp(int(self.times[0])), frame_id=WORLD_FRAME, id=f"leg-{leg['index']}",
                metadata=[m.KeyValuePair(key="name", value=str(leg["name"])),
                          m.KeyValuePair(key="horizontal_mode", value=str(leg["horizontal_mode"]))],
                lines=lines, spheres=spheres, arrows=arrows, texts=texts))
        self.plan.log(m.SceneUpdate(entities=entities), log_time=int(self.times[0]))

    def arrow(self, tail, head) -> Any:
        """A plan's direction arrow from ``tail`` to ``head`` (ENU, at one depth), the last ARROW_HEAD of its
        length the head: the pose's x axis turned about z (up) onto the arrow."""
        east, north = float(head[0] - tail[0]), float(head[1] - tail[1])
        length, yaw = math.hypot(east, north), 0.5 * math.atan2(north, east)  # yaw: the rotation's half angle
        return self.m.ArrowPrimitive(pose=self.pose_of(tail, (math.cos(yaw), 0.0, 0.0, math.sin(yaw))),
                                     shaft_length=(1.0 - ARROW_HEAD) * length, shaft_diameter=ARROW_DIAMETER,
                                     head_length=ARROW_HEAD * length, head_diameter=2.5 * ARROW_DIAMETER,
                                     color=self.color(PLAN_COLOR))

    def text(self, where, text: str, size: float) -> Any:
        """A label of the plan ``text``, 1 m above ``where`` (ENU), facing the camera at ``size`` pixels."""
        return self.m.TextPrimitive(pose=self.pose_of((where[0], where[1], where[2] + 1.0)), billboard=True,
                                    font_size=size, scale_invariant=True, color=self.color((1.0, 1.0, 1.0, 1.0)),
                                    text=text)

    def write_body(self) -> None:
        """The hull in base_link, once, following the frame: the prolate spheroid of the vehicle's length and
        diameter about the body origin, and an arrow from its bow forward (which end is the front)."""
        m = self.m
        length, diameter = float(self.run.hull["length"]), float(self.run.hull["diameter"])
        hull = m.SpherePrimitive(pose=self.pose_of((0.0, 0.0, 0.0)), size=m.Vector3(x=length, y=diameter, z=diameter),
                                 color=self.color(HULL_COLOR))
        bow = m.ArrowPrimitive(pose=self.pose_of((0.5 * length, 0.0, 0.0)), shaft_length=0.25 * length,
                               shaft_diameter=0.15 * diameter, head_length=0.1 * length, head_diameter=0.5 * diameter,
                               color=self.color(BOW_COLOR))
        ns = int(self.times[0])
        entity = m.SceneEntity(timestamp=self.stamp(ns), frame_id=BODY_FRAME, id="vehicle", frame_locked=True,
                               metadata=[m.KeyValuePair(key="length", value=f"{length:g}"),
                                         m.KeyValuePair(key="diameter", value=f"{diameter:g}")],
                               spheres=[hull], arrows=[bow])
        self.body.log(m.SceneUpdate(entities=[entity]), log_time=ns)

    def leg_depth(self, index: int) -> float:
        """The depth a leg's geometry is drawn at: the median of its finite z_ref, else of the vehicle's z."""
        ticks = np.asarray(self.run["leg"]) == index
        for name in ("z_ref", "z"):
            values = np.asarray(self.run[name], float)[ticks]
            values = values[np.isfinite(values)]
            if values.size:
                return float(np.median(values))
        return 0.0

    def close(self) -> None:
        optional = (self.estimate_pose, self.location, self.beacon_markers, self.range_json, self.range_lines)
        for channel in (*(c for c, _ in self.tick_json.values()), self.fix_json, self.tf, self.pose, self.plan,
                        self.body, self.fix_markers, *(channel for channel in optional if channel is not None)):
            channel.close()


def plan_primitives(horizontal_mode: str, geometry: Mapping[str, Any], depth: float) -> dict | None:
    """A leg's plan geometry as its horizontal mode declares it (maresim.guidance.registry.leg_plan, from
    LegInfo.geometry, NED metres; the plan.png draws the same), in ENU at ``depth`` (m, down): ``lines`` (point
    lists drawn as line strips: the polylines, then the circles as closed rings of RING_CHORDS chords in their
    direction), ``targets`` (the marked points), ``arrows`` ((tail, head) of each direction arrow), ``labels``
    ((point, text) of each of its labels) and ``label_at`` (where the leg's name goes); None for a leg whose mode
    has no plan (NO_PLAN), or whose geometry is empty."""
    try:
        plan = leg_plan(horizontal_mode, geometry)
    except ValueError as exc:
        raise InputError([f"a leg's {exc}"]) from None
    if plan is None:
        return None

    def at(points) -> np.ndarray:
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        return enu_position(points[:, 0], points[:, 1], np.full(len(points), depth))

    return {"lines": [at(line.points) for line in plan.polylines] + [at(circle.ring()) for circle in plan.circles],
            "targets": list(at([point.at for point in plan.points])),
            "arrows": [tuple(at(ends)) for ends in plan.arrows],
            "labels": [(at([label.at])[0], label.text) for label in plan.labels],
            "label_at": at([plan.anchor])[0]}


def geodetic(origin: Mapping[str, float], north, east) -> tuple[np.ndarray, np.ndarray]:
    """(latitude, longitude) in degrees of NED points (north, east; m) of a mission whose origin is at
    ``origin`` (``latitude``, ``longitude``, deg), on the plane tangent to WGS 84 there (see the module's
    Places). Longitudes are wrapped to [-180, 180); where the parallel's radius is zero (a pole) the
    longitude is lon0."""
    lat0, lon0 = math.radians(origin["latitude"]), float(origin["longitude"])
    meridian = WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * math.sin(lat0) ** 2) ** 1.5
    latitude = np.clip(origin["latitude"] + np.degrees(np.asarray(north, float) / meridian), -90.0, 90.0)
    phi = np.radians(latitude)
    parallel = WGS84_A / np.sqrt(1.0 - WGS84_E2 * np.sin(phi) ** 2) * np.cos(phi)  # the parallel's radius
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = np.where(parallel > 1e-6, np.degrees(np.asarray(east, float) / parallel), 0.0)
    return latitude, (lon0 + shift + 180.0) % 360.0 - 180.0



def ned_offsets(origin: Mapping[str, float], latitude: float, longitude: float) -> tuple[float, float]:
    """(north, east) in m of the point at ``latitude``, ``longitude`` (deg) from ``origin``: the inverse of
    ``geodetic`` (the same tangent plane), so that a point sent as geodetic comes back to its offsets."""
    lat0 = math.radians(origin["latitude"])
    meridian = WGS84_A * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * math.sin(lat0) ** 2) ** 1.5
    phi = math.radians(latitude)
    parallel = WGS84_A / math.sqrt(1.0 - WGS84_E2 * math.sin(phi) ** 2) * math.cos(phi)
    shift = (longitude - origin["longitude"] + 180.0) % 360.0 - 180.0
    return math.radians(latitude - origin["latitude"]) * meridian, math.radians(shift) * parallel

# --- the file -------------------------------------------------------------------------------------

def require_foxglove() -> None:
    """InputError (one line, how to install it) when foxglove-sdk, the extra ``mcap``, is missing."""
    try:
        import foxglove  # noqa: F401
    except ImportError:
        raise InputError(["writing MCAP needs foxglove-sdk: pip install \"maresim[mcap]\""]) from None


def export_run(run_dir: str | os.PathLike, format: str = "mcap") -> Path:
    """``maresim export RUN_DIR --format FORMAT``: write the run folder's log in ``format`` (one of FORMATS)
    beside it and return the file; InputError for an unknown format or a run folder that is not whole."""
    if format not in FORMATS:
        raise InputError([f"--format {format!r}: unknown format; allowed: {', '.join(FORMATS)}"])
    return write_mcap(run_dir)


def write_mcap(run, path: str | os.PathLike | OutputFolder | None = None) -> Path:
    """Write a run as MCAP for Foxglove and return the file's path.

    ``run`` is a run folder (``maresim run --out``'s: ``summary.json`` and ``log.parquet``; InputError
    naming the folder when either is missing or incomplete) or a flight's result (``maresim.fly``'s, or
    the flight layer's). ``path`` is the file to write, or a folder (an OutputFolder or an existing
    directory) to write ``log.mcap`` into; by default ``log.mcap`` in the run folder. The file is written
    atomically (a temporary file renamed onto the name): a failed export leaves the previous file, or
    none, never half of one. Into a folder, the folder is locked as ``maresim run`` locks it.
    """
    require_foxglove()
    if not (hasattr(run, "log") and hasattr(run, "legs")):  # a run folder
        if path is None:  # into the folder itself: read and write it under its lock, as maresim run writes it
            if not Path(run).is_dir():
                read_run(run)  # refuses a folder that is missing (OutputFolder would create it)
            with OutputFolder(run) as folder:
                source = read_run(folder.path)
                return folder.write(MCAP_NAME, lambda file: _write(source, file))
        source = read_run(run)
    elif path is None:
        raise TypeError("write_mcap(result) needs the path to write")
    else:
        source = run_of_result(run)
    if not isinstance(path, OutputFolder) and Path(path).is_dir():
        path = OutputFolder(path)
    if isinstance(path, OutputFolder):
        with using(path) as folder:
            return folder.write(MCAP_NAME, lambda file: _write(source, file))
    return write_atomic(path, lambda file: _write(source, file))


class _Sink:
    """The file under foxglove-sdk's MCAP writer, keeping the first OSError of a write (a full disk): the SDK
    only logs it and fails every later write, raising a bare FoxgloveError at the end, if at all."""

    def __init__(self, file) -> None:
        self.file = file
        self.error: OSError | None = None

    def _kept(self, exc: OSError) -> OSError:
        if self.error is None:
            self.error = exc
        return exc

    def write(self, data) -> int:
        try:
            return self.file.write(data)
        except OSError as exc:
            raise self._kept(exc)

    def flush(self) -> None:
        try:
            self.file.flush()
        except OSError as exc:
            raise self._kept(exc)

    def seek(self, *args) -> int:
        return self.file.seek(*args)

    def tell(self) -> int:
        return self.file.tell()

    def check(self) -> None:
        """Raise the first OSError of the file, if a write failed."""
        if self.error is not None:
            raise self.error


class _SdkLog(logging.Handler):
    """Holds what foxglove-sdk logs while a file is written (a failed write, once a message after it), so
    that the library prints nothing; the first error goes into the export's own."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.first: str | None = None

    def emit(self, record: logging.LogRecord) -> None:
        if self.first is None:
            self.first = record.getMessage()


def _write(run: ExportedRun, file) -> None:
    """Write ``run`` into ``file``; a failed write raises its OSError (write_atomic makes it a WriteError), the
    SDK's own errors an OSError naming them."""
    import foxglove

    sink, held, sdk_logger = _Sink(file), _SdkLog(), logging.getLogger("foxglove")
    sdk_logger.addHandler(held)
    propagate, sdk_logger.propagate = sdk_logger.propagate, False
    writer = McapWriter(run)
    try:
        mcap = foxglove.open_mcap(sink, context=writer.context)
        try:
            mcap.write_metadata("maresim", dict(run.metadata))
            writer.write(sink.check)
        except BaseException:
            with contextlib.suppress(Exception):  # the file is discarded: its end does not matter
                mcap.close()
            raise
        try:
            mcap.close()
        except RuntimeError as exc:  # foxglove-sdk's FoxgloveError
            sink.check()
            raise OSError(errno.EIO, f"the MCAP writer failed: {exc}") from None
        sink.check()
        if held.first is not None:
            raise OSError(errno.EIO, f"the MCAP writer failed: {held.first}")
    finally:
        writer.close()
        sdk_logger.removeHandler(held)
        sdk_logger.propagate = propagate


def shipped_layout() -> Path:
    """The Foxglove layout file installed with maresim (LAYOUT_FILE beside this module; docs/foxglove_layout.json
    is the same file): ``foxglove_layout()`` as it was when the package was built."""
    return Path(str(resources.files(__package__) / LAYOUT_FILE))


def foxglove_layout() -> str:
    """The Foxglove layout of docs/foxglove_layout.json, as JSON: a 3D panel on ``world`` following
    ``base_link`` (with the LBL beacons and ranges, or the USBL transceiver and fixes, of a run that has them) over a map following
    ``/vehicle/location`` (with an ``[origin]``), beside plots of depth, references, thrusts, modes and the LBL
    ranges' normalised innovations (the topics of this module)."""
    import foxglove.layouts as fl

    def plot(title: str, series: Sequence[tuple[str, str]]) -> Any:
        return fl.PlotPanel(title=title, config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=value, label=label) for value, label in series]))

    three_d = fl.ThreeDeePanel(title="MARES in world (ENU)", config=fl.ThreeDeeConfig(
        fixed_frame=WORLD_FRAME, follow_tf=BODY_FRAME, follow_mode="follow-position",
        topics={POSE_TOPIC: fl.BaseRendererPoseTopicSettings(visible=True, type="arrow"),
                ESTIMATE_POSE_TOPIC: fl.BaseRendererPoseTopicSettings(visible=True, type="arrow", color="#ffa500"),
                PLAN_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                BODY_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                FIX_MARKERS_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                BEACONS_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                RANGE_LINES_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                USBL_SCENE_TOPIC: fl.BaseRendererSceneUpdateTopicSettings(visible=True)}))
    world_map = fl.MapPanel(title="map (a mission with [origin])", config=fl.MapConfig(
        follow_topic=LOCATION_TOPIC, zoom_level=19))
    plots = [
        plot("depth (m)", [("/vehicle/state.z", "z"), ("/control/references.z_ref", "z_ref")]),
        plot("pitch and heading (rad)", [("/vehicle/state.theta", "theta"), ("/control/references.theta_ref",
                                                                              "theta_ref"),
                                         ("/vehicle/state.psi", "psi"), ("/control/references.psi_ref", "psi_ref")]),
        plot("speeds (m/s, rad/s)", [("/vehicle/state.u", "u"), ("/control/references.u_ref", "u_ref"),
                                     ("/vehicle/state.r", "r"), ("/control/references.r_ref", "r_ref")]),
        plot("thrusts (N)", [("/control/thrusts.f_port", "port"), ("/control/thrusts.f_starboard", "starboard"),
                             ("/control/thrusts.f_fore", "fore"), ("/control/thrusts.f_aft", "aft")]),
        plot("cross-track (m) and leg", [("/control/references.cross_track", "cross_track"),
                                         ("/control/modes.leg", "leg")]),
        plot("LBL ranges: normalised innovation", [(f"{RANGE_CHANNEL[0]}.innovation", "innovation")]),
    ]
    layout = fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=3, content=fl.SplitContainer(direction="column", items=[
            fl.SplitItem(proportion=2, content=three_d), fl.SplitItem(proportion=1, content=world_map)])),
        fl.SplitItem(proportion=2, content=fl.SplitContainer(
            direction="column", items=[fl.SplitItem(proportion=1, content=panel) for panel in plots])),
    ]))
    return json.dumps(json.loads(layout.to_json()), indent=2) + "\n"


__all__ = ["FORMATS", "MCAP_NAME", "enu_orientation", "enu_position", "export_run", "foxglove_layout", "geodetic", "leg_entries", "ned_offsets",
           "json_messages", "plan_primitives", "read_run", "require_foxglove", "shipped_layout", "write_mcap"]
