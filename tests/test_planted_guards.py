"""Guards for nine bugs that once passed every test but the golden hashes (issue 19, item 9).

Each test checks one behaviour against a source the code under test does not produce: a closed form of
the paper's laws, the mission file, the vehicle and gains files (read here with tomllib), or the true
state. Each names the bug it was seen to catch ("Planted: ..."): planted in a copy of src/, the test
failed, and the plant was reverted. Measured values are in the comments; margins are about 3x them.
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from maresim.control.gains import load_gains, override_gains, pack_controller
from maresim.control.leg_blocks import Memory
from maresim.control.velocity import horizontal_velocity_control
from maresim.control.vertical_position import depth_reference
from maresim.flight.mission_run import fly
from maresim.flight.simulation import Simulation
from maresim.guidance import waypoints
from maresim.mission.loading import mission_from_dict
from maresim.model.packed import pack_vehicle
from maresim.model.vehicle_file import gains_path_for, load_vehicle, resolve_vehicle_path
from maresim.sim import closed_loop

VEHICLE_FILE = resolve_vehicle_path("mares")
VEHICLE_TOML = tomllib.loads(VEHICLE_FILE.read_text())
GAINS_TOML = tomllib.loads(gains_path_for(VEHICLE_FILE).read_text())
THRUSTERS = {thruster["name"]: thruster for thruster in VEHICLE_TOML["thrusters"]}
PERIOD = GAINS_TOML["loop"]["control_period"]


def mission(legs, max_time=60.0, start=(0.0, 0.0, 5.0), **sections):
    data = dict(name="guard", vehicle="mares", seed=1, max_time=max_time,
                start=dict(position=list(start), attitude_deg=[0.0, 0.0, 0.0]), legs=legs, **sections)
    return mission_from_dict(data, source="guard", base_dir=None)


def hold(horizontal=None, depth=5.0, **leg):
    """A leg holding ``depth`` with the PI controller (eq. 34-38), ``horizontal`` (default: 0.5 m/s ahead)."""
    return dict(name="hold", vertical=dict(mode="depth", depth=depth),
                horizontal=horizontal or dict(mode="velocity", u=0.5, r=0.0), **leg)


def at(log, time):
    """The row index of the log at ``time`` (s)."""
    return int(np.searchsorted(log.t, time - 1e-9))


# --- 1. the horizontal velocity controller's gain k_e (eq. 12-14) ---------------------------------------

def _reduced_horizontal_model():
    """M and P of the (u, v, r) subsystem (port and starboard columns), built from the vehicle file's numbers."""
    body, added = VEHICLE_TOML["rigid_body"], VEHICLE_TOML["added_mass"]
    m, (x_g, y_g, _) = body["mass"], body["center_of_gravity"]
    mass = np.array([[m - added["X_udot"], 0.0, -m * y_g],
                     [0.0, m - added["Y_vdot"], m * x_g - added["Y_rdot"]],
                     [-m * y_g, m * x_g - added["N_vdot"], body["inertia"][2][2] - added["N_rdot"]]])
    columns = []
    for name in ("port", "starboard"):
        position, direction = np.array(THRUSTERS[name]["position"]), np.array(THRUSTERS[name]["direction"])
        columns.append([direction[0], direction[1], np.cross(position, direction)[2]])
    return mass, np.array(columns).T


