"""maresim.trials.read: a vehicle's own logs read as maresim's channels (issue 21, section 1).

Each test checks against an independent source: the run folder's Parquet read by pandas itself, numbers the
test wrote, messages the test gave imcpy's own serialiser. The bug planted in a scratch copy to watch each
fail is named in its docstring.
"""

from __future__ import annotations

import gzip
import math
import tomllib

import numpy as np
import pandas as pd
import pytest

import maresim
from maresim.errors import InputError
from maresim.sim.tables import MEASURED_COLUMNS, STATE_COLUMNS
from maresim.trials import read

THRUSTS = ("f_port", "f_starboard", "f_fore", "f_aft", "f_port_cmd", "f_starboard_cmd", "f_fore_cmd", "f_aft_cmd")


# --- maresim's own run folders -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A 20 s line flown with noisy depth, attitude and rates (so the log has the measured columns), its log
    also written as CSV."""
    from importlib.resources import files

    mission = tomllib.loads(files("maresim.missions").joinpath("paper/line.toml").read_text())  # shortened
    mission["max_time"] = 20.0
    mission["sensors"] = {"depth": {"sigma": 0.05}, "attitude": {"sigma_deg": 0.5}}
    folder = tmp_path_factory.mktemp("trials") / "line-run"
    maresim.run(mission, folder, csv=True, plots=False)
    return folder


def test_a_run_folder_reads_back_as_the_true_state_its_parquet_holds(run_folder):
    """The trial of a run folder, of its log.parquet and of its log.csv: t, the true state x ... r, the thrusts
    and the measured columns equal, bit for bit, the columns pandas reads from the folder's Parquet itself.
    Planted: the reader's numbers downcast to float32 (pd.to_numeric(downcast="float")) in tabular._numbers:
    the CSV's columns differ from the Parquet's by 1e-8."""
    truth = pd.read_parquet(run_folder / "log.parquet")
    names = ["t", *STATE_COLUMNS, *THRUSTS, *MEASURED_COLUMNS]
    assert len(truth) > 1000 and set(names) <= set(truth.columns)
    for path, form in ((run_folder, "maresim run"), (run_folder / "log.parquet", "maresim log"),
                       (run_folder / "log.csv", "csv")):
        trial = read(path)
        assert trial.name == "line-run" and trial.source.format == form, path
        assert list(trial.data.columns) == list(truth.columns), path
        for name in names:
            np.testing.assert_array_equal(trial.data[name].to_numpy(), truth[name].to_numpy(), err_msg=f"{path} {name}")
        assert list(trial.data["horizontal_mode"].astype(str)) == list(truth["horizontal_mode"].astype(str))
        assert trial.data.attrs["units"]["theta"] == "rad" and trial.data.attrs["units"]["f_port_cmd"] == "N"


# --- CSV and Parquet through a column map ---------------------------------------------------------------------

MAP_TOML = """
[columns]
t = { column = "time_ms", unit = "ms" }
z = { column = "depth_m", unit = "m" }
theta = { column = "pitch_deg", unit = "deg" }
r = { column = "yaw_rate_dps", unit = "deg/s" }
u = { column = "speed_kn", unit = "kn" }
psi = "heading_rad"
f_port_cmd = { column = "thr_port_pct", unit = "N", scale = 0.4 }
"""


def sea_log(rows: int = 50) -> pd.DataFrame:
    """A vehicle's own log: attitude at every row (50 Hz), depth every 5th (10 Hz), speed every 10th (5 Hz)."""
    k = np.arange(rows)
    return pd.DataFrame({
        "time_ms": 20.0 * k,
        "pitch_deg": np.where(True, 12.5 - 0.5 * k, 0.0),
        "heading_rad": 0.01 * k,
        "yaw_rate_dps": 3.0 + 0.1 * k,
        "depth_m": np.where(k % 5 == 0, 2.0 + 0.01 * k, np.nan),
        "speed_kn": np.where(k % 10 == 0, 1.0 + 0.02 * k, np.nan),
        "thr_port_pct": 50.0 + k,
        "battery_V": 24.0,  # a column the map does not name: not read
    })


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
@pytest.mark.parametrize("as_dict", [False, True])
def test_a_log_in_degrees_reads_back_in_si_through_its_map(tmp_path, suffix, as_dict):
    """Degrees, deg/s, ms, knots and per cent of 40 N come back as radians, rad/s, s, m/s and N equal to the
    numbers written, converted here by hand; the map from a TOML file or a dict reads the same.
    Planted: deg not converted (UNITS["deg"] factor 1): theta comes back as 12.5, not 0.218."""
    log = sea_log()
    path = tmp_path / f"sea{suffix}"
    log.to_csv(path, index=False) if suffix == ".csv" else log.to_parquet(path)
    (tmp_path / "map.toml").write_text(MAP_TOML)
    trial = read(path, tomllib.loads(MAP_TOML) if as_dict else tmp_path / "map.toml")
    data = trial.data
    assert list(data.columns) == ["t", "z", "theta", "r", "u", "psi", "f_port_cmd"]
    np.testing.assert_allclose(data["t"], log["time_ms"] / 1000.0, rtol=1e-15)
    np.testing.assert_allclose(data["theta"], log["pitch_deg"] * math.pi / 180.0, rtol=1e-15)
    np.testing.assert_allclose(data["r"], log["yaw_rate_dps"] * math.pi / 180.0, rtol=1e-15)
    np.testing.assert_allclose(data["u"], log["speed_kn"] * 1852.0 / 3600.0, rtol=1e-15)
    np.testing.assert_allclose(data["f_port_cmd"], log["thr_port_pct"] / 100.0 * 40.0, rtol=1e-15)
    np.testing.assert_array_equal(data["psi"], log["heading_rad"])
    assert trial.source.columns["theta"] == "pitch_deg [deg]" and trial.source.format == suffix.lstrip(".")
    assert trial.source.columns["f_port_cmd"] == "thr_port_pct [N] x 0.4"
    assert data.attrs["units"]["theta"] == "rad" and trial.name == "sea"


