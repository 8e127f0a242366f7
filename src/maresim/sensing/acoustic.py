"""What the acoustic positioning systems share (LBL, maresim.sensing.lbl; USBL, maresim.sensing.usbl): the water
the sound crosses, the sound speed the receiver computes with, the replies lost, reflected or out of range."""

from __future__ import annotations

from typing import Annotated

import numpy as np

from pydantic import AfterValidator

from ..validation import Positive, Vector2
from ..validation import record as _record
from .contract import Probability, Setup
from .sound_speed import mean_slowness, sound_profile


@_record
class Multipath:
    """Late replies: with ``probability``, a reply reaches its receiver by a reflected path longer than the direct
    one by a length uniform in ``extra_path`` = [min, max] (m), so that its range reads half of it long."""

    probability: Probability = 0.0
    extra_path: Vector2 = (2.0, 30.0)


def _checked_profile(value):
    sound_profile(value)  # raises ValueError with the pair and the value at fault
    return value


#: A speed of sound (m/s), or a profile [[depth, speed], ...] in increasing depth.
SoundSpeed = Annotated[Positive | tuple[Vector2, ...], AfterValidator(_checked_profile)]


@_record
class AcousticPositioning:
    """The keys of every acoustic ``[positioning]``: a reply is lost with probability ``dropout``, beyond
    ``max_range`` (m) at the interrogation, or inside one of the ``outages`` ([start, end] s); it takes a
    reflected path with the probability of ``multipath``; the water's ``sound_speed`` (m/s, or a profile) and the
    ``assumed_sound_speed`` the receiver turns travel times into ranges with (default: the water's)."""

    dropout: Probability = 0.0
    multipath: Multipath = Multipath()
    max_range: Positive = 1000.0
    sound_speed: SoundSpeed = 1500.0
    assumed_sound_speed: Positive | None = None
    outages: tuple[Vector2, ...] = ()

    @property
    def assumed_speed(self) -> float:
        """The speed the receiver converts travel times with: ``assumed_sound_speed``, or the water's; for a
        profile, its mean over the profile's depths in travel time (1 / the mean slowness from its first depth to
        its last: maresim.sensing.sound_speed.mean_slowness), the one speed that times a vertical path through it
        right."""
        if self.assumed_sound_speed is not None:
            return float(self.assumed_sound_speed)
        profile = sound_profile(self.sound_speed)
        return 1.0 / float(mean_slowness(profile, profile[0, 0], profile[-1, 0]))


def water_profile(positioning) -> np.ndarray:
    """The water's sound speed profile as the loop reads it ([[depth, speed]]; 1500 m/s without acoustic
    positioning)."""
    return sound_profile(positioning.sound_speed if isinstance(positioning, AcousticPositioning) else 1500.0)


def draw_replies(positioning: AcousticPositioning, times: np.ndarray, outages, rng: np.random.Generator):
    """Which of the replies to interrogations made at ``times`` (s) are lost and which reflected, and the extra
    path of each (m, 0 for a direct one), as floats (1.0 for yes), from ``rng``: only if replies can be lost or
    reflected, whether each is lost (``dropout``), whether each is reflected, the extra paths; then those made
    inside an outage window lost."""
    count = times.size
    lost, reflected, extra = np.zeros(count), np.zeros(count, dtype=bool), np.zeros(count)
    multipath = positioning.multipath
    if positioning.dropout > 0.0 or multipath.probability > 0.0:
        lost = (rng.random(count) < positioning.dropout).astype(float)
        reflected = rng.random(count) < multipath.probability
        extra = np.where(reflected, rng.uniform(*multipath.extra_path, count), 0.0)
    for start, end in outages:
        lost[(times >= start) & (times < end)] = 1.0
    return lost, reflected.astype(float), extra


def acoustic_setup(positioning: AcousticPositioning, count: int, outages, delay_ticks: int = 0) -> Setup:
    """The Setup of an acoustic sensor's row of the sensor table: ``count`` interrogations, a range error of
    ``range_sigma``, the replies lost (``dropout``, ``outages``) and reflected (``multipath``), and the fixes'
    ``delay_ticks`` (for the latency history)."""
    multipath = positioning.multipath
    return Setup(sigma=positioning.range_sigma, dropout=positioning.dropout,
                 outlier_probability=multipath.probability, outlier_size=tuple(multipath.extra_path),
                 count=count, outages=outages, delay_ticks=delay_ticks)
