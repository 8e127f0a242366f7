"""Plant perturbation: each scale group multiplies its own numbers and nothing else."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from maresim.errors import InputError
from maresim.mission.schema import Scale
from maresim.model.perturbation import SCALE_GROUPS, scale_factors, scaled_vehicle
from maresim.model.vehicle import Vehicle, added_mass_matrix, mass_matrix
from maresim.model.vehicle_file import load_vehicle

#: Which numbers of a vehicle (flattened key paths) each group multiplies.
GROUP_KEYS = {
    "mass": lambda key: key == "rigid_body.mass",
    "inertia": lambda key: key.startswith("rigid_body.inertia"),
    "added_mass": lambda key: key.startswith("added_mass."),
    "linear_damping": lambda key: key.startswith("damping.linear."),
    "quadratic_damping": lambda key: key.startswith("damping.quadratic."),
    "lift": lambda key: key.startswith("damping.lift."),
    "buoyancy": lambda key: key == "rigid_body.net_buoyancy",
    "thrust": lambda key: False,
}


def numbers(vehicle: Vehicle) -> dict[str, float]:
    """Every number of a vehicle by its key path, e.g. ``rigid_body.inertia[1][1]``."""
    found: dict[str, float] = {}

    def walk(prefix: str, value):
        if isinstance(value, dict):
            for key, item in value.items():
                walk(f"{prefix}.{key}" if prefix else key, item)
        elif isinstance(value, (list, tuple)):
            for index, item in enumerate(value):
                walk(f"{prefix}[{index}]", item)
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            found[prefix] = float(value)

    walk("", dataclasses.asdict(vehicle))
    return found


def test_scale_record_has_exactly_the_groups():
    assert tuple(field.name for field in dataclasses.fields(Scale)) == SCALE_GROUPS
    assert set(GROUP_KEYS) == set(SCALE_GROUPS)


@pytest.mark.parametrize("scale", [Scale(), None, {}, {"thrust": 1.7}], ids=["Scale()", "None", "empty", "thrust"])
def test_unit_factors_give_an_equal_vehicle(mares, scale):
    same = scaled_vehicle(mares, scale)
    assert isinstance(same, Vehicle)
    assert same == mares


@pytest.mark.parametrize("group", SCALE_GROUPS)
def test_each_group_scales_only_its_own_numbers(mares, group):
    before = numbers(mares)
    after = numbers(scaled_vehicle(mares, Scale(**{group: 1.5})))
    assert after.keys() == before.keys()
    own = {key for key in before if GROUP_KEYS[group](key)}
    if group != "thrust":
        assert any(before[key] != 0.0 for key in own), "the group must have a non-zero number to see"
    for key, value in before.items():
        expected = value * 1.5 if key in own else value
        assert after[key] == pytest.approx(expected, rel=1e-15, abs=0.0), key


def test_mass_moves_the_weight_and_keeps_the_net_buoyancy(mares):
    heavier = scaled_vehicle(mares, Scale(mass=1.1))
    assert heavier.rigid_body.weight == pytest.approx(1.1 * mares.rigid_body.weight)
    assert heavier.rigid_body.net_buoyancy == mares.rigid_body.net_buoyancy
    assert heavier.rigid_body.buoyancy - heavier.rigid_body.weight == pytest.approx(3.0)


def test_buoyancy_scales_the_net_buoyancy_only(mares):
    lighter = scaled_vehicle(mares, {"buoyancy": 2.0})
    assert lighter.rigid_body.net_buoyancy == pytest.approx(6.0)
    assert lighter.rigid_body.weight == mares.rigid_body.weight


def test_several_groups_together_give_the_mass_matrix_expected(mares):
    scaled = scaled_vehicle(mares, Scale(added_mass=0.8, linear_damping=1.3, quadratic_damping=1.3))
    assert np.allclose(added_mass_matrix(scaled.added_mass), 0.8 * added_mass_matrix(mares.added_mass), rtol=1e-15)
    expected = mass_matrix(mares) - 0.2 * added_mass_matrix(mares.added_mass)
    assert np.allclose(mass_matrix(scaled), expected, rtol=1e-14, atol=0.0)
    assert scaled.damping.linear.X_u == pytest.approx(1.3 * -1.66)
    assert scaled.damping.quadratic.X_uu == pytest.approx(1.3 * -19.0)
    assert scaled.damping.lift == mares.damping.lift
    assert scaled.thrusters == mares.thrusters and scaled.limits == mares.limits
    assert scaled.name == mares.name


def test_the_second_vehicle_scales_too():
    remus = load_vehicle("remus100")
    scaled = scaled_vehicle(remus, {"inertia": 2.0})
    assert np.allclose(scaled.rigid_body.inertia, 2.0 * np.asarray(remus.rigid_body.inertia))
    assert scaled.added_mass == remus.added_mass


def test_a_scale_that_breaks_a_vehicle_rule_is_refused(mares):
    # 100 x the mass with the CG 2 cm below the CB couples sway and roll more than the roll inertia allows.
    with pytest.raises(InputError, match=r"the mass matrix M = M_RB \+ M_A is not positive definite"):
        scaled_vehicle(mares, {"mass": 100.0})


@pytest.mark.parametrize(
    "scale, message",
    [
        ({"drag": 1.2}, "plant scale: scale.drag: unknown group (allowed: mass, inertia, added_mass, "
                        "linear_damping, quadratic_damping, lift, buoyancy, thrust)"),
        ({"mass": 0.0}, "plant scale: scale.mass = 0.0: must be a finite number > 0"),
        ({"lift": float("nan")}, "plant scale: scale.lift = nan: must be a finite number > 0"),
        ({"inertia": True}, "plant scale: scale.inertia = True: must be a finite number > 0"),
    ],
    ids=["unknown_group", "zero", "nan", "bool"],
)
def test_bad_factors_given_as_a_mapping_are_refused(mares, scale, message):
    with pytest.raises(InputError) as caught:
        scaled_vehicle(mares, scale)
    assert str(caught.value) == message


def test_scale_factors_fill_in_ones():
    assert scale_factors({"lift": 2}) == {group: (2.0 if group == "lift" else 1.0) for group in SCALE_GROUPS}
    assert scale_factors(Scale(thrust=0.5))["thrust"] == 0.5