def test_each_sensor_keeps_its_own_samples(tmp_path):
    """Depth at 10 Hz and speed at 5 Hz among 50 Hz attitude: each channel is NaN exactly where the log's
    cell is empty, and samples() gives a channel's own times only. Planted: the trial's rows forward-filled
    (data.ffill() in read_table): depth is no longer NaN between its samples."""
    log = sea_log()
    log.to_csv(tmp_path / "sea.csv", index=False)
    trial = read(tmp_path / "sea.csv", tomllib.loads(MAP_TOML))
    assert len(trial.data) == len(log)  # nothing resampled: one row per row of the log
    for name, column in (("z", "depth_m"), ("u", "speed_kn"), ("theta", "pitch_deg")):
        np.testing.assert_array_equal(trial.data[name].isna().to_numpy(), log[column].isna().to_numpy(), err_msg=name)
    depth = trial.samples("z")
    np.testing.assert_allclose(depth["t"], np.arange(0, 50, 5) * 0.02, rtol=1e-12)
    assert len(trial.samples("u")) == 5


# --- LSTS IMC logs written by imcpy ---------------------------------------------------------------------------

try:
    import imcpy
except ImportError:  # the imc extra is not installed: the IMC tests skip, the others run
    imcpy = None
needs_imc = pytest.mark.skipif(imcpy is None, reason="the imc extra (imcpy) is not installed")
T0 = 1_700_000_000.0
LAT0, LON0, HEIGHT0 = math.radians(41.18), math.radians(-8.70), 0.0
THRUSTER_IDS = {0: "f_port_cmd", 1: "f_starboard_cmd", 2: "f_fore_cmd", 3: "f_aft_cmd"}
IMC_MAP = {"imc": {"thrusters": {str(k): v for k, v in THRUSTER_IDS.items()}, "full_scale": 40.0}}


