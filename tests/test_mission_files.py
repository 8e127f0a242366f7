"""Mission files: the example validates; broken ones are refused with the key, the value and the rule."""

from __future__ import annotations

from maresim.missions import NOT_FOUND

from pathlib import Path

import pytest
from pydantic import ValidationError
from typer.testing import CliRunner

from maresim.cli import app
from maresim.errors import InputError
from maresim.mission import load_mission, mission_from_dict
from maresim.mission.schema import (
    HORIZONTAL_MODES,
    VERTICAL_MODES,
    AttitudeSensor,
    DepthSensor,
    Estimator,
    HorizontalCircle,
    HorizontalGoto,
    HorizontalLine,
    HorizontalVelocity,
    Leg,
    OutageFault,
    Positioning,
    RateSensor,
    Safety,
    Scale,
    Sensors,
    ThrusterFault,
    Until,
    VelocitySensor,
    VerticalDepth,
    VerticalHeave,
    VerticalPitch,
)
from maresim.validation import read_toml

ROOT = Path(__file__).parents[1]
VALID_TOUR = Path(__file__).parent / "fixtures/missions/valid_tour.toml"
TOUR_TEXT = VALID_TOUR.read_text()
MARES_TEXT = (ROOT / "src/maresim/model/data/mares.toml").read_text()
MARES_GAINS_TEXT = (ROOT / "src/maresim/model/data/mares.gains.toml").read_text()
ALL_LEGS = TOUR_TEXT[TOUR_TEXT.index("[[legs]]"):]
VALID_FAULTS = Path(__file__).parent / "fixtures/missions/valid_faults.toml"
FAULTS_TEXT = VALID_FAULTS.read_text()
POSITIONING_SECTION = FAULTS_TEXT[FAULTS_TEXT.index("[positioning]"):FAULTS_TEXT.index("[sensors.depth]")]

runner = CliRunner()

