"""A run's folder says how it was made: the mission as flown re-flies the same log, bit for bit, and the
recorded hashes and versions are those of the files and libraries actually used."""

from __future__ import annotations

import hashlib
import json
import platform
import shutil
from pathlib import Path

import numba
import numpy as np
import pandas as pd
import pyarrow.parquet as pq

import maresim
from maresim.campaign.sweep import SweepPlan, run_sweep
from maresim.model.vehicle_file import resolve_vehicle_path

ROOT = Path(__file__).resolve().parents[1]
#: A short mission with a plant of its own (a second vehicle file), a current and positioning: every input
#: the folder has to carry.
MISSION = """
name = "provenance"
seed = 4
max_time = 40.0
[start]
position = [0.0, 0.0, 3.0]
attitude_deg = [0.0, 0.0, 10.0]
[current]
velocity = [0.1, 0.2, 0.0]
[plant]
vehicle = "plant_vehicle.toml"
scale = { linear_damping = 1.1 }
[positioning]
rate_hz = 0.5
sigma = 1.0
[[legs]]
name = "line"
vertical = { mode = "depth", depth = 4.0 }
horizontal = { mode = "line", start = [0.0, 0.0], end = [30.0, 5.0], u = 0.8 }
until = { arrived = true }
"""


def _mission_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "inputs"
    folder.mkdir(parents=True)
    shutil.copyfile(resolve_vehicle_path("mares"), folder / "plant_vehicle.toml")
    (folder / "mission.toml").write_text(MISSION)
    return folder / "mission.toml"


def _same_log_bits(first: Path, second: Path) -> bool:
    """Whether two log.parquet files hold the same columns, the floats bit for bit (NaN included)."""
    a, b = pd.read_parquet(first), pd.read_parquet(second)
    if list(a.columns) != list(b.columns) or len(a) != len(b):
        return False
    floats = [name for name in a.columns if a[name].dtype.kind == "f"]
    others = [name for name in a.columns if name not in floats]
    return (np.array_equal(a[floats].to_numpy().view(np.uint64), b[floats].to_numpy().view(np.uint64))
            and a[others].equals(b[others]))


def test_the_mission_as_flown_flies_the_same_log_bit_for_bit(tmp_path):
    """Seed and gains overridden at fly(), a plant vehicle file, positioning: RUN/mission.toml re-flown gives
    the same log.parquet values. Planted bugs it catches: the gains overrides left out of mission.toml (the
    log differs), the run's seed not written (the fixes differ), the plant's vehicle not copied (refused)."""
    first = maresim.fly(maresim.load_mission(_mission_folder(tmp_path)), seed=9, gains={"line": {"K_pd": 0.25}})
    run = tmp_path / "run"
    first.save(run, plots=False)  # what the provenance is checked in: the files beside the log, not the figures
    for name in ("mission.toml", "vehicle.toml", "vehicle.gains.toml", "plant.toml"):
        assert (run / name).is_file(), name
    again = maresim.fly(maresim.load_mission(run / "mission.toml"))
    again.save(tmp_path / "again", plots=False)
    assert len(first.log) > 1000
    assert _same_log_bits(run / "log.parquet", tmp_path / "again" / "log.parquet")
    plain = maresim.fly(maresim.load_mission(_mission_folder(tmp_path / "plain_inputs")))
    assert not first.log[["x", "y"]].equals(plain.log[["x", "y"]])  # the overrides did change the flight