def _message(kind: str, time: float, source_entity: int = 10, **fields):
    message = getattr(imcpy, kind)()
    for field, value in fields.items():
        setattr(message, field, value)
    message.timestamp, message.src, message.src_ent = T0 + time, 0x2001, source_entity
    return message


def imc_messages() -> list:
    """Two seconds of a vehicle: attitude and rates and thrust at 50 Hz, depth at 10 Hz, the DVL at 5 Hz (one
    sample without a valid y), the navigation at 2 Hz (its reference moved 100 m north, 50 m east at 1 s),
    one stream estimate."""
    from imcpy.coordinates import WGS84

    messages = []
    for k in range(100):
        t = 0.02 * k
        messages.append(_message("EulerAngles", t, phi=0.001 * k, theta=-0.002 * k, psi=0.5 + 0.003 * k))
        messages.append(_message("AngularVelocity", t + 0.001, x=0.01 * k, y=-0.02 * k, z=0.03 * k))
        for thruster in THRUSTER_IDS:  # each thruster its own actuation: 0.25 * (id - 1.5) + k / 400
            messages.append(_message("SetThrusterActuation", t + 0.005, id=thruster,
                                     value=0.25 * (thruster - 1.5) + k / 400.0))
        if k % 5 == 0:
            messages.append(_message("Depth", t + 0.002, value=2.0 + 0.125 * k / 5))
        if k % 10 == 0:
            valid = 0x07 if k != 30 else 0x05  # y not valid at 0.6 s
            messages.append(_message("WaterVelocity", t + 0.003, validity=valid, x=1.0 + 0.0625 * k / 10, y=0.125,
                                     z=-0.0625))
        if k % 25 == 0:
            north, east = 2.0 * k, 1.0 * k  # the vehicle's true offset from (LAT0, LON0)
            lat, lon = (LAT0, LON0) if t < 1.0 else WGS84.displace(LAT0, LON0, 100.0, 50.0)
            offset = (0.0, 0.0) if t < 1.0 else (100.0, 50.0)
            messages.append(_message("EstimatedState", t + 0.004, lat=lat, lon=lon, height=HEIGHT0,
                                     x=north - offset[0], y=east - offset[1], vx=0.5, vy=0.25, depth=9.0, phi=9.0,
                                     theta=9.0, psi=9.0, u=7.0, v=0.0, w=0.0, p=9.0, q=9.0, r=9.0))
    messages.append(_message("EstimatedStreamVelocity", 1.5, x=0.125, y=-0.25, z=0.0))
    messages.append(_message("Announce", 0.0))  # a message the trial does not read
    messages[10], messages[11] = messages[11], messages[10]  # logged out of time order, as arrivals are
    return messages


def write_lsf(path, messages) -> None:
    data = b"".join(imcpy.Packet.serialize(message) for message in messages)
    path.write_bytes(gzip.compress(data) if path.name.endswith(".gz") else data)