# (case, text replaced in valid_tour.toml, replacement, the message after "<file>: ");
# "{dir}" in a message stands for the folder of the mission file.
INVALID = [
    ("unknown_top_level_key", "seed = 1 ", 'seed = 1\ncolour = "red" ',
     "colour: unknown key (allowed here: name, vehicle, seed, max_time, start, origin, current, waves, plant, positioning, sensors, estimator, safety, log, faults, requirements, gains, legs)"),
    ("unknown_key_in_leg", 'name = "circle"', 'name = "circle"\nspeed = 3',
     "legs[2].speed: unknown key (allowed here: name, vertical, horizontal, until)"),
    ("unknown_key_in_horizontal_part", "radius = 5.0", "radius = 5.0, speed = 1",
     "legs[2].horizontal.speed: unknown key (allowed here: mode, center, radius, direction, u, law)"),
    ("key_of_another_mode", 'mode = "pitch", pitch_deg', 'mode = "pitch", depth = 3, pitch_deg',
     "legs[3].vertical.depth: unknown key (allowed here: mode, pitch_deg)"),
    ("unknown_until_key", "until = { laps = 3 }", "until = { laps = 3, distance = 4 }",
     "legs[2].until.distance: unknown key (allowed here: time, depth, arrived, laps)"),
    ("unknown_current_key", "velocity = [0.2, 0.3, 0.0]", 'velocity = [0.2, 0.3, 0.0]\nkind = "gauss"',
     "current.kind: unknown key (allowed here: velocity, variation)"),
    ("seed_not_a_number", "seed = 1 ", 'seed = "one" ',
     "seed = 'one': must be a whole number"),
    ("seed_fractional", "seed = 1 ", "seed = 1.5 ",
     "seed = 1.5: must be a whole number"),
    ("seed_negative", "seed = 1 ", "seed = -1 ",
     "seed = -1: must be >= 0"),
    ("radius_not_a_number", "radius = 5.0", 'radius = "big"',
     "legs[2].horizontal.radius = 'big': must be a number"),
    ("until_not_a_table", "until = { time = 300.0 }", "until = 300.0",
     "legs[3].until = 300.0: must be a table"),
    ("vertical_not_a_table", 'vertical = { mode = "pitch", pitch_deg = 0.0 }', 'vertical = "pitch"',
     "legs[3].vertical = 'pitch': must be a table"),
    ("arrived_not_a_flag", "until = { arrived = true }", "until = { arrived = 1 }",
     "legs[1].until.arrived = 1: must be true or false"),
    ("end_not_a_point", "end = [200.0, 50.0]", "end = [0.0, 50.0, 3.0]",
     "legs[1].horizontal.end = [0.0, 50.0, 3.0]: must be a list of 2 numbers"),
    ("missing_seed", "seed = 1 ", "",
     "seed: missing (required)"),
    ("missing_leg_name", 'name = "dive"\n', "",
     "legs[0].name: missing (required)"),
    ("missing_line_end", ", end = [200.0, 50.0]", "",
     "legs[1].horizontal.end: missing (required)"),
    ("missing_mode", 'mode = "heave", ', "",
     "legs[0].vertical.mode: missing (required: one of 'velocity', 'heave', 'depth', 'pitch', 'external', 'yoyo')"),
    ("unknown_vertical_mode", 'mode = "heave"', 'mode = "hover"',
     "legs[0].vertical.mode = 'hover': must be one of 'velocity', 'heave', 'depth', 'pitch', 'external', 'yoyo'"),
    ("unknown_horizontal_mode", 'mode = "goto"', 'mode = "station"',
     "legs[3].horizontal.mode = 'station': must be one of 'velocity', 'heading', 'line', 'circle', 'goto', 'external', 'los', 'waypoints', 'rows'"),
    ("unknown_circle_direction", 'direction = "ccw"', 'direction = "left"',
     "legs[2].horizontal.direction = 'left': must be one of 'ccw' or 'cw'"),
    ("unknown_depth_controller", 'controller = "pi"', 'controller = "pid"',
     "legs[1].vertical.controller = 'pid': must be one of 'pi' or 'backstepping'"),
    ("depth_beyond_rating", "depth = 25.0 }", "depth = 125.0 }",
     "legs[2].vertical.depth = 125.0: must be in [0, 100] m (from the surface to the rated depth of MARES)"),
    ("negative_depth", "depth = 25.0 }", "depth = -1.0 }",
     "legs[2].vertical.depth = -1.0: must be in [0, 100] m (from the surface to the rated depth of MARES)"),
    ("start_above_the_surface", "position = [0.0, 0.0, 0.0]", "position = [0.0, 0.0, -2.0]",
     "start.position[2] = -2.0: must be in [0, 100] m (from the surface to the rated depth of MARES)"),
    ("until_depth_beyond_rating", "until = { depth = 1.5 }", "until = { depth = 101 }",
     "legs[0].until.depth = 101.0: must be in [0, 100] m (from the surface to the rated depth of MARES)"),
    ("speed_zero", "u = 0.5 }\nuntil = { arrived", "u = 0.0 }\nuntil = { arrived",
     "legs[1].horizontal.u = 0.0: must be in (0, 1.46] m/s (above 0, up to the top speed of MARES)"),
    ("speed_negative", "target = [50.0, 30.0], u = 0.5", "target = [50.0, 30.0], u = -0.5",
     "legs[3].horizontal.u = -0.5: must be in (0, 1.46] m/s (above 0, up to the top speed of MARES)"),
    ("speed_above_top_speed", "u = 0.8 }", "u = 1.5 }",
     "legs[2].horizontal.u = 1.5: must be in (0, 1.46] m/s (above 0, up to the top speed of MARES)"),
    ("velocity_mode_too_fast", 'mode = "velocity", u = 0.0', 'mode = "velocity", u = -2.0',
     "legs[0].horizontal.u = -2.0: must be in [-1.46, 1.46] m/s (|u| up to the top speed of MARES)"),
    ("radius_zero", "radius = 5.0", "radius = 0.0",
     "legs[2].horizontal.radius = 0.0: must be > 0"),
    ("radius_negative", "radius = 5.0", "radius = -5.0",
     "legs[2].horizontal.radius = -5.0: must be > 0"),
    ("tolerance_zero", "target = [50.0, 30.0], u = 0.5", "target = [50.0, 30.0], u = 0.5, tolerance = 0",
     "legs[3].horizontal.tolerance = 0: must be > 0"),
    ("zero_length_line", "end = [200.0, 50.0]", "end = [0.0, 50.0]",
     "legs[1].horizontal.end = [0.0, 50.0]: must be at least 0.1 m from start = [0.0, 50.0] (a line needs two "
     "distinct points; this one is 0 m long)"),
    ("no_legs", ALL_LEGS, "",
     "legs: missing (required)"),
    ("unknown_vehicle", 'vehicle = "mares"', 'vehicle = "nautilus"',
     "vehicle: unknown vehicle 'nautilus': not a built-in vehicle (mares, remus100) and no such file "
     "(looked for {dir}/nautilus)"),
    ("unknown_plant_vehicle", "[plant]", '[plant]\nvehicle = "my_real_mares.toml"',
     "plant.vehicle: unknown vehicle 'my_real_mares.toml': not a built-in vehicle (mares, remus100) and no such "
     "file (looked for {dir}/my_real_mares.toml)"),
    ("arrived_on_a_circle_leg", "until = { laps = 3 }", "until = { laps = 3, arrived = true }",
     "legs[2].until.arrived = True: only for a leg whose horizontal mode is 'line' or 'goto' or 'los' or 'waypoints' or 'rows' (this leg's is 'circle')"),
    ("arrived_without_horizontal_part", 'horizontal = { mode = "velocity", u = 0.0, r = 0.0 }\n'
     "until = { depth = 1.5 }", "until = { depth = 1.5, arrived = true }",
     "legs[0].until.arrived = True: only for a leg whose horizontal mode is 'line' or 'goto' or 'los' or 'waypoints' or 'rows' (this leg has none)"),
    ("laps_on_a_line_leg", "until = { arrived = true }", "until = { arrived = true, laps = 2 }",
     "legs[1].until.laps = 2.0: only for a leg whose horizontal mode is 'circle' (this leg's is 'line')"),
    ("laps_zero", "until = { laps = 3 }", "until = { laps = 0 }",
     "legs[2].until.laps = 0: must be > 0"),
    ("time_zero", "until = { time = 300.0 }", "until = { time = 0.0 }",
     "legs[3].until.time = 0.0: must be > 0"),
    ("unknown_scale_group", "added_mass = 0.8", "added_mass = 0.8, drag = 1.2",
     "plant.scale.drag: unknown key (allowed here: mass, inertia, added_mass, linear_damping, quadratic_damping, "
     "lift, buoyancy, thrust)"),
    ("scale_zero", "added_mass = 0.8", "added_mass = 0.0",
     "plant.scale.added_mass = 0.0: must be > 0"),
    ("scale_negative", "linear_damping = 1.3", "linear_damping = -1.3",
     "plant.scale.linear_damping = -1.3: must be > 0"),
    ("scale_nan", "added_mass = 0.8", "added_mass = nan",
     "plant.scale.added_mass = nan: must be a finite number (not nan or inf)"),
    ("max_time_infinite", "max_time = 900.0", "max_time = inf",
     "max_time = inf: must be a finite number (not nan or inf)"),
    ("max_time_zero", "max_time = 900.0", "max_time = 0.0",
     "max_time = 0.0: must be > 0"),
    ("current_nan", "velocity = [0.2, 0.3, 0.0]", "velocity = [0.2, nan, 0.0]",
     "current.velocity = [0.2, nan, 0.0]: must be a finite number (not nan or inf)"),
    ("pitch_singular", "attitude_deg = [0.0, 0.0, 0.0]", "attitude_deg = [0.0, 90.0, 0.0]",
     "start.attitude_deg[1] = 90.0: must be in (-89, 89) deg (the simulation stops within 1 deg of +-90 deg, "
     "where the Euler angles are singular)"),
    ("name_is_a_path", 'name = "paper-circle"', 'name = "runs/x"',
     "name = 'runs/x': must not contain '/' or '\\' nor be '.' or '..' (it names the output folder)"),
    ("leg_name_empty", 'name = "dive"', 'name = " "',
     "legs[0].name = ' ': must not be empty"),
    ("toml_syntax", "max_time = 900.0", "max_time = = 900.0",
     "not valid TOML: Invalid value (at line 6, column 12)"),
    # physically absurd values, once accepted and reported as a success
    ("current_absurd", "velocity = [0.2, 0.3, 0.0]", "velocity = [1e300, 0.3, 0.0]",
     "current.velocity = [1e+300, 0.3, 0.0]: its speed 1e+300 m/s must be in [0, 5] m/s (the strongest tidal "
     "currents reach about 5 m/s)"),
    ("start_far_away", "position = [0.0, 0.0, 0.0]", "position = [1e300, 0.0, 0.0]",
     "start.position[0] = 1e+300: must be in [-100,000, 100,000] m (within 100 km of the mission's origin)"),
    ("start_yaw_absurd", "attitude_deg = [0.0, 0.0, 0.0]", "attitude_deg = [0.0, 0.0, 1e300]",
     "start.attitude_deg[2] = 1e+300: must be in [-360, 360] deg (at most one turn either way)"),
    ("start_pitch_in_the_margin", "attitude_deg = [0.0, 0.0, 0.0]", "attitude_deg = [0.0, 89.5, 0.0]",
     "start.attitude_deg[1] = 89.5: must be in (-89, 89) deg (the simulation stops within 1 deg of +-90 deg, "
     "where the Euler angles are singular)"),
    ("start_velocity_absurd", "velocity = [0.0, 0.0, 0.0]", "velocity = [0.0, 1e300, 0.0]",
     "start.velocity[1] = 1e+300: must be in [-20, 20] m/s (no AUV is faster through the water)"),
    ("line_of_no_length", "end = [200.0, 50.0]", "end = [1e-300, 50.0]",
     "legs[1].horizontal.end = [1e-300, 50.0]: must be at least 0.1 m from start = [0.0, 50.0] (a line needs two "
     "distinct points; this one is 1e-300 m long)"),
    ("line_end_far_away", "end = [200.0, 50.0]", "end = [200.0, -2e5]",
     "legs[1].horizontal.end[1] = -200000.0: must be in [-100,000, 100,000] m (within 100 km of the mission's "
     "origin)"),
    ("radius_absurdly_small", "radius = 5.0", "radius = 1e-300",
     "legs[2].horizontal.radius = 1e-300: must be in [1, 10,000] m (from a turn the vehicle can fly to a circle "
     "within the 100 km of a mission)"),
    ("radius_absurdly_large", "radius = 5.0", "radius = 1e300",
     "legs[2].horizontal.radius = 1e+300: must be in [1, 10,000] m (from a turn the vehicle can fly to a circle "
     "within the 100 km of a mission)"),
    ("target_far_away", "target = [50.0, 30.0]", "target = [1e300, 30.0]",
     "legs[3].horizontal.target[0] = 1e+300: must be in [-100,000, 100,000] m (within 100 km of the mission's "
     "origin)"),
    ("tolerance_absurd", "target = [50.0, 30.0], u = 0.5", "target = [50.0, 30.0], u = 0.5, tolerance = 1e-300",
     "legs[3].horizontal.tolerance = 1e-300: must be in [0.1, 10,000] m (from a tenth of a metre to the largest "
     "circle)"),
    ("yaw_rate_absurd", 'mode = "velocity", u = 0.0, r = 0.0', 'mode = "velocity", u = 0.0, r = 1e300',
     "legs[0].horizontal.r = 1e+300: must be in [-1, 1] rad/s (57 deg/s; no AUV turns or pitches faster)"),
    ("heave_absurd", 'mode = "heave", w = 0.5', 'mode = "heave", w = 1e300',
     "legs[0].vertical.w = 1e+300: must be in [-1.46, 1.46] m/s (|w| up to the top speed of MARES)"),
    ("pitch_reference_in_the_margin", 'mode = "pitch", pitch_deg = 0.0', 'mode = "pitch", pitch_deg = -89.0',
     "legs[3].vertical.pitch_deg = -89.0: must be in (-89, 89) deg (the simulation stops within 1 deg of +-90 deg, "
     "where the Euler angles are singular)"),
    ("requirement_no_leg_reports", "[plant]", "[requirements]\nestimation_error_rms = 1.0\n\n[plant]",
     "requirements.estimation_error_rms = 1.0: no leg of this mission reports estimation_error_rms, so every run "
     "would pass it unchecked; it is reported by every leg of a mission with a [positioning] section (the legs "
     "here, vertical/horizontal: 'dive' (heave/velocity), 'line' (depth/line), 'circle' (depth/circle), 'hold' "
     "(pitch/goto); this mission has no [positioning] section)"),
    ("requirement_unknown", "[plant]", "[requirements]\ncross_trak_rms = 1.0\n\n[plant]",
     "requirements.cross_trak_rms = 1.0: unknown figure; allowed: depth_rms, depth_max_abs, depth_overshoot, "
     "time_to_depth, time_to_depth_settled, pitch_rms, pitch_max_abs, pitch_rms_deg, pitch_max_abs_deg, "
     "time_to_converge, cross_track_rms, cross_track_max, turn_overshoot_max, time_to_proximity, radial_rms, radial_max, hold_rms, "
     "hold_p95, hold_max, saturated_fraction, thrust_effort, estimation_error_rms, good_fixes_rejected_fraction"),
]


