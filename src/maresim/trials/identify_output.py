"""What ``maresim identify`` writes of a :class:`maresim.trials.identification.Identification` (which imports this):
``vehicle.toml`` (a complete vehicle file with the identified values, each with its interval and the trials in a
comment), ``identify.json`` and ``identify.png`` (docs/trials.md)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
from pathlib import Path
from typing import Any

import tomli_w

from ..mission.loading import toml_value
from ..model.vehicle_file import gains_path_for
from ..output_folder import OutputFolder, refuse_replacing_inputs, using
from ..version import __version__

#: The files Identification.save writes (the gains file only when the initial vehicle has one).
VEHICLE_NAME, JSON_NAME, FIGURE_NAME = "vehicle.toml", "identify.json", "identify.png"
GAINS_NAME = gains_path_for(Path(VEHICLE_NAME)).name


def _number(value: float) -> float | None:
    return float(value) if value is not None and math.isfinite(value) else None


def identification_json(found: Any) -> dict[str, Any]:
    """identify.json's structure (NaN and infinite values as null)."""
    frame = found.parameters
    names = list(frame.index)
    parameters = {
        name: {"initial": float(row.initial), "estimate": float(row.estimate), "std": _number(row.std),
               "ci95": [_number(row.ci95_low), _number(row.ci95_high)], "first_estimate": float(row.first_estimate),
               "relative_std": _number(row.relative_std), "flagged": bool(row.flagged), "key": row.key,
               "unit": row.unit}
        for name, row in zip(names, frame.itertuples())}
    correlation = {first: {second: _number(float(found.correlation.loc[first, second])) for second in names}
                   for first in names}
    flagged = [{**group, "determined": [{**item, "std": _number(item["std"]),
                                         "ci95": [_number(value) for value in item["ci95"]]}
                                        for item in group["determined"]]} for group in found.flagged]
    return {
        "parameters": parameters, "flagged": flagged, "correlation": correlation,
        "condition": _number(found.condition), "weakest_directions": found.weakest,
        "fit_before": found.fit_before, "fit_after": found.fit_after,
        "noise": {channel: _number(value) for channel, value in found.noise.items()},
        "trials": found.trials, "vehicle": {"initial": found.source or found.initial_vehicle.name},
        "window": found.window, "covariance": found.method, "evaluations": found.evaluations,
        "seconds": found.seconds,
    }


def _clean(value: Any) -> Any:
    if isinstance(value, float):
        return _number(value)
    if isinstance(value, dict):
        return {key: _clean(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(item) for item in value]
    return value


def vehicle_text(found: Any) -> str:
    """The identified vehicle as a vehicle file: every key, each identified value with its interval, the
    trials and, for a flagged one, what the trials do determine in a comment."""
    frame = found.parameters
    trials = ", ".join(found.trials)
    data = toml_value(dataclasses.asdict(found.vehicle))
    data["vehicle"]["notes"] = (f"{found.initial_vehicle.vehicle.notes} Identified by maresim identify from the "
                                f"trials {trials}: {', '.join(frame.index)}.")
    determined = {name: group for group in found.flagged for name in group["parameters"]}
    comments: dict[str, str] = {}
    for name, row in zip(frame.index, frame.itertuples()):
        if row.key is None or row.key.startswith("("):
            continue
        text = (f"identified {row.estimate:.6g} {row.unit}, 95 % {row.ci95_low:.4g} ... {row.ci95_high:.4g} "
                f"(initial {row.initial:.6g}; trials {trials})")
        if name in determined:
            combos = "; ".join(f"{item['combination']} = {item['estimate']:.4g} +- {item['std']:.2g}"
                               for item in determined[name]["determined"]) or "no combination"
            text = (f"NOT DETERMINED by the trials (flagged: {determined[name]['why']}); they determine {combos}. "
                    + text)
        key = re.sub(r"\[\d+\]$", "", row.key)
        text = f"{name}: {text}" if key != row.key else text
        comments[key] = (comments[key] + "; " if key in comments else "") + text
    origin = found.source or found.initial_vehicle.name
    header = [f"A vehicle identified by maresim identify (maresim {__version__}) from {origin}",
              f"and the trials {trials} ({found.window:g} s multiple-shooting windows). identify.json beside",
              "this file has the intervals, the correlations and the flags."]
    for name, gain in found.thrust_gain.items():
        row = frame.loc[name]
        header.append(f"{name} = {gain:.4g} (95 % {row.ci95_low:.4g} ... {row.ci95_high:.4g}): the delivered / "
                      f"commanded thrust, which a vehicle file cannot hold; fly it as [plant] scale.thrust, or "
                      f"scale the log's thrust columns by it (the column map's scale).")
    lines, table = [], ""
    for line in tomli_w.dumps(data).splitlines():
        header_match = re.match(r"^\[+([^\]]+)\]+$", line)
        if header_match:
            table = header_match.group(1)
        key_match = re.match(r"^([A-Za-z_]+) = ", line)
        full = f"{table}.{key_match.group(1)}" if key_match and table else None
        lines.append(f"{line}   # {comments[full]}" if full in comments else line)
    return "".join(f"# {line}\n" for line in header) + "\n" + "\n".join(lines) + "\n"


def save_identification(found: Any, out_dir: str | os.PathLike[str] | OutputFolder) -> list[Path]:
    """Write vehicle.toml (and vehicle.gains.toml, the initial vehicle's gains, when it has a file), identify.json
    and identify.png into ``out_dir`` (created, locked while written; each file atomically)."""
    from ..report.identify_figure import plot_identification

    text = json.dumps(_clean(identification_json(found)), indent=2, allow_nan=False) + "\n"
    with using(out_dir) as folder:
        inputs = {"vehicle": found.source, **{f"trial {name!r}": path for name, path in found.trials.items()}}
        refuse_replacing_inputs(folder, (VEHICLE_NAME, GAINS_NAME, JSON_NAME, FIGURE_NAME), inputs, "identification")
        written = [folder.write_text(VEHICLE_NAME, vehicle_text(found))]
        if found.source is not None and gains_path_for(Path(found.source)).is_file():
            written.append(folder.write_bytes(GAINS_NAME, gains_path_for(Path(found.source)).read_bytes()))
        written.append(folder.write_text(JSON_NAME, text))
        written.append(folder.write(FIGURE_NAME, lambda file: plot_identification(found, file)))
    return written
