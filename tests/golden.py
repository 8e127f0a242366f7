"""Golden logs: a SHA-256 of the log data of every shipped mission, on the true state and on acoustic fixes.

A change that is meant to leave every flight as it was (a refactor, a new layer around the loop) must
leave every hash unchanged; ``tests/test_golden_logs.py`` checks it. A change that is meant to change
flights (a fixed bug, new physics) regenerates them, and says so in its commit message:

    .venv/bin/python tests/golden.py          # rewrites tests/golden_logs.json, prints what changed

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

from maresim.mission.loading import LoadedMission, mission_from_dict
from maresim.missions import DEFAULT_MISSION

MISSIONS_ROOT = DEFAULT_MISSION.parent
GOLDEN_FILE = Path(__file__).with_name("golden_logs.json")
#: The acoustic positioning of section IV, for the missions that ship without one.
PAPER_POSITIONING = {"rate_hz": 0.5, "sigma": 1.5}
FIX_SEEDS = (1, 2, 3)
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


def compute_digests() -> dict[str, str]:
    from maresim.flight.mission_run import fly

    return {f"{mission_key(path)}:{variant}": log_digest(fly(variant_mission(path, variant)).log)
            for path in shipped_missions() for variant in VARIANTS}


def main() -> int:
    old = json.loads(GOLDEN_FILE.read_text()) if GOLDEN_FILE.exists() else {}
    new = compute_digests()
    changed = sorted(key for key in new.keys() | old.keys() if old.get(key) != new.get(key))
    GOLDEN_FILE.write_text(json.dumps(new, indent=2, sort_keys=True) + "\n")
    for key in changed:
        sys.stdout.write(f"changed: {key}\n")
    sys.stdout.write(f"{len(new)} golden logs written to {GOLDEN_FILE}; {len(changed)} changed\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
