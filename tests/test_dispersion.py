"""Dispersion files: broken ones are refused with key, value and rule; draws are seeded; apply is exact."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from maresim.campaign.dispersion import (
    PARAMETER_FORMS,
    Choice,
    Normal,
    Uniform,
    apply,
    check_against,
    column_name,
    dispersion_from_dict,
    draw,
    example_path,
    load_dispersion,
)
from maresim.errors import InputError
from maresim.mission import load_mission
from maresim.model.vehicle_file import builtin_vehicles, load_vehicle

ROOT = Path(__file__).parents[1]
STATION = ROOT / "missions/paper/station.toml"
LINE = ROOT / "missions/paper/line.toml"
TOUR = ROOT / "src/maresim/missions/default.toml"
FAULTS = Path(__file__).parent / "fixtures/missions/valid_faults.toml"
PAPER_MISSIONS = sorted((ROOT / "missions/paper").rglob("*.toml"))
MARES_FILE = builtin_vehicles()["mares"]
MARES_TEXT = MARES_FILE.read_text()

UNKNOWN = f"unknown parameter (allowed: {PARAMETER_FORMS})"


def write(folder: Path, text: str, name: str = "d.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def refusal(path: Path) -> str:
    with pytest.raises(InputError) as caught:
        load_dispersion(path)
    return str(caught.value)


# (case, the text of a dispersion file, the message after "<file>: ")
INVALID = [
    ("unknown_path",
     '[parameters]\n"current.sped" = { distribution = "uniform", low = 0.0, high = 0.3 }\n',
     "parameters.current.sped: unknown parameter (allowed: current.speed, current.direction_deg, "
     "plant.<section>.<key> for the sections rigid_body (mass, net_buoyancy), added_mass, damping.linear, "
     "damping.quadratic and damping.lift, plant.thrusters[<i>].max_force, plant.thrusters[<i>].time_constant, "
     "positioning.sigma, positioning.dropout, start.x, start.y, start.heading_deg, "
     "waves.significant_height, legs.depth, "
     "thrusters.<port|starboard|fore|aft>.efficiency, "
     "gains.<section>.<key> for the numbers of the gains file but loop.control_period)"),
    ("unknown_top_level_key",
     'seed = 3\n[parameters]\n"start.x" = { distribution = "normal", mean = 0.0, std = 1.0 }\n',
     "seed: unknown key (allowed here: parameters)"),
    ("no_parameters_table", 'title = "x"\n',
     "2 problems:\n  - title: unknown key (allowed here: parameters)\n  - parameters: missing (required)"),
    ("empty_parameters", "[parameters]\n",
     "parameters = {}: must list at least one parameter"),
    ("unknown_distribution",
     '[parameters]\n"start.x" = { distribution = "gauss", mean = 0.0, std = 1.0 }\n',
     "parameters.start.x.distribution = 'gauss': must be one of 'uniform', 'normal', 'choice', 'grid'"),
    ("missing_distribution",
     '[parameters]\n"start.x" = { mean = 0.0, std = 1.0 }\n',
     "parameters.start.x.distribution: missing (required: one of 'uniform', 'normal', 'choice', 'grid')"),
    ("not_a_table",
     '[parameters]\n"start.x" = 2.0\n',
     'parameters.start.x = 2.0: must be a table such as { distribution = "uniform", low = ..., high = ... }'),
    ("low_above_high",
     '[parameters]\n"current.speed" = { distribution = "uniform", low = 0.5, high = 0.2 }\n',
     "parameters.current.speed.high = 0.2: must be >= low = 0.5"),
    ("negative_std",
     '[parameters]\n"start.y" = { distribution = "normal", mean = 0.0, std = -1.0 }\n',
     "parameters.start.y.std = -1.0: must be >= 0"),
    ("normal_on_dropout",
     '[parameters]\n"positioning.dropout" = { distribution = "normal", mean = 0.1, std = 0.01 }\n',
     "parameters.positioning.dropout.distribution = 'normal': a normal distribution is unbounded; "
     "use uniform or choice for positioning.dropout, allowed range [0, 1)"),
    ("normal_on_current_speed",
     '[parameters]\n"current.speed" = { distribution = "normal", mean = 0.3, std = 0.01 }\n',
     "parameters.current.speed.distribution = 'normal': a normal distribution is unbounded; "
     "use uniform or choice for current.speed, allowed range [0, inf) m/s"),
    ("uniform_dropout_up_to_one",
     '[parameters]\n"positioning.dropout" = { distribution = "uniform", low = 0.0, high = 1.0 }\n',
     "parameters.positioning.dropout.high = 1.0: must be in [0, 1), the allowed range of "
     "positioning.dropout (the probability that a fix is lost)"),
    ("uniform_negative_sigma",
     '[parameters]\n"positioning.sigma" = { distribution = "uniform", low = -0.5, high = 2.0 }\n',
     "parameters.positioning.sigma.low = -0.5: must be in [0, inf) m, the allowed range of "
     "positioning.sigma (the error of a fix, 1 sigma per axis)"),
    ("efficiency_above_one",
     '[parameters]\n"thrusters.fore.efficiency" = { distribution = "choice", values = [0.5, 1.2] }\n',
     "parameters.thrusters.fore.efficiency.values[1] = 1.2: must be in [0, 1], the allowed range of "
     "thrusters.fore.efficiency (the fraction of its force the thruster delivers)"),
    ("unknown_thruster",
     '[parameters]\n"thrusters.left.efficiency" = { distribution = "uniform", low = 0.0, high = 1.0 }\n',
     "parameters.thrusters.left.efficiency: unknown thruster 'left' "
     "(allowed: thrusters.<port|starboard|fore|aft>.efficiency)"),
    ("weights_not_summing_to_one",
     '[parameters]\n"start.x" = { distribution = "choice", values = [0.0, 5.0], weights = [0.5, 0.6] }\n',
     "parameters.start.x.weights = [0.5, 0.6]: must sum to 1 (within 1e-9); they sum to 1.1"),
    ("weights_off_by_more_than_tolerance",
     '[parameters]\n"start.x" = { distribution = "choice", values = [0.0, 5.0], weights = [0.5, 0.500001] }\n',
     "parameters.start.x.weights = [0.5, 0.500001]: must sum to 1 (within 1e-9); they sum to 1.000001"),
    ("weights_length_mismatch",
     '[parameters]\n"start.x" = { distribution = "choice", values = [0.0, 5.0, 10.0], weights = [0.5, 0.5] }\n',
     "parameters.start.x.weights = [0.5, 0.5]: must have one weight per value (3 values, 2 weights)"),
    ("negative_weight",
     '[parameters]\n"start.x" = { distribution = "choice", values = [0.0, 5.0], weights = [-0.5, 1.5] }\n',
     "parameters.start.x.weights[0] = -0.5: must be >= 0"),
    ("empty_values",
     '[parameters]\n"start.x" = { distribution = "choice", values = [] }\n',
     "parameters.start.x.values = []: must list at least one value"),
    ("value_not_a_number",
     '[parameters]\n"start.x" = { distribution = "choice", values = [1.0, "two"] }\n',
     "parameters.start.x.values[1] = 'two': must be a number"),
    ("unknown_key_in_distribution",
     '[parameters]\n"start.x" = { distribution = "uniform", low = 0.0, high = 1.0, std = 1.0 }\n',
     "parameters.start.x.std: unknown key (allowed here: distribution, low, high)"),
    ("missing_field",
     '[parameters]\n"start.heading_deg" = { distribution = "normal", mean = 0.0 }\n',
     "parameters.start.heading_deg.std: missing (required)"),
    ("non_finite",
     '[parameters]\n"start.x" = { distribution = "uniform", low = 0.0, high = inf }\n',
     "parameters.start.x.high = inf: must be a finite number (not nan or inf)"),
    ("nan_mean",
     '[parameters]\n"start.x" = { distribution = "normal", mean = nan, std = 1.0 }\n',
     "parameters.start.x.mean = nan: must be a finite number (not nan or inf)"),
    ("unknown_plant_key",
     '[parameters]\n"plant.damping.quadratic.X_uuu" = { distribution = "uniform", low = 0.8, high = 1.2 }\n',
     "parameters.plant.damping.quadratic.X_uuu: 'X_uuu' is not a coefficient the dispersion can scale "
     "(allowed in damping.quadratic: X_uu, Y_vv, Z_ww, K_pp, M_qq, N_rr)"),
    ("plant_key_not_scalable",
     '[parameters]\n"plant.thrusters[2].position" = { distribution = "uniform", low = 0.8, high = 1.2 }\n',
     "parameters.plant.thrusters[2].position: 'position' is not a coefficient the dispersion can scale "
     "(allowed in thrusters[2]: max_force, time_constant)"),
    ("unknown_plant_section",
     '[parameters]\n"plant.hull.length" = { distribution = "uniform", low = 0.8, high = 1.2 }\n',
     "parameters.plant.hull.length: unknown plant parameter (allowed: plant.rigid_body.<mass|net_buoyancy>, "
     "plant.added_mass.<key>, plant.damping.linear.<key>, plant.damping.quadratic.<key>, "
     "plant.damping.lift.<Y_uv|Z_uw>, plant.thrusters[<i>].<max_force|time_constant>)"),
    ("factor_zero_on_mass",
     '[parameters]\n"plant.rigid_body.mass" = { distribution = "uniform", low = 0.0, high = 1.2 }\n',
     "parameters.plant.rigid_body.mass.low = 0.0: must be in (0, inf), the allowed range of "
     "plant.rigid_body.mass (a relative factor on a value that must stay positive)"),
    ("negative_factor",
     '[parameters]\n"plant.damping.linear.X_u" = { distribution = "choice", values = [1.0, -1.0] }\n',
     "parameters.plant.damping.linear.X_u.values[1] = -1.0: must be in [0, inf), the allowed range of "
     "plant.damping.linear.X_u (a relative factor; a negative one would reverse the sign of the coefficient)"),
    ("normal_factor_too_wide",
     '[parameters]\n"plant.thrusters[0].max_force" = { distribution = "normal", mean = 1.0, std = 0.3 }\n',
     "parameters.plant.thrusters[0].max_force.std = 0.3: a relative factor under a normal distribution needs "
     "mean - 6 std > 0 (here 1.0 - 6 x 0.3 = -0.8); use std < mean / 6 = 0.166667, or a uniform or choice "
     "distribution"),
    ("given_twice",
     '[parameters]\n"start.x" = { distribution = "normal", mean = 0.0, std = 1.0 }\n'
     'start.x = { distribution = "normal", mean = 0.0, std = 2.0 }\n',
     "parameters.start.x: given twice (once as a quoted key, once as dotted keys)"),
    ("toml_syntax", "[parameters\n",
     "not valid TOML: Expected ']' at the end of a table declaration (at line 1, column 12)"),
]


@pytest.mark.parametrize("case, text, message", INVALID, ids=[case[0] for case in INVALID])
def test_invalid_dispersion_is_refused_with_key_value_and_rule(tmp_path, case, text, message):
    path = write(tmp_path, text)
    assert refusal(path) == f"{path}: {message}"


def test_every_problem_of_a_file_is_listed_at_once(tmp_path):
    path = write(tmp_path, (
        "[parameters]\n"
        '"current.speed" = { distribution = "uniform", low = -0.1, high = 0.3 }\n'
        '"positioning.dropout" = { distribution = "normal", mean = 0.2, std = 0.05 }\n'
        '"start.y" = { distribution = "uniform", low = 3.0, high = 1.0 }\n'
    ))
    assert refusal(path) == (
        f"{path}: 3 problems:\n"
        "  - parameters.current.speed.low = -0.1: must be in [0, inf) m/s, the allowed range of current.speed "
        "(the horizontal speed of the current)\n"
        "  - parameters.positioning.dropout.distribution = 'normal': a normal distribution is unbounded; "
        "use uniform or choice for positioning.dropout, allowed range [0, 1)\n"
        "  - parameters.start.y.high = 1.0: must be >= low = 3.0"
    )


def test_missing_file_and_folder_are_refused(tmp_path):
    assert refusal(tmp_path / "none.toml") == f"{tmp_path / 'none.toml'}: file not found"
    assert refusal(tmp_path) == f"{tmp_path}: is a folder, not a dispersion file"


def test_valid_file_keeps_file_order_and_accepts_dotted_keys(tmp_path):
    path = write(tmp_path, (
        "[parameters]\n"
        '"thrusters.aft.efficiency" = { distribution = "choice", values = [1, 0.5], weights = [0.25, 0.75] }\n'
        'start.x = { distribution = "normal", mean = 0, std = 2 }\n'
        '"plant.thrusters[3].time_constant" = { distribution = "uniform", low = 0.5, high = 2 }\n'
        "[parameters.current]\n"
        'speed = { distribution = "uniform", low = 0.1, high = 0.1 }\n'
    ))
    dispersion = load_dispersion(path)
    assert dispersion.source == str(path)
    assert dispersion.parameters == (
        ("thrusters.aft.efficiency", Choice(values=(1.0, 0.5), weights=(0.25, 0.75))),
        ("start.x", Normal(mean=0.0, std=2.0)),
        ("plant.thrusters[3].time_constant", Uniform(low=0.5, high=2.0)),
        ("current.speed", Uniform(low=0.1, high=0.1)),
    )
    with pytest.raises(dataclasses.FrozenInstanceError):
        dispersion.source = "other"  # type: ignore[misc]


# --- what needs the mission ------------------------------------------------------------------------


def test_positioning_parameter_needs_a_positioning_section():
    dispersion = dispersion_from_dict(
        {"parameters": {"positioning.sigma": {"distribution": "uniform", "low": 0.5, "high": 3.0}}}, "d.toml"
    )
    with pytest.raises(InputError) as caught:
        check_against(dispersion, load_mission(STATION))
    assert str(caught.value) == (
        f"d.toml: parameters.positioning.sigma: the mission {STATION} has no [positioning] section "
        "(add one there, or remove this parameter)"
    )
    check_against(dispersion, load_mission(FAULTS))  # this one has a [positioning] section


def test_plant_key_must_exist_in_the_plant_vehicle_file():
    dispersion = dispersion_from_dict(
        {"parameters": {"plant.thrusters[4].max_force": {"distribution": "uniform", "low": 0.9, "high": 1.1}}},
        "d.toml",
    )
    with pytest.raises(InputError) as caught:
        check_against(dispersion, load_mission(STATION))
    assert str(caught.value) == (
        f"d.toml: parameters.plant.thrusters[4].max_force: the plant vehicle file {MARES_FILE} of the mission "
        f"{STATION} has no thrusters[4] (it has 4 thrusters, [0] to [3])"
    )


# --- drawing ---------------------------------------------------------------------------------------


MIXED = dispersion_from_dict({"parameters": {
    "current.speed": {"distribution": "uniform", "low": 0.1, "high": 0.4},
    "start.x": {"distribution": "normal", "mean": 2.0, "std": 0.5},
    "thrusters.port.efficiency": {"distribution": "choice", "values": [1.0, 0.5, 0.0], "weights": [0.7, 0.3, 0.0]},
    "start.heading_deg": {"distribution": "choice", "values": [-10.0, 0.0, 10.0]},
}}, "mixed")


def test_draw_is_deterministic_for_a_seed_and_differs_across_seeds():
    first = draw(MIXED, np.random.default_rng(42))
    again = draw(MIXED, np.random.default_rng(42))
    other = draw(MIXED, np.random.default_rng(43))
    assert first == again
    assert list(first) == ["current.speed", "start.x", "thrusters.port.efficiency", "start.heading_deg"]
    assert all(type(value) is float for value in first.values())
    assert first["current.speed"] != other["current.speed"] and first["start.x"] != other["start.x"]


def test_draw_uses_only_the_given_generator_state():
    generator = np.random.default_rng(7)
    generator.random(3)
    state = generator.bit_generator.state
    drawn = draw(MIXED, generator)
    replay = np.random.default_rng(0)
    replay.bit_generator.state = state
    assert draw(MIXED, replay) == drawn


def test_draws_respect_the_supports_and_the_statistics():
    n = 20000
    rng = np.random.default_rng(2024)
    draws = [draw(MIXED, rng) for _ in range(n)]
    speed = np.array([d["current.speed"] for d in draws])
    assert speed.min() >= 0.1 and speed.max() < 0.4
    # mean of U(0.1, 0.4) is 0.25, its standard error 0.3 / sqrt(12 n); 5 standard errors
    assert abs(speed.mean() - 0.25) < 5 * 0.3 / math.sqrt(12 * n)
    assert speed.min() < 0.1 + 0.01 and speed.max() > 0.4 - 0.01  # the whole support is reached
    x = np.array([d["start.x"] for d in draws])
    assert abs(x.mean() - 2.0) < 5 * 0.5 / math.sqrt(n)
    assert abs(x.std() - 0.5) < 5 * 0.5 / math.sqrt(2 * n)
    efficiency = np.array([d["thrusters.port.efficiency"] for d in draws])
    assert set(np.unique(efficiency)) == {0.5, 1.0}  # weight 0 is never drawn
    share = np.mean(efficiency == 0.5)
    assert abs(share - 0.3) < 5 * math.sqrt(0.3 * 0.7 / n)
    heading = np.array([d["start.heading_deg"] for d in draws])
    assert set(np.unique(heading)) == {-10.0, 0.0, 10.0}
    for value in (-10.0, 0.0, 10.0):  # no weights: equal chances
        assert abs(np.mean(heading == value) - 1 / 3) < 5 * math.sqrt(2 / 9 / n)


# --- applying --------------------------------------------------------------------------------------


def test_plant_factor_multiplies_the_plant_only():
    loaded = load_mission(STATION)
    applied = apply(loaded, {"plant.damping.quadratic.X_uu": 1.3, "plant.thrusters[2].max_force": 0.5})
    nominal = load_vehicle("mares")
    assert applied.plant_vehicle.damping.quadratic.X_uu == pytest.approx(-19.0 * 1.3)
    assert applied.plant_vehicle.thrusters[2].max_force == pytest.approx(21.5 * 0.5)
    assert applied.vehicle == nominal == loaded.vehicle  # the controllers keep the nominal model
    assert loaded.plant_vehicle.damping.quadratic.X_uu == -19.0  # the input is untouched
    unchanged = dataclasses.replace(
        applied.plant_vehicle,
        damping=dataclasses.replace(applied.plant_vehicle.damping, quadratic=nominal.damping.quadratic),
        thrusters=nominal.thrusters,
    )
    assert unchanged == nominal  # nothing else of the plant moved
    assert applied.path == loaded.path and applied.mission == loaded.mission


def test_plant_factors_apply_to_the_plant_file_then_the_scale(tmp_path):
    write(tmp_path, MARES_TEXT.replace("X_uu = -19.0", "X_uu = -25.0").replace("mass = 32.2", "mass = 30.0"),
          "real.toml")
    mission = write(tmp_path, STATION.read_text() + (
        '\n[plant]\nvehicle = "real.toml"\nscale = { quadratic_damping = 2.0, mass = 1.5 }\n'
    ), "mission.toml")
    loaded = load_mission(mission)
    applied = apply(loaded, {"plant.damping.quadratic.X_uu": 0.8, "plant.rigid_body.mass": 1.1})
    assert applied.plant_vehicle.damping.quadratic.X_uu == pytest.approx(-25.0 * 0.8 * 2.0)
    assert applied.plant_vehicle.rigid_body.mass == pytest.approx(30.0 * 1.1 * 1.5)
    assert applied.plant_vehicle.rigid_body.net_buoyancy == pytest.approx(3.0)  # B - W is kept
    assert applied.vehicle.damping.quadratic.X_uu == -19.0
    assert applied.thrust_scale == loaded.thrust_scale == 1.0


def test_current_speed_and_direction_give_the_expected_vector(tmp_path):
    loaded = load_mission(STATION)  # current [0.2, 0.3, 0.0]
    both = apply(loaded, {"current.speed": 0.5, "current.direction_deg": 90.0}).mission.current
    assert both.velocity == pytest.approx((0.0, 0.5, 0.0), abs=1e-15)
    southwest = apply(loaded, {"current.speed": 0.2, "current.direction_deg": 225.0}).mission.current
    assert southwest.velocity == pytest.approx((-0.2 / math.sqrt(2), -0.2 / math.sqrt(2), 0.0))
    speed_only = apply(loaded, {"current.speed": 0.1}).mission.current  # direction from the mission's
    direction = math.atan2(0.3, 0.2)
    assert speed_only.velocity == pytest.approx((0.1 * math.cos(direction), 0.1 * math.sin(direction), 0.0))
    turned = apply(loaded, {"current.direction_deg": 180.0}).mission.current  # speed from the mission's
    assert turned.velocity == pytest.approx((-math.hypot(0.2, 0.3), 0.0, 0.0), abs=1e-15)
    still = apply(load_mission(LINE), {"current.speed": 0.25}).mission.current  # no current: direction 0
    assert still.velocity == pytest.approx((0.25, 0.0, 0.0))
    varying = write(tmp_path, STATION.read_text().replace(
        "velocity = [0.2, 0.3, 0.0]",
        "velocity = [0.2, 0.3, 0.05]\nvariation = { speed_sigma = 0.05, direction_sigma_deg = 10.0, time_constant = 60.0 }",
    ))
    kept = apply(load_mission(varying), {"current.speed": 0.4, "current.direction_deg": 0.0}).mission.current
    assert kept.velocity == pytest.approx((0.4, 0.0, 0.05))  # the vertical component is kept ...
    assert kept.variation == load_mission(varying).mission.current.variation  # ... and so is the variation


def test_start_offsets_are_added():
    loaded = load_mission(STATION)  # starts at (0, 0, 5), attitude 0
    start = apply(loaded, {"start.x": 3.0, "start.y": -2.5, "start.heading_deg": 30.0}).mission.start
    assert start.position == (3.0, -2.5, 5.0)
    assert start.attitude_deg == (0.0, 0.0, 30.0)
    assert start.velocity == loaded.mission.start.velocity


def test_efficiency_becomes_a_thruster_fault_at_time_zero():
    loaded = load_mission(FAULTS)  # has a thruster fault and an outage fault of its own
    faults = apply(loaded, {"thrusters.fore.efficiency": 0.0, "thrusters.aft.efficiency": 0.6}).mission.faults
    assert faults[:2] == loaded.mission.faults
    assert [(f.kind, f.time, f.thruster, f.efficiency) for f in faults[2:]] == [
        ("thruster", 0.0, "fore", 0.0), ("thruster", 0.0, "aft", 0.6),
    ]
    healthy = apply(loaded, {"thrusters.fore.efficiency": 1.0}).mission.faults
    assert healthy == loaded.mission.faults  # a thruster at 1.0 is not a fault


def test_positioning_values_are_set():
    loaded = load_mission(FAULTS)
    positioning = apply(loaded, {"positioning.sigma": 4.0, "positioning.dropout": 0.5}).mission.positioning
    assert (positioning.sigma, positioning.dropout) == (4.0, 0.5)
    assert dataclasses.replace(positioning, sigma=1.5, dropout=0.3) == loaded.mission.positioning


def test_nothing_else_of_the_mission_changes():
    loaded = load_mission(FAULTS)
    applied = apply(loaded, {"start.x": 1.0})
    assert applied.mission == dataclasses.replace(
        loaded.mission, start=dataclasses.replace(loaded.mission.start, position=(1.0, 0.0, 0.0))
    )
    assert applied.vehicle == loaded.vehicle and applied.plant_vehicle == loaded.plant_vehicle


def test_a_drawn_value_that_breaks_a_rule_names_parameter_and_value():
    loaded = load_mission(STATION)
    with pytest.raises(InputError) as caught:
        apply(loaded, {"plant.rigid_body.mass": -0.05, "start.x": 1.0})
    assert str(caught.value) == (
        f"{STATION} with dispersed values: plant.rigid_body.mass = -0.05: must be in (0, inf), the allowed range "
        "of plant.rigid_body.mass (a relative factor on a value that must stay positive)"
    )
    with pytest.raises(InputError) as caught:
        apply(loaded, {"positioning.dropout": 0.2})
    assert str(caught.value) == (
        f"{STATION} with dispersed values: positioning.dropout = 0.2: the mission has no [positioning] section"
    )
    with pytest.raises(InputError) as caught:
        apply(loaded, {"thrusters.port.efficiency": float("nan")})
    assert str(caught.value) == (
        f"{STATION} with dispersed values: thrusters.port.efficiency = nan: must be a finite number (not nan or inf)"
    )


def test_a_factor_that_breaks_a_vehicle_rule_is_refused(tmp_path):
    text = MARES_TEXT.replace("Y_rdot = 0.0", "Y_rdot = 0.5").replace("N_vdot = 0.0", "N_vdot = 0.5")
    write(tmp_path, text, "coupled.toml")
    mission = write(tmp_path, STATION.read_text() + '\n[plant]\nvehicle = "coupled.toml"\n', "mission.toml")
    loaded = load_mission(mission)
    assert apply(loaded, {"plant.added_mass.Y_rdot": 1.0}).plant_vehicle.added_mass.Y_rdot == 0.5
    with pytest.raises(InputError) as caught:
        apply(loaded, {"plant.added_mass.Y_rdot": 1.2})
    assert str(caught.value) == (
        f"{mission} with dispersed values: with plant.added_mass.Y_rdot = 1.2: the plant vehicle breaks a rule: "
        "added_mass.Y_rdot = 0.6 and added_mass.N_vdot = 0.5: must be equal (M_A is symmetric for a body in an "
        "ideal fluid)"
    )


# --- column names and the shipped example ----------------------------------------------------------


def test_column_names_are_the_paths():
    assert column_name("plant.damping.quadratic.X_uu") == "plant.damping.quadratic.X_uu"
    assert column_name("plant.thrusters[1].max_force") == "plant.thrusters[1].max_force"
    with pytest.raises(InputError):
        column_name("plant.damping.quadratic.X_uuu")
    example = load_dispersion(example_path())
    names = [column_name(path) for path in example.paths]
    assert len(set(names)) == len(names)


@pytest.mark.parametrize("mission", [TOUR, *PAPER_MISSIONS], ids=lambda p: p.stem)
def test_shipped_example_applies_to_the_tour_and_the_paper_missions(mission):
    example = load_dispersion(example_path())
    loaded = load_mission(mission)
    check_against(example, loaded)
    rng = np.random.default_rng(5)
    for _ in range(10):
        values = draw(example, rng)
        applied = apply(loaded, values)
        assert applied.plant_vehicle.damping.quadratic.X_uu == pytest.approx(
            load_vehicle("mares").damping.quadratic.X_uu * values["plant.damping.quadratic.X_uu"]
        )
        assert applied.mission.start.position[0] == pytest.approx(
            loaded.mission.start.position[0] + values["start.x"]
        )
        assert math.hypot(*applied.mission.current.velocity[:2]) == pytest.approx(values["current.speed"])


def test_shipped_example_disperses_every_kind_of_parameter_it_can():
    example = load_dispersion(example_path())
    prefixes = {path.split(".")[0] for path in example.paths}
    assert prefixes == {"current", "plant", "start", "thrusters"}  # positioning: not in the paper missions
    assert {type(distribution) for _, distribution in example.parameters} == {Uniform, Normal, Choice}


def test_the_documentation_covers_every_parameter_and_field():
    text = (ROOT / "docs/campaigns.md").read_text()
    forms = ["current.speed", "current.direction_deg", "positioning.sigma", "positioning.dropout", "start.x",
             "start.y", "start.heading_deg", "thrusters.<name>.efficiency", "plant.thrusters[i].max_force",
             "plant.thrusters[i].time_constant", "plant.rigid_body.mass", "plant.rigid_body.net_buoyancy",
             "plant.added_mass.", "plant.damping.linear.", "plant.damping.quadratic.", "plant.damping.lift."]
    fields = ["distribution", "low", "high", "mean", "std", "values", "weights"]
    missing = [word for word in forms + fields if f"`{word}" not in text]
    assert not missing
    assert re.search(r"mean - 6 ?(×|x|\*)? ?std", text)