# The same, with the text replaced in valid_faults.toml: positioning, sensors, estimator, safety, faults.
INVALID_ENVIRONMENT = [
    ("unknown_positioning_key", "[positioning]", "[positioning]\nfrequency_hz = 0.5",
     "positioning.frequency_hz: unknown key (allowed here: kind, rate_hz, sigma, latency, dropout, outages, "
     "outlier_probability, outlier_size)"),
    ("unknown_depth_sensor_key", "[sensors.depth]", "[sensors.depth]\noffset = 0.1",
     "sensors.depth.offset: unknown key (allowed here: sigma, bias)"),
    ("unknown_sensor", "[sensors.rates]", "[sensors.gyro]",
     "sensors.gyro: unknown key (allowed here: depth, attitude, rates, velocity, heading)"),
    ("unknown_estimator_key", "gate = 4.0", 'gate = 4.0\nfilter = "ukf"',
     "estimator.filter: unknown key (allowed here: kind, position_noise, current_noise, initial_sigma, "
     "initial_current_sigma, gate, max_rejections, range_gate, range_gate_floor, range_gate_slope)"),
    ("unknown_safety_key", "[safety]", "[safety]\nmin_altitude = 2.0",
     "safety.min_altitude: unknown key (allowed here: max_depth, max_position_sigma, on_fault, action)"),
    ("rate_hz_not_a_number", "rate_hz = 0.5 ", 'rate_hz = "fast" ',
     "positioning.rate_hz = 'fast': must be a number"),
    ("rate_hz_zero", "rate_hz = 0.5 ", "rate_hz = 0.0 ",
     "positioning.rate_hz = 0.0: must be > 0"),
    ("velocity_rate_hz_negative", "rate_hz = 2.0", "rate_hz = -2.0",
     "sensors.velocity.rate_hz = -2.0: must be > 0"),
    ("dropout_one", "dropout = 0.3 ", "dropout = 1.0 ",
     "positioning.dropout = 1.0: must be < 1.0"),
    ("dropout_negative", "dropout = 0.3 ", "dropout = -0.1 ",
     "positioning.dropout = -0.1: must be >= 0.0"),
    ("outlier_probability_one", "outlier_probability = 0.05", "outlier_probability = 1",
     "positioning.outlier_probability = 1: must be < 1.0"),
    ("positioning_sigma_negative", "sigma = 1.5 ", "sigma = -1.5 ",
     "positioning.sigma = -1.5: must be >= 0.0"),
    ("depth_sigma_negative", "sigma = 0.05 ", "sigma = -0.05 ",
     "sensors.depth.sigma = -0.05: must be >= 0.0"),
    ("latency_negative", "latency = 1.0 ", "latency = -1.0 ",
     "positioning.latency = -1.0: must be >= 0.0"),
    ("attitude_sigma_not_a_number", "sigma_deg = 0.2", 'sigma_deg = "0.2"',
     "sensors.attitude.sigma_deg = '0.2': must be a number"),
    ("outage_end_before_start", "outages = [[200.0, 320.0]]", "outages = [[320.0, 200.0]]",
     "positioning.outages[0] = [320.0, 200.0]: the end must come after the start"),
    ("outage_of_no_length", "outages = [[200.0, 320.0]]", "outages = [[30.0, 40.0], [200.0, 200.0]]",
     "positioning.outages[1] = [200.0, 200.0]: the end must come after the start"),
    ("outage_before_the_mission", "outages = [[200.0, 320.0]]", "outages = [[-20.0, 20.0]]",
     "positioning.outages[0] = [-20.0, 20.0]: must start at 0 s or later"),
    ("outage_after_max_time", "outages = [[200.0, 320.0]]", "outages = [[600.0, 700.0]]",
     "positioning.outages[0] = [600.0, 700.0]: must start before max_time = 600.0 s"),
    ("outage_not_a_window", "outages = [[200.0, 320.0]]", "outages = [[200.0, 320.0, 400.0]]",
     "positioning.outages[0] = [200.0, 320.0, 400.0]: must be a list of 2 numbers"),
    ("outlier_size_min_above_max", "outlier_size = [50.0, 700.0]", "outlier_size = [700.0, 50.0]",
     "positioning.outlier_size = [700.0, 50.0]: must be [min, max] with 0 < min <= max (m)"),
    ("outlier_size_zero", "outlier_size = [50.0, 700.0]", "outlier_size = [0.0, 700.0]",
     "positioning.outlier_size = [0.0, 700.0]: must be [min, max] with 0 < min <= max (m)"),
    ("gate_zero", "gate = 4.0", "gate = 0.0",
     "estimator.gate = 0.0: must be > 0"),
    ("velocity_reference_air", 'reference = "ground"', 'reference = "air"',
     "sensors.velocity.reference = 'air': must be one of 'water' or 'ground'"),
    ("velocity_enabled_not_a_flag", "enabled = true", "enabled = 1",
     "sensors.velocity.enabled = 1: must be true or false"),
    ("safety_depth_beyond_rating", "max_depth = 30.0 ", "max_depth = 150.0 ",
     "safety.max_depth = 150.0: must be in (0, 100] m (up to the rated depth of MARES)"),
    ("safety_depth_zero", "max_depth = 30.0 ", "max_depth = 0.0 ",
     "safety.max_depth = 0.0: must be > 0"),
    ("max_position_sigma_negative", "max_position_sigma = 15.0", "max_position_sigma = -15.0",
     "safety.max_position_sigma = -15.0: must be > 0"),
    ("on_fault_unknown", 'on_fault = "abort"', 'on_fault = "explode"',
     "safety.on_fault = 'explode': must be one of 'abort' or 'continue'"),
    ("safe_action_unknown", 'action = "surface"', 'action = "sink"',
     "safety.action = 'sink': must be one of 'float' or 'surface'"),
    ("fault_at_max_time", "time = 400.0 ", "time = 600.0 ",
     "faults[0].time = 600.0: must be < max_time = 600.0 s"),
    ("fault_beyond_max_time", "time = 400.0 ", "time = 750.0 ",
     "faults[0].time = 750.0: must be < max_time = 600.0 s"),
    ("outage_fault_end_before_start", "end = 160.0", "end = 90.0",
     "faults[1].end = 90.0: must be > start = 100.0 s"),
    ("outage_fault_after_max_time", "start = 100.0\nend = 160.0", "start = 650.0\nend = 700.0",
     "faults[1].start = 650.0: must be < max_time = 600.0 s"),
    ("outage_fault_without_positioning", POSITIONING_SECTION, "",
     "faults[1].kind = 'positioning_outage': the mission has no [positioning] section"),
    ("fix_sigma_absurd", "sigma = 1.5 ", "sigma = 1e300 ",
     "positioning.sigma = 1e+300: must be in [0, 1,000] m (acoustic positioning off by more than 1 km is no "
     "positioning)"),
    ("outliers_absurd", "outlier_size = [50.0, 700.0]", "outlier_size = [50.0, 1e300]",
     "positioning.outlier_size[1] = 1e+300: must be in (0, 100,000] m (within the 100 km of a mission)"),
    ("depth_bias_absurd", "bias = 0.02 ", "bias = -1e300 ",
     "sensors.depth.bias = -1e+300: must be in [-100, 100] m (a depth gauge off by more than 100 m is broken)"),
    ("attitude_noise_absurd", "sigma_deg = 0.2", "sigma_deg = 1e300",
     "sensors.attitude.sigma_deg = 1e+300: must be in [0, 90] deg (an attitude off by more than 90 deg is no "
     "reading)"),
    ("gyro_bias_absurd", "bias_deg_s = 0.0", "bias_deg_s = 1e300",
     "sensors.rates.bias_deg_s = 1e+300: must be in [-180, 180] deg/s (a gyro off by half a turn per second is "
     "broken)"),
    ("dvl_noise_absurd", "sigma = 0.03 ", "sigma = 1e300 ",
     "sensors.velocity.sigma = 1e+300: must be in [0, 20] m/s (noise above any AUV's speed)"),
    ("current_varying_absurdly", "velocity = [0.1, 0.2, 0.0]",
     "velocity = [0.1, 0.2, 0.0]\nvariation = { speed_sigma = 1e300, direction_sigma_deg = 5.0, time_constant = 60.0 }",
     "current.variation.speed_sigma = 1e+300: must be in [0, 5] m/s (the strongest tidal currents reach about 5 m/s)"),
    ("requirement_of_a_mode_not_flown", "[[legs]]", "[requirements]\nhold_rms = 1.0\n\n[[legs]]",
     "requirements.hold_rms = 1.0: no leg of this mission reports hold_rms, so every run would pass it unchecked; "
     "it is reported by legs whose horizontal mode is 'goto' (the legs here, vertical/horizontal: 'dive' "
     "(heave/velocity), 'line' (depth/line))"),
]

