"""A vehicle built in Python is flown (issue 19, item 2): ``maresim.fly(mission, vehicle=..., plant=...)``, a
mission dict whose ``vehicle`` is a Vehicle, ``maresim run --vehicle FILE``, Gains as a record, and the run's
folder writing the vehicle as flown so that ``maresim run DIR/mission.toml`` flies the same log again.

The flights are checked against closed forms of eq. (4) for a vehicle at rest with its thrusters off (only
buoyancy, added mass and heave damping act), with the numbers read from the vehicle file's text."""

from __future__ import annotations

import math
import re
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import maresim
import maresim.mission
import maresim.mission.loading
from maresim.cli import app
from maresim.errors import InputError
from maresim.model.vehicle_file import resolve_vehicle_path

ROOT = Path(__file__).resolve().parents[1]
MARES_FILE = resolve_vehicle_path("mares")
MARES = tomllib.loads(MARES_FILE.read_text())
runner = CliRunner()
#: The drift: 40 s at 50 m with every thruster off (external thrust legs that fly() holds at zero).
DRIFT = {"name": "drift", "seed": 1, "max_time": 40.0,
         "start": {"position": [0.0, 0.0, 50.0], "attitude_deg": [0.0, 0.0, 0.0]},
         "legs": [{"name": "drift", "vertical": {"mode": "external", "control": "thrust"},
                   "horizontal": {"mode": "external", "control": "thrust"}}]}
HEAVY_MASS = 40.0  # kg, against the file's 32.2


def first_heave(mass: float, net_buoyancy: float = MARES["rigid_body"]["net_buoyancy"], dt: float = 0.01) -> float:
    """w after ``dt`` from rest (m/s, z down): (m - Z_wdot) w_dot = -(B - W) (eq. 4 at rest; damping ~ w is
    negligible over one tick)."""
    return -net_buoyancy / (mass - MARES["added_mass"]["Z_wdot"]) * dt


def terminal_heave(net_buoyancy: float) -> float:
    """The steady heave of a buoyant vehicle at rest (m/s, z down): Z_w w + Z_ww |w| w = B - W, for w < 0."""
    linear, quadratic = -MARES["damping"]["linear"]["Z_w"], -MARES["damping"]["quadratic"]["Z_ww"]
    return -(-linear + math.sqrt(linear ** 2 + 4.0 * quadratic * net_buoyancy)) / (2.0 * quadratic)


def edited_vehicle_file(folder: Path, *, mass: float | None = None, name: str | None = None,
                        gains: bool = True) -> Path:
    """A copy of mares.toml edited as text (not through maresim), with mares.gains.toml beside it if ``gains``."""
    folder.mkdir(parents=True, exist_ok=True)
    text = MARES_FILE.read_text()
    if mass is not None:
        text, count = re.subn(r"(?m)^mass = [0-9.]+", f"mass = {mass!r}", text)
        assert count == 1
    if name is not None:
        text, count = re.subn(r'(?m)^name = "MARES"', f'name = "{name}"', text)
        assert count == 1
    path = folder / "heavy.toml"
    path.write_text(text)
    if gains:
        shutil.copyfile(resolve_vehicle_path("mares").with_name("mares.gains.toml"), folder / "heavy.gains.toml")
    return path


def heave_after_one_tick(log: pd.DataFrame) -> float:
    return float(log.w[np.isclose(log.t, 0.01)].iloc[0])


@pytest.fixture(scope="module")
def heavy():
    return maresim.load_vehicle("mares", overrides={"rigid_body.mass": HEAVY_MASS})


@pytest.mark.parametrize("how", ["argument", "dict", "file"])
def test_a_heavier_vehicle_accelerates_as_its_mass_says(how, heavy, tmp_path):
    """The vehicle given as fly(vehicle=Vehicle), as a mission dict's ``vehicle`` Vehicle, or as a vehicle
    file the mission names: the first tick's heave is the closed form's with the changed mass (measured within
    2.2e-4 relative: damping over one tick; allowed 7e-4), not the file's. Planted: the Vehicle dropped for the mission's "mares"
    (_given_vehicles keeping data["vehicle"] = "mares") fails the argument and dict cases."""
    if how == "argument":
        result = maresim.fly(DRIFT, vehicle=heavy)
    elif how == "dict":
        result = maresim.fly({**DRIFT, "vehicle": heavy})
    else:
        result = maresim.fly({**DRIFT, "vehicle": str(edited_vehicle_file(tmp_path, mass=HEAVY_MASS))})
    assert result.mission.vehicle.rigid_body.mass == HEAVY_MASS
    assert abs(first_heave(MARES["rigid_body"]["mass"]) - first_heave(HEAVY_MASS)) > 0.1 * abs(first_heave(HEAVY_MASS))
    assert heave_after_one_tick(result.log) == pytest.approx(first_heave(HEAVY_MASS), rel=7e-4)


