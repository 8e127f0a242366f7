"""What the controllers read, visible: Simulation.state's ``measured`` (``x_meas`` ... ``r_meas``) and the log's
``*_meas`` columns, which a mission has when its [sensors] add noise or bias (maresim.sim.tables.logs_measured).

Checked against the mission file's sigma and bias (closed forms of the noise's mean and spread), against the true
state, and between the snapshot Python reads and the row the compiled loop logs for the same tick."""

from __future__ import annotations

import math

import numpy as np
import pytest

import maresim
from maresim.flight.simulation import STATE_FIELDS
from maresim.sim import closed_loop
from maresim.sim.tables import LOG_COLUMNS, MEASURED_COLUMNS


def mission(max_time: float = 20.0, **sections) -> dict:
    """MARES at 5 m heading north, holding 5 m and flying north at 0.8 m/s (a heading leg)."""
    return {"name": "measured", "seed": 2, "max_time": max_time,
            "start": {"position": [0.0, 0.0, 5.0], "attitude_deg": [0.0, 0.0, 0.0]},
            "legs": [{"name": "north", "vertical": {"mode": "depth", "depth": 5.0},
                      "horizontal": {"mode": "heading", "heading_deg": 0.0, "u": 0.8}}], **sections}


#: Each instrument with its own noise and bias (values of the mission file; degrees as the file has them).
DEPTH_SIGMA, DEPTH_BIAS = 0.05, 0.02
ATTITUDE_SIGMA_DEG, ATTITUDE_BIAS_DEG = 0.3, -0.2
RATES_SIGMA_DEG_S, RATES_BIAS_DEG_S = 0.4, 0.1
NOISY = {"depth": {"sigma": DEPTH_SIGMA, "bias": DEPTH_BIAS},
         "attitude": {"sigma_deg": ATTITUDE_SIGMA_DEG, "bias_deg": ATTITUDE_BIAS_DEG},
         "rates": {"sigma_deg_s": RATES_SIGMA_DEG_S, "bias_deg_s": RATES_BIAS_DEG_S}}
POSITIONING = {"rate_hz": 0.5, "sigma": 1.5}


def stepped(data: dict) -> tuple[list, maresim.FlightResult]:
    """The Simulation's state before every step (and once after the end), and its result."""
    sim = maresim.Simulation(data)
    states = [sim.state]
    while not sim.done:
        sim.step()
        states.append(sim.state)
    return states, sim.result()


def test_the_logged_measurements_carry_the_missions_noise_and_bias():
    """Over a 120 s run (n = 12,001 ticks), the logged measured minus the true value of each instrument's channel
    (depth in m; roll, pitch, yaw in deg; p, q, r in deg/s) has the mean of the mission's bias, within
    6.5 sigma / sqrt(n), and the standard deviation of its sigma, within 3.5 % (3x what was measured: 2.19
    sigma / sqrt(n), for roll, and 1.1 %); the position and the velocities through the water (no positioning, no
    velocity sensor) are the truth exactly. The columns have their state's units in the log's attrs.

    Planted and caught: the measured columns logged from the true state (no noise: mean 0, spread 0); the attitude's
    noise applied in degrees (57 times the spread); the rates' bias taken for the attitude's (mean off by 110 sigma /
    sqrt(n) of the attitude)."""
    log = maresim.fly(mission(max_time=120.0, sensors=NOISY)).log
    n = len(log)
    degree = math.pi / 180.0
    channels = [("z", 1.0, DEPTH_SIGMA, DEPTH_BIAS)]
    channels += [(name, degree, ATTITUDE_SIGMA_DEG, ATTITUDE_BIAS_DEG) for name in ("phi", "theta", "psi")]
    channels += [(name, degree, RATES_SIGMA_DEG_S, RATES_BIAS_DEG_S) for name in ("p", "q", "r")]
    for name, unit, sigma, bias in channels:
        error = (log[f"{name}_meas"] - log[name]).to_numpy() / unit  # in the mission file's unit
        assert abs(error.mean() - bias) <= 6.5 * sigma / math.sqrt(n), name
        assert error.std() == pytest.approx(sigma, rel=0.035), name
    for name in ("x", "y", "u", "v", "w"):
        assert np.array_equal(log[f"{name}_meas"], log[name]), name
    assert {name: log.attrs["units"][name] for name in ("z_meas", "theta_meas", "q_meas", "u_meas")} == {
        "z_meas": "m", "theta_meas": "rad", "q_meas": "rad/s", "u_meas": "m/s"}