# Faults are told apart by ``kind`` (leg parts by ``mode``): the key path of a message must not carry
# the union's tag ("faults[0].thruster.efficiency"), an unknown key lists the allowed ones, and an
# unknown kind names the kinds there are.
INVALID_FAULT_PARTS = [
    ("unknown_fault_kind", 'kind = "thruster"', 'kind = "battery"',
     "faults[0].kind = 'battery': must be one of 'thruster', 'positioning_outage'"),
    ("missing_fault_kind", 'kind = "thruster"\n', "",
     "faults[0].kind: missing (required: one of 'thruster', 'positioning_outage')"),
    ("unknown_thruster", 'thruster = "port"', 'thruster = "bow"',
     "faults[0].thruster = 'bow': must be one of 'port', 'starboard', 'fore' or 'aft'"),
    ("efficiency_above_one", "efficiency = 0.0 ", "efficiency = 1.5 ",
     "faults[0].efficiency = 1.5: must be <= 1.0"),
    ("efficiency_negative", "efficiency = 0.0 ", "efficiency = -0.5 ",
     "faults[0].efficiency = -0.5: must be >= 0.0"),
    ("fault_time_negative", "time = 400.0 ", "time = -1.0 ",
     "faults[0].time = -1.0: must be >= 0.0"),
    ("key_of_another_fault_kind", 'thruster = "port"', 'thruster = "port"\nstart = 3.0',
     "faults[0].start: unknown key (allowed here: kind, time, thruster, efficiency)"),
]

