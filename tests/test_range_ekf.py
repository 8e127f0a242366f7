"""The range EKF (maresim.navigation.range_ekf) on its own: its compiled kernels called from Python on small arrays,
the vehicle's truth and the ranges simulated here (no closed loop).

Independent sources: filterpy's ExtendedKalmanFilter with the measurement model and its Jacobian written here, the
chi-square distribution of a consistent filter's errors (scipy), the horizontal dilution of precision of the
beacons' geometry, and the truth the test itself moves.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from maresim.navigation import dead_reckoning, kalman, range_ekf
from maresim.navigation.contract import RANGE_MEASUREMENT, RANGE_TUNING_DEFAULTS, TUNING, Tuning
from maresim.navigation.registry import ESTIMATOR_CODES, ESTIMATORS
from maresim.sensing.draws import FIX_ACCEPTED, FIX_REJECTED, FIX_RESET, FIX_UNUSED

EKF = range_ekf.ESTIMATOR
#: The issue's three beacons (x, y, z: m, NED), the vehicle at 5 m depth, the ranges' 1 sigma.
BEACONS = np.array([[0.0, 0.0, 30.0], [300.0, 0.0, 30.0], [150.0, 250.0, 30.0]])
DEPTH, SOUND_SPEED, RANGE_SIGMA = 5.0, 1500.0, 0.3
PERIOD = 1.0 / 3.0  # s per prediction; a range every other one (2 s a cycle of three beacons)


def tuning(**changes) -> np.ndarray:
    values = dict(FIX_SIGMA=1.0, GATE=4.0, MAX_REJECTIONS=5, POSITION_NOISE=0.02, CURRENT_NOISE=5e-4,
                  INITIAL_SIGMA=2.0, INITIAL_CURRENT_SIGMA=0.3, VELOCITY_SIGMA=0.01, **RANGE_TUNING_DEFAULTS)
    values.update(changes)
    return TUNING.pack(**values)


def measurement(measured, beacon, depth=DEPTH, emit_depth=DEPTH, displacement=(0.0, 0.0), sigma=RANGE_SIGMA):
    return RANGE_MEASUREMENT.pack(RANGE=measured, BEACON=beacon, DEPTH=depth, EMIT_DEPTH=emit_depth,
                                  DISPLACEMENT=displacement, SIGMA=sigma)


def two_way_range(emitted_at, received_at, emit_depth, depth, beacon):
    """Half the path from the position at the interrogation to the beacon and back (written here, not imported)."""
    out = np.linalg.norm(np.append(emitted_at, emit_depth) - beacon)
    back = np.linalg.norm(np.append(received_at, depth) - beacon)
    return 0.5 * (out + back)


def fly(seed, tune, beacons=BEACONS, start=(0.0, 50.0), ground=(1.0, 0.0), current=(0.0, 0.2), duration=300.0,
        multipath=0.0, multipath_from=0.0, estimate=None):
    """A vehicle on a straight line at ``ground`` velocity through a ``current`` that walks as the filter's model
    says (CURRENT_NOISE), the filter predicting with the water velocity plus white noise of POSITION_NOISE's
    density and started from its own prior about the truth (or at ``estimate``, the current known); a range every
    other prediction, to each beacon in turn, from the true positions at the interrogation and at the reception,
    a fraction ``multipath`` of them (from ``multipath_from`` s on) longer by 1-15 m; after MAX_REJECTIONS of a
    beacon's in a row, reopened and the range offered again (one beacon's ranges refused while another's are
    taken is a filter that has lost the first: counted over all ranges, the rejections would never be in a row).
    Returns the position errors (truth - estimate),
    the position covariances, the ranges' normalised innovations and statuses."""
    rng = np.random.default_rng(seed)
    q, q_current = tune[Tuning.POSITION_NOISE], tune[Tuning.CURRENT_NOISE]
    true_position, true_current = np.array(start, float), np.array(current, float)
    water = np.array(ground, float) - true_current
    state, covariance = np.zeros(4), np.zeros((4, 4))
    initial = rng.normal(0.0, tune[Tuning.INITIAL_SIGMA], 2) + true_position if estimate is None else estimate
    EKF.initialise(state, covariance, initial[0], initial[1], tune)
    if estimate is None:
        state[2:] = true_current + rng.normal(0.0, tune[Tuning.INITIAL_CURRENT_SIGMA], 2)
    else:
        state[2:] = true_current
    steps = int(round(duration / PERIOD))
    errors, covariances, innovations, statuses = np.empty((steps, 2)), np.empty((steps, 2, 2)), [], []
    rejections = np.zeros(len(beacons), int)  # in a row, by beacon
    for step in range(steps):
        water_measured = water + rng.normal(0.0, q / np.sqrt(PERIOD), 2)
        EKF.predict(state, covariance, water_measured[0], water_measured[1], PERIOD, tune)
        true_position += PERIOD * (water + true_current)
        true_current += rng.normal(0.0, q_current * np.sqrt(PERIOD), 2)
        water = np.array(ground, float) - true_current
        if step % 2 == 1:
            which = (step // 2) % len(beacons)
            beacon = beacons[which]
            travel = 2.0 * np.linalg.norm(np.append(true_position, DEPTH) - beacon) / SOUND_SPEED
            emitted_at = true_position - travel * (water + true_current)
            measured = two_way_range(emitted_at, true_position, DEPTH, DEPTH, beacon) + RANGE_SIGMA * rng.normal()
            if rng.random() < multipath and step * PERIOD >= multipath_from:
                measured += rng.uniform(1.0, 15.0)
            displacement = travel * (water_measured + state[2:])  # the estimate's own, over the travel time
            m = measurement(measured, beacon, displacement=displacement)
            status, innovation, _ = EKF.correct_range(state, covariance, m, tune)
            rejections[which] = rejections[which] + 1 if status == FIX_REJECTED else 0
            if rejections[which] > tune[Tuning.MAX_REJECTIONS]:  # reopen, and the range offered again
                EKF.reopen(state, covariance, tune)
                status, innovation, _ = EKF.correct_range(state, covariance, m, tune)
                status, rejections[which] = (FIX_RESET if status == FIX_ACCEPTED else status), 0
            innovations.append(innovation)
            statuses.append(status)
        errors[step] = true_position - state[:2]
        covariances[step] = covariance[:2, :2]
    return errors, covariances, np.array(innovations), np.array(statuses)


# --- the same estimate as filterpy's EKF ------------------------------------------------------------------------


def _hx(x, m):
    p = x[:2, 0]
    return np.array([[two_way_range(p - m["DISPLACEMENT"], p, m["EMIT_DEPTH"], m["DEPTH"], m["BEACON"])]])


def _jacobian(x, m):
    p, beacon = x[:2, 0], m["BEACON"]
    out = np.append(p - m["DISPLACEMENT"], m["EMIT_DEPTH"]) - beacon
    back = np.append(p, m["DEPTH"]) - beacon
    gradient = 0.5 * (out / np.linalg.norm(out) + back / np.linalg.norm(back))
    return np.array([[gradient[0], gradient[1], 0.0, 0.0]])


def test_the_estimate_is_filterpys_ekf_to_round_off():
    """Predictions with a known water velocity and 30 ranges from three beacons (displacements up to 1 m, the
    depth changing between interrogation and reception) through the kernels and through filterpy's
    ExtendedKalmanFilter (F, B, Q of kf_predict; Hx and the Jacobian written here; Joseph form): the same state and
    covariance after every step (measured: 5.4e-16 of the state, 3.5e-15 of the covariance, relative to their largest
    element).
    Planted and caught: the Jacobian's sign flipped (the next predicted range 272.08 m, filterpy's 271.96), the
    displacement left out of h (92.87 against 92.82 m), K R K^T left out of Joseph's form (203.025 against
    203.017 m)."""
    from filterpy.kalman import ExtendedKalmanFilter

    rng = np.random.default_rng(7)
    tune = tuning(RANGE_GATE=np.inf)
    state, covariance = np.zeros(4), np.zeros((4, 4))
    EKF.initialise(state, covariance, 40.0, 80.0, tune)
    oracle = ExtendedKalmanFilter(dim_x=4, dim_z=1, dim_u=2)
    oracle.x, oracle.P = state.reshape(4, 1).copy(), covariance.copy()
    q, q_current = tune[Tuning.POSITION_NOISE], tune[Tuning.CURRENT_NOISE]
    truth = np.array([42.0, 79.0])
    worst_state = worst_covariance = 0.0
    for step in range(60):
        dt = 0.2 + 0.3 * rng.random()
        water = np.array([1.0, -0.2]) + 0.1 * rng.normal(size=2)
        EKF.predict(state, covariance, water[0], water[1], dt, tune)
        oracle.F = np.block([[np.eye(2), dt * np.eye(2)], [np.zeros((2, 2)), np.eye(2)]])
        oracle.B = np.vstack([dt * np.eye(2), np.zeros((2, 2))])
        oracle.Q = np.diag([q * q * dt] * 2 + [q_current * q_current * dt] * 2)
        oracle.predict(u=water.reshape(2, 1))
        truth += dt * (water + [0.05, 0.2])
        if step % 2 == 1:
            beacon = BEACONS[(step // 2) % 3]
            displacement = rng.uniform(-1.0, 1.0, 2)
            emit_depth, depth = 5.0 + rng.uniform(-2.0, 2.0), 5.0 + rng.uniform(-2.0, 2.0)
            measured = two_way_range(truth - displacement, truth, emit_depth, depth, beacon) + 0.3 * rng.normal()
            m = measurement(measured, beacon, depth, emit_depth, displacement)
            status, _, predicted = EKF.correct_range(state, covariance, m, tune)
            view = RANGE_MEASUREMENT.view(m)
            assert status == FIX_ACCEPTED
            assert predicted == pytest.approx(_hx(oracle.x, view)[0, 0], rel=1e-12)
            oracle.update(np.array([[measured]]), _jacobian, _hx, R=np.array([[0.09]]), args=(view,),
                          hx_args=(view,))
        worst_state = max(worst_state, np.abs(state - oracle.x[:, 0]).max() / np.abs(oracle.x).max())
        worst_covariance = max(worst_covariance, np.abs(covariance - oracle.P).max() / np.abs(oracle.P).max())
    assert worst_state < 2e-15 and worst_covariance < 1e-14


# --- consistency ---------------------------------------------------------------------------------------------


RUNS = 100


@pytest.fixture(scope="module")
def clean_runs():
    """RUNS runs of 300 s with the default tuning (POSITION_NOISE 0.02), no multipath."""
    return [fly(seed, tuning()) for seed in range(RUNS)]


def test_the_filter_is_consistent(clean_runs):
    """Over 100 runs of 300 s (a vehicle at 1 m/s past three beacons through 0.2 m/s of current), the position's
    NEES (2 degrees of freedom) and the ranges' NIS (1) averaged over the runs lie in their 95 % chi-square bands
    (measured: NEES 2.00 on average, in the band at 91 % of the ticks; NIS 0.998, in it for 96 % of the ranges),
    and the error lies within the filter's 95 % ellipse at 95.3 % of the ticks.
    Planted and caught: K R K^T left out of the covariance update (NEES 8.3), S with 1 % of the range's variance
    (NIS 1.92), the Jacobian's sign flipped (NEES 10,000)."""
    errors = np.array([run[0] for run in clean_runs])
    covariances = np.array([run[1] for run in clean_runs])
    nis = np.array([run[2] for run in clean_runs]) ** 2
    nees = np.einsum("rki,rkij,rkj->rk", errors, np.linalg.inv(covariances), errors)
    low, high = chi2.ppf([0.025, 0.975], 2 * RUNS) / RUNS
    mean_nees = nees.mean(axis=0)
    assert low < mean_nees.mean() < high
    assert np.mean((mean_nees > low) & (mean_nees < high)) > 0.8
    low, high = chi2.ppf([0.025, 0.975], RUNS) / RUNS
    mean_nis = nis.mean(axis=0)
    assert low < mean_nis.mean() < high
    assert np.mean((mean_nis > low) & (mean_nis < high)) > 0.85
    assert abs(np.mean(nees < chi2.ppf(0.95, 2)) - 0.95) < 0.015


# --- the gate ----------------------------------------------------------------------------------------------------


def _rms(runs, after=60.0):
    errors = np.array([run[0] for run in runs])[:, int(round(after / PERIOD)):]
    return np.sqrt((errors ** 2).sum(axis=-1).mean())


def test_the_gate_keeps_the_error_of_multipath_within_a_fifth_of_the_clean_error(clean_runs):
    """With 5 % of the replies longer by 1-15 m (multipath, from the first minute on), the gated filter's position
    RMS after it is within 1.2 times the clean runs' (measured: 0.144 m clean, 1.13 times that gated), the same
    filter without its gate over 3 times (measured 5.3). From the first ping on, the filter can lose itself (1 run
    in 200: maresim.navigation.range_ekf says how); the first minute is left out. Planted and caught: the gate's
    test left out (5.3 times)."""
    clean = _rms(clean_runs)
    gated = _rms([fly(seed, tuning(), multipath=0.05, multipath_from=60.0) for seed in range(RUNS)])
    ungated = _rms([fly(seed, tuning(RANGE_GATE=np.inf), multipath=0.05, multipath_from=60.0)
                    for seed in range(RUNS)])
    assert gated < 1.2 * clean
    assert ungated > 3.0 * clean


# --- the geometry ----------------------------------------------------------------------------------------------


def hdop(position, beacons):
    """sqrt(trace((G^T G)^-1)), G the unit horizontal vectors from the beacons to ``position``."""
    towards = np.asarray(position, float) - beacons[:, :2]
    unit = towards / np.linalg.norm(towards, axis=1, keepdims=True)
    return np.sqrt(np.trace(np.linalg.inv(unit.T @ unit)))


def test_the_error_grows_near_a_two_beacon_baseline_as_the_dilution_of_precision():
    """Two beacons 300 m apart at the vehicle's depth, the vehicle holding station at 150, 60, 30 and 15 m from the
    middle of their baseline for 60 s (the current known, no process noise to speak of): the filter's sigma
    (sqrt of the trace of the position's covariance) and the error RMS over 200 runs grow as the horizontal
    dilution of precision, 1.41 to 7.14 (measured: the sigma's ratio to the HDOP's within 0.4 %, the RMS's within
    5 %). Planted and caught: dh/dy taken as dh/dx."""
    beacons = np.array([[0.0, 0.0, DEPTH], [300.0, 0.0, DEPTH]])
    tune = tuning(POSITION_NOISE=1e-6, CURRENT_NOISE=1e-7, INITIAL_CURRENT_SIGMA=1e-4)
    offsets = (150.0, 60.0, 30.0, 15.0)
    sigmas, rms = [], []
    for offset in offsets:
        runs = [fly(seed, tune, beacons=beacons, start=(150.0, offset), ground=(0.0, 0.0), duration=60.0)
                for seed in range(200)]
        covariance = runs[0][1][-1]
        sigmas.append(np.sqrt(np.trace(covariance)))
        rms.append(np.sqrt(np.mean([(run[0][-1] ** 2).sum() for run in runs])))
    dilution = np.array([hdop((150.0, offset), beacons) for offset in offsets])
    assert np.allclose(np.array(sigmas) / sigmas[0], dilution / dilution[0], rtol=0.012)
    assert np.allclose(np.array(rms) / rms[0], dilution / dilution[0], rtol=0.15)


def test_two_beacons_leave_the_mirror_image_undetected_unless_the_vehicle_crosses_fast():
    """Beacons A and B only, the filter started at the mirror image of the vehicle across their baseline (100 m
    off), its current right: on a track along the baseline it stays there, its error 100 m, no range rejected
    and the normalised innovations' mean square that of a consistent filter (measured 0.93); on a track away
    from the baseline at 0.5 m/s the filter follows the mirror image of the track (its error twice the distance
    to the baseline: the current estimate takes the difference of the two velocities, 1 m/s), still none
    rejected (mean square 1.01); at 2 m/s the wrong side shows: half the ranges are rejected (measured 49 %).
    Planted and caught: the Jacobian's sign flipped (the estimate leaves the mirror image: 126 m off it)."""
    beacons = BEACONS[:2]
    errors, _, innovations, statuses = fly(3, tuning(), beacons=beacons, start=(0.0, 50.0), ground=(1.0, 0.0),
                                           duration=200.0, estimate=np.array([0.0, -50.0]))
    assert np.abs(errors[-1] - [0.0, 100.0]).max() < 1.0
    assert np.mean(innovations ** 2) < 1.5 and not np.any(statuses == FIX_REJECTED)
    errors, _, innovations, statuses = fly(3, tuning(), beacons=beacons, start=(150.0, 50.0), ground=(0.0, 0.5),
                                           duration=100.0, estimate=np.array([150.0, -50.0]))
    assert np.abs(errors[-1] - [0.0, 2 * (50.0 + 0.5 * 100.0)]).max() < 1.0
    assert np.mean(innovations ** 2) < 1.5 and not np.any(statuses == FIX_REJECTED)
    _, _, _, statuses = fly(3, tuning(), beacons=beacons, start=(150.0, 50.0), ground=(0.0, 2.0), duration=100.0,
                            estimate=np.array([150.0, -50.0]))
    assert np.mean(statuses == FIX_REJECTED) > 0.25


# --- the other estimators, and reopen ------------------------------------------------------------------------


def test_only_the_range_ekf_takes_ranges():
    """kalman and dead_reckoning return FIX_UNUSED for a range (no innovation, no predicted range) and leave their
    state and covariance as they were; the range EKF, registered under its name, accepts it (planted: the range
    EKF's correct_range left as kalman's)."""
    tune = tuning()
    m = measurement(101.0, BEACONS[0])
    for estimator in (kalman.ESTIMATOR, dead_reckoning.ESTIMATOR):
        state, covariance = np.zeros(estimator.state_size), np.zeros((estimator.covariance_size,) * 2)
        estimator.initialise(state, covariance, 60.0, 80.0, tune)
        before = state.copy(), covariance.copy()
        status, innovation, predicted = estimator.correct_range(state, covariance, m, tune)
        assert (status, innovation) == (FIX_UNUSED, 0.0) and np.isnan(predicted)
        assert np.array_equal(state, before[0]) and np.array_equal(covariance, before[1])
    assert ESTIMATORS[ESTIMATOR_CODES["range_ekf"]] is EKF
    state, covariance = np.zeros(4), np.zeros((4, 4))
    EKF.initialise(state, covariance, 60.0, 80.0, tune)
    status, _, predicted = EKF.correct_range(state, covariance, m, tune)
    assert status == FIX_ACCEPTED and predicted == pytest.approx(np.hypot(100.0, 25.0))


def test_reopen_gives_the_position_back_its_initial_uncertainty():
    """After ranges have shrunk and correlated the covariance, reopen adds INITIAL_SIGMA^2 to the position's
    variances and INITIAL_CURRENT_SIGMA^2 to the current's and clears every correlation, the estimate kept; a
    filter that had refused a range takes it after (planted: reopen leaving the correlations, or the variances as
    they were, or the current's as it was)."""
    tune = tuning(INITIAL_SIGMA=3.0, INITIAL_CURRENT_SIGMA=0.25)
    state, covariance = np.zeros(4), np.zeros((4, 4))
    EKF.initialise(state, covariance, 60.0, 80.0, tune)
    for step in range(30):
        EKF.predict(state, covariance, 1.0, 0.0, 0.5, tune)
        beacon = BEACONS[step % 3]
        EKF.correct_range(state, covariance, measurement(two_way_range(state[:2], state[:2], DEPTH, DEPTH, beacon)
                                                        + 0.1, beacon), tune)
    assert covariance[0, 0] < 0.1 and abs(covariance[0, 2]) > 1e-4  # shrunk, correlated with the current
    estimate, before = state.copy(), covariance.copy()
    far = measurement(two_way_range(state[:2], state[:2], DEPTH, DEPTH, BEACONS[0]) + 6.0, BEACONS[0])
    assert EKF.correct_range(state, covariance, far, tune)[0] == FIX_REJECTED
    EKF.reopen(state, covariance, tune)
    assert np.array_equal(state, estimate)
    assert np.allclose(covariance[:2, :2], np.diag(np.diag(before)[:2] + 9.0), rtol=0, atol=1e-15)
    assert np.all(covariance[:2, 2:] == 0.0) and np.all(covariance[2:, :2] == 0.0)
    assert np.allclose(covariance[2:, 2:], np.diag(np.diag(before)[2:] + 0.0625), rtol=0, atol=1e-15)
    assert EKF.correct_range(state, covariance, far, tune)[0] == FIX_ACCEPTED
