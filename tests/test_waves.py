"""Waves near the surface (maresim.model.waves, the plant's wave terms, the depth gauge's pressure head).

Every expectation is computed here from the closed forms of deep-water linear theory (Newman, Marine
Hydrodynamics, sec. 6.2), the spectra's formulas (DNV-RP-C205, sec. 3.5.5) and Lamb's added mass of a prolate
spheroid, from the mission's numbers and the drawn wave table (the sea's input), never from what the code logged
of itself. Calm water keeping every golden hash is tests/test_golden_logs.py (run untouched with this change).
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from maresim.errors import InputError
from maresim.flight.mission_run import fly
from maresim.flight.simulation import Simulation
from maresim.mission.loading import load_mission
from maresim.model.packed import pack_vehicle
from maresim.model.kinematics import ATTITUDE_MEMO_SIZE
from maresim.model.plant import WORKSPACE_ROWS, STATE_SIZE, initial_state, rk4_step
from maresim.model.vehicle_file import load_vehicle
from maresim.model.waves import (
    FREQUENCY_BAND, SEA_SIZE, Component, SeaSample, Waves, draw_components, sea_sample, spectrum_density, waves_rng,
)
from maresim.sim.tables import LOG_COLUMNS

G = 9.81
RHO = 1025.0
PAPER = Path(__file__).resolve().parents[1] / "src" / "maresim" / "missions" / "paper" / "vertical.toml"


def _jonswap(omega, hs, tp, gamma):
    """JONSWAP by Hs, Tp (DNV-RP-C205 eq. 3.5.5.4), normalised on the drawn band to Hs^2 / 16."""
    wp = 2 * np.pi / tp
    pm = 5 / 16 * hs ** 2 * wp ** 4 * omega ** -5 * np.exp(-1.25 * (wp / omega) ** 4)
    sigma = np.where(omega <= wp, 0.07, 0.09)
    shape = pm * gamma ** np.exp(-((omega - wp) ** 2) / (2 * sigma ** 2 * wp ** 2))
    band = np.linspace(FREQUENCY_BAND[0] * wp, FREQUENCY_BAND[1] * wp, 40001)
    pm_band = 5 / 16 * hs ** 2 * wp ** 4 * band ** -5 * np.exp(-1.25 * (wp / band) ** 4)
    s_band = np.where(band <= wp, 0.07, 0.09)
    total = np.trapezoid(pm_band * gamma ** np.exp(-((band - wp) ** 2) / (2 * s_band ** 2 * wp ** 2)), band)
    return shape * hs ** 2 / 16 / total, band


def _field(waves_table, t, x, y, z):
    """The compiled sum at one point: velocity (3) and pressure head."""
    sea = np.zeros(SEA_SIZE)
    sea_sample(t, x, y, z, waves_table, sea)
    return sea[SeaSample.VELOCITY:SeaSample.VELOCITY + 3].copy(), sea[SeaSample.HEAD]


def test_orbital_velocity_variance_is_the_spectrums_within_the_sampling_bound():
    """The orbital velocity at a fixed point, 1.5 m down, sampled over 6,000 s, has the variance of the JONSWAP
    sea of the mission's Hs, Tp: int w^2 exp(-2 k z) S(w) dw for the horizontal and the vertical velocity, and the
    surface elevation (the pressure head at z = 0) Hs^2 / 16.

    The bound: N components stratified in equal parts of the energy (amplitude^2 / 2 = m0 / N each, m0 = Hs^2/16)
    make the variance an average over frequencies drawn from S / m0: V_N = m0 / N sum f(w_i) with f = w^2
    exp(-2 w^2 z / g); E[V_N] = m0 E_S[f] (the integral) and Var[V_N] <= m0^2 Var_S[f] / N (stratification is never
    worse than independent draws), so |V_N - V| <= 4 m0 sqrt(Var_S[f] / N) but for 1 in 16 (Chebyshev) and far
    fewer (for a near-Gaussian mean, 6e-5); the finite record adds cross terms of order 1 / (dw T) (dw the typical
    spacing, 0.06 rad/s; T = 6,000 s: under 0.3 %), allowed as 2 %. Measured: 0.4 % off, the bound 13 %; the
    elevation 0.3 % off (2 % allowed). Planted: exp(+k z) in the decay (fails)."""
    hs, tp, gamma, n, z = 0.5, 4.0, 3.3, 64, 1.5
    table = draw_components(Waves(significant_height=hs, peak_period=tp, gamma=gamma, components=n, spreading=2.0),
                            waves_rng(7))
    times = np.arange(0.0, 6000.0, 0.35)
    velocity, head = np.zeros((times.size, 3)), np.zeros(times.size)
    surface = np.zeros(times.size)
    for i, t in enumerate(times):
        velocity[i], _ = _field(table, t, 3.0, -2.0, z)
        surface[i] = _field(table, t, 3.0, -2.0, 0.0)[1]
    m0 = hs ** 2 / 16
    omega = np.linspace(0.01, 12.0, 60001)
    density, _ = _jonswap(omega, hs, tp, gamma)
    inside = (omega >= FREQUENCY_BAND[0] * 2 * np.pi / tp) & (omega <= FREQUENCY_BAND[1] * 2 * np.pi / tp)
    density = np.where(inside, density, 0.0)
    f = omega ** 2 * np.exp(-2 * omega ** 2 * z / G)
    expected = np.trapezoid(f * density, omega)
    mean_f = expected / m0
    var_f = np.trapezoid((f - mean_f) ** 2 * density, omega) / m0
    bound = 4 * m0 * math.sqrt(var_f / n) + 0.02 * expected
    horizontal = velocity[:, 0].var() + velocity[:, 1].var()
    assert abs(horizontal - expected) < bound, (horizontal, expected, bound)
    assert abs(velocity[:, 2].var() - expected) < bound, (velocity[:, 2].var(), expected, bound)
    assert abs(surface.var() - m0) < 0.02 * m0, (surface.var(), m0)
    assert np.trapezoid(density, omega) == pytest.approx(m0, rel=1e-3)


def test_spectrum_and_drawn_sea_peak_at_the_peak_period():
    """The spectrum (JONSWAP and PM) peaks at w_p = 2 pi / Tp; the drawn sea's elevation at a fixed point, by a
    Welch estimate over 8,000 s, peaks within 8 % of 1 / Tp (measured: 2 %). Planted: w_p = 1 / Tp in the
    spectrum (no 2 pi; fails)."""
    from scipy.signal import welch

    for spectrum in ("jonswap", "pierson-moskowitz"):
        waves = Waves(spectrum=spectrum, significant_height=1.0, peak_period=6.0)
        omega = np.linspace(0.3, 5.0, 200001)
        peak = omega[np.argmax(spectrum_density(waves, omega))]
        assert peak == pytest.approx(2 * np.pi / 6.0, rel=2e-3)
    table = draw_components(Waves(significant_height=1.0, peak_period=6.0, components=256), waves_rng(3))
    dt = 0.5
    times = np.arange(0.0, 8000.0, dt)
    elevation = np.array([_field(table, t, 0.0, 0.0, 0.0)[1] for t in times])
    frequency, power = welch(elevation, fs=1 / dt, nperseg=1024)
    assert frequency[np.argmax(power)] == pytest.approx(1 / 6.0, rel=0.08)


def test_regular_wave_decays_as_exp_minus_kz_and_goes_where_it_says():
    """A regular wave (H = 0.4 m, T = 5 s, going to 90 deg: east): the orbital speed at depths 1 m and 3 m is
    a w exp(-k z) with k = w^2 / g, their ratio exp(-k * 2 m); under a crest the water moves east (the way the
    wave goes) and the crest reaches a point 10 m east a time 10 k / w later. Planted: exp(+k z) (the ratio
    inverted), the direction taken as where the waves come from (b + 180 deg: the crest's water goes west, the
    crest arrives earlier); both fail."""
    height, period = 0.4, 5.0
    table = draw_components(Waves(spectrum="regular", significant_height=height, peak_period=period,
                                  direction_deg=90.0), waves_rng(1))
    omega = 2 * np.pi / period
    k = omega ** 2 / G
    times = np.linspace(0.0, period, 401)
    speeds = {}
    for z in (1.0, 3.0):
        speeds[z] = max(np.linalg.norm(_field(table, t, 0.0, 0.0, z)[0]) for t in times)
        assert speeds[z] == pytest.approx(height / 2 * omega * math.exp(-k * z), rel=1e-3)
    assert speeds[3.0] / speeds[1.0] == pytest.approx(math.exp(-k * 2.0), rel=1e-3)
    heads = np.array([_field(table, t, 0.0, 0.0, 0.5)[1] for t in times])
    crest = times[np.argmax(heads)]
    velocity, _ = _field(table, crest, 0.0, 0.0, 0.5)
    assert velocity[1] > 0.9 * height / 2 * omega * math.exp(-k * 0.5) and abs(velocity[0]) < 1e-3
    east = np.array([_field(table, t, 0.0, 10.0, 0.5)[1] for t in times])
    lag = (times[np.argmax(east)] - crest) % period
    assert lag == pytest.approx(10.0 * k / omega, abs=2 * (times[1] - times[0]))


def _lamb_k2(a, b):
    """Lamb's transverse added-mass factor of a prolate spheroid of semi-axes a > b."""
    e = math.sqrt(1 - (b / a) ** 2)
    log = math.log((1 + e) / (1 - e))
    beta = 1 / e ** 2 - (1 - e ** 2) / (2 * e ** 3) * log
    return beta / (2 - beta)


