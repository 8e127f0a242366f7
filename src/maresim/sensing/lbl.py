"""Long-baseline acoustic ranging (``[positioning] kind = "lbl"``): the vehicle interrogates seabed beacons and
measures each reply's two-way travel time.

What is drawn before the run (from the ``ranges`` stream, maresim.sensing.draws) is one row of the samples table
per interrogation: its emission tick (``ping_period`` cycles, the beacons one after the other within a cycle or
all at once), whether its reply is lost (``dropout``, an outage), whether it takes a reflected path
(``multipath``: a path longer by a uniform ``extra_path``), and the range's timing noise. Everything that depends
on where the vehicle is (the travel times, out of range) is solved in the loop (maresim.sim.ranging).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import AfterValidator, Field

from ..model.state import State
from ..validation import Positive, Text, Vector2, Vector3
from ..validation import record as _record
from .contract import RANGE, NonNegative, Probability, SensorKind, Setup
from .positioning import outages
from .sound_speed import mean_slowness, sound_profile

#: The ping schedules: beacon j of a cycle of B is interrogated j * ping_period / B after the cycle's start
#: ("sequential"), or every beacon at the cycle's start ("simultaneous": each replies on its own channel).
SCHEDULES = ("sequential", "simultaneous")


@_record
class Beacon:
    """A transponder: its ``name``, ``position`` (x north, y east, z depth; m) and ``turnaround`` (s), the time
    from receiving an interrogation to sending its reply."""

    name: Text
    position: Vector3
    turnaround: NonNegative = 0.0


@_record
class Multipath:
    """Late replies: with ``probability``, a reply reaches the vehicle by a reflected path longer than the direct
    one by a length uniform in ``extra_path`` = [min, max] (m), so that its range reads half of it long."""

    probability: Probability = 0.0
    extra_path: Vector2 = (2.0, 30.0)


def _checked_profile(value):
    sound_profile(value)  # raises ValueError with the pair and the value at fault
    return value


#: A speed of sound (m/s), or a profile [[depth, speed], ...] in increasing depth.
SoundSpeed = Annotated[Positive | tuple[Vector2, ...], AfterValidator(_checked_profile)]


@_record
class LblPositioning:
    """Long-baseline positioning: ranges to ``beacons`` every ``ping_period`` s (see the module's docstring).

    A range is ``assumed_sound_speed`` (default: the water's) times half the travel time less the beacon's
    turnaround, with a Gaussian error ``range_sigma`` (m); a reply is lost with probability ``dropout``, when the
    beacon is beyond ``max_range`` (m) at the interrogation, or inside a positioning outage."""

    kind: Literal["lbl"] = "lbl"
    beacons: Annotated[tuple[Beacon, ...], Field(min_length=1)]
    ping_period: Positive = 2.0
    schedule: Literal[SCHEDULES] = "sequential"
    range_sigma: NonNegative = 0.3
    dropout: Probability = 0.0
    multipath: Multipath = Multipath()
    max_range: Positive = 1000.0
    sound_speed: SoundSpeed = 1500.0
    assumed_sound_speed: Positive | None = None
    outages: tuple[Vector2, ...] = ()

    @property
    def assumed_speed(self) -> float:
        """The speed the vehicle converts travel times with: ``assumed_sound_speed``, or the water's; for a profile,
        its mean over the profile's depths in travel time (1 / the mean slowness from its first depth to its last:
        maresim.sensing.sound_speed.mean_slowness), the one speed that times a vertical path through it right."""
        if self.assumed_sound_speed is not None:
            return float(self.assumed_sound_speed)
        profile = sound_profile(self.sound_speed)
        return 1.0 / float(mean_slowness(profile, profile[0, 0], profile[-1, 0]))


def emission_times(positioning: LblPositioning, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """The interrogations of a run of ``duration`` s, in the order they are made: (times (s), beacon indices).
    The first cycle starts one ``ping_period`` after the start (as the position fixes' first sample)."""
    count = len(positioning.beacons)
    period = positioning.ping_period
    cycles = int(math.floor(duration / period + 1e-9))
    cycle_starts = np.repeat(np.arange(1, cycles + 1) * period, count)
    beacons = np.tile(np.arange(count), cycles)
    offsets = beacons * (period / count) if positioning.schedule == "sequential" else np.zeros(beacons.size)
    times = cycle_starts + offsets
    keep = times <= duration + 1e-9
    return times[keep], beacons[keep]


def configure(mission, duration: float, period: float) -> Setup | None:
    """The ranges of a mission whose ``[positioning]`` is LBL: one sample per interrogation."""
    positioning = mission.positioning
    if not isinstance(positioning, LblPositioning):
        return None
    multipath = positioning.multipath
    return Setup(sigma=positioning.range_sigma, dropout=positioning.dropout,
                 outlier_probability=multipath.probability, outlier_size=tuple(multipath.extra_path),
                 count=emission_times(positioning, duration)[0].size, outages=outages(mission))


def draw(mission, count: int, outages, period: float, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """The ``count`` interrogations' samples, by column of the samples table (maresim.sensing.table.Sample):
    VALID the emission tick, LOST, OUTLIER (a reflected reply), VALUES the range's error (m) and the extra path (m,
    0 for a direct reply); ARRIVAL is the emission tick too (the reply's arrival is solved in the loop). Drawn in
    this order: the Gaussian errors, then, only if replies can be lost or reflected, whether each is lost,
    whether each is reflected, the extra paths. None without LBL (``count`` 0)."""
    if count == 0:
        return {}
    positioning = mission.positioning
    times = emission_times(positioning, mission.max_time)[0][:count]
    ticks = np.round(times / period)
    error = positioning.range_sigma * rng.standard_normal(count)
    lost, reflected, extra = np.zeros(count), np.zeros(count, dtype=bool), np.zeros(count)
    multipath = positioning.multipath
    if positioning.dropout > 0.0 or multipath.probability > 0.0:
        lost = (rng.random(count) < positioning.dropout).astype(float)
        reflected = rng.random(count) < multipath.probability
        extra = np.where(reflected, rng.uniform(*multipath.extra_path, count), 0.0)
    for start, end in outages:
        lost[(times >= start) & (times < end)] = 1.0
    return {"VALID": ticks, "ARRIVAL": ticks, "LOST": lost, "OUTLIER": reflected.astype(float),
            "VALUES": np.column_stack([error, extra])}


SENSOR = SensorKind(name="ranges", description="two-way travel-time ranges to LBL beacons (error, extra path)",
                    record=LblPositioning, units=("m", "m"), measures=State.X, role=RANGE, biased=False,
                    configure=configure, draw=draw)


def beacon_table(positioning) -> np.ndarray:
    """The beacons as the loop reads them: a row per beacon (x, y, z, turnaround); none without LBL."""
    if not isinstance(positioning, LblPositioning):
        return np.zeros((0, 4))
    return np.array([(*beacon.position, beacon.turnaround) for beacon in positioning.beacons], dtype=float)


def water_profile(positioning) -> np.ndarray:
    """The water's sound speed profile as the loop reads it ([[depth, speed]]; 1500 m/s without LBL)."""
    return sound_profile(positioning.sound_speed if isinstance(positioning, LblPositioning) else 1500.0)
