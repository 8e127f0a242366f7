"""Sensors of section IV's environment, drawn before a run from their own seeded random streams."""