def test_held_vehicle_heave_force_is_froude_krylov_plus_added_mass():
    """A level MARES held still at 1.5 m under the crest of a regular wave (H = 0.5 m, T = 4 s): released, its
    acceleration (from the plant's positions over two 2 ms steps, the calm water's buoyancy acceleration
    taken off) times m - Z_wdot is the heave force, which for a body small against the wavelength is
    (rho V + A33) a w^2 exp(-k z) (Froude-Krylov plus added mass), with V and A33 = k2 rho V of the 1.5 m x 0.2 m
    spheroid (Lamb's k2). Measured: 0.6 % off (3 % allowed). Planted: the Froude-Krylov term left out (A33
    alone, half the force), exp(+k z); both fail."""
    vehicle = load_vehicle("mares")
    params = pack_vehicle(vehicle)
    height, period, depth = 0.5, 4.0, 1.5
    table = draw_components(Waves(spectrum="regular", significant_height=height, peak_period=period), waves_rng(2))
    omega, k = 2 * np.pi / period, (2 * np.pi / period) ** 2 / G
    t0 = table[0, Component.PHASE] / omega  # the crest at x = 0
    amplitude = height / 2 * omega * math.exp(-k * depth)
    h = 0.002

    def second_difference(waves_table, relative_u):
        state = initial_state(position=(0.0, 0.0, depth), velocity=(relative_u, 0.0, 0.0))
        work, sea, out = np.zeros((WORKSPACE_ROWS, STATE_SIZE)), np.zeros(SEA_SIZE), np.empty(STATE_SIZE)
        z = [state[2]]
        for step in range(2):
            rk4_step(t0 + step * h, h, state, np.zeros(4), np.ones(4), np.zeros(1), np.zeros((1, 3)), waves_table,
                     sea, params, work, out, np.full(ATTITUDE_MEMO_SIZE, np.nan))
            state = out.copy()
            z.append(state[2])
        return (z[2] - 2 * z[1] + z[0]) / h ** 2

    # held: the velocity through the water is minus the water's (the crest's orbital velocity is horizontal)
    waves_accel = second_difference(table, -amplitude)
    calm_accel = second_difference(np.zeros((0, table.shape[1])), 0.0)
    force = (vehicle.rigid_body.mass - vehicle.added_mass.Z_wdot) * (waves_accel - calm_accel)
    a, b = vehicle.vehicle.length / 2, vehicle.vehicle.diameter / 2
    displaced = RHO * 4 / 3 * math.pi * a * b * b
    expected = (displaced + _lamb_k2(a, b) * displaced) * height / 2 * omega ** 2 * math.exp(-k * depth)
    assert force == pytest.approx(expected, rel=0.03), (force, expected)


