"""Trials from LSTS IMC logs (``Data.lsf``, ``Data.lsf.gz``, as DUNE writes them), read with imcpy's LSFReader
(the ``imc`` extra: ``pip install maresim[imc]``).

Each message type is a sensor with its own times (the messages' header timestamps, counted from the log's first
message read): the trial has one row per time any of them was logged, and each channel is NaN at the others.
The messages and the channels they give (field definitions: LSTS/imc IMC.xml):

- EulerAngles phi, theta, psi (rad) -> phi, theta, psi;
- AngularVelocity x, y, z (rad/s, body) -> p, q, r;
- Depth value (m) -> z;
- the DVL's velocity, body frame as DUNE's navigation reads it (``[imc] dvl``): WaterVelocity (default: the
  velocity through the water, which maresim's u, v, w are) or GroundVelocity (over the ground: the same in still
  water) x, y, z -> u, v, w, a component NaN where its validity bit is clear;
- EstimatedState, the vehicle's navigation: its position (x, y from its WGS-84 reference, moved to the first
  message's reference when the navigation redefines it) -> x_est, y_est, and vx, vy -> vx_est, vy_est; its depth,
  attitude, rates and u, v, w -> z, phi ... r, u, v, w only for a channel no sensor message above gives;
- EstimatedStreamVelocity x, y (north, east) -> current_x_est, current_y_est;
- SetThrusterActuation value (-1 ... 1) of each thruster id of ``[imc] thrusters`` x its full scale (N) ->
  that thruster's f_*_cmd.

A message type published by more than one entity is refused unless ``[imc] entities`` chooses one (src_ent).
Time order: an IMC message carries its own time and the file holds them in order of arrival, so rows are
sorted by time (each channel keeps its own samples; two samples of one channel at one time are refused).
"""

from __future__ import annotations

import gzip
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError
from .column_map import DVL_MESSAGES, ImcMap
from .trial import TrialSource, with_units

#: Suffixes of IMC logs.
IMC_SUFFIXES = (".lsf", ".lsf.gz")
#: Sensor message -> {channel: field}.
SENSOR_FIELDS = {
    "EulerAngles": {"phi": "phi", "theta": "theta", "psi": "psi"},
    "AngularVelocity": {"p": "x", "q": "y", "r": "z"},
    "Depth": {"z": "value"},
    "EstimatedStreamVelocity": {"current_x_est": "x", "current_y_est": "y"},
}
DVL_FIELDS = {"u": "x", "v": "y", "w": "z"}
#: The validity bit of each DVL component (IMC.xml: VAL_VEL_X, VAL_VEL_Y, VAL_VEL_Z).
DVL_VALID = {"x": 0x01, "y": 0x02, "z": 0x04}
#: EstimatedState's fields read always, and those read only for a channel no sensor message gives.
ESTIMATE_FIELDS = {"vx_est": "vx", "vy_est": "vy"}
ESTIMATE_FALLBACK = {"z": "depth", "phi": "phi", "theta": "theta", "psi": "psi", "u": "u", "v": "v", "w": "w",
                     "p": "p", "q": "q", "r": "r"}
THRUST_MESSAGE = "SetThrusterActuation"


def is_imc(path: Path) -> bool:
    return path.name.lower().endswith(IMC_SUFFIXES)


def read_imc(path: Path, imc_map: ImcMap | None) -> tuple[pd.DataFrame, TrialSource]:
    """The IMC log at ``path`` as a trial's data and source (module docstring)."""
    imc_map = imc_map or ImcMap()
    where = str(path)
    messages = _messages(path, imc_map)
    dvl = DVL_MESSAGES[imc_map.dvl]
    samples: dict[str, tuple[np.ndarray, np.ndarray, str]] = {}  # channel -> (times, values, what it came from)
    for kind, fields in {**SENSOR_FIELDS, dvl: DVL_FIELDS}.items():
        for channel, field in fields.items():
            found = messages[kind]
            if not found:
                continue
            values = np.array([getattr(m, field) for m in found], dtype=float)
            if kind == dvl:
                valid = np.array([int(m.validity) & DVL_VALID[field] for m in found], dtype=bool)
                values = np.where(valid, values, np.nan)
            samples[channel] = (_times(found), values, f"{kind}.{field}")
    if messages["EstimatedState"]:
        found = messages["EstimatedState"]
        times = _times(found)
        north, east = _positions(found)
        samples["x_est"] = (times, north, "EstimatedState.x (from the first message's lat, lon)")
        samples["y_est"] = (times, east, "EstimatedState.y (from the first message's lat, lon)")
        for channel, field in {**ESTIMATE_FIELDS, **ESTIMATE_FALLBACK}.items():
            if channel not in samples:
                samples[channel] = (times, np.array([getattr(m, field) for m in found], dtype=float),
                                    f"EstimatedState.{field}")
    samples.update(_thrusts(messages[THRUST_MESSAGE], imc_map, where))
    if not samples:
        raise InputError([f"none of the messages read ({', '.join(messages)}) is in the log; expected an IMC log of "
                          f"a vehicle (DUNE's Data.lsf)"], source=where)
    origin = min(float(times[0]) for times, _, _ in samples.values())
    rows = np.unique(np.concatenate([times for times, _, _ in samples.values()]))
    data = {"t": rows - origin}
    for channel, (times, values, what) in samples.items():
        twice = np.flatnonzero(np.diff(times) == 0)
        if twice.size:
            raise InputError([f"{what} ({channel}): two samples at time {times[twice[0]]!r} s; expected one sample of "
                              f"a channel at a time"], source=where)
        column = np.full(len(rows), np.nan)
        column[np.searchsorted(rows, times)] = values
        data[channel] = column
    source = TrialSource(where, "imc", {"t": "message timestamps - the first", **{
        channel: what for channel, (_, _, what) in samples.items()}}, time_origin=origin)
    return with_units(pd.DataFrame(data)), source