#: Every invalid case: (text it is made from, case, old, new, message).
CASES = (
    [pytest.param(TOUR_TEXT, *case, id=case[0]) for case in INVALID]
    + [pytest.param(FAULTS_TEXT, *case, id=case[0]) for case in INVALID_ENVIRONMENT]
    + [pytest.param(FAULTS_TEXT, *case, id=case[0]) for case in INVALID_FAULT_PARTS]
)


def write_case(folder: Path, case: str, old: str, new: str, text: str = TOUR_TEXT) -> Path:
    base = "valid_tour.toml" if text is TOUR_TEXT else "valid_faults.toml"
    assert old in text, f"case {case}: the text to replace is not in {base}"
    path = folder / f"{case}.toml"
    path.write_text(text.replace(old, new, 1))
    return path


def test_enough_invalid_cases_are_pinned():
    assert len(INVALID) >= 18
    assert len(INVALID_ENVIRONMENT) + len(INVALID_FAULT_PARTS) >= 14
    names = [case[0] for case in INVALID + INVALID_ENVIRONMENT + INVALID_FAULT_PARTS]
    assert len(set(names)) == len(names)


@pytest.mark.parametrize("text, case, old, new, message", CASES)
def test_invalid_mission_is_refused_with_its_message(tmp_path, text, case, old, new, message):
    path = write_case(tmp_path, case, old, new, text)
    with pytest.raises(InputError) as caught:
        load_mission(path)
    assert str(caught.value) == f"{path}: {message.format(dir=tmp_path)}"
    assert caught.value.source == str(path)


@pytest.mark.parametrize("text, case, old, new, message", CASES)
def test_validate_command_exits_2_with_the_message(tmp_path, text, case, old, new, message):
    path = write_case(tmp_path, case, old, new, text)
    result = runner.invoke(app, ["validate", str(path)])
    assert result.exit_code == 2
    assert result.stderr == f"maresim: {path}: {message.format(dir=tmp_path)}\n"
    assert result.stdout == ""


def test_validate_command_accepts_the_example():
    result = runner.invoke(app, ["validate", str(VALID_TOUR)])
    assert result.exit_code == 0, result.output
    assert result.stdout == f"{VALID_TOUR}: valid (4 legs, vehicle MARES)\n"


def test_validate_command_counts_a_single_leg(tmp_path):
    path = write_case(tmp_path, "one_leg", ALL_LEGS, ALL_LEGS[: ALL_LEGS.index("[[legs]]", 1)])
    result = runner.invoke(app, ["validate", str(path)])
    assert result.exit_code == 0, result.output
    assert result.stdout == f"{path}: valid (1 leg, vehicle MARES)\n"


def test_validate_command_on_a_missing_file_exits_2(tmp_path):
    result = runner.invoke(app, ["validate", str(tmp_path / "nowhere.toml")])
    assert result.exit_code == 2
    assert result.stderr == f"maresim: {tmp_path / 'nowhere.toml'}: {NOT_FOUND}\n"


def test_the_example_loads_with_its_values_and_defaults(mares):
    loaded = load_mission(VALID_TOUR)
    mission = loaded.mission
    assert loaded.path == VALID_TOUR
    assert (mission.name, mission.vehicle, mission.seed, mission.max_time) == ("paper-circle", "mares", 1, 900.0)
    assert mission.current.velocity == (0.2, 0.3, 0.0)
    assert [leg.name for leg in mission.legs] == ["dive", "line", "circle", "hold"]
    dive, line, circle, hold = mission.legs
    assert dive.vertical == VerticalHeave(w=0.5, pitch_deg=0.0)
    assert dive.horizontal == HorizontalVelocity(u=0.0, r=0.0)
    assert dive.until == Until(depth=1.5)
    assert line.vertical == VerticalDepth(depth=5.0, controller="pi")
    assert line.horizontal == HorizontalLine(start=(0.0, 50.0), end=(200.0, 50.0), u=0.5)
    assert line.until.arrived is True
    assert circle.vertical.pitch_deg == 0.0 and circle.vertical.controller == "pi"  # the defaults
    assert circle.horizontal == HorizontalCircle(center=(25.0, 0.0), radius=5.0, direction="ccw", u=0.8)
    assert circle.horizontal.law == "paper"
    assert circle.until.laps == 3.0
    assert hold.vertical == VerticalPitch(pitch_deg=0.0)
    assert hold.horizontal == HorizontalGoto(target=(50.0, 30.0), u=0.5, tolerance=2.0)
    assert hold.until == Until(time=300.0)
    assert mission.plant.vehicle is None
    assert mission.plant.scale == Scale(linear_damping=1.3, quadratic_damping=1.3, added_mass=0.8)


def test_the_plant_is_the_nominal_vehicle_scaled(mares):
    loaded = load_mission(VALID_TOUR)
    assert loaded.vehicle == mares
    assert loaded.plant_vehicle != mares
    assert loaded.plant_vehicle.damping.linear.Y_v == pytest.approx(1.3 * mares.damping.linear.Y_v)
    assert loaded.plant_vehicle.damping.quadratic.N_rr == pytest.approx(1.3 * mares.damping.quadratic.N_rr)
    assert loaded.plant_vehicle.added_mass.Z_wdot == pytest.approx(0.8 * mares.added_mass.Z_wdot)
    assert loaded.plant_vehicle.damping.lift == mares.damping.lift
    assert loaded.plant_vehicle.rigid_body == mares.rigid_body
    assert loaded.thrust_scale == 1.0


def test_without_a_plant_table_the_plant_is_the_nominal_vehicle(tmp_path, mares):
    path = write_case(tmp_path, "no_plant", TOUR_TEXT[TOUR_TEXT.index("[plant]"):TOUR_TEXT.index("[[legs]]")], "")
    loaded = load_mission(path)
    assert loaded.mission.plant is None
    assert loaded.plant_vehicle == loaded.vehicle == mares
    assert loaded.thrust_scale == 1.0


def test_thrust_scale_is_handed_to_the_runner_not_to_the_vehicle(tmp_path, mares):
    path = write_case(tmp_path, "weak", "added_mass = 0.8", "added_mass = 0.8, thrust = 0.7")
    loaded = load_mission(path)
    assert loaded.thrust_scale == 0.7
    assert loaded.plant_vehicle.thrusters == mares.thrusters


