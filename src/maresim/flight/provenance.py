"""What a run was made from, written beside its results so that the folder says how it was made.

A run's folder holds the mission as flown (``mission.toml``: every key explicit, the seed and the gains
overrides of the run applied) and copies of the files it read (``vehicle.toml`` and the gains file beside
it, ``vehicle.gains.toml``, the name the vehicle-file convention gives it; ``plant.toml`` when ``[plant]``
names a vehicle file; a Vehicle or Gains given in Python is written as its file, every key), so that
``maresim run FOLDER/mission.toml`` flies the same run again, bit for bit.
``summary.json`` and the Parquet file's key-value metadata hold :func:`provenance`: maresim's version,
the seed, the versions of Python, numpy and numba, the SHA-256 of every input file, and the unit of every
log column.
"""

from __future__ import annotations

import dataclasses
import platform
from pathlib import Path
from typing import Any

import numba
import numpy as np
import tomli_w

from ..mission.loading import GAINS_INPUT, PLANT_INPUT, VEHICLE_INPUT, LoadedMission, toml_value
from ..model.vehicle_file import gains_path_for
from ..sim.log_units import units_of
from ..sim.tables import log_columns
from ..version import __version__

#: The files of the mission as flown, by the role of the input each replaces.
FLOWN_MISSION = "mission.toml"
FLOWN_VEHICLE = "vehicle.toml"
FLOWN_GAINS = gains_path_for(Path(FLOWN_VEHICLE)).name
FLOWN_PLANT = "plant.toml"
FLOWN_NAMES = {VEHICLE_INPUT: FLOWN_VEHICLE, GAINS_INPUT: FLOWN_GAINS, PLANT_INPUT: FLOWN_PLANT}
#: Every file name this module writes into a run's folder.
PROVENANCE_FILES = (FLOWN_MISSION, FLOWN_VEHICLE, FLOWN_GAINS, FLOWN_PLANT)
#: The Parquet key-value metadata key that holds the provenance (a JSON text).
PARQUET_KEY = "maresim"
_HEADER = ("# The mission as flown by maresim {version}: every key explicit, the run's seed and gains overrides\n"
           "# applied; the vehicle and gains files beside it are copies of those read (of a Vehicle or Gains given\n"
           "# in Python: every key). `maresim run` on this file flies the same run again.\n")


def flown_files(loaded: LoadedMission) -> dict[str, bytes]:
    """The mission as flown and the input files it reads, by file name, ready to write."""
    data = toml_value(dataclasses.asdict(loaded.mission))
    data["vehicle"] = FLOWN_VEHICLE
    files = {FLOWN_NAMES[role]: file.content for role, file in loaded.inputs.items() if role in FLOWN_NAMES}
    if PLANT_INPUT in loaded.inputs:  # a [plant] vehicle file, or a dispersed plant (a sweep's run)
        data.setdefault("plant", {})["vehicle"] = FLOWN_PLANT
    text = _HEADER.format(version=__version__) + tomli_w.dumps(data)
    return {FLOWN_MISSION: text.encode("utf-8"), **files}


def provenance(loaded: LoadedMission) -> dict[str, Any]:
    """maresim's version, the seed, the numerical stack's versions, each input file's path and SHA-256 as it
    was loaded (the mission file too when the mission came from one; a Vehicle or Gains given in Python has
    no path, and the SHA-256 of the file written for it), and the unit of every column of its log."""
    return {
        "maresim": __version__, "seed": loaded.mission.seed, "python": platform.python_version(),
        "numpy": np.__version__, "numba": numba.__version__,
        "inputs": {role: {"path": str(file.path.resolve()) if file.path is not None else None, "sha256": file.sha256}
                   for role, file in loaded.inputs.items()},
        "units": units_of(log_columns(loaded.mission.sensors, loaded.mission.waves)),
    }
