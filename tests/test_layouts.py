"""The packed vectors the compiled loop reads: offsets that never overlap, and packs that fill every slot.

The widths below are written from the meaning of each field (a 3x3 matrix is 9 wide), not read from the
code; every offset constant of a layout must appear here, so a new field without a width fails too.
"""

from __future__ import annotations

import numpy as np
import pytest

from maresim.control import gains as G
from maresim.control.gains import load_gains, pack_controller
from maresim.layout import Layout
from maresim.model import packed as P
from maresim.model.vehicle_file import gains_path_for, load_vehicle, resolve_vehicle_path
from maresim.sim import closed_loop as C
from maresim.sim import leg_table as L

VEHICLE_WIDTHS = {
    "MASS": 1, "WEIGHT": 1, "BUOYANCY": 1, "CENTER_OF_GRAVITY": 3, "CENTER_OF_BUOYANCY": 3, "INERTIA": 9,
    "ADDED_MASS": 36, "MASS_INVERSE": 36, "LINEAR_DAMPING": 6, "QUADRATIC_DAMPING": 6, "LIFT": 2,
    "ALLOCATION": 24, "MAX_FORCE": 4, "TIME_CONSTANT": 4, "DIAMETER": 1,
}
_PATH_BLOCK = 7  # PathGains: reference speed, K_psi, K_pd, K_id, integral bound, proximity, approach
CONTROLLER_WIDTHS = {
    "CONTROL_PERIOD": 1, "VV_K_E": 1, "VV_MAX_W": 1, "VV_MAX_Q": 1, "VH_K_E": 1, "VH_MAX_U": 1, "VH_MAX_R": 1,
    "DZ_KP": 1, "DZ_KI": 1, "DZ_MAX_ERROR": 1, "DZ_MAX_W": 1, "PT_KP": 1, "PT_KI": 1, "PT_MAX_ERROR": 1,
    "PT_MAX_Q": 1, "BS_K_E": 1, "BS_K_ALPHA2": 1, "BS_DELTA": 3, "BS_MAX_Z": 1, "BS_MAX_THETA": 1,
    "HEADING_K_PSI": 1, "MAX_R_REF": 1, "LINE": _PATH_BLOCK, "CIRCLE": _PATH_BLOCK,
    "GOTO_K_PSI": 1, "GOTO_K_PX": 1, "GOTO_K_IX": 1, "GOTO_K_PV": 1, "GOTO_K_PY": 1, "GOTO_K_IY": 1,
    "GOTO_MAX_HOLD_SPEED": 1, "GOTO_PROXIMITY": 1, "GOTO_APPROACH": 1, "M_VERTICAL": 9, "M_HORIZONTAL": 9,
    "PINV_VERTICAL": 6, "PINV_HORIZONTAL": 6, "PT_PRIORITY_ERROR": 1,
}
LEG_WIDTHS = {name: 1 for name in (
    "VERTICAL_MODE", "DEPTH_CONTROLLER", "HORIZONTAL_MODE", "CIRCLE_LAW", "W_REF", "Q_REF", "DEPTH", "PITCH",
    "SPEED", "YAW_RATE", "HEADING", "POINT_X", "POINT_Y", "END_X", "END_Y", "RADIUS", "DIRECTION", "TOLERANCE",
    "UNTIL_TIME", "UNTIL_DEPTH", "UNTIL_ARRIVED", "UNTIL_LAPS", "VERTICAL_THRUST", "HORIZONTAL_THRUST")}
#: Blocks of log columns the loop writes as base + i: each must be contiguous in LOG_COLUMNS.
LOG_BLOCKS = {
    "C_X": ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"),
    "C_F_PORT": ("f_port", "f_starboard", "f_fore", "f_aft"),
    "C_F_PORT_CMD": ("f_port_cmd", "f_starboard_cmd", "f_fore_cmd", "f_aft_cmd"),
    "C_CURRENT_X": ("current_x", "current_y"),
    "C_X_EST": ("x_est", "y_est", "vx_est", "vy_est", "current_x_est", "current_y_est", "sigma_x", "sigma_y"),
    "C_FIX_X": ("fix_x", "fix_y"),
}


def _offsets(module, names) -> dict[str, int]:
    return {name: getattr(module, name) for name in names}


def _declared(module, prefix: str = "", exclude: tuple[str, ...] = ()) -> set[str]:
    """Upper-case integer constants of ``module`` starting with ``prefix``, less ``exclude``."""
    return {name for name, value in vars(module).items()
            if name.isupper() and name.startswith(prefix) and isinstance(value, int) and not isinstance(value, bool)
            and name not in exclude}


def _assert_tiles(offsets: dict[str, int], widths: dict[str, int], size: int) -> None:
    """Every slot of [0, size) belongs to exactly one field."""
    owner = np.full(size, -1)
    for index, (name, offset) in enumerate(offsets.items()):
        span = slice(offset, offset + widths[name])
        assert offset + widths[name] <= size, f"{name} runs past the end ({size})"
        assert np.all(owner[span] == -1), f"{name} overlaps {[list(offsets)[i] for i in owner[span] if i >= 0]}"
        owner[span] = index
    assert np.all(owner >= 0), f"slots owned by no field: {np.flatnonzero(owner < 0).tolist()}"


