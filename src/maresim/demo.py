"""The open-loop demonstration: MARES flown on thrust steps in surge, yaw and heave, with no controller.

It shows the plant as it is: slightly positively buoyant, and open-loop unstable in yaw and pitch at
speed (the Munk moment of a finless hull, docs/conventions.md), which is what the controllers of section III
are for.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from .model.packed import max_force, pack_vehicle
from .model.plant import initial_state
from .model.vehicle_file import load_vehicle
from .output_folder import OutputFolder, using
from .report.openloop_figure import plot_open_loop
from .sim.integrator import PlantSettings
from .sim.openloop import piecewise_thrust, run_thrust_schedule

#: (start time in s, thrust of port, starboard, fore, aft in N)
DEMO_SCHEDULE = (
    (5.0, (3.0, 3.0, 0.0, 0.0)),     # surge step
    (60.0, (4.0, 2.0, 0.0, 0.0)),    # yaw step: more port thrust turns to starboard
    (70.0, (3.0, 3.0, 0.0, 0.0)),
    (90.0, (3.0, 3.0, 5.0, 5.0)),    # heave step: both vertical thrusters push down
    (120.0, (0.0, 0.0, 0.0, 0.0)),   # all off: the vehicle floats up
)
DEMO_DURATION = 150.0
DEMO_START_DEPTH = 10.0


@dataclasses.dataclass(frozen=True, slots=True)
class DemoOutput:
    log_path: Path
    figure_path: Path
    rows: int
    final_position: tuple[float, float, float]


def run_open_loop_demo(out_dir: Path | OutputFolder, vehicle: str | Path = "mares") -> DemoOutput:
    """Fly :data:`DEMO_SCHEDULE` and write ``log.parquet`` and ``openloop.png`` into ``out_dir`` (locked while
    this runs; each file written atomically)."""
    loaded = load_vehicle(vehicle)
    params = pack_vehicle(loaded)
    settings = PlantSettings()
    commands = piecewise_thrust(DEMO_SCHEDULE, DEMO_DURATION, settings.control_period)
    with using(out_dir) as folder:
        log = run_thrust_schedule(params, commands, start=initial_state(position=(0.0, 0.0, DEMO_START_DEPTH)),
                                  settings=settings)
        log_path = folder.write("log.parquet", log.write_parquet)
        title = (f"{loaded.name}, open loop: surge step at 5 s, yaw step 60-70 s, heave step 90-120 s, thrust off "
                 f"at 120 s")
        figure_path = folder.write("openloop.png", lambda file: plot_open_loop(log, max_force(params), title, file))
    final = (float(log["x"][-1]), float(log["y"][-1]), float(log["z"][-1]))
    return DemoOutput(log_path=log_path, figure_path=figure_path, rows=len(log), final_position=final)