def test_the_recorded_provenance_is_that_of_the_inputs_and_libraries(tmp_path):
    """summary.json and the Parquet metadata hold the version, seed, the SHA-256 of each input file (computed
    here from the files themselves) and a unit for every column. Planted bug it catches: hashing the
    copies' names instead of the files read, or recording the mission's seed instead of the run's."""
    path = _mission_folder(tmp_path)
    result = maresim.fly(maresim.load_mission(path), seed=12)
    result.save(tmp_path / "run", plots=False)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    recorded = summary["provenance"]
    parts = sorted((tmp_path / "run" / "log.parquet").iterdir())
    assert parts and all(pq.read_schema(part).metadata[b"maresim"] == pq.read_schema(parts[0]).metadata[b"maresim"]
                         for part in parts)
    metadata = json.loads(pq.read_schema(parts[0]).metadata[b"maresim"])
    assert metadata == recorded
    assert recorded["seed"] == 12 and recorded["maresim"] == maresim.__version__
    assert (recorded["numpy"], recorded["numba"], recorded["python"]) == (np.__version__, numba.__version__,
                                                                          platform.python_version())
    files = {"mission": path, "vehicle": resolve_vehicle_path("mares"),
             "gains": resolve_vehicle_path("mares").with_name("mares.gains.toml"),
             "plant vehicle": path.parent / "plant_vehicle.toml"}
    assert set(recorded["inputs"]) == set(files)
    for role, file in files.items():
        assert recorded["inputs"][role]["sha256"] == hashlib.sha256(file.read_bytes()).hexdigest(), role
    columns = pq.read_schema(parts[0]).names
    assert set(recorded["units"]) == set(columns)
    assert (recorded["units"]["z"], recorded["units"]["psi"], recorded["units"]["f_port"]) == ("m", "rad", "N")
    assert {"mission.toml", "vehicle.toml", "vehicle.gains.toml", "plant.toml"} <= set(summary["files"])


def test_a_sweep_folder_holds_its_base_mission_as_flown(tmp_path):
    """The sweep's folder has the base mission as flown, its inputs and the dispersion file, and its plan
    record the versions. Planted bug it catches: the dispersion copied from another file."""
    dispersion = ROOT / "tests" / "data" / "sweep_pitched_away.dispersion.toml"
    mission = ROOT / "tests" / "data" / "sweep_short_station.toml"
    run_sweep(SweepPlan(mission_path=mission, runs=2, seed=3, dispersion_path=dispersion), tmp_path / "sweep", jobs=1,
              plots=False)
    folder = tmp_path / "sweep"
    assert (folder / "dispersion.toml").read_bytes() == dispersion.read_bytes()
    flown = maresim.load_mission(folder / "mission.toml")
    original = maresim.load_mission(mission)
    assert flown.gains == original.gains and flown.vehicle == original.vehicle
    assert flown.mission.legs == original.mission.legs and flown.mission.seed == original.mission.seed
    plan = json.loads((folder / "sweep.plan.json").read_text())
    assert plan["provenance"]["numba"] == numba.__version__


def test_the_record_is_of_the_files_as_loaded_not_as_they_are_at_the_end(tmp_path):
    """A vehicle file edited while the mission flies: the copy in the run's folder and its recorded SHA-256 are
    of the file that was loaded, and re-flying the folder gives the same log. Planted bug it catches (the
    first version did it): reading the inputs again when the folder is written."""
    path = _mission_folder(tmp_path)
    plant_file = path.parent / "plant_vehicle.toml"
    loaded_bytes = plant_file.read_bytes()
    result = maresim.fly(maresim.load_mission(path))
    plant_file.write_text(loaded_bytes.decode().replace("[", "# edited after the flight\n[", 1))
    result.save(tmp_path / "run", plots=False)
    assert (tmp_path / "run" / "plant.toml").read_bytes() == loaded_bytes
    recorded = json.loads((tmp_path / "run" / "summary.json").read_text())["provenance"]["inputs"]
    assert recorded["plant vehicle"]["sha256"] == hashlib.sha256(loaded_bytes).hexdigest()
    assert recorded["mission"]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    again = maresim.fly(maresim.load_mission(tmp_path / "run" / "mission.toml"))
    again.save(tmp_path / "again", plots=False)
    assert _same_log_bits(tmp_path / "run" / "log.parquet", tmp_path / "again" / "log.parquet")


def test_an_overridden_mission_keeps_its_mission_file_in_the_record(tmp_path):
    """fly(seed=, gains=) validates the mission again: its record still names the mission file it came from."""
    path = _mission_folder(tmp_path)
    summary = maresim.fly(maresim.load_mission(path), seed=2, gains={"line": {"K_pd": 0.2}}).summary
    assert summary["provenance"]["inputs"]["mission"]["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert summary["provenance"]["seed"] == 2