def test_a_plant_given_as_a_vehicle_is_the_water_and_the_nominal_model_stays(heavy):
    """plant=Vehicle (net buoyancy 6 N against the file's 3 N): the drift rises at the terminal heave of the
    plant's buoyancy (closed form, measured within 2e-15 m/s; allowed 1e-13; the two buoyancies' terminal
    heaves differ by 0.06 m/s), while the controllers keep the file's vehicle. Planted: plant= ignored (the
    nominal vehicle flown as the plant) gives the 3 N terminal heave and fails."""
    buoyant = maresim.load_vehicle("mares", overrides={"rigid_body.net_buoyancy": 6.0})
    result = maresim.fly(DRIFT, plant=buoyant)
    assert result.mission.vehicle == maresim.load_vehicle("mares")
    assert result.mission.plant_vehicle.rigid_body.net_buoyancy == 6.0
    assert abs(terminal_heave(6.0) - terminal_heave(3.0)) > 0.05
    assert float(result.log.w.iloc[-1]) == pytest.approx(terminal_heave(6.0), abs=1e-13)  # measured 2e-15


def test_fly_on_a_loaded_mission_replaces_its_vehicle(heavy):
    """fly(LoadedMission, vehicle=) and Simulation(vehicle=) fly the given vehicle, as fly(dict) does.
    Planted: _prepared returning a LoadedMission unchanged when only vehicle= is given fails."""
    loaded = maresim.load_mission(DRIFT)
    flown = maresim.fly(loaded, vehicle=heavy)
    assert heave_after_one_tick(flown.log) == pytest.approx(first_heave(HEAVY_MASS), rel=7e-4)
    sim = maresim.Simulation(loaded, vehicle=heavy, seed=2)
    sim.step(1)
    assert sim.state.w == pytest.approx(first_heave(HEAVY_MASS), rel=7e-4)


def test_gains_given_as_a_record_are_the_gains_flown():
    """gains=maresim.load_gains("mares", overrides=...) replaces the gains file: without cross-track feedback
    the line is held 1.6 m off (the docs' figure), with the file's gains within 1e-3 m. Planted: a Gains
    record ignored (the file's gains flown) fails."""
    mission = maresim.load_mission(ROOT / "missions" / "paper" / "line.toml")
    slack = maresim.load_gains("mares", overrides={"line": {"K_pd": 0.0, "K_id": 0.0}})
    assert slack.line.K_pd == 0.0 and maresim.load_gains(MARES_FILE).line.K_pd > 0.0
    result = maresim.fly(mission, gains=slack)
    late = result.log[result.log.t > result.log.t.iloc[-1] - 200.0]
    assert float((late.y - 50.0).abs().mean()) > 1.0
    assert result.mission.gains == slack
    assert result.summary["provenance"]["inputs"]["gains"]["path"] is None


def test_a_vehicle_whose_gains_are_not_known_is_refused(heavy):
    """A Vehicle of a name no built-in has, with no gains given, is refused naming what to give; with its
    gains it flies. Planted: falling back to mares.gains.toml for any name passes it silently and fails."""
    stranger = maresim.load_vehicle("mares", overrides={"vehicle.name": "Nemo"})
    with pytest.raises(InputError) as refused:
        maresim.load_mission(DRIFT, vehicle=stranger)
    assert len(refused.value.problems) == 1
    assert "'Nemo'" in refused.value.problems[0] and "gains=maresim.load_gains(FILE)" in refused.value.problems[0]
    assert maresim.load_mission(DRIFT, vehicle=stranger, gains=maresim.load_gains("mares")).vehicle.name == "Nemo"
    with pytest.raises(InputError, match=r"vehicle = 3: must be a built-in vehicle's name"):
        maresim.fly(DRIFT, vehicle=3)


