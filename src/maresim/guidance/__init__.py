"""Guidance laws of section III.D-F: references (u_ref, r_ref) for the horizontal velocity controller."""

#: Guidance phases, as logged.
NO_PHASE, APPROACH, PROXIMITY = 0, 1, 2
PHASE_NAMES = ("none", "approach", "proximity")
