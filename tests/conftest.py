"""Shared fixtures: the shipped vehicles and the idealised variants the invariance tests need."""

from __future__ import annotations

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
