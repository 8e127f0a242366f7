"""Waves near the surface: a sea state (``[waves]`` of a mission), its components and their kinematics.

Deep-water linear (Airy) waves, NED with z the depth (positive down), directions where the waves go to, from
north. Component i has amplitude a_i, frequency w_i, wavenumber k_i = w_i^2 / g (the deep-water dispersion
relation), direction b_i and phase e_i; its phase at (x, y, t) is th_i = k_i (x cos b_i + y sin b_i) - w_i t + e_i
and its surface elevation a_i cos th_i. Below the surface, with E_i = exp(-k_i z) (Newman, Marine Hydrodynamics,
sec. 6.2; Faltinsen, Sea Loads, ch. 2):

- orbital velocity v_i = a_i w_i E_i (cos b_i cos th_i, sin b_i cos th_i, -sin th_i) (under a crest the water
  moves where the wave goes, and it rises where the elevation is rising: w = -d(zeta)/dt is down-positive);
- its time derivative (the fluid's acceleration of linear theory) a_i w_i^2 E_i (cos b_i sin th_i,
  sin b_i sin th_i, cos th_i);
- the dynamic pressure p_i = rho g a_i E_i cos th_i, i.e. a pressure head a_i E_i cos th_i (m) that a pressure
  depth gauge adds to the depth.

The sea is the sum of the components. A spectral sea (JONSWAP or Pierson-Moskowitz, in terms of the significant
height Hs and the peak period Tp) is drawn from the mission's seed: N frequencies stratified in equal parts of
the spectrum's energy (one drawn at random within each part, so no two runs repeat on a grid and the record
never repeats), each with the amplitude sqrt(2 m0 / N) (m0 = Hs^2 / 16, so the elevation's variance is exactly
m0), a direction drawn from the spreading cos^(2s)(b - b0) on |b - b0| < 90 deg (s = 0: long-crested), and a
uniform phase. A regular wave is one component of height H = 2 a (its significant height) and period T.

The compiled loop evaluates the sum (:func:`sea_sample`, every component: trigonometric and exponential calls)
at most every SAMPLE_SPACING seconds, and within that spacing a Taylor expansion of the summed field about the
sample (:func:`sea_velocity`, independent of N): third order in time, first in space (the errors are stated
with SAMPLE_SPACING).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from ..compiled import inline_kernel, kernel
from ..layout import Fields, Layout
from ..validation import Real
from ..validation import record as _record
from .vehicle import GRAVITY

SPECTRA = ("jonswap", "pierson-moskowitz", "regular")
#: Breaking: no wave steeper than H / L = 1/7 (Michell's limit, about 0.142; the significant wave of a spectral sea
#: against the peak's wavelength).
BREAKING_STEEPNESS = 1.0 / 7.0
#: The peak periods a wind sea or swell may have (s): shorter is no longer a gravity wave that reaches an AUV's depth,
#: longer no longer a sea (the longest swells are about 25 s).
PEAK_PERIOD_RANGE = (1.0, 25.0)
#: JONSWAP's peak enhancement factor: 1 is Pierson-Moskowitz; the fits of the North Sea data lie within [1, 7]
#: (DNV-RP-C205, sec. 3.5.5).
GAMMA_RANGE = (1.0, 7.0)
#: The cos^(2s) spreading exponent: 0 (long-crested) to 30 (swell-like, a few degrees wide).
SPREADING_RANGE = (0.0, 30.0)
#: Components of a spectral sea.
COMPONENTS_RANGE = (1, 1024)
#: Significant heights (m): above 0 up to 20 m (the highest seas measured).
HEIGHT_RANGE = (0.0, 20.0)
#: The part of a spectrum the components are drawn from, in multiples of the peak frequency: below 0.5 w_p a
#: JONSWAP or PM spectrum holds nothing (exp(-1.25 * 16) of its peak), above 4 w_p under 0.6 % of its energy.
FREQUENCY_BAND = (0.5, 4.0)
#: The compiled loop samples the sum at most this often (s); between samples, the expansion about the last one.
#: Its errors, relative to a component (w the component's frequency, d the vehicle's displacement since the
#: sample): (w dt)^4 / 24 in time and (k d)^2 / 2 in space: for Tp = 4 s at the peak 3e-5, and 1.3e-3 at 2 m/s;
#: at 4 w_p (the band's top, where little energy is) 7e-3 in time.
SAMPLE_SPACING = 0.1
#: The spawn key of the waves' random stream (the mission's seed's SeedSequence, apart from the sensors' streams).
WAVES_STREAM_KEY = 1000


@_record
class Waves:
    """``[waves]``: the sea state. ``spectrum`` jonswap, pierson-moskowitz or regular; ``significant_height`` (m;
    a regular wave's height, crest to trough), ``peak_period`` (s; a regular wave's period), ``gamma`` (JONSWAP's
    peak enhancement), ``direction_deg`` (where the waves go to, from north), ``spreading`` (the cos^(2s) exponent
    s; 0 long-crested), ``components`` (drawn from the mission's seed; a regular wave is one)."""

    spectrum: Literal[SPECTRA] = "jonswap"
    significant_height: Real = 0.5
    peak_period: Real = 4.0
    gamma: Real | None = None
    direction_deg: Real = 0.0
    spreading: Real = 0.0
    components: Annotated[int, Field(strict=True)] | None = None

    @property
    def count(self) -> int:
        """The number of components: one for a regular wave, else ``components`` (64 when not given)."""
        if self.spectrum == "regular":
            return 1
        return 64 if self.components is None else self.components

    @property
    def peak_enhancement(self) -> float:
        return 3.3 if self.gamma is None else self.gamma


def wavelength(period: float) -> float:
    """Deep-water wavelength (m) of a wave of ``period`` (s): g T^2 / (2 pi)."""
    return GRAVITY * period * period / (2.0 * math.pi)


def wave_problems(waves: Waves | None, key: str = "waves") -> list[str]:
    """What is wrong with ``[waves]`` (empty when it may fly): each problem names its key, value and range."""
    if waves is None:
        return []
    problems = []
    height, period = waves.significant_height, waves.peak_period
    if not HEIGHT_RANGE[0] < height <= HEIGHT_RANGE[1]:
        problems.append(f"{key}.significant_height = {height!r}: must be in (0, {HEIGHT_RANGE[1]:g}] m (calm water: "
                        f"leave [waves] out)")
    if not PEAK_PERIOD_RANGE[0] <= period <= PEAK_PERIOD_RANGE[1]:
        problems.append(f"{key}.peak_period = {period!r}: must be in [{PEAK_PERIOD_RANGE[0]:g}, "
                        f"{PEAK_PERIOD_RANGE[1]:g}] s (a wind sea or swell)")
    elif height > 0:
        steepness = height / wavelength(period)
        if steepness > BREAKING_STEEPNESS:
            shortest = math.sqrt(2.0 * math.pi * height / (GRAVITY * BREAKING_STEEPNESS))
            problems.append(f"{key}: significant_height = {height!r} m at peak_period = {period!r} s is steeper than "
                            f"breaking: H / L = {steepness:.3f} > 1/7 (L = g T^2 / 2 pi = {wavelength(period):.3g} m); "
                            f"the period must be at least {shortest:.3g} s for this height")
    if waves.gamma is not None:
        if waves.spectrum != "jonswap":
            problems.append(f"{key}.gamma = {waves.gamma!r}: only a jonswap spectrum has a peak enhancement "
                            f"(spectrum = {waves.spectrum!r})")
        elif not GAMMA_RANGE[0] <= waves.gamma <= GAMMA_RANGE[1]:
            problems.append(f"{key}.gamma = {waves.gamma!r}: must be in [{GAMMA_RANGE[0]:g}, {GAMMA_RANGE[1]:g}] "
                            f"(1 is Pierson-Moskowitz)")
    if not SPREADING_RANGE[0] <= waves.spreading <= SPREADING_RANGE[1]:
        problems.append(f"{key}.spreading = {waves.spreading!r}: must be in [{SPREADING_RANGE[0]:g}, "
                        f"{SPREADING_RANGE[1]:g}] (the cos^2s exponent; 0 long-crested)")
    if not -360.0 <= waves.direction_deg <= 360.0:
        problems.append(f"{key}.direction_deg = {waves.direction_deg!r}: must be in [-360, 360] deg")
    if waves.spectrum == "regular":
        if waves.components not in (None, 1):
            problems.append(f"{key}.components = {waves.components!r}: a regular wave is one component")
        if waves.spreading != 0.0:
            problems.append(f"{key}.spreading = {waves.spreading!r}: a regular wave is long-crested (0)")
    elif waves.components is not None and not COMPONENTS_RANGE[0] <= waves.components <= COMPONENTS_RANGE[1]:
        problems.append(f"{key}.components = {waves.components!r}: must be in [{COMPONENTS_RANGE[0]}, "
                        f"{COMPONENTS_RANGE[1]:,}]")
    return problems


# --- spectra ---------------------------------------------------------------------------------------------------


def pierson_moskowitz(omega, significant_height: float, peak_period: float):
    """S(w) (m^2 s / rad) of the Pierson-Moskowitz spectrum by Hs and Tp (the ITTC two-parameter form, DNV-RP-C205
    eq. 3.5.5.1): 5/16 Hs^2 w_p^4 w^-5 exp(-5/4 (w_p / w)^4)."""
    omega = np.asarray(omega, dtype=float)
    peak = 2.0 * math.pi / peak_period
    return 5.0 / 16.0 * significant_height ** 2 * peak ** 4 * omega ** -5.0 * np.exp(-1.25 * (peak / omega) ** 4)


def spectrum_density(waves: Waves, omega):
    """The sea's spectrum S(w) (m^2 s / rad) on FREQUENCY_BAND, scaled so that its integral there is Hs^2 / 16.

    JONSWAP: PM times gamma^exp(-(w - w_p)^2 / (2 sigma^2 w_p^2)), sigma 0.07 below the peak and 0.09 above
    (Hasselmann et al. 1973; DNV-RP-C205 eq. 3.5.5.4), normalised numerically rather than by Goda's factor."""
    omega = np.asarray(omega, dtype=float)
    shape = _shape(waves, omega)
    grid = _band_grid(waves)
    total = np.trapezoid(_shape(waves, grid), grid)
    inside = (omega >= grid[0]) & (omega <= grid[-1])
    return np.where(inside, shape * waves.significant_height ** 2 / 16.0 / total, 0.0)


def _shape(waves: Waves, omega):
    density = pierson_moskowitz(omega, waves.significant_height, waves.peak_period)
    if waves.spectrum == "jonswap":
        peak = 2.0 * math.pi / waves.peak_period
        sigma = np.where(omega <= peak, 0.07, 0.09)
        density = density * waves.peak_enhancement ** np.exp(-((omega - peak) ** 2) / (2.0 * sigma ** 2 * peak ** 2))
    return density


def _band_grid(waves: Waves, points: int = 20_001) -> np.ndarray:
    peak = 2.0 * math.pi / waves.peak_period
    return np.linspace(FREQUENCY_BAND[0] * peak, FREQUENCY_BAND[1] * peak, points)


# --- the components --------------------------------------------------------------------------------------------


class Component(Fields):
    """A row of the wave table the compiled loop reads: one component."""

    AMPLITUDE = 1  # a (m)
    FREQUENCY = 1  # w (rad/s)
    WAVENUMBER = 1  # k = w^2 / g (rad/m)
    COS_DIRECTION = 1  # cos b (b where the component goes to, from north)
    SIN_DIRECTION = 1
    PHASE = 1  # e (rad)


COMPONENT = Layout.of("wave component", Component)
COMPONENT_WIDTH = COMPONENT.size
#: The wave table of calm water (no component): the compiled loop then skips the waves.
NO_WAVES = np.zeros((0, COMPONENT_WIDTH))


def waves_rng(seed: int) -> np.random.Generator:
    """The waves' random stream of a mission's ``seed`` (its own spawn key: the sensors' streams are unchanged)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(WAVES_STREAM_KEY,)))


def draw_components(waves: Waves | None, rng: np.random.Generator) -> np.ndarray:
    """The wave table (components x COMPONENT_WIDTH) of ``waves`` (NO_WAVES for None), drawn from ``rng``:
    frequencies, directions and phases as the module says."""
    if waves is None:
        return NO_WAVES
    count = waves.count
    heading = math.radians(waves.direction_deg)
    if waves.spectrum == "regular":
        omega = np.array([2.0 * math.pi / waves.peak_period])
        amplitude = np.array([waves.significant_height / 2.0])
        directions = np.array([heading])
        phases = rng.uniform(0.0, 2.0 * math.pi, 1)
    else:
        grid = _band_grid(waves)
        density = spectrum_density(waves, grid)
        cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(grid))])
        cumulative /= cumulative[-1]
        fractions = (np.arange(count) + rng.uniform(0.0, 1.0, count)) / count  # one draw in each equal-energy part
        omega = np.interp(fractions, cumulative, grid)
        amplitude = np.full(count, math.sqrt(2.0 * waves.significant_height ** 2 / 16.0 / count))
        directions = heading + _spreading_draws(waves.spreading, count, rng)
        phases = rng.uniform(0.0, 2.0 * math.pi, count)
    table = np.zeros((count, COMPONENT_WIDTH))
    table[:, Component.AMPLITUDE] = amplitude
    table[:, Component.FREQUENCY] = omega
    table[:, Component.WAVENUMBER] = omega ** 2 / GRAVITY
    table[:, Component.COS_DIRECTION] = np.cos(directions)
    table[:, Component.SIN_DIRECTION] = np.sin(directions)
    table[:, Component.PHASE] = phases
    return table


def _spreading_draws(spreading: float, count: int, rng: np.random.Generator) -> np.ndarray:
    """Directions relative to the mean (rad) drawn from cos^(2s) on (-pi/2, pi/2) by its inverse cumulative
    distribution (zeros for s = 0, long-crested)."""
    if spreading == 0.0:
        return np.zeros(count)
    grid = np.linspace(-0.5 * math.pi, 0.5 * math.pi, 4001)
    density = np.cos(grid) ** (2.0 * spreading)
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(grid))])
    return np.interp(rng.uniform(0.0, 1.0, count), cumulative / cumulative[-1], grid)


# --- the compiled kinematics -----------------------------------------------------------------------------------


class SeaSample(Fields):
    """The summed field at a point and a time, with the derivatives its expansion needs (the loop's sea vector)."""

    VALID = 1  # 1 once sampled
    TIME = 1  # t0 (s)
    POSITION = 3  # x0, y0, z0 (m; z0 is the depth the decay was taken at, never above the surface)
    VELOCITY = 3  # v (m/s, NED)
    ACCELERATION = 3  # dv/dt
    JERK = 3  # d2v/dt2
    SNAP = 3  # d3v/dt3
    GRADIENT = 9  # dv_j/dx_l, row-major
    ACCELERATION_GRADIENT = 9  # d(dv_j/dt)/dx_l
    HEAD = 1  # the dynamic pressure head (m)
    HEAD_RATE = 1
    HEAD_ACCELERATION = 1
    HEAD_JERK = 1
    HEAD_GRADIENT = 3


SEA_SAMPLE = Layout.of("sea sample", SeaSample)
SEA_SIZE = SEA_SAMPLE.size


@kernel
def sea_sample(t, x, y, z, waves, sea):
    """sea = the sum of the components of ``waves`` and its derivatives at (x, y, z) and t (SeaSample).

    Above the surface (z < 0) the decay is taken at z = 0: linear theory says nothing there, and an exponential
    that grows would throw a surfacing vehicle. Per component: v = a w E (cb c, sb c, -s), dv/dt = a w^2 E (cb s,
    sb s, c), d2v/dt2 = -w^2 v, d3v/dt3 = -w^2 dv/dt; d/dx = -(k cb / w) d/dt, d/dy = -(k sb / w) d/dt and
    d/dz = -k on every field (c, s the cosine and sine of the phase, E = exp(-k z))."""
    depth = max(z, 0.0)
    vx = vy = vz = ax = ay = az = jx = jy = jz = sx = sy = sz = 0.0
    gxx = gxy = gxz = gyx = gyy = gyz = gzx = gzy = gzz = 0.0
    hxx = hxy = hxz = hyx = hyy = hyz = hzx = hzy = hzz = 0.0
    p0 = p1 = p2 = p3 = px = py = pz = 0.0
    for n in range(waves.shape[0]):
        amplitude, omega, k = waves[n, Component.AMPLITUDE], waves[n, Component.FREQUENCY], waves[n, Component.WAVENUMBER]
        cb, sb = waves[n, Component.COS_DIRECTION], waves[n, Component.SIN_DIRECTION]
        theta = k * (cb * x + sb * y) - omega * t + waves[n, Component.PHASE]
        c, s = math.cos(theta), math.sin(theta)
        head = amplitude * math.exp(-k * depth)
        speed = head * omega
        w2 = omega * omega
        ux, uy, uz = speed * cb * c, speed * sb * c, -speed * s
        bx, by, bz = speed * omega * cb * s, speed * omega * sb * s, speed * omega * c
        fx, fy = k * cb / omega, k * sb / omega
        vx += ux
        vy += uy
        vz += uz
        ax += bx
        ay += by
        az += bz
        jx -= w2 * ux
        jy -= w2 * uy
        jz -= w2 * uz
        sx -= w2 * bx
        sy -= w2 * by
        sz -= w2 * bz
        gxx -= fx * bx
        gxy -= fy * bx
        gxz -= k * ux
        gyx -= fx * by
        gyy -= fy * by
        gyz -= k * uy
        gzx -= fx * bz
        gzy -= fy * bz
        gzz -= k * uz
        hxx += fx * w2 * ux
        hxy += fy * w2 * ux
        hxz -= k * bx
        hyx += fx * w2 * uy
        hyy += fy * w2 * uy
        hyz -= k * by
        hzx += fx * w2 * uz
        hzy += fy * w2 * uz
        hzz -= k * bz
        hc, hs = head * c, head * omega * s
        p0 += hc
        p1 += hs
        p2 -= w2 * hc
        p3 -= w2 * hs
        px -= k * cb * head * s
        py -= k * sb * head * s
        pz -= k * hc
    sea[SeaSample.VALID], sea[SeaSample.TIME] = 1.0, t
    sea[SeaSample.POSITION], sea[SeaSample.POSITION + 1], sea[SeaSample.POSITION + 2] = x, y, depth
    sea[SeaSample.VELOCITY], sea[SeaSample.VELOCITY + 1], sea[SeaSample.VELOCITY + 2] = vx, vy, vz
    sea[SeaSample.ACCELERATION], sea[SeaSample.ACCELERATION + 1], sea[SeaSample.ACCELERATION + 2] = ax, ay, az
    sea[SeaSample.JERK], sea[SeaSample.JERK + 1], sea[SeaSample.JERK + 2] = jx, jy, jz
    sea[SeaSample.SNAP], sea[SeaSample.SNAP + 1], sea[SeaSample.SNAP + 2] = sx, sy, sz
    g, h = SeaSample.GRADIENT, SeaSample.ACCELERATION_GRADIENT
    sea[g], sea[g + 1], sea[g + 2], sea[g + 3], sea[g + 4] = gxx, gxy, gxz, gyx, gyy
    sea[g + 5], sea[g + 6], sea[g + 7], sea[g + 8] = gyz, gzx, gzy, gzz
    sea[h], sea[h + 1], sea[h + 2], sea[h + 3], sea[h + 4] = hxx, hxy, hxz, hyx, hyy
    sea[h + 5], sea[h + 6], sea[h + 7], sea[h + 8] = hyz, hzx, hzy, hzz
    sea[SeaSample.HEAD], sea[SeaSample.HEAD_RATE], sea[SeaSample.HEAD_ACCELERATION] = p0, p1, p2
    sea[SeaSample.HEAD_JERK] = p3
    sea[SeaSample.HEAD_GRADIENT], sea[SeaSample.HEAD_GRADIENT + 1], sea[SeaSample.HEAD_GRADIENT + 2] = px, py, pz


@inline_kernel
def refresh_sea(t, x, y, z, waves, sea):
    """Sample the sea again when the sample is missing, SAMPLE_SPACING old or from the future (a new run)."""
    t0 = sea[SeaSample.TIME]
    if sea[SeaSample.VALID] != 1.0 or t >= t0 + SAMPLE_SPACING - 1e-9 or t < t0 - 1e-9:
        sea_sample(t, x, y, z, waves, sea)


@inline_kernel
def sea_velocity(t, x, y, z, sea, velocity, acceleration, gradient):
    """The field at (x, y, z), t by the expansion about ``sea``: velocity and acceleration (3 each, NED) and the
    velocity's gradient (9, row-major: the sample's). Returns the pressure head (m)."""
    tau = t - sea[SeaSample.TIME]
    dx = x - sea[SeaSample.POSITION]
    dy = y - sea[SeaSample.POSITION + 1]
    dz = max(z, 0.0) - sea[SeaSample.POSITION + 2]
    half_tau2, sixth_tau3 = 0.5 * tau * tau, tau * tau * tau / 6.0
    for j in range(3):
        g = SeaSample.GRADIENT + 3 * j
        h = SeaSample.ACCELERATION_GRADIENT + 3 * j
        velocity[j] = (sea[SeaSample.VELOCITY + j] + tau * sea[SeaSample.ACCELERATION + j]
                       + half_tau2 * sea[SeaSample.JERK + j] + sixth_tau3 * sea[SeaSample.SNAP + j]
                       + sea[g] * dx + sea[g + 1] * dy + sea[g + 2] * dz)
        acceleration[j] = (sea[SeaSample.ACCELERATION + j] + tau * sea[SeaSample.JERK + j]
                           + half_tau2 * sea[SeaSample.SNAP + j]
                           + sea[h] * dx + sea[h + 1] * dy + sea[h + 2] * dz)
        for l in range(3):
            gradient[3 * j + l] = sea[g + l]
    return (sea[SeaSample.HEAD] + tau * sea[SeaSample.HEAD_RATE] + half_tau2 * sea[SeaSample.HEAD_ACCELERATION]
            + sixth_tau3 * sea[SeaSample.HEAD_JERK] + sea[SeaSample.HEAD_GRADIENT] * dx
            + sea[SeaSample.HEAD_GRADIENT + 1] * dy + sea[SeaSample.HEAD_GRADIENT + 2] * dz)