def test_a_python_vehicle_run_is_reflown_from_its_folder_bit_for_bit(heavy, tmp_path):
    """maresim.run with a Vehicle, a plant Vehicle and a Gains record writes them into the folder, every key
    (each file read back is the record), and `maresim run DIR/mission.toml` flies the same log, bit for bit.
    Planted: flown_files writing the built-in mares.toml for a Vehicle given in Python (the record not
    written) fails the read-back; mission.toml keeping the Python plant's name instead of plant.toml fails
    the re-flight."""
    plant = maresim.load_vehicle("mares", overrides={"rigid_body.net_buoyancy": 4.0, "rigid_body.mass": 33.0})
    gains = maresim.load_gains("mares", overrides={"line": {"K_pd": 0.25}})
    mission = maresim.load_mission(ROOT / "missions" / "paper" / "line.toml", overrides={"max_time": 60.0})
    first = maresim.run(mission, tmp_path / "first", vehicle=heavy, plant=plant, gains=gains, seed=5, plots=False)
    folder = tmp_path / "first"
    assert maresim.load_vehicle(folder / "vehicle.toml") == heavy
    assert maresim.load_vehicle(folder / "plant.toml") == plant
    assert maresim.load_gains(folder / "vehicle.gains.toml") == gains
    assert first.summary["provenance"]["inputs"]["vehicle"]["path"] is None
    outcome = runner.invoke(app, ["run", str(folder / "mission.toml"), "--out", str(tmp_path / "again"), "--no-plots"])
    assert outcome.exit_code == 0, outcome.output
    a, b = pd.read_parquet(folder / "log.parquet"), pd.read_parquet(tmp_path / "again" / "log.parquet")
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == 6001
    floats = [name for name in a.columns if a[name].dtype.kind == "f"]
    assert np.array_equal(a[floats].to_numpy().view(np.uint64), b[floats].to_numpy().view(np.uint64))
    assert a.drop(columns=floats).equals(b.drop(columns=floats))
    default = maresim.fly(mission, seed=5, gains={"line": {"K_pd": 0.25}})
    assert not np.array_equal(default.log.z.to_numpy(), a.z.to_numpy())  # the records changed the flight


def test_maresim_run_vehicle_flies_a_vehicle_file_without_its_own_gains(tmp_path):
    """`maresim run MISSION --vehicle FILE`, FILE an edited mares.toml with no gains file beside it: the
    flight accelerates as FILE's mass says, the folder holds FILE as vehicle.toml and mares.gains.toml as its
    gains (the built-in of its [vehicle] name). Planted: --vehicle not passed to load_mission (the mission's
    mares flown) fails the closed form."""
    vehicle = edited_vehicle_file(tmp_path / "mine", mass=HEAVY_MASS, gains=False)
    mission = tmp_path / "drift.toml"
    import tomli_w

    mission.write_text(tomli_w.dumps(DRIFT))
    outcome = runner.invoke(app, ["run", str(mission), "--vehicle", str(vehicle), "--out", str(tmp_path / "run"),
                                  "--no-plots"])
    assert outcome.exit_code == 0, outcome.output
    run = tmp_path / "run"
    assert (run / "vehicle.toml").read_bytes() == vehicle.read_bytes()
    assert (run / "vehicle.gains.toml").read_bytes() == MARES_FILE.with_name("mares.gains.toml").read_bytes()
    log = pd.read_parquet(run / "log.parquet")
    assert heave_after_one_tick(log) == pytest.approx(first_heave(HEAVY_MASS), rel=7e-4)
    refused = runner.invoke(app, ["run", str(mission), "--vehicle",
                                  str(edited_vehicle_file(tmp_path / "other", name="Nemo", gains=False))])
    assert refused.exit_code == 2 and "'Nemo'" in refused.output


def test_there_is_one_load_mission():
    """maresim.load_mission and maresim.mission.load_mission are one function, taking a path, a shipped
    mission's name, a dict, key-path overrides and the vehicle inputs alike. Planted: api.load_mission as a
    wrapper of its own fails the identity."""
    assert maresim.load_mission is maresim.mission.load_mission is maresim.mission.loading.load_mission
    by_name = maresim.mission.load_mission("paper/line", overrides={"max_time": 50.0})
    by_path = maresim.load_mission(ROOT / "missions" / "paper" / "line.toml", overrides={"max_time": 50.0})
    as_dict = maresim.load_mission(tomllib.loads((ROOT / "missions" / "paper" / "line.toml").read_text()),
                                   overrides={"max_time": 50.0})
    assert by_name.mission == by_path.mission == as_dict.mission
    assert by_name.mission.max_time == 50.0
    assert maresim.load_vehicle is maresim.model.vehicle_file.load_vehicle
