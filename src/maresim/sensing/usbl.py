"""Ultra-short-baseline positioning (``[positioning] kind = "usbl"``): a transceiver on a buoy or a ship interrogates
the vehicle's transponder, times its reply and measures the direction it comes from, computes the fix there and
sends it to the vehicle by modem, ``delay`` s after the reply reached it.

What is drawn before the run (from the ``usbl`` stream, maresim.sensing.draws) is one row of the samples table per
interrogation: its tick (one every ``ping_period``, the first one period after the start), whether its reply is
lost (``dropout``, an outage), whether it takes a reflected path (``multipath``) and how much longer, and the errors
of the range (m), the bearing and the elevation (rad). Everything that depends on where the vehicle is (the travel
times, out of range, the fix) is solved in the loop (maresim.sim.usbl); the fix's error covariance is what the
transceiver computes from its own error figures (:func:`fix_covariance`).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from ..compiled import inline_kernel
from ..model.state import State
from ..validation import Positive, Vector2, Vector3
from ..validation import record as _record
from .acoustic import AcousticPositioning, acoustic_setup, draw_replies
from .contract import ACOUSTIC_FIX, NonNegative, SensorKind, Setup, tick_count
from .positioning import outages
from .sound_speed import sound_profile


@_record
class Transceiver:
    """The USBL head: its ``position`` (x north, y east, z depth; m) at t = 0, moving at ``velocity`` (north, east;
    m/s) on a straight line, as a ship on a survey line (a moored buoy: (0, 0))."""

    position: Vector3
    velocity: Vector2 = (0.0, 0.0)


@_record
class UsblPositioning(AcousticPositioning):
    """USBL positioning: an interrogation every ``ping_period`` s from the ``transceiver`` (see the module's
    docstring), in the water and with the losses of :class:`~maresim.sensing.acoustic.AcousticPositioning`.

    The vehicle's transponder replies ``turnaround`` s after the interrogation reaches it; the transceiver measures
    the slant range (``assumed_sound_speed`` times half the round trip less the turnaround, error ``range_sigma``
    m), the bearing and the elevation of the reply's arrival (errors ``bearing_sigma_deg``,
    ``elevation_sigma_deg``), computes the fix and sends it: it reaches the vehicle ``delay`` s later. It listens for
    one reply at a time: the ping period is longer than the round trip to ``max_range`` (500 m by default, 0.67 s
    and back)."""

    kind: Literal["usbl"] = "usbl"
    transceiver: Transceiver
    ping_period: Positive = 1.0
    max_range: Positive = 500.0
    range_sigma: NonNegative = 0.2
    bearing_sigma_deg: NonNegative = 1.0
    elevation_sigma_deg: NonNegative = 1.0
    delay: NonNegative = 0.8
    turnaround: NonNegative = 0.0


def interrogation_times(positioning: UsblPositioning, duration: float) -> np.ndarray:
    """The interrogations of a run of ``duration`` s (s): every ``ping_period``, the first one period after the
    start (as the position fixes' first sample)."""
    return np.arange(1, int(math.floor(duration / positioning.ping_period + 1e-9)) + 1) * positioning.ping_period


def configure(mission, duration: float, period: float) -> Setup | None:
    """The interrogations of a mission whose ``[positioning]`` is USBL: one sample each."""
    positioning = mission.positioning
    if not isinstance(positioning, UsblPositioning):
        return None
    return acoustic_setup(positioning, interrogation_times(positioning, duration).size, outages(mission),
                          min(math.ceil(latest_fix(positioning) / period) + 1, tick_count(duration, period)))


#: The farthest a vehicle (and a transceiver on a ship) may move during an interrogation's round trip, beyond
#: max_range (m): the latency history is sized to it.
MOTION_MARGIN = 50.0


def latest_fix(positioning: UsblPositioning) -> float:
    """The longest a fix can take from the reply it describes to the vehicle (s): the reply's travel from
    ``max_range`` (and MOTION_MARGIN) at the slowest sound speed of the water, the longest reflected path's extra
    length, and the modem's ``delay``."""
    slowest = float(np.min(sound_profile(positioning.sound_speed)[:, 1]))
    farthest = positioning.max_range + MOTION_MARGIN + positioning.multipath.extra_path[1]
    return farthest / slowest + positioning.delay


def draw(mission, count: int, outages, period: float, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """The ``count`` interrogations' samples, by column of the samples table (maresim.sensing.table.Sample):
    VALID and ARRIVAL the interrogation's tick (the fix's validity and arrival are solved in the loop), LOST,
    OUTLIER (a reflected reply), VALUES the errors of the range (m), the bearing and the elevation (rad), and the
    extra path (m, 0 for a direct reply). Drawn in this order: the range errors, the bearing errors, the
    elevation errors, then the replies lost and reflected (maresim.sensing.acoustic.draw_replies)."""
    if count == 0:
        return {}
    positioning = mission.positioning
    times = interrogation_times(positioning, mission.max_time)[:count]
    ticks = np.round(times / period)
    range_error = positioning.range_sigma * rng.standard_normal(count)
    bearing_error = math.radians(positioning.bearing_sigma_deg) * rng.standard_normal(count)
    elevation_error = math.radians(positioning.elevation_sigma_deg) * rng.standard_normal(count)
    lost, reflected, extra = draw_replies(positioning, times, outages, rng)
    return {"VALID": ticks, "ARRIVAL": ticks, "LOST": lost, "OUTLIER": reflected,
            "VALUES": np.column_stack([range_error, bearing_error, elevation_error, extra])}


SENSOR = SensorKind(name="usbl", description="USBL interrogations from a transceiver (errors of the range, bearing "
                    "and elevation; extra path)", record=UsblPositioning, units=("m", "rad", "rad", "m"),
                    measures=State.X, role=ACOUSTIC_FIX, biased=False, configure=configure, draw=draw)


@inline_kernel
def transceiver_at(transceiver, t):
    """(x, y, z) of the transceiver at ``t`` (s): ``transceiver`` its position at t = 0 (3) and horizontal
    velocity (2), as :func:`transceiver_row` packs them."""
    return transceiver[0] + t * transceiver[3], transceiver[1] + t * transceiver[4], transceiver[2]


def transceiver_row(positioning) -> tuple[float, ...]:
    """The transceiver as the loop reads it: x, y, z at t = 0 and its velocity north, east (zeros without USBL)."""
    if not isinstance(positioning, UsblPositioning):
        return (0.0,) * 5
    return (*positioning.transceiver.position, *positioning.transceiver.velocity)


@inline_kernel
def fix_covariance(slant_range, bearing, elevation, range_sigma, bearing_sigma, elevation_sigma):
    """The covariance (variance x, covariance xy, variance y; m^2) of the horizontal position of a USBL fix at
    ``slant_range`` (m) in the direction (``bearing``, ``elevation``) (rad, as
    maresim.sensing.travel_time.usbl_direction), from independent errors of the range (m) and of the angles (rad),
    to first order: along the bearing, (cos(e) sigma_r)^2 + (r sin(e) sigma_e)^2; across it, (r cos(e) sigma_b)^2."""
    ce, se, cb, sb = np.cos(elevation), np.sin(elevation), np.cos(bearing), np.sin(bearing)
    along = (ce * range_sigma) ** 2 + (slant_range * se * elevation_sigma) ** 2
    across = (slant_range * ce * bearing_sigma) ** 2
    return (along * cb * cb + across * sb * sb, (along - across) * cb * sb, along * sb * sb + across * cb * cb)
