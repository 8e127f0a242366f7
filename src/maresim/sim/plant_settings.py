"""The plant's integration settings: RK4 step, control period and the pitch margin from +-90 deg.

Plain Python, apart from the compiled integrator, so that checking a mission file (which needs these
numbers) does not load numba.
"""

from __future__ import annotations

import dataclasses
import math

from ..errors import InputError

#: The plant's RK4 step (s); a control period shorter than it becomes the step.
PLANT_STEP = 0.01
#: How close to +-90 deg the pitch may come (deg), where the zyx Euler-angle rates are singular.
PITCH_MARGIN_DEG = 1.0


@dataclasses.dataclass(frozen=True, slots=True, kw_only=True)
class PlantSettings:
    """Plant step (s), control period (s) and the pitch margin (deg) kept from +-90 deg."""

    step: float = PLANT_STEP
    control_period: float = 0.1
    pitch_margin_deg: float = PITCH_MARGIN_DEG

    def __post_init__(self) -> None:
        problems = []
        if not (math.isfinite(self.step) and self.step > 0):
            problems.append(f"step = {self.step!r}: must be > 0 s")
        if not (math.isfinite(self.control_period) and self.control_period > 0):
            problems.append(f"control_period = {self.control_period!r}: must be > 0 s")
        elif not problems and abs(self.control_period / self.step - round(self.control_period / self.step)) > 1e-9:
            problems.append(
                f"control_period = {self.control_period!r}: must be a whole number of plant steps "
                f"(step = {self.step!r} s)"
            )
        if not (0 < self.pitch_margin_deg < 90):
            problems.append(f"pitch_margin_deg = {self.pitch_margin_deg!r}: must be in (0, 90) deg")
        if problems:
            raise InputError(problems, source="plant settings")

    @classmethod
    def for_control_period(cls, control_period: float) -> "PlantSettings":
        """The settings of a mission flown at ``control_period``: the plant step, or the period if shorter."""
        return cls(step=min(PLANT_STEP, control_period), control_period=control_period)

    @property
    def steps_per_tick(self) -> int:
        return int(round(self.control_period / self.step))

    @property
    def pitch_limit(self) -> float:
        """Largest |theta| (rad) the kinematics accept."""
        return math.radians(90.0 - self.pitch_margin_deg)