@needs_imc
@pytest.mark.parametrize("name", ["Data.lsf", "Data.lsf.gz"])
def test_an_imc_log_written_by_imcpy_reads_to_the_messages_values(tmp_path, name):
    """Every channel at its own messages' times with the values put in them: EulerAngles, AngularVelocity
    (p, q, r), Depth (z), WaterVelocity (u, v, w; v NaN where its validity bit is clear), EstimatedState's
    position from its first reference, each thruster's actuation x 40 N on its own channel; EstimatedState's
    attitude (9 rad) is not read where EulerAngles gives it. Planted: the thruster id map shifted (id + 1
    looked up in imc._thrusters): f_port_cmd gets thruster 1's values; and the DVL's validity bits ignored:
    v at 0.6 s is 0.125, not NaN."""
    folder = tmp_path / "20261224_mares_trial"
    folder.mkdir()
    write_lsf(folder / name, imc_messages())
    trial = read(folder / name, IMC_MAP)
    data = trial.data
    assert trial.name == "20261224_mares_trial" and trial.source.format == "imc"
    assert trial.source.time_origin == T0 and trial.source.columns["theta"] == "EulerAngles.theta"
    assert np.all(np.diff(data["t"]) > 0)
    k = np.arange(100)

    def at(channel, times):
        samples = trial.samples(channel)
        np.testing.assert_allclose(samples["t"], times, atol=1e-6, err_msg=channel)
        return samples[channel].to_numpy()

    np.testing.assert_allclose(at("theta", 0.02 * k), -0.002 * k, rtol=1e-12)
    np.testing.assert_allclose(at("psi", 0.02 * k), 0.5 + 0.003 * k, rtol=1e-12)
    np.testing.assert_allclose(at("r", 0.02 * k + 0.001), 0.03 * k, rtol=1e-12)
    np.testing.assert_allclose(at("z", 0.1 * np.arange(20) + 0.002), 2.0 + 0.125 * np.arange(20), rtol=1e-7)
    dvl_times = 0.2 * np.arange(10) + 0.003
    np.testing.assert_allclose(at("u", dvl_times), 1.0 + 0.0625 * np.arange(10), rtol=1e-7)
    v = data.loc[np.isclose(data["t"], dvl_times[:, None]).any(axis=0), "v"].to_numpy()
    np.testing.assert_array_equal(np.isnan(v), np.arange(10) == 3)
    for thruster, channel in THRUSTER_IDS.items():
        expected = 40.0 * np.float32(0.25 * (thruster - 1.5) + k / 400.0).astype(float)
        np.testing.assert_allclose(at(channel, 0.02 * k + 0.005), expected, rtol=1e-7, err_msg=channel)
    np.testing.assert_allclose(at("x_est", 0.5 * np.arange(4) + 0.004), 50.0 * np.arange(4), atol=2e-3)
    np.testing.assert_allclose(at("y_est", 0.5 * np.arange(4) + 0.004), 25.0 * np.arange(4), atol=2e-3)
    np.testing.assert_allclose(at("current_y_est", [1.5]), [-0.25])
    assert trial.source.columns["u"] == "WaterVelocity.x"
    assert not np.any(data[["phi", "theta", "psi", "p", "q", "r", "z"]].to_numpy() == 9.0)


@needs_imc
def test_the_dvl_may_be_the_ground_velocity_and_estimated_state_fills_what_no_sensor_gives(tmp_path):
    """With dvl = "ground" the log's WaterVelocity is not read (no u, v, w from it); without EulerAngles the
    attitude comes from EstimatedState. Planted: the fallback read even where a sensor gives the channel."""
    messages = [m for m in imc_messages() if type(m).__name__ not in ("EulerAngles",)]
    write_lsf(tmp_path / "Data.lsf", messages)
    trial = read(tmp_path / "Data.lsf", {"imc": {**IMC_MAP["imc"], "dvl": "ground"}})
    assert trial.source.columns["theta"] == "EstimatedState.theta" and trial.source.columns["u"] == "EstimatedState.u"
    np.testing.assert_allclose(trial.samples("theta")["theta"], 9.0)
    np.testing.assert_allclose(trial.samples("u")["u"], 7.0)
    assert trial.source.columns["r"] == "AngularVelocity.z"


# --- bad input: one line naming the file, the column, the value and what was expected -------------------------

def _bad_csv(tmp_path, change):
    log = sea_log(10)
    change(log)
    log.to_csv(tmp_path / "sea.csv", index=False)
    return tmp_path / "sea.csv"


def _no_time_column(log):
    del log["time_ms"]


def _backwards(log):
    log.loc[6, "time_ms"] = 50.0


def _no_time(log):
    log.loc[3, "time_ms"] = np.nan


def _text(log):
    log["pitch_deg"] = log["pitch_deg"].astype(object)
    log.loc[4, "pitch_deg"] = "n/a"


