"""Vehicle files: the shipped ones load; broken ones are refused with a message naming key, value and rule."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from maresim.errors import InputError
from maresim.model.vehicle import mass_matrix
from maresim.model.vehicle_file import builtin_vehicles, load_vehicle

MARES_TEXT = (Path(__file__).parents[1] / "src/maresim/model/data/mares.toml").read_text()
#: The inertia matrix as mares.toml writes it (three rows on their own lines).
_INERTIA_AT = MARES_TEXT.index("inertia = [") + len("inertia = ")
INERTIA = MARES_TEXT[_INERTIA_AT:MARES_TEXT.index("\n]", _INERTIA_AT) + 2]

# (case, text replaced in mares.toml, replacement, the message after "<file>: ")
INVALID = [
    ("mass_negative", "mass = 32.2 ", "mass = -32.2 ",
     "rigid_body.mass = -32.2: must be > 0"),
    ("mass_zero", "mass = 32.2 ", "mass = 0.0 ",
     "rigid_body.mass = 0.0: must be > 0"),
    ("not_a_number", "mass = 32.2 ", 'mass = "heavy" ',
     "rigid_body.mass = 'heavy': must be a number"),
    ("nan", "X_u = -1.66 ", "X_u = nan ",
     "damping.linear.X_u = nan: must be a finite number (not nan or inf)"),
    ("infinite", "Y_vv = -133.0 ", "Y_vv = -inf ",
     "damping.quadratic.Y_vv = -inf: must be a finite number (not nan or inf)"),
    ("unknown_key", "[damping.lift]", "[damping.lift]\nM_uw = -1.0",
     "damping.lift.M_uw: unknown key (allowed here: Y_uv, Z_uw)"),
    ("missing_key", "K_pdot = -0.04 ", "# K_pdot removed ",
     "added_mass.K_pdot: missing (required)"),
    ("positive_damping", "N_r = -1.35 ", "N_r = 1.35 ",
     "damping.linear.N_r = 1.35: must be <= 0"),
    ("zero_direction", 'name = "fore"                    # vertical: heave and pitch\nposition = [0.50, 0.0, 0.0]\n'
     "direction = [0.0, 0.0, 1.0]",
     'name = "fore"\nposition = [0.50, 0.0, 0.0]\ndirection = [0.0, 0.0, 0.0]',
     "thrusters[2].direction = [0.0, 0.0, 0.0]: must not be zero"),
    ("direction_not_unit", "direction = [1.0, 0.0, 0.0]      # unit vector of positive thrust",
     "direction = [2.0, 0.0, 0.0]",
     "thrusters[0].direction = [2.0, 0.0, 0.0]: must be a unit vector (its length is 2, allowed 1 +- 1e-06)"),
    ("max_force_zero", "max_force = 21.5                 # N, saturation in both directions", "max_force = 0.0",
     "thrusters[0].max_force = 0.0: must be > 0"),
    ("negative_lag", "time_constant = 0.0              # s, first-order lag", "time_constant = -0.1 #",
     "thrusters[0].time_constant = -0.1: must be >= 0"),
    ("mass_matrix_not_positive", "X_udot = -1.04 ", "X_udot = 40.0 ",
     "rigid_body.mass and added_mass: the mass matrix M = M_RB + M_A is not positive definite "
     "(smallest eigenvalue -7.828); added-mass derivatives are negative under SNAME signs"),
    ("added_mass_not_symmetric", "Y_rdot = 0.0 ", "Y_rdot = 1.5 ",
     "added_mass.Y_rdot = 1.5 and added_mass.N_vdot = 0.0: must be equal (M_A is symmetric for a body in an "
     "ideal fluid)"),
    ("inertia_not_symmetric", "[0.13, 0.0, 0.0],", "[0.13, 0.2, 0.0],",
     "rigid_body.inertia = [[0.13, 0.2, 0.0], [0.0, 3.7, 0.0], [0.0, 0.0, 3.7]]: must be symmetric"),
    ("inertia_wrong_shape", "[0.0, 0.0, 3.7],", "",
     "rigid_body.inertia = [[0.13, 0.0, 0.0], [0.0, 3.7, 0.0]]: must be a 3x3 matrix (a list of 3 rows of 3 numbers)"),
    ("vector_wrong_length", "center_of_gravity = [0.0, 0.0, 0.02]", "center_of_gravity = [0.0, 0.02]",
     "rigid_body.center_of_gravity = [0.0, 0.02]: must be a list of 3 numbers"),
    ("duplicate_thruster", 'name = "aft"', 'name = "fore"',
     "thrusters: the names are port, starboard, fore, fore; need exactly one each of port, starboard, fore, aft"),
    ("unknown_thruster", 'name = "aft"', 'name = "bow"',
     "thrusters[3].name = 'bow': must be one of 'port', 'starboard', 'fore' or 'aft'"),
    ("negative_rated_depth", "rated_depth = 100.0 ", "rated_depth = -5.0 ",
     "limits.rated_depth = -5.0: must be > 0"),
    ("toml_syntax", "mass = 32.2 ", "mass = = 32.2 ",
     "not valid TOML: Invalid value (at line 20, column 8)"),
    # physically absurd numbers, once accepted (a vehicle that cannot move "completed" its mission)
    ("empty_name", 'name = "MARES"', 'name = ""',
     "vehicle.name = '': must not be empty"),
    ("mass_absurdly_small", "mass = 32.2 ", "mass = 1e-300 ",
     "rigid_body.mass = 1e-300: must be in [0.1, 100,000] kg (from a hand-launched AUV to the largest UUV)"),
    ("length_absurd", "length = 1.5 ", "length = 1e-300 ",
     "vehicle.length = 1e-300: must be in [0.1, 100] m (from a hand-launched AUV to the largest UUV)"),
    ("diameter_absurd", "diameter = 0.20 ", "diameter = 1e300 ",
     "vehicle.diameter = 1e+300: must be in [0.01, 20] m (from a hand-launched AUV to the largest UUV)"),
    ("max_force_absurdly_small", "max_force = 21.5                 # N, saturation in both directions",
     "max_force = 1e-300",
     "thrusters[0].max_force = 1e-300: must be in [0.01, 100,000] N (below 0.01 N a thruster cannot move even the "
     "smallest AUV)"),
    ("lag_absurd", "time_constant = 0.0              # s, first-order lag", "time_constant = 1e6 #",
     "thrusters[0].time_constant = 1000000.0: must be in [0, 10] s (a thruster responds within seconds)"),
    ("top_speed_absurd", "top_speed = 1.46 ", "top_speed = 1e300 ",
     "limits.top_speed = 1e+300: must be in (0, 20] m/s (no AUV is faster through the water)"),
    ("rated_depth_absurd", "rated_depth = 100.0 ", "rated_depth = 1e308 ",
     "limits.rated_depth = 1e+308: must be in (0, 11,000] m (down to the deepest ocean)"),
    ("net_buoyancy_beyond_the_weight", "net_buoyancy = 3.0 ", "net_buoyancy = 400.0 ",
     "rigid_body.net_buoyancy = 400.0: must be in [-315.882, 315.882] N (B - W within the weight m g: neither "
     "weightless in water nor displacing twice its weight)"),
    ("center_of_buoyancy_outside", "center_of_buoyancy = [0.0, 0.0, 0.0]", "center_of_buoyancy = [0.0, 0.0, -5.0]",
     "rigid_body.center_of_buoyancy = [0.0, 0.0, -5.0]: must lie within the vehicle's length (1.5 m) of the body "
     "origin (the centre of buoyancy)"),
    ("thruster_outside", "position = [-0.70, 0.10, 0.0]", "position = [-70.0, 0.10, 0.0]",
     "thrusters[1].position = [-70.0, 0.1, 0.0]: must lie within the vehicle's length (1.5 m) of the body origin "
     "(the centre of buoyancy)"),
    ("inertia_of_no_body", "[0.0, 0.0, 3.7],", "[0.0, 0.0, 8.0],",
     "rigid_body.inertia = [[0.13, 0.0, 0.0], [0.0, 3.7, 0.0], [0.0, 0.0, 8.0]]: its principal moments 0.13, 3.7, 8 "
     "kg m^2 break I1 + I2 >= I3, which the inertia of every real body obeys"),
    ("inertia_too_large", INERTIA, "[[80.0, 0.0, 0.0], [0.0, 80.0, 0.0], [0.0, 0.0, 80.0]]",
     "rigid_body.inertia = [[80.0, 0.0, 0.0], [0.0, 80.0, 0.0], [0.0, 0.0, 80.0]]: its largest principal moment 80 "
     "kg m^2 exceeds mass x (length^2 + diameter^2) = 73.74 kg m^2 (no part of the vehicle is that far from the "
     "origin)"),
]


@pytest.mark.parametrize("case, old, new, message", INVALID, ids=[case[0] for case in INVALID])
def test_invalid_vehicle_file_is_refused_with_its_message(tmp_path, case, old, new, message):
    assert old in MARES_TEXT, f"fixture {case}: the text to replace is not in mares.toml"
    path = tmp_path / f"{case}.toml"
    path.write_text(MARES_TEXT.replace(old, new, 1))
    with pytest.raises(InputError) as caught:
        load_vehicle(path)
    assert str(caught.value) == f"{path}: {message}"


def test_several_problems_are_reported_together(tmp_path):
    path = tmp_path / "two.toml"
    path.write_text(MARES_TEXT.replace("mass = 32.2 ", "mass = -1.0 ").replace("N_r = -1.35 ", "N_r = 2.0 "))
    with pytest.raises(InputError) as caught:
        load_vehicle(path)
    assert caught.value.problems == ["rigid_body.mass = -1.0: must be > 0", "damping.linear.N_r = 2.0: must be <= 0"]


def test_unknown_vehicle_name_lists_the_builtins():
    with pytest.raises(InputError, match=r"unknown vehicle 'nautilus': not a built-in vehicle \(mares, remus100\)"):
        load_vehicle("nautilus")


def test_override_of_a_missing_key_is_refused():
    with pytest.raises(InputError, match=r"override 'rigid_body.masss': rigid_body.masss does not exist in the file"):
        load_vehicle("mares", overrides={"rigid_body.masss": 30.0})


def test_override_is_validated_like_the_file():
    with pytest.raises(InputError, match=r"thrusters\[1\].max_force = -3: must be > 0"):
        load_vehicle("mares", overrides={"thrusters[1].max_force": -3})


def test_override_changes_only_its_value(mares):
    heavier = load_vehicle("mares", overrides={"rigid_body.mass": 35.0, "thrusters[2].time_constant": 0.2})
    assert heavier.rigid_body.mass == 35.0
    assert heavier.thrusters[2].time_constant == 0.2
    assert heavier.added_mass == mares.added_mass
    assert heavier.thrusters[0] == mares.thrusters[0]


@pytest.mark.parametrize("name", sorted(builtin_vehicles()))
def test_shipped_vehicle_loads_with_symmetric_positive_definite_mass_matrix(name):
    vehicle = load_vehicle(name)
    matrix = mass_matrix(vehicle)
    assert np.abs(matrix - matrix.T).max() <= 1e-12 * np.abs(matrix).max()
    assert np.linalg.eigvalsh(matrix).min() > 0.1
    assert [t.name for t in vehicle.thrusters_in_order()] == ["port", "starboard", "fore", "aft"]


def test_mares_numbers_are_those_of_the_model_notes(mares):
    assert mares.rigid_body.mass == 32.2
    assert mares.rigid_body.buoyancy - mares.rigid_body.weight == pytest.approx(3.0)
    assert mares.damping.quadratic.X_uu == -19.0
    assert mares.limits.rated_depth == 100.0
    assert all(t.max_force == 21.5 for t in mares.thrusters)


def test_a_folder_is_refused_as_a_vehicle_file(tmp_path):
    folder = tmp_path / "mares.toml"
    folder.mkdir()
    with pytest.raises(InputError) as caught:
        load_vehicle(folder)
    assert str(caught.value) == f"{folder}: is a folder, not a vehicle file"


def test_a_vehicle_that_cannot_push_is_refused_on_every_thruster(tmp_path):
    """max_force = 1e-300 on all four: the mission "completed" with a vehicle that never moved."""
    path = tmp_path / "weak.toml"
    path.write_text(MARES_TEXT.replace("max_force = 21.5", "max_force = 1e-300"))
    with pytest.raises(InputError) as caught:
        load_vehicle(path)
    assert caught.value.problems == [
        f"thrusters[{i}].max_force = 1e-300: must be in [0.01, 100,000] N (below 0.01 N a thruster cannot move even "
        f"the smallest AUV)" for i in range(4)]


@pytest.mark.parametrize("old, new, pair", [
    ("position = [-0.70, -0.10, 0.0]", "position = [-0.70, 0.10, 0.0]", "port and starboard cannot control surge and "
     "yaw independently (their allocation on those axes, [[1.0, 1.0], [-0.1, -0.1]], is singular)"),
    ("position = [-0.50, 0.0, 0.0]", "position = [0.50, 0.0, 0.0]", "fore and aft cannot control heave and pitch "
     "independently (their allocation on those axes, [[1.0, 1.0], [-0.5, -0.5]], is singular)"),
], ids=["stern_pair_on_one_line", "vertical_pair_at_one_point"])
def test_a_thruster_pair_that_cannot_control_its_axes_is_refused(tmp_path, old, new, pair):
    """The controllers steer yaw with the stern pair's difference and pitch with the vertical pair's; two
    thrusters at one place give no difference. The closed form: the columns [d; r x d] of the pair coincide."""
    path = tmp_path / "blind.toml"
    path.write_text(MARES_TEXT.replace(old, new, 1))
    with pytest.raises(InputError) as caught:
        load_vehicle(path)
    assert caught.value.problems == [
        "thrusters: the allocation matrix P has rank 3, need 4 (some thrusters push the same way from the same line)",
        f"thrusters: {pair}: the controllers need both",
    ]


def test_the_shipped_vehicles_are_plausible_and_controllable():
    """Every number of mares and remus100 within its range, both pairs controllable: no rule refuses them."""
    from maresim.model.vehicle_file import physical_problems

    for name in builtin_vehicles():
        assert physical_problems(load_vehicle(name)) == []
