"""Shared fixtures: the shipped vehicles and the idealised variants the invariance tests need; and the numba
cache warmed once, before the first test, by two processes at once (the closed loop and the open loop)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from maresim.model.vehicle_file import load_vehicle

DAMPING_KEYS = {
    "linear": ("X_u", "Y_v", "Z_w", "K_p", "M_q", "N_r"),
    "quadratic": ("X_uu", "Y_vv", "Z_ww", "K_pp", "M_qq", "N_rr"),
    "lift": ("Y_uv", "Z_uw"),
}

#: W = B: no net heave force.
NEUTRAL = {"rigid_body.net_buoyancy": 0.0}
#: W = B and the CG at the CB: g(eta) = 0.
NO_RESTORING = {**NEUTRAL, "rigid_body.center_of_gravity": [0.0, 0.0, 0.0]}
#: D = 0.
NO_DAMPING = {f"damping.{group}.{key}": 0.0 for group, keys in DAMPING_KEYS.items() for key in keys}


@pytest.fixture(scope="session")
def mares():
    return load_vehicle("mares")


@pytest.fixture(scope="session")
def neutral_mares():
    """MARES with W = B (CG still 0.02 m below the CB)."""
    return load_vehicle("mares", overrides=NEUTRAL)


@pytest.fixture(scope="session")
def symmetric_mares():
    """MARES with W = B and the CG at the CB: pure surge stays pure surge (the real one pitches away)."""
    return load_vehicle("mares", overrides=NO_RESTORING)


@pytest.fixture(scope="session")
def conservative_mares():
    """MARES with D = 0 and g = 0: only inertia and Coriolis remain, so kinetic energy is conserved."""
    return load_vehicle("mares", overrides={**NO_RESTORING, **NO_DAMPING})


#: What compiles maresim's kernels, in two halves flown by a process each: the closed loop (the tour, as `maresim
#: bench --cold` times it; ~75 s of CPU) and the open-loop plant (the benchmark's kernels; ~16 s). The two share
#: rk4_step and advance_control_period, of one signature in the whole suite: both processes write the same entry
#: then, each file replaced whole (numba writes a temporary and renames it), so either copy is a valid one.
WARM_UP = {
    "closed loop": "from maresim.flight.mission_run import fly\n"
                   "from maresim.mission.loading import load_mission\n"
                   "from maresim.missions import DEFAULT_MISSION\n"
                   "fly(load_mission(DEFAULT_MISSION))\n",
    "open loop": "import numpy as np\n"
                 "from maresim.model.current import CurrentProfile\n"
                 "from maresim.model.packed import pack_vehicle\n"
                 "from maresim.model.plant import initial_state\n"
                 "from maresim.model.vehicle_file import load_vehicle\n"
                 "from maresim.sim.integrator import PlantSettings\n"
                 "from maresim.sim.openloop import bare_plant_steps, piecewise_thrust, run_thrust_schedule\n"
                 "params, settings, current = pack_vehicle(load_vehicle('mares')), PlantSettings(), CurrentProfile.constant()\n"
                 "run_thrust_schedule(params, piecewise_thrust([(0.0, (3.0, 3.0, 1.0, 1.0))], 1.0, settings.control_period),"
                 " settings=settings)\n"
                 "bare_plant_steps(1, settings.step, initial_state(), np.ones(4), params, current.times, current.velocities)\n",
}


def pytest_sessionstart(session):
    """Warm the numba cache before any test runs: on a fresh clone (CI) compiling takes about a minute of CPU,
    which one process would spend in whichever test flies first. Two processes compile the two halves side by
    side; then every test (and every pytest-xdist worker, which starts after this hook of the controller) loads
    the kernels from the cache instead of compiling them: no two workers compile the same kernel at once (numba
    writes its index without a lock: two signatures of one kernel saved at once could lose one or swap their
    files). On a warm cache this costs two interpreters' start (~2 s of CPU, side by side)."""
    if hasattr(session.config, "workerinput") or session.config.option.collectonly:  # an xdist worker: warmed
        return
    processes = {name: subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        text=True, env=os.environ.copy())
                 for name, code in WARM_UP.items()}
    for name, process in processes.items():
        output, _ = process.communicate()
        if process.returncode != 0:
            raise pytest.UsageError(f"tests/conftest.py: warming the numba cache ({name}) failed:\n{output}")
