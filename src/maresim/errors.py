"""The errors maresim raises: bad input (files, keys, values) and simulations that cannot go on."""

from __future__ import annotations

from typing import Any


class MaresimError(Exception):
    """Base class of every error maresim raises on purpose."""


class InputError(MaresimError, ValueError):
    """A file or a value given by the user breaks a rule.

    The message says where (file and key path), the value and the rule, so that the user can fix it
    without reading the code.
    """

    def __init__(self, problems: list[str], source: str | None = None) -> None:
        self.problems = list(problems)
        self.source = source
        head = f"{source}: " if source else ""
        if len(self.problems) == 1:
            text = head + self.problems[0]
        else:
            text = head + f"{len(self.problems)} problems:\n" + "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(text)


class SimulationError(MaresimError, RuntimeError):
    """A run had to stop. ``partial`` holds what it produced up to then (never lost)."""

    def __init__(self, message: str, time: float, partial: Any = None) -> None:
        super().__init__(message)
        self.time = time
        self.partial = partial


class NonFiniteStateError(SimulationError):
    """A state variable became NaN or infinite; the run stopped at its last finite state."""


class DivergedStateError(SimulationError):
    """A state variable jumped within one plant step further than any motion explains (the dynamics blew up)."""


class PitchSingularityError(SimulationError):
    """Pitch came within the set margin of +-90 deg, where the Euler-angle rates are singular."""


def describe_value(value: Any) -> str:
    """Short printable form of a user value for error messages."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
