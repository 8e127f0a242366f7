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
    in a random direction. ``kind = "fix"`` is the default (``"lbl"``: maresim.sensing.lbl).
    """

    kind: Literal["fix"] = "fix"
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


def outages(mission) -> tuple[tuple[float, float], ...]:
    """The windows (s) of the mission's ``[positioning]`` outages and of its ``positioning_outage`` faults."""
    return tuple(mission.positioning.outages) + tuple(
        (fault.start, fault.end) for fault in mission.faults if isinstance(fault, OutageFault))


def configure(mission, duration: float, period: float) -> Setup | None:
    """The mission's ``[positioning]`` of position fixes, its outages those of the section and of the faults."""
    positioning = mission.positioning
    if not isinstance(positioning, Positioning):
        return None
    return Setup(sigma=positioning.sigma, delay_ticks=delay_ticks(positioning.latency, duration, period),
                 rate_hz=positioning.rate_hz, dropout=positioning.dropout,
                 outlier_probability=positioning.outlier_probability, outlier_size=tuple(positioning.outlier_size),
                 outages=outages(mission))


SENSOR = SensorKind(name="positioning", description="acoustic fixes of the horizontal position (x, y)",
                    record=Positioning, units=("m", "m"), measures=State.X, role=POSITION_FIX, biased=False,
                    configure=configure)