def _messages(path: Path, imc_map: ImcMap) -> dict[str, list]:
    """The log's messages of each type read, sorted by time, each from its one (chosen) entity."""
    try:
        import imcpy
        from imcpy.lsf import LSFReader
    except ImportError:
        raise InputError(["reading an IMC log needs imcpy: pip install maresim[imc]"], source=str(path)) from None
    if not path.exists():
        raise InputError(["does not exist"], source=str(path))
    kinds = ["EstimatedState", *SENSOR_FIELDS, DVL_MESSAGES[imc_map.dvl], THRUST_MESSAGE]
    try:
        raw = path.read_bytes()
        if path.name.lower().endswith(".gz"):
            raw = gzip.decompress(raw)
        messages: dict[str, list] = {kind: [] for kind in kinds}
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for message in LSFReader.read(raw, types=[getattr(imcpy, kind) for kind in kinds], use_index=False,
                                          save_index=False):
                messages[type(message).__name__].append(message)
        broken = [w for w in caught if "synchronization" in str(w.message)]  # imcpy's word for a foreign byte
        if broken:
            raise InputError([f"not an IMC log past message {sum(map(len, messages.values()))}: "
                              f"{broken[0].message}; expected IMC messages (sync 0xFE54) to the end"],
                             source=str(path))
    except InputError:
        raise
    except Exception as exc:  # OSError, gzip's errors, imcpy's for a log ending inside a message
        raise InputError([f"cannot be read as an IMC log: {exc}"], source=str(path)) from None
    return {kind: sorted(_one_entity(kind, found, imc_map, path), key=lambda m: m.timestamp)
            for kind, found in messages.items()}


def _one_entity(kind: str, found: list, imc_map: ImcMap, path: Path) -> list:
    entities = sorted({(m.src, m.src_ent) for m in found})
    if kind in imc_map.entities:
        chosen = imc_map.entities[kind]
        found = [m for m in found if m.src_ent == chosen]
        if not found:
            raise InputError([f"{kind}: no message from entity {chosen} (imc.entities.{kind}); expected one of the "
                              f"entities logged: {', '.join(str(e) for _, e in entities) or 'none'}"], source=str(path))
        entities = sorted({(m.src, m.src_ent) for m in found})
    if len(entities) > 1:
        raise InputError([f"{kind}: published by {len(entities)} entities (system, entity: "
                          f"{', '.join(map(str, entities))}); expected one: choose it in the column map, "
                          f"[imc] entities = {{ {kind} = <entity id> }}"], source=str(path))
    return found


def _times(found: list) -> np.ndarray:
    return np.array([m.timestamp for m in found], dtype=float)


def _positions(found: list) -> tuple[np.ndarray, np.ndarray]:
    """North and east of each EstimatedState from the first one's WGS-84 reference (lat, lon, height)."""
    from imcpy.coordinates import WGS84

    first = found[0]
    north, east = np.empty(len(found)), np.empty(len(found))
    for k, m in enumerate(found):
        dn = de = 0.0
        if (m.lat, m.lon, m.height) != (first.lat, first.lon, first.height):
            dn, de, _ = WGS84.displacement(first.lat, first.lon, first.height, m.lat, m.lon, m.height)
        north[k], east[k] = m.x + dn, m.y + de
    return north, east


def _thrusts(found: list, imc_map: ImcMap, where: str) -> dict[str, tuple[np.ndarray, np.ndarray, str]]:
    logged = sorted({m.id for m in found})
    samples = {}
    for thruster, channel in imc_map.thrusters.items():
        mine = [m for m in found if m.id == thruster]
        if not mine:
            raise InputError([f"{THRUST_MESSAGE} id {thruster} ({channel} in the column map's imc.thrusters) is not "
                              f"in the log; expected one of the ids logged: {', '.join(map(str, logged)) or 'none'}"],
                             source=where)
        values = np.array([m.value for m in mine], dtype=float)
        beyond = np.flatnonzero(~(np.abs(values) <= 1.0))
        if beyond.size:
            k = int(beyond[0])
            raise InputError([f"{THRUST_MESSAGE} id {thruster} ({channel}): value {float(values[k])!r} at time "
                              f"{mine[k].timestamp!r} s; expected an actuation from -1 to 1"], source=where)
        scale = imc_map.full_scale[thruster]
        samples[channel] = (_times(mine), values * scale, f"{THRUST_MESSAGE}[id={thruster}].value x {scale:g} N")
    return samples
