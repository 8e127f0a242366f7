"""Golden logs: a SHA-256 of the log data of every shipped mission, on the true state and on acoustic fixes.

A change that is meant to leave every flight as it was (a refactor, a new layer around the loop) must
leave every hash unchanged; ``tests/test_golden_logs.py`` checks it. A change that is meant to change
flights (a fixed bug, new physics) regenerates them, and says so in its commit message:

    .venv/bin/python tests/golden.py          # rewrites tests/golden_logs.json, prints what changed

Each entry holds the log's digest (what the test compares) and a short digest of each column, so that a
failing test, and this script, name the columns that moved (a refactor's difference points at its column).

Each shipped mission flies in four variants: ``true_state`` (no ``[positioning]``: the controllers read
the true state) and ``fixes_seed1`` to ``fixes_seed3`` (the mission's own ``[positioning]``, or the
paper's 0.5 Hz and 1.5 m where it has none, with seeds 1 to 3).
"""

from __future__ import annotations

import hashlib
import json
import sys
import tomllib
from pathlib import Path

import numpy as np

from maresim.mission.loading import LoadedMission, mission_from_dict
from maresim.missions import DEFAULT_MISSION

MISSIONS_ROOT = DEFAULT_MISSION.parent
GOLDEN_FILE = Path(__file__).with_name("golden_logs.json")
#: The acoustic positioning of section IV, for the missions that ship without one.
PAPER_POSITIONING = {"rate_hz": 0.5, "sigma": 1.5}
FIX_SEEDS = (1, 2, 3)
#: Hex digits kept of each column's SHA-256: 64 bits, enough to name a column that moved (the log's own digest,
#: kept whole, is what a test compares).
COLUMN_DIGITS = 16
VARIANTS = ("true_state", *(f"fixes_seed{seed}" for seed in FIX_SEEDS))


def shipped_missions() -> list[Path]:
    """Every mission file maresim ships, in a fixed order."""
    return sorted(MISSIONS_ROOT.rglob("*.toml"))


def mission_key(path: Path) -> str:
    return path.relative_to(MISSIONS_ROOT).as_posix()


def variant_mission(path: Path, variant: str) -> LoadedMission:
    """The mission of ``path`` in ``variant`` (one of VARIANTS)."""
    data = tomllib.loads(path.read_text())
    if variant == "true_state":
        data.pop("positioning", None)
        data.pop("requirements", None)  # some bound figures of the estimator, which this variant has not
    else:
        data.setdefault("positioning", dict(PAPER_POSITIONING))
        data["seed"] = int(variant.removeprefix("fixes_seed"))
    return mission_from_dict(data, source=f"{path} ({variant})", base_dir=path.parent)


def log_digest(log) -> str:
    """SHA-256 of the log's column names and its float64 data, row-major, little-endian."""
    digest = hashlib.sha256()
    digest.update(",".join(log.columns).encode())
    digest.update(log.data.astype("<f8", copy=False).tobytes(order="C"))
    return digest.hexdigest()


def column_digests(log) -> dict[str, str]:
    """Per column, the first COLUMN_DIGITS hex digits of the SHA-256 of its float64 data (little-endian): what
    names the columns a change moved when the log's own digest differs."""
    data = log.data.astype("<f8", copy=False)
    return {name: hashlib.sha256(np.ascontiguousarray(data[:, k]).tobytes()).hexdigest()[:COLUMN_DIGITS]
            for k, name in enumerate(log.columns)}


def golden_entry(log) -> dict:
    """What the golden file keeps of a log: its digest and its columns' (``column_digests``), in column order."""
    return {"log": log_digest(log), "columns": column_digests(log)}


def differences(flown: dict, golden: dict) -> str:
    """What differs between the golden entry of a flown log and the golden one, in words: the columns whose data
    differ, those added or gone, or only their order."""
    now, then = flown["columns"], golden["columns"]
    moved = [name for name in now if name in then and now[name] != then[name]]
    parts = [f"columns whose values differ: {', '.join(moved)}"] if moved else []
    added, gone = [name for name in now if name not in then], [name for name in then if name not in now]
    parts += [f"columns added: {', '.join(added)}"] if added else []
    parts += [f"columns gone: {', '.join(gone)}"] if gone else []
    if not parts and list(now) != list(then):
        parts.append("the same columns in another order")
    return "; ".join(parts) or "the log's digest differs, each column's does not"


def compute_entries() -> dict[str, dict]:
    from maresim.flight.mission_run import fly

    return {f"{mission_key(path)}:{variant}": golden_entry(fly(variant_mission(path, variant)).log)
            for path in shipped_missions() for variant in VARIANTS}


def _digest(entry) -> str | None:
    """The log digest of a golden entry (None for none); a file written before the columns' digests held it alone."""
    return entry.get("log") if isinstance(entry, dict) else entry


def main() -> int:
    old = json.loads(GOLDEN_FILE.read_text()) if GOLDEN_FILE.exists() else {}
    new = compute_entries()
    changed = sorted(key for key in new.keys() | old.keys() if _digest(old.get(key)) != _digest(new.get(key)))
    # the entries in key order, each entry's columns in the log's order (differences() tells a reordering)
    GOLDEN_FILE.write_text(json.dumps(dict(sorted(new.items())), indent=2) + "\n")
    for key in changed:
        both = key in new and isinstance(old.get(key), dict)
        sys.stdout.write(f"changed: {key} ({differences(new[key], old[key]) if both else 'new or gone'})\n")
    sys.stdout.write(f"{len(new)} golden logs written to {GOLDEN_FILE}; {len(changed)} changed\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