@pytest.mark.parametrize("sections", [{}, {"sensors": {"velocity": {"enabled": True}}}, {"positioning": POSITIONING}],
                         ids=["exact", "velocity_sensor_only", "positioning"])
def test_without_noise_the_log_keeps_its_columns_and_the_state_reads_the_truth(sections):
    """Exact instruments (no [sensors], or only a velocity sensor, or positioning alone): the log has exactly
    its columns of before (no *_meas: the golden logs stay as they were), and at every tick Simulation.state's
    measured depth, attitude and rates are the true ones bit for bit; x, y are the truth, or the estimate
    (x_est, y_est) with positioning; u, v, w the truth, or with positioning the estimator's model's.

    Planted and caught: the snapshot's x, y read from the filter without positioning (the filter starts at the
    start and does not move); the columns logged whatever the sensors (63 columns); with positioning, the state's
    u, v, w read from the truth (the loop's controllers read the estimator's model's, in the run vector)."""
    sim = maresim.Simulation(mission(**sections))
    positioning = "positioning" in sections
    states, model_apart = [], 0.0
    while True:
        state = sim.state
        states.append(state)
        truth = dict(zip(STATE_FIELDS, state[1:13]))
        expected = {**truth, **({"x": state.x_est, "y": state.y_est} if positioning else {})}
        if positioning:  # the estimator's own velocity model, as the loop keeps it in the run for the next tick
            model = sim._run[closed_loop.Run.MODEL_STATE + 6:closed_loop.Run.MODEL_STATE + 9].tolist()
            expected.update(zip(("u", "v", "w"), model))
            model_apart = max(model_apart, abs(model[0] - truth["u"]))
        assert list(state.measured) == [expected[name] for name in STATE_FIELDS]
        assert [getattr(state, f"{name}_meas") for name in STATE_FIELDS] == list(state.measured)
        if sim.done:
            break
        sim.step()
    assert tuple(sim.result().log.columns) == LOG_COLUMNS
    assert states[-1].x > 10.0  # the vehicle moved: a snapshot frozen at the start would fail
    assert model_apart > 1e-6 if positioning else model_apart == 0.0  # the model's u is not the true one


@pytest.mark.parametrize("positioning", [False, True], ids=["true_position", "positioning"])
def test_the_state_shows_the_row_the_log_holds_for_its_tick(positioning):
    """Noisy [sensors]: before each step, Simulation.state's measured values are the *_meas of the row the loop
    then logs for that tick (and that row's true x ... r are the state's), and they are not the truth (depth);
    after the end they are the last row's. With positioning, on the ticks no fix reaches (fix_status none);
    a fix corrects x, y during the step. Stepped, the log is fly()'s bit for bit.

    Planted and caught: the snapshot measured at the tick before (the noise one row off); the snapshot of an
    ended run measured at the tick after its end (past the noise table) instead of showing its last tick's;
    with positioning, the snapshot's x, y the true ones (the log's are the estimate)."""
    data = mission(sensors=NOISY, **({"positioning": POSITIONING} if positioning else {}))
    states, result = stepped(data)
    log = result.log
    assert tuple(log.columns) == LOG_COLUMNS + MEASURED_COLUMNS
    assert len(states) == len(log) + 1  # one state per tick, and the one after the end
    flown = maresim.fly(data).log
    assert np.array_equal(log[list(MEASURED_COLUMNS)].to_numpy(), flown[list(MEASURED_COLUMNS)].to_numpy())
    rows = log[["t", *STATE_FIELDS, *MEASURED_COLUMNS]].to_numpy()
    compared = 0
    fixes = log["fix_status"].astype(str).to_numpy()
    for k, state in enumerate(states[:-1]):
        assert rows[k, 0] == pytest.approx(state.t, abs=1e-9)
        assert list(rows[k, 1:13]) == list(state[1:13])
        if fixes[k] != "none":
            continue
        assert list(rows[k, 13:]) == list(state.measured), k
        assert state.z_meas != state.z
        compared += 1
    assert compared >= len(states) - 1 - (12 if positioning else 0)  # 20 s of 0.5 Hz fixes: 10 ticks with one
    assert list(states[-1].measured) == list(rows[-1, 13:])
    flown_whole = maresim.Simulation(data).run()  # one call of the loop, from the start to the end
    assert list(flown_whole.state.measured) == list(rows[-1, 13:])
    if positioning:  # the estimate is not the truth: x_meas is the filter's, not the true x
        assert np.abs(log["x_meas"] - log["x"]).max() > 0.1
        assert np.array_equal(log["x_meas"], log["x_est"]) and np.array_equal(log["y_meas"], log["y_est"])