def _paper_with_waves(waves: dict | None, max_time: float = 200.0, **extra) -> dict:
    data = tomllib.loads(PAPER.read_text())
    data["max_time"] = max_time
    if waves is not None:
        data["waves"] = waves
    data.update(extra)
    return data


def test_log_and_depth_gauge_show_the_sea_at_the_vehicle():
    """The paper's dive in a regular wave (H = 0.3 m, T = 5 s, going to 30 deg): the logged wave_u, wave_v,
    wave_w are the orbital velocity at the logged true position and time, and z_meas - z (exact gauge) is the
    dynamic pressure head a exp(-k z) cos(theta) there (deeper under a crest), within 1 % of the amplitude (the
    loop's expansion about its last sample of the sea). Planted: the head's sign (z_meas - z = -head; fails)."""
    height, period, direction = 0.3, 5.0, 30.0
    waves = {"spectrum": "regular", "significant_height": height, "peak_period": period, "direction_deg": direction}
    loaded = load_mission(_paper_with_waves(waves, max_time=20.0))
    result = fly(loaded)
    log = result.log
    table = draw_components(loaded.mission.waves, waves_rng(loaded.mission.seed))
    omega, k = 2 * np.pi / period, (2 * np.pi / period) ** 2 / G
    cb, sb = math.cos(math.radians(direction)), math.sin(math.radians(direction))
    t, x, y, z = log["t"], log["x"], log["y"], np.maximum(log["z"], 0.0)
    theta = k * (cb * x + sb * y) - omega * t + table[0, Component.PHASE]
    decay = height / 2 * np.exp(-k * z)
    head = decay * np.cos(theta)
    assert np.max(np.abs((log["z_meas"] - log["z"]) - head)) < 0.01 * height / 2
    assert np.max(np.abs(log["wave_u"] - decay * omega * cb * np.cos(theta))) < 0.01 * height / 2 * omega
    assert np.max(np.abs(log["wave_v"] - decay * omega * sb * np.cos(theta))) < 0.01 * height / 2 * omega
    assert np.max(np.abs(log["wave_w"] + decay * omega * np.sin(theta))) < 0.01 * height / 2 * omega


