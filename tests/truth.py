"""Geometry the tests compute from the true state alone, independently of the code under test."""

from __future__ import annotations

import numpy as np


def signed_laps(x: np.ndarray, y: np.ndarray, center, direction: str) -> float:
    """Revolutions about ``center`` in ``direction`` ("ccw" or "cw" on a north-up map) along a track.

    In NED (x north, y east) the angle atan2(y, x) grows clockwise on a north-up map, so
    counter-clockwise laps are its decrease.
    """
    angle = np.unwrap(np.arctan2(np.asarray(y) - center[1], np.asarray(x) - center[0]))
    clockwise = (angle[-1] - angle[0]) / (2.0 * np.pi)
    return float(-clockwise if direction == "ccw" else clockwise)