BAD_TABLES = {
    # name: (change to the log, change to the map, the pieces of the message)
    "time_goes_backwards": (_backwards, {}, ["sea.csv", "'time_ms'", "line 8 = 50.0 ms", "line 7 = 100.0 ms",
                                             "never go backwards"]),
    "a_time_missing": (_no_time, {}, ["sea.csv", "'time_ms'", "line 5 = nan", "expected a finite time"]),
    "a_column_not_in_the_log": (_no_time_column, {}, ["sea.csv", "'time_ms'", "not in the log",
                                                              "expected one of pitch_deg"]),
    "a_non_numeric_column": (_text, {}, ["sea.csv", "'pitch_deg'", "(theta)", "line 6 = 'n/a'", "not a number",
                                         "expected numbers"]),
    "an_unknown_unit": (lambda log: None, {"theta": {"column": "pitch_deg", "unit": "grad"}},
                        ["map.toml", "columns.theta.unit", "'grad'", "'pitch_deg'", "unknown unit",
                         "expected one of rad, deg"]),
    "a_unit_of_another_quantity": (lambda log: None, {"z": {"column": "depth_m", "unit": "deg"}},
                                   ["map.toml", "columns.z.unit", "'deg'", "'depth_m'", "expected one of m"]),
    "a_map_without_t": (lambda log: None, {"t": None}, ["sea.csv", "maps no column to t", "expected t ="]),
}


@pytest.mark.parametrize("case", list(BAD_TABLES))
def test_bad_input_is_one_line_naming_file_column_value_and_expectation(tmp_path, case):
    """Planted, one per case: the time check removed (checked_time not called: both time cases); the map's
    column looked up without the check (a KeyError); pd.to_numeric(errors="coerce") without the check (the
    text read as NaN); an unknown unit not refused (a KeyError later); the unit's quantity not checked; t not
    required (a KeyError)."""
    change_log, change_map, pieces = BAD_TABLES[case]
    path = _bad_csv(tmp_path, change_log)
    table = tomllib.loads(MAP_TOML)
    for key, value in change_map.items():
        table["columns"].pop(key) if value is None else table["columns"].__setitem__(key, value)
    import tomli_w

    (tmp_path / "map.toml").write_text(tomli_w.dumps(table))
    with pytest.raises(InputError) as caught:
        read(path, tmp_path / "map.toml")
    message = str(caught.value)
    assert "\n" not in message and all(piece in message for piece in pieces), message


def test_a_table_without_a_map_must_be_named_as_maresims_log(tmp_path):
    """A log of its own names, read without a map: refused, naming the file and its first column that is
    not maresim's; without t, naming the missing channel. Planted: unknown columns kept (no check in
    tabular._named)."""
    sea_log(5).to_csv(tmp_path / "sea.csv", index=False)
    with pytest.raises(InputError, match=r"sea\.csv: no column 't' .*expected maresim's log columns"):
        read(tmp_path / "sea.csv")
    pd.DataFrame({"t": [0.0, 0.1], "depth_m": [1.0, 2.0]}).to_csv(tmp_path / "named.csv", index=False)
    with pytest.raises(InputError, match=r"named\.csv: column 'depth_m' is not one of maresim's log columns"):
        read(tmp_path / "named.csv")