def test_vehicle_vector_fields_tile_it():
    """Catches two vehicle parameters packed into one slot (one overwrites the other) or a gap."""
    assert _declared(P, exclude=("SIZE",)) == set(VEHICLE_WIDTHS)
    _assert_tiles(_offsets(P, VEHICLE_WIDTHS), VEHICLE_WIDTHS, P.SIZE)


def test_controller_vector_fields_tile_it():
    """Catches two gains sharing a slot of the controller vector, or a block too short for its gains."""
    excluded = ("CONTROLLER_SIZE", *(name for name in dir(G) if name.startswith("PATH_")))
    declared = {name for name in _declared(G, exclude=excluded) if not name.endswith(("_DOF", "_THRUSTERS"))}
    assert declared == set(CONTROLLER_WIDTHS)
    _assert_tiles(_offsets(G, CONTROLLER_WIDTHS), CONTROLLER_WIDTHS, G.CONTROLLER_SIZE)
    assert sorted(getattr(G, name) for name in dir(G) if name.startswith("PATH_")) == list(range(_PATH_BLOCK))


def test_leg_table_columns_tile_a_row():
    """Catches two leg fields stored in one column of the leg table."""
    modes = tuple(name for name in dir(L) if name.startswith(("V_", "H_")))
    assert _declared(L, exclude=("LEG_WIDTH", *modes)) == set(LEG_WIDTHS)
    _assert_tiles(_offsets(L, LEG_WIDTHS), LEG_WIDTHS, L.LEG_WIDTH)


@pytest.mark.parametrize("prefix, size_name", [("M_", "MEMORY_SIZE"), ("S_", "SETTINGS_SIZE")])
def test_memory_and_settings_fields_tile_their_vectors(prefix, size_name):
    """Catches two entries of the leg memory (or of the run settings) in one slot."""
    names = _declared(C, prefix)
    _assert_tiles(_offsets(C, names), dict.fromkeys(names, 1), getattr(C, size_name))


def test_log_columns_are_unique_and_blocks_contiguous():
    """Catches a column written at base + i that is not the i-th of its block (a value in the wrong column)."""
    assert len(set(C.LOG_COLUMNS)) == len(C.LOG_COLUMNS) == C.LOG_WIDTH
    for base, names in LOG_BLOCKS.items():
        start = getattr(C, base)
        assert C.LOG_COLUMNS[start:start + len(names)] == names, base


class _Recorder(np.ndarray):
    """A float array that counts the writes of every slot (each __setitem__ adds one to the slots it touches)."""

    def __setitem__(self, key, value):
        counts = self.writes
        counts[np.arange(counts.size)[key]] += 1
        super().__setitem__(key, value)


class _RecordingNumpy:
    """numpy, but ``full`` and ``zeros`` return a _Recorder filled with NaN (so an unwritten slot stays NaN)."""

    def __getattr__(self, name):
        return getattr(np, name)

    @staticmethod
    def _new(size, *args, **kwargs):
        array = np.full(size, np.nan).view(_Recorder)
        array.writes = np.zeros(size, dtype=int)
        return array

    full = zeros = _new


@pytest.mark.parametrize("name", ["mares", "remus100"])
def test_packs_write_every_slot_exactly_once(monkeypatch, name):
    """pack_vehicle and pack_controller set each slot once: none left unset (NaN), none set twice.

    Catches a field the pack forgets (the kernels would read a default 0 or garbage) and two fields
    packed over each other. The vehicle goes through Layout.pack, which checks that itself.
    """
    vehicle = load_vehicle(name)
    gains = load_gains(gains_path_for(resolve_vehicle_path(name)))
    assert np.all(np.isfinite(P.pack_vehicle(vehicle)))
    monkeypatch.setattr(G, "np", _RecordingNumpy())
    packed = pack_controller(vehicle, gains)
    assert np.all(np.isfinite(np.asarray(packed))), np.flatnonzero(~np.isfinite(np.asarray(packed)))
    assert np.all(packed.writes == 1), np.flatnonzero(packed.writes != 1)


def test_layout_pack_takes_every_field_once_at_its_width():
    """Catches a pack that accepts a forgotten field, a misspelt one, or a value of the wrong size."""
    layout = Layout("demo", A=1, B=3)
    assert layout.pack(A=1.0, B=[2.0, 3.0, 4.0]).tolist() == [1.0, 2.0, 3.0, 4.0]
    assert layout.offsets == {"A": 0, "B": 1} and layout.size == 4
    for values, message in ((dict(A=1.0), "missing fields \\['B'\\]"),
                            (dict(A=1.0, B=[1, 2, 3], C=0.0), "unknown fields \\['C'\\]"),
                            (dict(A=1.0, B=[1, 2]), "B has 2 values, its width is 3")):
        with pytest.raises(ValueError, match=message):
            layout.pack(**values)
    assert layout.view(layout.pack(A=5.0, B=[1, 2, 3]))["A"] == 5.0