def test_calm_water_logs_no_wave_columns():
    """Without [waves] the log's columns are the calm ones (the golden hashes: tests/test_golden_logs.py)."""
    loaded = load_mission(_paper_with_waves(None, max_time=1.0))
    assert Simulation(loaded).log_columns == LOG_COLUMNS


def test_same_seed_same_sea_and_stepping_flies_the_same():
    """The same seed draws the same components (another seed others), and a mission in waves flown in one call
    and stepped tick by tick from Python gives the same log, bit for bit (the sea's sample lives in the run).
    Planted: the waves' stream unseeded (np.random.default_rng(); fails)."""
    waves = Waves(significant_height=0.5, peak_period=4.0, components=32, spreading=3.0)
    assert np.array_equal(draw_components(waves, waves_rng(5)), draw_components(waves, waves_rng(5)))
    assert not np.array_equal(draw_components(waves, waves_rng(5)), draw_components(waves, waves_rng(6)))
    data = _paper_with_waves({"significant_height": 0.5, "peak_period": 4.0, "components": 32}, max_time=8.0)
    flown = fly(load_mission(data)).log
    simulation = Simulation(load_mission(data))
    while not simulation.done:
        simulation.step(7)
    stepped = simulation.result().log
    assert np.array_equal(flown.data, stepped.data, equal_nan=True)


@pytest.mark.parametrize("waves, pinned", [
    ({"significant_height": 2.0, "peak_period": 1.5}, "waves: significant_height = 2.0 m at peak_period = 1.5 s is "
                                                       "steeper than breaking: H / L = 0.569 > 1/7"),
    ({"significant_height": 0.0}, "waves.significant_height = 0.0: must be in (0, 20] m"),
    ({"significant_height": -1.0}, "waves.significant_height = -1.0: must be in (0, 20] m"),
    ({"peak_period": 40.0}, "waves.peak_period = 40.0: must be in [1, 25] s"),
    ({"spectrum": "pierson-moskowitz", "gamma": 3.3}, "waves.gamma = 3.3: only a jonswap spectrum has a peak"),
    ({"gamma": 0.5}, "waves.gamma = 0.5: must be in [1, 7]"),
    ({"components": 0}, "waves.components = 0: must be in [1, 1,024]"),
    ({"spreading": -1.0}, "waves.spreading = -1.0: must be in [0, 30]"),
    ({"spectrum": "regular", "components": 8}, "waves.components = 8: a regular wave is one component"),
    ({"spectrum": "regular", "spreading": 2.0}, "waves.spreading = 2.0: a regular wave is long-crested"),
])
def test_bad_waves_refused_with_key_value_and_range(waves, pinned):
    """Each bad [waves] is refused before anything flies, naming the key, the value and the allowed range."""
    with pytest.raises(InputError) as caught:
        load_mission(_paper_with_waves(waves, max_time=1.0))
    assert pinned in str(caught.value)


def test_unknown_wave_key_and_spectrum_refused():
    with pytest.raises(InputError, match="waves"):
        load_mission(_paper_with_waves({"height": 1.0}, max_time=1.0))
    with pytest.raises(InputError, match="spectrum"):
        load_mission(_paper_with_waves({"spectrum": "bretschneider"}, max_time=1.0))


def test_sweep_axes_set_the_sea_height_and_every_depth():
    """The envelope's axes (maresim.campaign.dispersion): ``waves.significant_height`` gives a mission without
    [waves] the default sea with that height (and replaces a mission's own), ``legs.depth`` sets every depth
    mode's target and until.depth, against the paper mission file's legs. Planted: until.depth left alone (the
    dive ends at 1.5 m; fails)."""
    from maresim.campaign.dispersion import apply

    loaded = load_mission(_paper_with_waves(None, max_time=10.0))
    swept = apply(loaded, {"waves.significant_height": 0.8, "legs.depth": 3.0}).mission
    assert swept.waves == Waves(significant_height=0.8)
    file_legs = tomllib.loads(PAPER.read_text())["legs"]
    for leg, written in zip(swept.legs, file_legs):
        if "depth" in written.get("vertical", {}):
            assert leg.vertical.depth == 3.0
        if "depth" in written.get("until", {}):
            assert leg.until.depth == 3.0
    again = apply(load_mission(_paper_with_waves({"peak_period": 6.0}, max_time=10.0)),
                  {"waves.significant_height": 1.2}).mission
    assert (again.waves.significant_height, again.waves.peak_period) == (1.2, 6.0)