@needs_imc
def test_bad_imc_input_names_the_file_the_thruster_and_the_value(tmp_path):
    """A thruster id the log does not have, an actuation beyond 1, a message from two entities, bytes after
    the messages that are not IMC. Planted: ids of the map missing from the log skipped; the actuation's
    range not checked; entities merged; imcpy's warning of a bad sync number not turned into an error (the
    messages before it read as the whole log)."""
    write_lsf(tmp_path / "Data.lsf", imc_messages())
    bad_id = {"imc": {"thrusters": {"7": "f_port_cmd"}, "full_scale": 40.0}}
    with pytest.raises(InputError, match=r"Data\.lsf: SetThrusterActuation id 7 \(f_port_cmd in .*\) is not in the "
                                         r"log; expected one of the ids logged: 0, 1, 2, 3"):
        read(tmp_path / "Data.lsf", bad_id)
    write_lsf(tmp_path / "big.lsf", [_message("SetThrusterActuation", 0.0, id=0, value=1.5)])
    with pytest.raises(InputError, match=r"big\.lsf: SetThrusterActuation id 0 \(f_port_cmd\): value 1\.5 at time "
                                         r".* expected an actuation from -1 to 1"):
        read(tmp_path / "big.lsf", IMC_MAP | {"imc": {"thrusters": {"0": "f_port_cmd"}, "full_scale": 40.0}})
    write_lsf(tmp_path / "two.lsf", [_message("Depth", 0.0, value=1.0), _message("Depth", 0.1, 12, value=1.0)])
    with pytest.raises(InputError, match=r"two\.lsf: Depth: published by 2 entities .*\[imc\] entities"):
        read(tmp_path / "two.lsf")
    (tmp_path / "tail.lsf").write_bytes(imcpy.Packet.serialize(_message("Depth", 0.0, value=1.0)) + b"x" * 40)
    with pytest.raises(InputError, match=r"tail\.lsf: not an IMC log past message 1: .*expected IMC messages"):
        read(tmp_path / "tail.lsf")
    only = read(tmp_path / "two.lsf", {"imc": {"entities": {"Depth": 12}}})
    np.testing.assert_allclose(only.samples("z")["t"], [0.0])  # the chosen entity's one sample, t from it


def test_an_imc_log_without_imcpy_names_the_extra(tmp_path, monkeypatch):
    """Without imcpy an IMC log is refused with the extra to install, not an ImportError. Planted: the import
    not caught in imc._messages."""
    (tmp_path / "Data.lsf").write_bytes(b"")
    monkeypatch.setitem(__import__("sys").modules, "imcpy", None)
    with pytest.raises(InputError, match=r"Data\.lsf: reading an IMC log needs imcpy: pip install maresim\[imc\]"):
        read(tmp_path / "Data.lsf")


def test_the_errors_docs_trials_md_shows_are_the_ones_raised(tmp_path, monkeypatch):
    """docs/trials.md cannot lie: each error of its "Bad input" block is raised, word for word (up to its
    "..."), by the log and map it describes. Planted: a CSV's rows counted from 0 as a Parquet's (``"row"``
    for ``"line"`` in tabular._raw_table): the first two lines differ."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "trials.md").read_text(encoding="utf-8")
    shown = re.search(r"## Bad input.*?```\n(.*?)```", text, re.S).group(1).splitlines()
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sea").mkdir()
    k = np.arange(10)
    good = pd.DataFrame({"time_s": 0.025 * k, "pitch_deg": 1.0 * k, "yaw_rate": 0.5 * k, "thr_port_pct": 50.0})
    columns = {"t": "time_s", "theta": {"column": "pitch_deg", "unit": "deg"}}

    def error(change_log=None, change_map=None):
        log, table = good.copy(), {"columns": dict(columns)}
        (change_log or (lambda _: None))(log)
        (change_map or (lambda _: None))(table["columns"])
        log.to_csv("sea/dive3.csv", index=False)
        import tomli_w

        Path("sea/mares.columns.toml").write_text(tomli_w.dumps(table))
        with pytest.raises(InputError) as caught:
            read("sea/dive3.csv", "sea/mares.columns.toml")
        return str(caught.value)

    def backwards(log):
        log.loc[5, "time_s"], log.loc[6, "time_s"] = 0.1, 0.05

    def text_cell(log):
        log["pitch_deg"] = log["pitch_deg"].astype(object)
        log.loc[4, "pitch_deg"] = "n/a"

    raised = [error(backwards), error(text_cell), error(change_map=lambda c: c.update(z="depth")),
              error(change_map=lambda c: c.update(theta={"column": "pitch_deg", "unit": "grad"})),
              error(change_map=lambda c: c.pop("t"))]
    assert len(shown) == len(raised)
    for doc, real in zip(shown, raised):
        assert real.startswith(doc.removesuffix("...")) if doc.endswith("...") else real == doc, (doc, real)