def test_optional_parts_take_their_defaults(tmp_path):
    path = tmp_path / "minimal.toml"
    path.write_text(
        'name = "minimal"\nseed = 0\nmax_time = 10\n[start]\nposition = [0, 0, 2]\nattitude_deg = [0, 0, 0]\n'
        '[[legs]]\nname = "drift"\n'
    )
    loaded = load_mission(path)
    mission = loaded.mission
    assert mission.vehicle == "mares" and mission.current is None and mission.plant is None
    assert mission.start.velocity == (0.0, 0.0, 0.0)
    assert mission.max_time == 10.0 and isinstance(mission.max_time, float)
    assert mission.legs == (Leg(name="drift"),)
    assert mission.legs[0].vertical is None and mission.legs[0].horizontal is None
    assert mission.legs[0].until == Until()


def test_the_faults_example_loads_with_its_values():
    mission = load_mission(VALID_FAULTS).mission
    assert (mission.name, mission.seed, mission.max_time) == ("line-with-faults", 7, 600.0)
    assert mission.positioning == Positioning(
        rate_hz=0.5, sigma=1.5, latency=1.0, dropout=0.3, outages=((200.0, 320.0),),
        outlier_probability=0.05, outlier_size=(50.0, 700.0),
    )
    assert mission.positioning.dropout == 0.3
    assert mission.positioning.outages[0] == (200.0, 320.0)
    assert mission.sensors == Sensors(
        depth=DepthSensor(sigma=0.05, bias=0.02),
        attitude=AttitudeSensor(sigma_deg=0.2, bias_deg=0.0),
        rates=RateSensor(sigma_deg_s=0.1, bias_deg_s=0.0),
        velocity=VelocitySensor(enabled=True, reference="ground", rate_hz=2.0, sigma=0.03),
    )
    assert mission.estimator == Estimator(
        kind="kalman", position_noise=0.05, current_noise=0.002, initial_sigma=3.0, initial_current_sigma=0.3,
        gate=4.0
    )
    assert mission.safety == Safety(max_depth=30.0, max_position_sigma=15.0, on_fault="abort", action="surface")
    thruster, outage = mission.faults
    assert thruster == ThrusterFault(time=400.0, thruster="port", efficiency=0.0)
    assert (thruster.kind, mission.faults[0].efficiency) == ("thruster", 0.0)
    assert outage == OutageFault(start=100.0, end=160.0) and outage.kind == "positioning_outage"
    assert [leg.name for leg in mission.legs] == ["dive", "line"]


def test_validate_command_accepts_the_faults_example():
    result = runner.invoke(app, ["validate", str(VALID_FAULTS)])
    assert result.exit_code == 0, result.output
    assert result.stdout == f"{VALID_FAULTS}: valid (2 legs, vehicle MARES)\n"


def test_without_the_new_sections_the_world_is_the_papers(tmp_path):
    """No [positioning]: control on the true position; exact sensors, no DVL, no faults, never abort."""
    mission = load_mission(VALID_TOUR).mission
    assert mission.positioning is None
    assert mission.sensors == Sensors()
    assert mission.sensors.depth == DepthSensor(sigma=0.0, bias=0.0)
    assert mission.sensors.velocity.enabled is False and mission.sensors.velocity.reference == "water"
    assert mission.estimator == Estimator()
    assert mission.safety == Safety(max_depth=None, max_position_sigma=20.0, on_fault="continue", action="float")
    assert mission.faults == ()
    path = write_case(tmp_path, "bare_positioning", "[[legs]]", "[positioning]\n\n[[legs]]")
    positioning = load_mission(path).mission.positioning
    assert positioning == Positioning(rate_hz=0.5, sigma=1.5, latency=0.0, dropout=0.0, outages=(),
                                      outlier_probability=0.0, outlier_size=(50.0, 700.0))


def test_environment_problems_are_reported_together(tmp_path):
    text = FAULTS_TEXT.replace("outlier_size = [50.0, 700.0]", "outlier_size = [700.0, 50.0]")
    text = text.replace("max_depth = 30.0 ", "max_depth = 101.0 ").replace("time = 400.0 ", "time = 600.0 ")
    path = tmp_path / "three.toml"
    path.write_text(text.replace("end = 160.0", "end = 100.0"))
    with pytest.raises(InputError) as caught:
        load_mission(path)
    assert caught.value.problems == [
        "positioning.outlier_size = [700.0, 50.0]: must be [min, max] with 0 < min <= max (m)",
        "safety.max_depth = 101.0: must be in (0, 100] m (up to the rated depth of MARES)",
        "faults[0].time = 600.0: must be < max_time = 600.0 s",
        "faults[1].end = 100.0: must be > start = 100.0 s",
    ]


def test_the_safety_depth_is_checked_against_the_missions_vehicle(tmp_path):
    copy_vehicle(tmp_path / "shallow.toml", "SHALLOW", rated_depth=20.0)
    text = FAULTS_TEXT.replace('vehicle = "mares"', 'vehicle = "shallow.toml"')
    path = tmp_path / "shallow_safety.toml"
    path.write_text(text)
    with pytest.raises(InputError) as caught:
        load_mission(path)
    assert caught.value.problems == [
        "safety.max_depth = 30.0: must be in (0, 20] m (up to the rated depth of SHALLOW)"
    ]


def test_the_faults_example_of_the_documentation_validates(tmp_path):
    text = (ROOT / "docs/missions.md").read_text()
    blocks = [block[: block.index("```")] for block in text.split("```toml\n")[1:]]
    (example,) = [block for block in blocks if "[[faults]]" in block]
    path = tmp_path / "doc_example.toml"
    path.write_text(example)
    mission = load_mission(path).mission
    assert mission.positioning.dropout == 0.3 and mission.positioning.outages == ((120.0, 240.0),)
    assert mission.safety.on_fault == "abort"
    assert mission.faults == (ThrusterFault(time=300.0, thruster="port", efficiency=0.0),)


def test_type_problems_are_reported_together(tmp_path):
    text = TOUR_TEXT.replace("seed = 1 ", 'seed = "one" ').replace("radius = 5.0", "radius = -5.0")
    path = tmp_path / "two.toml"
    path.write_text(text.replace('mode = "heave"', 'mode = "hover"'))
    with pytest.raises(InputError) as caught:
        load_mission(path)
    assert caught.value.problems == [
        "seed = 'one': must be a whole number",
        "legs[0].vertical.mode = 'hover': must be one of 'velocity', 'heave', 'depth', 'pitch', 'external', 'yoyo'",
        "legs[2].horizontal.radius = -5.0: must be > 0",
    ]
    assert str(caught.value).startswith(f"{path}: 3 problems:\n  - seed = 'one'")


def test_range_problems_are_reported_together(tmp_path):
    text = TOUR_TEXT.replace("depth = 25.0 }", "depth = 125.0 }").replace("u = 0.8 }", "u = 2.0 }")
    path = tmp_path / "three.toml"
    path.write_text(text.replace("end = [200.0, 50.0]", "end = [0.0, 50.0]"))
    with pytest.raises(InputError) as caught:
        load_mission(path)
    assert caught.value.problems == [
        "legs[1].horizontal.end = [0.0, 50.0]: must be at least 0.1 m from start = [0.0, 50.0] (a line needs two "
        "distinct points; this one is 0 m long)",
        "legs[2].vertical.depth = 125.0: must be in [0, 100] m (from the surface to the rated depth of MARES)",
        "legs[2].horizontal.u = 2.0: must be in (0, 1.46] m/s (above 0, up to the top speed of MARES)",
    ]


