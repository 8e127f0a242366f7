"""The packed vectors the compiled loop reads: offsets that never overlap, and packs that fill every slot.

The widths below are written from the meaning of each field (a 3x3 matrix is 9 wide), not read from the
code; every offset constant of a layout must appear here, so a new field without a width fails too.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from maresim import layout as layout_module
from maresim.control import gains as G
from maresim.control.gains import load_gains, pack_controller
from maresim.layout import Layout
from maresim.model import packed as P
from maresim.navigation import contract
from maresim.model.vehicle_file import gains_path_for, load_vehicle, resolve_vehicle_path
from maresim.sim import closed_loop as C
from maresim.sim import leg_table as L

VEHICLE_WIDTHS = {
    "MASS": 1, "WEIGHT": 1, "BUOYANCY": 1, "CENTER_OF_GRAVITY": 3, "CENTER_OF_BUOYANCY": 3, "INERTIA": 9,
    "ADDED_MASS": 36, "MASS_INVERSE": 36, "LINEAR_DAMPING": 6, "QUADRATIC_DAMPING": 6, "LIFT": 2,
    "ALLOCATION": 24, "MAX_FORCE": 4, "TIME_CONSTANT": 4, "DIAMETER": 1,
}
#: A PathGains block: reference speed, K_psi, K_pd, K_id, integral bound, proximity, approach.
PATH_WIDTHS = dict.fromkeys(("SPEED", "K_PSI", "K_PD", "K_ID", "MAX_INTEGRAL", "PROXIMITY", "APPROACH"), 1)
_PATH_BLOCK = len(PATH_WIDTHS)
CONTROLLER_WIDTHS = {
    "CONTROL_PERIOD": 1, "VV_K_E": 1, "VV_MAX_W": 1, "VV_MAX_Q": 1, "VH_K_E": 1, "VH_MAX_U": 1, "VH_MAX_R": 1,
    "DZ_KP": 1, "DZ_KI": 1, "DZ_MAX_ERROR": 1, "DZ_MAX_W": 1, "PT_KP": 1, "PT_KI": 1, "PT_MAX_ERROR": 1,
    "PT_MAX_Q": 1, "BS_K_E": 1, "BS_K_ALPHA2": 1, "BS_DELTA": 3, "BS_MAX_Z": 1, "BS_MAX_THETA": 1,
    "HEADING_K_PSI": 1, "MAX_R_REF": 1, "LINE": _PATH_BLOCK, "CIRCLE": _PATH_BLOCK,
    "GOTO_K_PSI": 1, "GOTO_K_PX": 1, "GOTO_K_IX": 1, "GOTO_K_PV": 1, "GOTO_K_PY": 1, "GOTO_K_IY": 1,
    "GOTO_MAX_HOLD_SPEED": 1, "GOTO_PROXIMITY": 1, "GOTO_APPROACH": 1, "M_VERTICAL": 9, "M_HORIZONTAL": 9,
    "PINV_VERTICAL": 6, "PINV_HORIZONTAL": 6, "PT_PRIORITY_ERROR": 1,
    "GH_WEAK": 1, "GH_STRONG": 1, "GH_K_P": 1, "GH_K_PSI": 1, "GH_TURN_SPEED": 1,
    "LOS_LOOKAHEAD": 1, "ILOS_LOOKAHEAD": 1, "ILOS_KAPPA": 1,
}
#: Every leg's fields, and each mode's block (one slot each: modes, codes, metres, radians, m/s).
COMMON_LEG_FIELDS = ("VERTICAL_MODE", "HORIZONTAL_MODE", "VERTICAL_THRUST", "HORIZONTAL_THRUST", "UNTIL_TIME",
                     "UNTIL_DEPTH", "UNTIL_ARRIVED", "UNTIL_LAPS", "DATA_ADDRESS", "DATA_SIZE")
MODE_FIELDS = {
    ("vertical", "velocity"): ("W_REF", "Q_REF"), ("vertical", "heave"): ("W_REF", "PITCH"),
    ("vertical", "depth"): ("DEPTH", "PITCH", "CONTROLLER"), ("vertical", "pitch"): ("PITCH",),
    ("vertical", "external"): (), ("vertical", "yoyo"): ("PITCH", "DEPTH_MIN", "DEPTH_MAX"),
    ("horizontal", "velocity"): ("SPEED", "YAW_RATE"), ("horizontal", "heading"): ("SPEED", "HEADING"),
    ("horizontal", "line"): ("SPEED", "START_X", "START_Y", "END_X", "END_Y"),
    ("horizontal", "circle"): ("SPEED", "CENTER_X", "CENTER_Y", "RADIUS", "DIRECTION", "LAW"),
    ("horizontal", "goto"): ("SPEED", "TARGET_X", "TARGET_Y", "TOLERANCE"),
    ("horizontal", "external"): (),
    ("horizontal", "los"): ("SPEED", "START_X", "START_Y", "END_X", "END_Y", "LOOKAHEAD"),
    # the points of a path are its leg data, not in the row
    ("horizontal", "waypoints"): ("SPEED", "LAW", "JOIN"),
    ("horizontal", "rows"): ("SPEED", "LAW", "JOIN"),
}
#: The leg memory: every leg's, the vertical modes' integrals, and each horizontal mode's own.
COMMON_MEMORY_FIELDS = ("LEG_START", "START_DEPTH", "PHASE", "ARRIVED", "LAPS", "INT_Z", "INT_THETA",
                        "VERTICAL_DIRECTION")
HORIZONTAL_MEMORY_FIELDS = {"line": ("INT_PATH",), "circle": ("INT_PATH", "PROXIMITY_REACHED", "PREVIOUS_ANGLE"),
                            "goto": ("INT_X", "INT_Y", "LAW", "AXIS"),
                            "waypoints": ("SEGMENT", "INT_PATH", "CURRENT_N", "CURRENT_E", "FROM_X", "FROM_Y", "STAGE"),
                            "rows": ("SEGMENT", "INT_PATH", "CURRENT_N", "CURRENT_E", "FROM_X", "FROM_Y", "STAGE")}
#: Blocks of log columns the loop writes as base + i: each must be contiguous in LOG_COLUMNS.
LOG_BLOCKS = {
    "STATE": ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"),
    "F_PORT": ("f_port", "f_starboard", "f_fore", "f_aft"),
    "F_PORT_CMD": ("f_port_cmd", "f_starboard_cmd", "f_fore_cmd", "f_aft_cmd"),
    "CURRENT_X": ("current_x", "current_y"),
    "ESTIMATE": ("x_est", "y_est", "vx_est", "vy_est", "current_x_est", "current_y_est", "sigma_x", "sigma_y"),
    "FIX": ("fix_x", "fix_y", "fix_status", "fix_innovation", "fix_outlier"),
    "MEASURED": tuple(f"{name}_meas" for name in ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")),
    "WAVE": ("wave_u", "wave_v", "wave_w"),
}
#: The plant's state, from the model (eq. 1-4): pose, velocity through the water, the thrusters' lagged thrusts.
STATE_FIELDS = ("X", "Y", "Z", "PHI", "THETA", "PSI", "U", "V", "W", "P", "Q", "R",
                "THRUST_PORT", "THRUST_STARBOARD", "THRUST_FORE", "THRUST_AFT")


def _offsets(module, names) -> dict[str, int]:
    return {name: getattr(module, name) for name in names}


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
    assert {field.name for field in P.VehicleParams} == set(VEHICLE_WIDTHS)
    _assert_tiles(_offsets(P.VehicleParams, VEHICLE_WIDTHS), VEHICLE_WIDTHS, P.SIZE)


def test_controller_vector_fields_tile_it():
    """Catches two gains sharing a slot of the controller vector, or a block too short for its gains.

    Planted: a hand-numbered ``CIRCLE = LINE + 6`` left after the CONTROLLER layout (the circle block
    overlapping the line's) fails here and in test_controller_vector_holds_each_gain_at_its_offset.
    """
    assert {field.name for field in G.Gain} == set(CONTROLLER_WIDTHS)
    _assert_tiles(_offsets(G.Gain, CONTROLLER_WIDTHS), CONTROLLER_WIDTHS, G.CONTROLLER_SIZE)
    assert {field.name for field in G.PathGain} == set(PATH_WIDTHS)
    _assert_tiles(_offsets(G.PathGain, PATH_WIDTHS), PATH_WIDTHS, _PATH_BLOCK)
    assert G.CONTROLLER.widths == CONTROLLER_WIDTHS and G.CONTROLLER.size == G.CONTROLLER_SIZE
    assert G.PATH.widths == PATH_WIDTHS and G.PATH.size == _PATH_BLOCK


def _registered(part: str) -> dict:
    from maresim.control.vertical_modes import VERTICAL
    from maresim.guidance.registry import HORIZONTAL

    return {mode.name: mode for mode in (VERTICAL if part == "vertical" else HORIZONTAL)}


def test_every_leg_field_and_each_mode_block_tile_the_leg_row():
    """Catches two fields of a leg in one column: the fields every leg has tile the row's head, and each
    mode's own fields tile its block, after them; every registered mode is listed here."""
    from maresim.control import leg_blocks as B

    _assert_tiles(_offsets(B.LegRow, COMMON_LEG_FIELDS), dict.fromkeys(COMMON_LEG_FIELDS, 1), B.VERTICAL_BLOCK)
    listed = {key for key in MODE_FIELDS}
    registered = {(part, name) for part in ("vertical", "horizontal") for name in _registered(part)}
    assert listed == registered, "every registered mode's fields are listed in MODE_FIELDS, from their meaning"
    for part in ("vertical", "horizontal"):
        for name, mode in _registered(part).items():
            fields = MODE_FIELDS[(part, name)]
            widths = fields if isinstance(fields, dict) else dict.fromkeys(fields, 1)
            assert mode.fields.widths == widths, (part, name)
            start = B.VERTICAL_BLOCK if part == "vertical" else B.HORIZONTAL_BLOCK
            end = B.HORIZONTAL_BLOCK if part == "vertical" else L.LEG_WIDTH
            assert start + mode.fields.size <= end, (part, name)


def test_a_leg_row_holds_each_field_of_its_modes_at_its_offset():
    """Catches a mode's field packed into another's slot: a leg of every mode packed, then read back by name.

    Planted bug it catches: the circle's centre packed as (y, x)."""
    from maresim.control import vertical_modes as V
    from maresim.guidance import registry as R
    from maresim.mission.schema import Until

    records = {
        "line": R.BY_NAME["line"].record(start=(1.0, 2.0), end=(3.0, 4.0), u=0.5),
        "circle": R.BY_NAME["circle"].record(center=(5.0, 6.0), radius=7.0, direction="cw", u=0.6, law="feedforward"),
        "goto": R.BY_NAME["goto"].record(target=(8.0, 9.0), u=0.7, tolerance=1.5),
    }
    expected = {
        "line": {"SPEED": 0.5, "START_X": 1.0, "START_Y": 2.0, "END_X": 3.0, "END_Y": 4.0},
        "circle": {"SPEED": 0.6, "CENTER_X": 5.0, "CENTER_Y": 6.0, "RADIUS": 7.0, "DIRECTION": -1.0, "LAW": 1.0},
        "goto": {"SPEED": 0.7, "TARGET_X": 8.0, "TARGET_Y": 9.0, "TOLERANCE": 1.5},
    }
    depth = V.BY_NAME["depth"].record(depth=12.0, pitch_deg=3.0, controller="backstepping")
    from maresim.control.leg_blocks import HORIZONTAL_BLOCK, VERTICAL_BLOCK, LegRow

    for name, record in records.items():
        row = L.leg_row(depth, record, Until(time=5.0))
        for field, value in expected[name].items():
            assert row[HORIZONTAL_BLOCK + R.BY_NAME[name].fields.offsets[field]] == value, (name, field)
        assert row[LegRow.HORIZONTAL_MODE] == R.HORIZONTAL_CODES[name] and row[LegRow.UNTIL_TIME] == 5.0
        vertical = V.DEPTH_FIELDS.offsets
        assert row[VERTICAL_BLOCK + vertical["DEPTH"]] == 12.0
        assert row[VERTICAL_BLOCK + vertical["CONTROLLER"]] == 1.0
        assert row[VERTICAL_BLOCK + vertical["PITCH"]] == pytest.approx(np.radians(3.0), rel=1e-15)


def test_leg_memory_tiles_its_blocks():
    """Catches two entries of the leg memory in one slot: every leg's entries and the vertical integrals
    tile the head, each horizontal mode's memory fits its block."""
    from maresim.control import leg_blocks as B

    _assert_tiles(_offsets(B.Memory, COMMON_MEMORY_FIELDS), dict.fromkeys(COMMON_MEMORY_FIELDS, 1),
                  B.HORIZONTAL_MEMORY_BLOCK)
    for name, fields in HORIZONTAL_MEMORY_FIELDS.items():
        memory = _registered("horizontal")[name].memory
        assert tuple(memory.widths) == fields
        assert B.HORIZONTAL_MEMORY_BLOCK + memory.size <= B.MEMORY_SIZE == C.MEMORY_SIZE


@pytest.mark.parametrize("fields, layout", [(C.Settings, C.SETTINGS), (contract.Tuning, contract.TUNING),
                                            (C.Run, C.RUN)])
def test_settings_fields_tile_their_vectors(fields, layout):
    """Catches two entries of the run settings (or of the estimator's tuning within them, or of the run's vector)
    in one slot."""
    names = [field.name for field in fields]
    assert names == list(layout.widths)
    _assert_tiles(_offsets(fields, names), {name: layout.widths[name] for name in names}, layout.size)


def test_the_plant_state_is_the_models_order():
    """The plant's state layout holds the pose, the velocity through the water and the thrusts in the model's order
    (eq. 1-4), the log's true state is its first 12 fields, and the plant's vector is as long. Planted bug it catches:
    PHI and THETA swapped in State (the kernels would read the pitch as the roll)."""
    from maresim.model.plant import STATE_SIZE
    from maresim.model.state import State

    assert [field.name for field in State] == list(STATE_FIELDS) and [int(field) for field in State] == list(range(16))
    assert STATE_SIZE == len(STATE_FIELDS)
    assert [name.upper() for name in C.LOG_COLUMNS[C.Column.STATE:C.Column.STATE + 12]] == list(STATE_FIELDS[:12])


def test_log_columns_are_unique_and_blocks_contiguous():
    """Catches a column written at base + i that is not the i-th of its block (a value in the wrong column)."""
    assert len(set(C.LOG_COLUMNS)) == len(C.LOG_COLUMNS) == C.LOG_WIDTH
    columns = C.LOG_COLUMNS + C.MEASURED_COLUMNS + C.WAVE_COLUMNS
    for field in C.Column:  # a field of one slot is its column, named as it is
        if field.name not in LOG_BLOCKS:
            assert columns[field].lower() == field.name.lower(), field
    for base, names in LOG_BLOCKS.items():
        start = C.Column[base]
        assert columns[start:start + len(names)] == names, base


class _Recorder(np.ndarray):
    """A float array that counts the writes of every slot (each __setitem__ adds one to the slots it touches)."""

    def __setitem__(self, key, value):
        counts = self.writes
        counts[np.arange(counts.size)[key]] += 1
        super().__setitem__(key, value)


class _RecordingNumpy:
    """numpy, but ``empty``, ``full`` and ``zeros`` return a _Recorder filled with NaN (so an unwritten slot
    stays NaN)."""

    def __getattr__(self, name):
        return getattr(np, name)

    @staticmethod
    def _new(size, *args, **kwargs):
        array = np.full(size, np.nan).view(_Recorder)
        array.writes = np.zeros(size, dtype=int)
        return array

    empty = full = zeros = _new


@pytest.mark.parametrize("name", ["mares", "remus100"])
def test_packs_write_every_slot_exactly_once(monkeypatch, name):
    """pack_vehicle and pack_controller set each slot once: none left unset (NaN), none set twice.

    Catches a field the pack forgets (the kernels would read a default 0 or garbage) and two fields
    packed over each other, or a slot written again after the pack. Both go through Layout.pack, whose
    vector (and every later write to it) is recorded. Planted: pack_controller writing the circle's
    PATH block again at CIRCLE - 1 after the pack fails here (slots 30-36 written twice).
    """
    vehicle = load_vehicle(name)
    gains = load_gains(gains_path_for(resolve_vehicle_path(name)))
    monkeypatch.setattr(layout_module, "np", _RecordingNumpy())
    monkeypatch.setattr(G, "np", _RecordingNumpy())
    for packed in (P.pack_vehicle(vehicle), pack_controller(vehicle, gains)):
        assert isinstance(packed, _Recorder)
        assert np.all(np.isfinite(np.asarray(packed))), np.flatnonzero(~np.isfinite(np.asarray(packed)))
        assert np.all(packed.writes == 1), np.flatnonzero(packed.writes != 1)


#: Where each gain of the gains file must be read in the controller vector: {offset name: (section, key)};
#: the path blocks are checked slot by slot with PATH_KEYS, the reduced models in the test.
CONTROLLER_GAINS = {
    "CONTROL_PERIOD": ("loop", "control_period"),
    "VV_K_E": ("velocity_vertical", "k_e"), "VV_MAX_W": ("velocity_vertical", "max_error_w"),
    "VV_MAX_Q": ("velocity_vertical", "max_error_q"),
    "VH_K_E": ("velocity_horizontal", "k_e"), "VH_MAX_U": ("velocity_horizontal", "max_error_u"),
    "VH_MAX_R": ("velocity_horizontal", "max_error_r"),
    "DZ_KP": ("depth_pi", "K_pz"), "DZ_KI": ("depth_pi", "K_iz"), "DZ_MAX_ERROR": ("depth_pi", "max_error_z"),
    "DZ_MAX_W": ("depth_pi", "max_w_ref"),
    "PT_KP": ("pitch_pi", "K_ptheta"), "PT_KI": ("pitch_pi", "K_itheta"),
    "PT_MAX_ERROR": ("pitch_pi", "max_error_theta"), "PT_MAX_Q": ("pitch_pi", "max_q_ref"),
    "BS_K_E": ("depth_backstepping", "k_e"), "BS_K_ALPHA2": ("depth_backstepping", "k_alpha2"),
    "BS_DELTA": ("depth_backstepping", "delta"), "BS_MAX_Z": ("depth_backstepping", "max_error_z"),
    "BS_MAX_THETA": ("depth_backstepping", "max_error_theta"),
    "LOS_LOOKAHEAD": ("los", "lookahead"), "ILOS_LOOKAHEAD": ("ilos", "lookahead"), "ILOS_KAPPA": ("ilos", "kappa"),
    "HEADING_K_PSI": ("heading", "K_psi"), "MAX_R_REF": ("heading", "max_r_ref"),
    "GOTO_K_PSI": ("goto", "K_psi"), "GOTO_K_PX": ("goto", "K_px"), "GOTO_K_IX": ("goto", "K_ix"),
    "GOTO_K_PV": ("goto", "K_pv"), "GOTO_K_PY": ("goto", "K_py"), "GOTO_K_IY": ("goto", "K_iy"),
    "GOTO_MAX_HOLD_SPEED": ("goto", "max_hold_speed"), "GOTO_PROXIMITY": ("goto", "proximity_distance"),
    "GOTO_APPROACH": ("goto", "approach_distance"),
    "GH_WEAK": ("goto_hold", "weak_current"), "GH_STRONG": ("goto_hold", "strong_current"),
    "GH_K_P": ("goto_hold", "K_p"), "GH_K_PSI": ("goto_hold", "K_psi"), "GH_TURN_SPEED": ("goto_hold", "turn_speed"),
}
PATH_KEYS = {
    "SPEED": "reference_speed", "K_PSI": "K_psi", "K_PD": "K_pd", "K_ID": "K_id",
    "MAX_INTEGRAL": "max_integral_term", "PROXIMITY": "proximity_distance", "APPROACH": "approach_distance",
}


def _distinct_gains(gains):
    """``gains`` with every number replaced by a different one (so a gain read from another's slot shows)."""
    counter = iter(range(1, 1000))
    sections = {}
    for section in dataclasses.fields(gains):
        part = getattr(gains, section.name)
        values = {}
        for field in dataclasses.fields(part):
            value = getattr(part, field.name)
            values[field.name] = (tuple(0.01 * next(counter) for _ in value) if isinstance(value, tuple)
                                  else 0.01 * next(counter))
        sections[section.name] = dataclasses.replace(part, **values)
    return dataclasses.replace(gains, **sections)


@pytest.mark.parametrize("name", ["mares", "remus100"])
def test_controller_vector_holds_each_gain_at_its_offset(name):
    """Each slot of the controller vector holds the gain the kernels read there, by name, and every slot is
    checked.

    Catches gains packed into the wrong field or read from the wrong offset. Planted, each fails here:
    the line and circle PATH blocks swapped in pack_controller (only this test sees it, every slot still
    written once); the circle's block written again at CIRCLE - 1 after the pack (also fails
    test_packs_write_every_slot_exactly_once); a hand-numbered ``CIRCLE = LINE + 6`` (also fails
    test_controller_vector_fields_tile_it).
    """
    vehicle = load_vehicle(name)
    gains = _distinct_gains(load_gains(gains_path_for(resolve_vehicle_path(name))))
    ctrl = pack_controller(vehicle, gains)
    checked = np.zeros(G.CONTROLLER_SIZE, dtype=int)

    def expect(offset, value):
        value = np.ravel(value)
        assert ctrl[offset:offset + value.size].tolist() == value.tolist(), offset
        checked[offset:offset + value.size] += 1

    for constant, (section, key) in CONTROLLER_GAINS.items():
        expect(G.Gain[constant], getattr(getattr(gains, section), key))
    for block, section in (("LINE", gains.line), ("CIRCLE", gains.circle)):
        for constant, key in PATH_KEYS.items():
            expect(G.Gain[block] + G.PathGain[constant], getattr(section, key))
    expect(G.Gain.PT_PRIORITY_ERROR, np.radians(gains.pitch_pi.priority_error_deg))
    vertical_mass, vertical_pinv = G.reduced_model(vehicle, (0, 2, 4), G.VERTICAL_THRUSTERS)
    horizontal_mass, horizontal_pinv = G.reduced_model(vehicle, (0, 1, 5), G.HORIZONTAL_THRUSTERS)
    for constant, matrix in (("M_VERTICAL", vertical_mass), ("M_HORIZONTAL", horizontal_mass),
                             ("PINV_VERTICAL", vertical_pinv), ("PINV_HORIZONTAL", horizontal_pinv)):
        expect(G.Gain[constant], matrix)
    assert np.all(checked == 1), np.flatnonzero(checked != 1)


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


def test_the_estimators_log_blocks_are_the_logs_columns():
    """The estimator writes the fixes and the estimate into blocks of a log row by its own layouts: they must
    be the log's columns, in the order the docs give them (README "The main job"; the log's names are derived
    from those layouts, so the order is checked against the documented one). Planted bug it catches: sigma_x
    and sigma_y swapped in EstimateLog (the log would name the x variance sigma_y)."""
    from maresim.navigation.estimator import ESTIMATE_LOG, FIX_LOG

    fix_columns = C.LOG_COLUMNS[C.Column.FIX:C.Column.FIX + FIX_LOG.size]
    assert fix_columns == ("fix_x", "fix_y", "fix_status", "fix_innovation", "fix_outlier")
    estimate_columns = C.LOG_COLUMNS[C.Column.ESTIMATE:C.Column.ESTIMATE + ESTIMATE_LOG.size]
    assert estimate_columns == ("x_est", "y_est", "vx_est", "vy_est", "current_x_est", "current_y_est", "sigma_x",
                                "sigma_y")
