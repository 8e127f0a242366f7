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
from pydantic import Field

from ..model.state import State
from ..validation import Positive, Text, Vector3
from ..validation import record as _record
from .acoustic import AcousticPositioning, acoustic_setup, draw_replies
from .contract import RANGE, NonNegative, SensorKind, Setup
from .positioning import outages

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
class LblPositioning(AcousticPositioning):
    """Long-baseline positioning: ranges to ``beacons`` every ``ping_period`` s (see the module's docstring), in
    the water and with the errors of :class:`~maresim.sensing.acoustic.AcousticPositioning`.

    A range is ``assumed_sound_speed`` (default: the water's) times half the travel time less the beacon's
    turnaround, with a Gaussian error ``range_sigma`` (m); a reply is lost with probability ``dropout``, when the
    beacon is beyond ``max_range`` (m) at the interrogation, or inside a positioning outage."""

    kind: Literal["lbl"] = "lbl"
    beacons: Annotated[tuple[Beacon, ...], Field(min_length=1)]
    ping_period: Positive = 2.0
    schedule: Literal[SCHEDULES] = "sequential"
    range_sigma: NonNegative = 0.3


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
    return acoustic_setup(positioning, emission_times(positioning, duration)[0].size, outages(mission))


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
    lost, reflected, extra = draw_replies(positioning, times, outages, rng)
    return {"VALID": ticks, "ARRIVAL": ticks, "LOST": lost, "OUTLIER": reflected,
            "VALUES": np.column_stack([error, extra])}


SENSOR = SensorKind(name="ranges", description="two-way travel-time ranges to LBL beacons (error, extra path)",
                    record=LblPositioning, units=("m", "m"), measures=State.X, role=RANGE, biased=False,
                    configure=configure, draw=draw)


def beacon_table(positioning) -> np.ndarray:
    """The beacons as the loop reads them: a row per beacon (x, y, z, turnaround); none without LBL."""
    if not isinstance(positioning, LblPositioning):
        return np.zeros((0, 4))
    return np.array([(*beacon.position, beacon.turnaround) for beacon in positioning.beacons], dtype=float)