def test_the_horizontal_velocity_law_scales_its_error_term_with_the_overridden_k_e():
    """Eq. (12)/(14): f = P^+ [(C + D) nu + g - k_e M e]; two values of k_e differ by -(k2 - k1) P^+ M e
    whatever C, D and g are, with k_e taken from a gains override.

    Planted: the kernel's ``k_e = ctrl[VH_K_E]`` replaced by 1.0 (the shipped value): the difference is 0."""
    vehicle = load_vehicle("mares")
    gains = load_gains(gains_path_for(VEHICLE_FILE))
    packed = pack_vehicle(vehicle)
    nu = np.array([0.7, 0.05, 0.02, 0.01, -0.02, 0.08])
    u_ref, r_ref = 0.5, -0.05  # errors 0.2 m/s and 0.13 rad/s, inside the saturations (0.4, 0.3)
    thrusts = {}
    for k_e in (0.5, 3.0):
        ctrl = pack_controller(vehicle, override_gains(gains, {"velocity_horizontal": {"k_e": k_e}}))
        out = np.zeros(2)
        horizontal_velocity_control(10.0, nu, 1.0, 0.0, 1.0, 0.0, u_ref, r_ref, packed, ctrl, np.zeros((8, 6)), out)
        thrusts[k_e] = out
    mass, allocation = _reduced_horizontal_model()
    error = np.array([nu[0] - u_ref, 0.0, nu[5] - r_ref])
    expected = -(3.0 - 0.5) * np.linalg.pinv(allocation) @ mass @ error
    np.testing.assert_allclose(thrusts[3.0] - thrusts[0.5], expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("k_e", [0.5, 2.0])
def test_the_yaw_rate_error_decays_at_the_overridden_k_e(k_e):
    """On the nominal plant V = 1/2 e^T e obeys V_dot = -2 k_e V (eq. 12-14): a small yaw-rate step's error
    decays as exp(-k_e t), with k_e from the mission's [gains] (measured 0.501 and 2.055 1/s, 0.5-2 s).

    Planted: the kernel's k_e replaced by 1.0: the error decays at 1.0 /s whatever the override."""
    log = fly(mission([hold(dict(mode="velocity", u=0.5, r=0.05))], max_time=3.0,
                      gains={"velocity_horizontal": {"k_e": k_e}})).log
    error = log["r"] - 0.05
    first, last = at(log, 0.5), at(log, 2.0)
    rate = -math.log(abs(error[last]) / abs(error[first])) / (log.t[last] - log.t[first])
    assert rate == pytest.approx(k_e, rel={0.5: 0.01, 2.0: 0.08}[k_e])  # measured 0.501 and 2.055


# --- 2. the depth PI's anti-windup (eq. 38) ------------------------------------------------------------

def test_the_depth_reference_holds_its_integral_at_zero_outside_the_error_bound():
    """Eq. (38) in the depth loop itself (eq. 34, 36): beyond max_error_z the integral is 0 whatever it was,
    and the proportional term takes the error clipped to max_error_z.

    Planted: depth_reference integrating the error always (no eq. 38): the integral becomes 0.3 - 0.1."""
    depth_pi = GAINS_TOML["depth_pi"]
    ctrl = pack_controller(load_vehicle("mares"), load_gains(gains_path_for(VEHICLE_FILE)))
    w_ref, integral = depth_reference(0.0, 10.0, 0.0, 0.0, 0.3, PERIOD, ctrl)
    assert integral == 0.0
    assert w_ref == pytest.approx(min(depth_pi["K_pz"] * depth_pi["max_error_z"], depth_pi["max_w_ref"]))
    error = 0.2  # inside the bound: the integral grows by e dt
    _, integral = depth_reference(5.0 + error, 5.0, 0.0, 0.0, 0.3, PERIOD, ctrl)
    assert integral == pytest.approx(0.3 + error * PERIOD, rel=1e-12)


def test_a_long_dive_leaves_the_depth_integral_at_zero_until_the_error_is_inside_its_bound():
    """A 20 m dive drives the depth PI into saturation for about 48 s: on every tick with |e_z| > max_error_z
    (e_z = (z - z_ref) / cos(theta), eq. 34, from the true state) the integral is exactly 0 (eq. 38), and on
    the first tick back inside it restarts from zero (e_z dt).

    Planted: depth_reference integrating the error always: it reaches about -400 m s before the error is
    back inside."""
    max_error = GAINS_TOML["depth_pi"]["max_error_z"]
    sim = Simulation(mission([hold(depth=20.0)], max_time=60.0, start=(0.0, 0.0, 0.0)))
    errors, integrals = [], []
    while not sim.done:
        state = sim.state  # the state the tick's controllers read (exact sensors, no positioning)
        sim.step()
        errors.append((state.z - 20.0) / math.cos(state.theta))
        integrals.append(sim._run[closed_loop.Run.MEMORY + Memory.INT_Z])
    errors, integrals = np.array(errors[:-1]), np.array(integrals[:-1])  # the last tick only logs the end
    outside = np.abs(errors) > max_error
    assert outside.sum() >= 4000  # 4,769 ticks of saturation
    assert np.all(integrals[outside] == 0.0)
    back = int(np.argmax(outside[:-1] & ~outside[1:])) + 1  # the first tick inside after one outside
    assert outside[back - 1] and not outside[back]
    assert integrals[back] == pytest.approx(errors[back] * PERIOD, rel=1e-9)


# --- 3. ILOS: the integral carried into the next segment as the current it stands for -------------------

def test_the_ilos_integral_starts_the_next_segment_as_the_current_across_it():
    """docs/missions.md: at a switch the integral is carried as the current it stands for. A north segment
    in a 0.2 m/s current from the west settles at the crab angle atan(kappa y / Delta) of u sin = 0.2 m/s;
    the next segment turns 60 deg, and its integral starts from the same current's component across it,
    0.2 cos(60 deg) = 0.1 m/s (the mission file's current; measured 0.1003 after the switch's tick).

    Planted: _switch leaving the integral as it was for ilos: the next segment starts from 0.2 m/s."""
    u, lookahead, kappa = 0.8, GAINS_TOML["ilos"]["lookahead"], GAINS_TOML["ilos"]["kappa"]
    turn = math.radians(60.0)
    points = [[0.0, 0.0], [120.0, 0.0], [120.0 + 120.0 * math.cos(turn), 120.0 * math.sin(turn)]]
    sim = Simulation(mission([hold(dict(mode="waypoints", points=points, u=u, law="ilos"), until=dict(arrived=True))],
                             max_time=200.0, current=dict(velocity=[0.0, 0.2, 0.0])))
    memory = slice(closed_loop.Run.MEMORY, closed_loop.Run.MEMORY + closed_loop.MEMORY_SIZE)
    while not sim.done:
        state, before = sim.state, sim._run[memory].copy()
        sim.step()
        after = sim._run[memory]
        if after[waypoints.WaypointsMemory.SEGMENT] == 1.0:
            break
    assert after[waypoints.WaypointsMemory.SEGMENT] == 1.0

    def current_for(integral):  # u sin(beta), beta = atan(kappa y_int / Delta)
        return u * math.sin(math.atan(kappa * integral / lookahead))

    assert current_for(before[waypoints.WaypointsMemory.INT_PATH]) == pytest.approx(0.2, abs=1e-3)  # 0.2000
    # the transformation of docs/missions.md, then the switch's own tick of d(y_int)/dt on the new segment
    across = current_for(before[waypoints.WaypointsMemory.INT_PATH]) * math.cos(turn)
    carried = lookahead / kappa * math.tan(math.asin(across / u))
    x1, y1 = points[1]
    cross = -(state.x - x1) * math.sin(turn) + (state.y - y1) * math.cos(turn)
    offset = cross + kappa * carried
    expected = carried + PERIOD * lookahead * cross / (lookahead ** 2 + offset ** 2)
    assert after[waypoints.WaypointsMemory.INT_PATH] == pytest.approx(expected, rel=1e-9)
    assert current_for(after[waypoints.WaypointsMemory.INT_PATH]) == pytest.approx(0.2 * math.cos(turn),
                                                                   abs=1e-3)  # 0.1003


# --- 4. a thruster fault strikes the thruster the mission names ----------------------------------------

@pytest.mark.parametrize("thruster", ["port", "starboard", "fore", "aft"])
def test_a_thruster_fault_silences_the_named_thruster_and_turns_the_vehicle_its_way(thruster):
    """From the fault's time the named thruster delivers nothing (its efficiency 0, the mission's fault) and
    its partner still pushes; the true rate turns away from the moment the failed thruster gave, computed
    from its force and the vehicle file's thruster position: yaw for a stern thruster, pitch for a vertical.

    Planted: fault_table striking the other thruster of the pair (port for starboard, fore for aft)."""
    fault_time = 10.0
    log = fly(mission([hold(dict(mode="velocity", u=0.8, r=0.0))], max_time=fault_time + 0.5,
                      faults=[dict(kind="thruster", time=fault_time, thruster=thruster, efficiency=0.0)])).log
    partner = {"port": "starboard", "starboard": "port", "fore": "aft", "aft": "fore"}[thruster]
    before, after = at(log, fault_time) - 1, slice(at(log, fault_time), None)
    assert np.all(log[f"f_{thruster}"][after] == 0.0)
    assert np.abs(log[f"f_{partner}"][after]).min() > 1.0  # 6.7 N (stern), 1.5 N (vertical)
    spec = THRUSTERS[thruster]
    moment = np.cross(spec["position"], spec["direction"]) * log[f"f_{thruster}"][before]  # K, M, N (N m)
    axis, rate = (2, "r") if thruster in ("port", "starboard") else (1, "q")
    assert abs(moment[axis]) > 0.1  # 0.67 N m (stern), 0.75-0.83 N m (vertical)
    change = log[rate][-1] - log[rate][before]
    assert np.sign(change) == -np.sign(moment[axis]) and abs(change) > 0.005  # 0.02-0.045 rad/s


# --- 5. [plant] scale.thrust -----------------------------------------------------------------------------

@pytest.mark.parametrize("scale", [1.0, 0.5])
def test_scaled_thrust_sets_the_steady_surge_speed_of_the_vehicle_files_damping(scale):
    """Two stern thrusts of 10 N, delivered at ``scale`` of their force, balance the surge drag of the vehicle
    file, s (f_p + f_s) = -X_u u - X_u|u| u^2: u = 0.98323 m/s at 1, 0.68311 m/s at 0.5 (measured within 4.1e-5
    relative after 60 s, the surge still settling).

    Planted: loop_settings ignoring loaded.thrust_scale (1.0): 0.983 m/s at scale 0.5."""
    sections = {} if scale == 1.0 else {"plant": {"scale": {"thrust": scale}}}
    sim = Simulation(mission([hold(dict(mode="external", control="thrust"))], max_time=60.0, **sections))
    sim.set_thrust([10.0, 10.0, 0.0, 0.0])
    sim.run()
    damping = VEHICLE_TOML["damping"]
    linear, quadratic, force = -damping["linear"]["X_u"], -damping["quadratic"]["X_uu"], scale * 20.0
    expected = (-linear + math.sqrt(linear ** 2 + 4.0 * quadratic * force)) / (2.0 * quadratic)
    assert sim.state.u == pytest.approx(expected, rel=1.5e-4)  # measured 4.1e-5 (0.5) after 60 s, still settling


# --- 6 and 8. the filter's covariance, and the supervisor's limit on it ----------------------------------

ESTIMATOR = dict(position_noise=0.005, current_noise=0.0005, initial_sigma=2.0, initial_current_sigma=0.3)


def riccati_sigma(ticks, fix_sigma=None, fix_every=None):
    """1-sigma of x_est at each tick, from the discrete Riccati recursion of the filter's model (kalman.py's
    docstring: x_{k+1} = x_k + dt (v + c_x), c constant, white process noise of the [estimator]'s densities),
    one axis; a fix (variance fix_sigma^2) every ``fix_every`` ticks is applied before the tick's supervisor
    and log, the prediction after them."""
    covariance = np.diag([ESTIMATOR["initial_sigma"] ** 2, ESTIMATOR["initial_current_sigma"] ** 2])
    transition = np.array([[1.0, PERIOD], [0.0, 1.0]])
    noise = np.diag([ESTIMATOR["position_noise"] ** 2 * PERIOD, ESTIMATOR["current_noise"] ** 2 * PERIOD])
    sigma = np.empty(ticks)
    for tick in range(ticks):
        if fix_every and tick > 0 and tick % fix_every == 0:
            gain = covariance[:, 0] / (covariance[0, 0] + fix_sigma ** 2)
            covariance = covariance - np.outer(gain, covariance[0])
        sigma[tick] = math.sqrt(covariance[0, 0])
        covariance = transition @ covariance @ transition.T + noise
    return sigma


@pytest.mark.parametrize("fix_sigma", [4.0, 0.5])
def test_the_filter_weighs_each_fix_by_the_missions_sigma(fix_sigma):
    """The filter's sigma_x on every tick equals the Riccati recursion with the mission's fix variance
    sigma^2 (every fix accepted; measured within 4e-16 relative, for 4 and 0.5 m over 120 s).

    Planted: loop_settings giving the filter 1.5 m whatever [positioning] sigma says."""
    log = fly(mission([hold()], max_time=120.0, positioning=dict(rate_hz=0.5, sigma=fix_sigma),
                      estimator=ESTIMATOR)).log
    sigma = log["sigma_x"][:-1]  # the last row is the final state
    assert set(log.labels("fix_status")[:-1]) == {"none", "accepted"}
    expected = riccati_sigma(len(sigma), fix_sigma, round(1.0 / (0.5 * PERIOD)))
    np.testing.assert_allclose(sigma, expected, rtol=1e-9)


@pytest.mark.parametrize("limit", [3.0, 5.0])
def test_the_supervisor_aborts_when_the_position_sigma_passes_its_limit(limit):
    """With no fix at all the covariance grows by the recursion alone; the supervisor ends the mission on
    the first tick whose 1-sigma exceeds safety.max_position_sigma (docs/missions.md): 7.46 s for 3 m.

    Planted: the supervisor comparing the variance with the limit, not its square (abort at 0 s for 3 m)."""
    result = fly(mission([hold()], max_time=60.0, estimator=ESTIMATOR, safety=dict(max_position_sigma=limit),
                         positioning=dict(outages=[[0.0, 100.0]])))
    supervisor = result.log.labels("supervisor")
    first = int(np.argmax(supervisor != "normal"))
    expected = int(np.argmax(riccati_sigma(6001) > limit))
    assert result.status == "aborted" and supervisor[first] == "position uncertainty"
    assert expected > 0 and result.log.t[first] == pytest.approx(expected * PERIOD, abs=1e-9)


# --- 7. the safe action "surface" ----------------------------------------------------------------------

def test_surfacing_after_an_abort_rises_at_the_safe_actions_speed():
    """After a depth-limit abort with safety.action = "surface" the true depth only decreases once the dive's
    momentum is spent (0.11 m of overshoot), the vehicle rises at the 0.3 m/s of the safe action
    (sim/closed_loop.py; measured 0.3000) and the run ends at the surface (0.3 m) within 300 s.

    Planted: the safe action asking for w = +0.3 m/s (down): the vehicle dives for the 300 s."""
    result = fly(mission([hold(depth=12.0)], max_time=200.0, safety=dict(max_depth=8.0, action="surface")))
    log = result.log
    aborted = int(np.argmax(log.labels("supervisor") != "normal"))
    z, t = log["z"][aborted:], log.t[aborted:]
    assert result.status == "aborted" and z[0] >= 8.0
    assert z.max() <= z[0] + 0.3  # 0.11 m
    deepest = int(np.argmax(z))
    assert np.all(np.diff(z[deepest:]) <= 1e-9)
    assert z[-1] <= closed_loop.SURFACED_DEPTH and t[-1] - t[0] < 60.0  # 27 s
    rising = (z < z[0] - 1.0) & (z > 1.0)
    assert np.median(-np.diff(z)[rising[1:]] / PERIOD) == pytest.approx(0.3, abs=0.01)


# --- 9. the instruments: noise and bias of [sensors] ------------------------------------------------------

@pytest.mark.parametrize("sensors, column, expected", [
    (dict(depth=dict(bias=0.4)), "z", 5.0 - 0.4),  # the loop holds the measured depth: the truth 0.4 m above
    (dict(attitude=dict(bias_deg=3.0)), "theta", math.radians(-3.0)),  # pitch held at 0 as measured
    (dict(attitude=dict(bias_deg=3.0)), "psi", math.radians(-3.0)),  # heading 0 as measured
])
def test_a_biased_instrument_moves_the_true_state_by_its_bias(sensors, column, expected):
    """The controllers fly the measured depth and attitude; their integrators remove the measured error, so
    the true state settles off the reference by minus the mission's bias (measured within 1.4e-4 m,
    2.1e-4 deg).

    Planted: measure() reading the truth (the instrument table dropped): no offset."""
    log = fly(mission([hold(dict(mode="heading", heading_deg=0.0, u=0.5))], max_time=100.0, sensors=sensors)).log
    late = log[column][at(log, 80.0):-1]
    assert np.abs(late - expected).max() <= (5e-4 if column == "z" else math.radians(6e-4))


def test_a_biased_rate_gyro_turns_the_vehicle_against_its_bias():
    """A yaw-rate reference of 0 tracked on a gyro biased by b = 1 deg/s (eq. 14 on the measured r): the
    true yaw rate settles between -b and -b / 2 (measured -0.78 b: the law's damping term, computed on the
    measured rate, gives back part of the bias).

    Planted: measure() reading the truth: no turn."""
    bias = math.radians(1.0)
    log = fly(mission([hold(dict(mode="velocity", u=0.5, r=0.0))], max_time=30.0,
                      sensors=dict(rates=dict(bias_deg_s=1.0)))).log
    late = log["r"][at(log, 10.0):-1]
    assert np.all((late >= -bias) & (late <= -0.5 * bias))


def test_depth_noise_reaches_the_depth_pi_with_its_sigma():
    """White depth noise of sigma enters w_ref = -K_pz e_z - K_iz int(e_z) (eq. 36) tick by tick: the change
    of w_ref from one tick to the next has the standard deviation K_pz sqrt(2) sigma (the integral's share,
    K_iz sigma dt, is 1e-4 of it; measured 0.0687 against 0.0707 for 0.05 m).

    Planted: measure() reading the truth: 7e-9 m/s."""
    sigma = 0.05
    log = fly(mission([hold()], max_time=60.0, sensors=dict(depth=dict(sigma=sigma)))).log
    steps = np.diff(log["w_ref"][at(log, 20.0):-1])
    expected = GAINS_TOML["depth_pi"]["K_pz"] * math.sqrt(2.0) * sigma
    assert steps.std() == pytest.approx(expected, rel=0.15)