def test_an_empty_list_of_legs_is_refused():
    with pytest.raises(InputError) as caught:
        load_mission(VALID_TOUR, overrides={"legs": []})
    assert str(caught.value) == f"{VALID_TOUR}: legs = []: must list at least one leg"


def test_overrides_change_only_their_values():
    base = load_mission(VALID_TOUR).mission
    changed = load_mission(VALID_TOUR, overrides={"seed": 3, "legs[1].horizontal.u": 0.75}).mission
    assert changed.seed == 3 and base.seed == 1
    assert changed.legs[1].horizontal.u == 0.75
    assert changed.legs[1].horizontal.start == base.legs[1].horizontal.start
    assert changed.legs[0] == base.legs[0] and changed.legs[2:] == base.legs[2:]
    assert changed.start == base.start and changed.plant == base.plant


def test_an_override_is_checked_like_the_file():
    with pytest.raises(InputError) as caught:
        load_mission(VALID_TOUR, overrides={"legs[2].horizontal.u": 1.6})
    assert str(caught.value) == (
        f"{VALID_TOUR}: legs[2].horizontal.u = 1.6: must be in (0, 1.46] m/s (above 0, up to the top speed of MARES)"
    )


def test_an_override_of_a_key_not_in_the_file_is_refused():
    with pytest.raises(InputError) as caught:
        load_mission(VALID_TOUR, overrides={"legs[9].name": "extra"})
    assert str(caught.value) == f"{VALID_TOUR}: override 'legs[9].name': legs[9] does not exist in the file"


