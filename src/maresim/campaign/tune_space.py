"""The search space of ``maresim tune``: which gains are free, between which bounds, on which scale.

A free gain is written ``section.key=low:high`` (an entry of the gains file, ``line.K_pd=0.02:0.5``) or
``section`` (every number of that section, each between a quarter and four times its value in the
mission's gains, narrowed into the gains file's own range). Bounds are checked against the rules of the
gains file itself (:func:`maresim.control.gains.override_gains`: signs, plausible ranges, rate gains at
most 1 / control period, hysteresis against the gains it is not tuned with): each bound must be a value
the gains file would accept, with the mission's other gains as they are. Nothing is clipped silently.

Scale: a gain is searched on a log scale when its bounds span a decade or more (``low > 0`` and
``high >= LOG_SPAN * low``), on a linear one otherwise: a gain known within a factor of ten is as likely
wrong by a factor as by an amount.
"""

from __future__ import annotations

import dataclasses
import math
import re

from ..control.gains import Gains, override_gains, scalar_gains
from ..errors import InputError, describe_value
from .dispersion import UNDISPERSED_GAINS

#: Bounds spanning this ratio or more are searched on a log scale.
LOG_SPAN = 10.0
#: A whole section's gains are searched over [value / SECTION_SPAN, value * SECTION_SPAN].
SECTION_SPAN = 4.0
#: Halvings (in log) of a whole section's default bound towards its value until the gains file accepts it.
_NARROWINGS = 40
_ENTRY = re.compile(r"(?P<section>[A-Za-z_][A-Za-z0-9_]*)\.(?P<key>[A-Za-z_][A-Za-z0-9_]*)=(?P<low>[^:]+):(?P<high>.+)")
_SECTION = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_FORM = "section.key=low:high (for example line.K_pd=0.02:0.5) or a section's name (for example line)"


@dataclasses.dataclass(frozen=True, slots=True)
class FreeGain:
    """One gain the tuning varies: ``section.key`` within [low, high], on a log scale if ``log``."""

    section: str
    key: str
    low: float
    high: float
    log: bool

    @property
    def name(self) -> str:
        return f"{self.section}.{self.key}"


def scale_of(low: float, high: float) -> bool:
    """Whether [low, high] is searched on a log scale (it spans LOG_SPAN or more, above 0)."""
    return low > 0.0 and high >= LOG_SPAN * low


def _tunable() -> dict[str, tuple[str, ...]]:
    return {section: tuple(keys) for section, keys in scalar_gains().items() if section not in UNDISPERSED_GAINS}


def _refusal(gains: Gains, section: str, key: str, value: float) -> str | None:
    """Why the gains file refuses ``section.key = value`` with the other gains as they are (None: accepted)."""
    try:
        override_gains(gains, {section: {key: value}})
    except InputError as exc:
        return "; ".join(exc.problems)
    return None


def _entry(spec: str, gains: Gains, tunable: dict[str, tuple[str, ...]], problems: list[str]) -> list[FreeGain]:
    match = _ENTRY.fullmatch(spec.strip())
    if match is None:
        problems.append(f"--free {describe_value(spec)}: not a gain with bounds; the form is {_FORM}")
        return []
    section, key = match["section"], match["key"]
    where = f"--free {spec}"
    if section in UNDISPERSED_GAINS:
        problems.append(f"{where}: {section}.{key} cannot be tuned ({UNDISPERSED_GAINS[section]})")
        return []
    if section not in tunable:
        problems.append(f"{where}: unknown gains section {section!r} (allowed: {', '.join(tunable)})")
        return []
    if key not in tunable[section]:
        problems.append(f"{where}: {key!r} is not a number of the gains file's [{section}] "
                        f"(allowed: {', '.join(tunable[section])})")
        return []
    try:
        low, high = float(match["low"]), float(match["high"])
    except ValueError:
        problems.append(f"{where}: the bounds {match['low']!r}:{match['high']!r} must be numbers")
        return []
    if not (math.isfinite(low) and math.isfinite(high)) or low >= high:
        problems.append(f"{where}: the bounds must be finite with low < high (here {low!r}:{high!r})")
        return []
    own = [f"{where}: {name} = {value!r} is outside the gains file's range: {why}"
           for name, value in (("low", low), ("high", high)) if (why := _refusal(gains, section, key, value))]
    problems.extend(own)
    return [] if own else [FreeGain(section, key, low, high, scale_of(low, high))]


def _narrowed(gains: Gains, section: str, key: str, value: float, factor: float) -> float:
    """``value * factor`` moved (geometrically) towards ``value`` until the gains file accepts it."""
    bound = value * factor
    for _ in range(_NARROWINGS):
        if _refusal(gains, section, key, bound) is None:
            return bound
        bound = math.sqrt(bound * value)
    return value


def _section(name: str, gains: Gains, tunable: dict[str, tuple[str, ...]], problems: list[str]) -> list[FreeGain]:
    if name in UNDISPERSED_GAINS:
        problems.append(f"--free {name}: the section cannot be tuned ({UNDISPERSED_GAINS[name]})")
        return []
    if name not in tunable:
        problems.append(f"--free {name}: unknown gains section {name!r} (allowed: {', '.join(tunable)}, "
                        f"or {_FORM})")
        return []
    free = []
    for key in tunable[name]:
        value = getattr(getattr(gains, name), key)
        if value <= 0.0:  # a gain at 0 has no scale to search around: give it bounds to free it
            continue
        low = _narrowed(gains, name, key, value, 1.0 / SECTION_SPAN)
        high = _narrowed(gains, name, key, value, SECTION_SPAN)
        if high > low:
            free.append(FreeGain(name, key, low, high, scale_of(low, high)))
    return free


def parse_free(specs: list[str] | tuple[str, ...], gains: Gains) -> tuple[FreeGain, ...]:
    """The free gains of ``specs`` (each an entry with bounds or a section's name; a comma separates several
    in one string), checked against ``gains`` (the mission's); every problem in one InputError."""
    tunable = _tunable()
    problems: list[str] = []
    free: list[FreeGain] = []
    for spec in [part for text in specs for part in str(text).split(",") if part.strip()]:
        if _SECTION.fullmatch(spec.strip()):
            free.extend(_section(spec.strip(), gains, tunable, problems))
        else:
            free.extend(_entry(spec, gains, tunable, problems))
    names = [gain.name for gain in free]
    problems.extend(f"--free: {name} is given more than once" for name in sorted({n for n in names if names.count(n) > 1}))
    if not free and not problems:
        problems.append(f"--free: no gain to tune; give at least one, as {_FORM}")
    if problems:
        raise InputError(problems, source="tune")
    return tuple(free)


def start_point(free: tuple[FreeGain, ...], gains: Gains) -> dict[str, float]:
    """The mission's own value of each free gain, where it lies within the bounds (the first trial)."""
    point = {}
    for gain in free:
        value = float(getattr(getattr(gains, gain.section), gain.key))
        if gain.low <= value <= gain.high:
            point[gain.name] = value
    return point


def overrides_of(free: tuple[FreeGain, ...], values: dict[str, float]) -> dict[str, dict[str, float]]:
    """The gains overrides ({section: {key: value}}) of the free gains' values (by ``section.key``)."""
    overrides: dict[str, dict[str, float]] = {}
    for gain in free:
        overrides.setdefault(gain.section, {})[gain.key] = float(values[gain.name])
    return overrides
