"""Acoustic positioning (section IV): horizontal fixes of the position, late by the latency, lost, wild or out of
range in outages; applied by the estimator at their time of validity."""

from __future__ import annotations

from typing import Literal

from ..model.state import State
from ..validation import Positive, Vector2
from ..validation import record as _record
from .contract import POSITION_FIX, NonNegative, Probability, SensorKind, Setup, delay_ticks


@_record
class Positioning:
    """Acoustic positioning: horizontal fixes at ``rate_hz`` with Gaussian error ``sigma`` per axis (m).

    A fix describes the position ``latency`` s before it arrives. ``dropout`` is the probability that
    a fix is lost; ``outages`` are [start, end] windows (s) with no fixes; a fix is wild with
    probability ``outlier_probability``, off by a distance drawn uniformly in ``outlier_size`` (m)
    in a random direction.
    """

    rate_hz: Positive = 0.5
    sigma: NonNegative = 1.5
    latency: NonNegative = 0.0
    dropout: Probability = 0.0
    outages: tuple[Vector2, ...] = ()
    outlier_probability: Probability = 0.0
    outlier_size: Vector2 = (50.0, 700.0)


@_record
class OutageFault:
    """No positioning fixes from ``start`` to ``end`` (s)."""

    kind: Literal["positioning_outage"] = "positioning_outage"
    start: NonNegative
    end: Positive


def configure(mission, duration: float, period: float) -> Setup | None:
    """The mission's ``[positioning]``, its outages those of the section and of the mission's faults."""
    positioning = mission.positioning
    if positioning is None:
        return None
    outages = tuple(positioning.outages) + tuple(
        (fault.start, fault.end) for fault in mission.faults if isinstance(fault, OutageFault))
    return Setup(sigma=positioning.sigma, delay_ticks=delay_ticks(positioning.latency, duration, period),
                 rate_hz=positioning.rate_hz, dropout=positioning.dropout,
                 outlier_probability=positioning.outlier_probability, outlier_size=tuple(positioning.outlier_size),
                 outages=outages)


SENSOR = SensorKind(name="positioning", description="acoustic fixes of the horizontal position (x, y)",
                    record=Positioning, units=("m", "m"), measures=State.X, role=POSITION_FIX, biased=False,
                    configure=configure)