def copy_vehicle(path: Path, name: str, rated_depth: float = 100.0, gains: str | None = MARES_GAINS_TEXT) -> Path:
    """A copy of mares.toml named ``name``, with ``gains`` as its gains file beside it (none if None)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    text = MARES_TEXT.replace('name = "MARES"', f'name = "{name}"', 1)
    path.write_text(text.replace("rated_depth = 100.0 ", f"rated_depth = {rated_depth} ", 1))
    if gains is not None:
        path.with_name(path.stem + ".gains.toml").write_text(gains)
    return path


def test_vehicle_paths_are_relative_to_the_mission_file(tmp_path, monkeypatch):
    copy_vehicle(tmp_path / "vehicles/shallow.toml", "SHALLOW", rated_depth=30.0)
    copy_vehicle(tmp_path / "missions/truth.toml", "TRUTH")
    mission_dir = tmp_path / "missions"
    text = TOUR_TEXT.replace('vehicle = "mares"', 'vehicle = "../vehicles/shallow.toml"')
    path = mission_dir / "relative.toml"
    path.write_text(text.replace("[plant]", '[plant]\nvehicle = "truth.toml"'))
    monkeypatch.chdir(tmp_path / "vehicles")  # neither name resolves from the working directory
    loaded = load_mission(path)
    assert loaded.vehicle.name == "SHALLOW" and loaded.vehicle.limits.rated_depth == 30.0
    assert loaded.plant_vehicle.name == "TRUTH"
    mares_truth = read_toml(mission_dir / "truth.toml")
    assert loaded.plant_vehicle.damping.linear.X_u == pytest.approx(1.3 * mares_truth["damping"]["linear"]["X_u"])


def test_the_limits_are_those_of_the_missions_vehicle(tmp_path):
    copy_vehicle(tmp_path / "shallow.toml", "SHALLOW", rated_depth=20.0)
    path = write_case(tmp_path, "too_deep", 'vehicle = "mares"', 'vehicle = "shallow.toml"')
    with pytest.raises(InputError) as caught:
        load_mission(path)
    assert caught.value.problems == [
        "legs[2].vertical.depth = 25.0: must be in [0, 20] m (from the surface to the rated depth of SHALLOW)"
    ]


def test_a_broken_vehicle_file_is_named_with_its_problem(tmp_path):
    broken = tmp_path / "broken.toml"
    broken.write_text(MARES_TEXT.replace("mass = 32.2 ", "mass = -32.2 ", 1))
    (tmp_path / "broken.gains.toml").write_text(MARES_GAINS_TEXT)
    path = write_case(tmp_path, "broken_vehicle", 'vehicle = "mares"', 'vehicle = "broken.toml"')
    with pytest.raises(InputError) as caught:
        load_mission(path)
    assert str(caught.value) == (
        f"{path}: vehicle = 'broken.toml': the vehicle file {broken} is invalid: rigid_body.mass = -32.2: must be > 0"
    )


def test_a_scale_that_breaks_the_plant_is_refused(tmp_path):
    path = write_case(tmp_path, "heavy", "added_mass = 0.8", "added_mass = 0.8, mass = 100.0")
    with pytest.raises(InputError) as caught:
        load_mission(path)
    (problem,) = caught.value.problems
    assert problem.startswith(
        "plant.scale: the scaled plant breaks a vehicle rule: rigid_body.mass and added_mass: "
        "the mass matrix M = M_RB + M_A is not positive definite"
    )


def test_mission_from_dict_matches_the_file():
    data = read_toml(VALID_TOUR)
    loaded = mission_from_dict(data, source="tour", base_dir=VALID_TOUR.parent)
    assert loaded.path is None
    assert loaded.mission == load_mission(VALID_TOUR).mission
    data["legs"][2]["horizontal"]["radius"] = 0
    with pytest.raises(InputError) as caught:
        mission_from_dict(data, source="tour", base_dir=None)
    assert str(caught.value) == "tour: legs[2].horizontal.radius = 0: must be > 0"


def test_records_take_their_mode_tag_by_default():
    assert VerticalDepth(depth=5.0).mode == "depth"
    assert HorizontalGoto(target=(1.0, 2.0), u=0.5).mode == "goto"
    with pytest.raises(ValidationError, match="Input should be 'depth'"):
        VerticalDepth(depth=5.0, mode="pitch")


#: The paper's missions and the built-in default mission, whichever exist.
SHIPPED = sorted(
    path for folder in (ROOT / "missions", ROOT / "src/maresim/missions") for path in folder.rglob("*.toml")
)


@pytest.mark.parametrize("path", SHIPPED, ids=[str(p.relative_to(ROOT)) for p in SHIPPED])
def test_every_shipped_mission_validates(path):
    loaded = load_mission(path)
    assert loaded.mission.legs


#: A short mission that flies every vertical and every horizontal mode (and a leg with neither part).
EVERY_MODE = """
name = "every-mode"
seed = 2
max_time = 240.0
[start]
position = [0.0, 0.0, 3.0]
attitude_deg = [0.0, 0.0, 0.0]
[[legs]]
name = "velocity"
vertical = { mode = "velocity", w = 0.1, q = 0.0 }
horizontal = { mode = "velocity", u = 0.3, r = 0.0 }
until = { time = 5.0 }
[[legs]]
name = "heave and heading"
vertical = { mode = "heave", w = 0.1 }
horizontal = { mode = "heading", heading_deg = 45.0, u = 0.5 }
until = { time = 15.0 }
[[legs]]
name = "depth and line"
vertical = { mode = "depth", depth = 4.0 }
horizontal = { mode = "line", start = [0.0, 0.0], end = [30.0, 10.0], u = 0.6 }
until = { time = 20.0 }
[[legs]]
name = "pitch and circle"
vertical = { mode = "pitch", pitch_deg = 0.0 }
horizontal = { mode = "circle", center = [30.0, 20.0], radius = 8.0, u = 0.6 }
until = { time = 20.0 }
[[legs]]
name = "hold and goto"
horizontal = { mode = "goto", target = [20.0, 20.0], u = 0.6 }
until = { time = 80.0 }
[[legs]]
name = "line of sight"
horizontal = { mode = "los", start = [20.0, 20.0], end = [0.0, 40.0], u = 0.6, lookahead = 4.0 }
until = { time = 20.0 }
[[legs]]
name = "waypoints and yoyo"
vertical = { mode = "yoyo", depth_min = 3.0, depth_max = 6.0, pitch_deg = 15.0 }
horizontal = { mode = "waypoints", points = [[0.0, 40.0], [20.0, 40.0], [20.0, 60.0]], u = 0.6, law = "los" }
until = { time = 20.0 }
[[legs]]
name = "rows"
horizontal = { mode = "rows", origin = [20.0, 60.0], heading_deg = 180.0, length = 20.0, spacing = 8.0, count = 2, u = 0.6, law = "paper" }
until = { time = 20.0 }
[[legs]]
name = "drift"
until = { time = 5.0 }
[[legs]]
name = "external"
vertical = { mode = "external" }
horizontal = { mode = "external", control = "thrust" }
until = { time = 5.0 }
"""


@pytest.mark.parametrize("positioning", [False, True], ids=["true_state", "on_fixes"])
def test_the_declared_figures_of_each_leg_are_those_its_summary_has(tmp_path, positioning):
    """The requirement check relies on leg_entries (what a leg of given modes reports): compared here with
    the summaries of a real flight of every mode, on the true state and on fixes. A misspelt figure, or
    a mode whose figures the derivation gets wrong, fails here; every requirement a sweep can check is a
    figure some flown leg has."""
    from maresim.mission.loading import leg_entries, leg_modes
    from maresim.mission.schema import REQUIREMENT_METRICS
    from maresim.flight.mission_run import fly, summary_of

    path = tmp_path / "every_mode.toml"
    path.write_text(EVERY_MODE.replace("[[legs]]", "[positioning]\n[[legs]]", 1) if positioning else EVERY_MODE)
    loaded = load_mission(path)
    summary = summary_of(fly(loaded))
    assert [leg["name"] for leg in summary["legs"]] == [leg.name for leg in loaded.mission.legs]
    flown = set()
    for leg, figures in zip(loaded.mission.legs, summary["legs"]):
        assert (figures["vertical_mode"], figures["horizontal_mode"]) == leg_modes(leg)
        assert sorted(leg_entries(*leg_modes(leg), positioning=positioning)) == sorted(figures), leg.name
        flown |= set(figures)
    modes = {leg_modes(leg) for leg in loaded.mission.legs}
    assert {v for v, _ in modes} == set(VERTICAL_MODES) and {h for _, h in modes} == set(HORIZONTAL_MODES)
    if positioning:
        assert set(REQUIREMENT_METRICS) <= flown


def _fields_of(record: type, seen: set[type]) -> set[str]:
    """Every field name of a record and of the records its fields hold."""
    import dataclasses
    import typing

    from maresim.mission.loading import _records_in

    names: set[str] = set()
    if record in seen:
        return names
    seen.add(record)
    hints = typing.get_type_hints(record, include_extras=True)
    for field in dataclasses.fields(record):
        names.add(field.name)
        for inner in _records_in(hints[field.name]):
            names |= _fields_of(inner, seen)
    return names


def test_the_documentation_covers_every_field_and_section():
    """docs/missions.md names every key of the format (walked from the records, so a new one must be
    documented), the [requirements] and [current] variation sections, every figure a requirement may
    bound, the shipped tour's real path, and links docs/limits.md."""
    from maresim.mission.schema import REQUIREMENT_METRICS, Mission

    text = (ROOT / "docs/missions.md").read_text()
    keys = _fields_of(Mission, set())
    assert {"variation", "speed_sigma", "requirements", "max_rejections"} <= keys
    written = [(f"`{key}", f"`[{key}", f"`[[{key}", f".{key}]`") for key in sorted(keys)]  # a key, or a table
    assert not [forms[0][1:] for forms in written if not any(form in text for form in forms)]
    assert not [figure for figure in REQUIREMENT_METRICS if f"`{figure}`" not in text]
    assert "## `[requirements]`" in text and "`variation`" in text and "The current is constant over the run." not in text
    assert "missions/tour.toml" not in text and "src/maresim/missions/default.toml" in text
    assert (ROOT / "src/maresim/missions/default.toml").is_file() and "docs/limits.md" in text


def test_the_limits_page_gives_every_declared_limit():
    """Every plausible range declared for missions, vehicles and gains, and the limits on files, lists and
    memory, appear in docs/limits.md as the messages write them."""
    from maresim.control import gains
    from maresim.mission import loading
    from maresim.model import vehicle_file
    from maresim.validation import MAX_FILE_BYTES, MAX_NESTING, Range

    def ranges(value):
        if isinstance(value, Range):
            yield value
        elif isinstance(value, dict):
            for item in value.values():
                yield from ranges(item)
        elif isinstance(value, tuple):
            for item in value:
                yield from ranges(item)

    from maresim.guidance.registry import HORIZONTAL

    declared = [found for module in (loading, vehicle_file, gains) for value in vars(module).values()
                for found in ranges(value)]
    declared += [found for mode in HORIZONTAL for found in ranges(tuple(mode.ranges.values()))]
    from maresim.control import yoyo

    declared += [found for value in vars(yoyo).values() for found in ranges(value)]
    assert len(declared) >= 30
    text = (ROOT / "docs/limits.md").read_text()
    assert not sorted({str(found) for found in declared if str(found) not in text})
    for figure in (f"{MAX_FILE_BYTES:,} bytes", f"{MAX_NESTING} levels", f"{loading.MAX_LIST_LENGTH:,} entries",
                   "4 GiB", loading.MEMORY_LIMIT_VARIABLE, f"{loading.LINE_LENGTH:g} m", "(-89, 89) deg"):
        assert figure in text, figure
    assert loading.DEFAULT_MEMORY_LIMIT == 4 * 1024 ** 3
