"""What each leg of a mission file should put on the plan views, written from the TOML alone (tomllib and
docs/missions.md), with nothing of maresim: the independent source of the plan tests of
test_mission_figures.py and test_mcap_export.py.

Coordinates are the mission's (x north, y east; m). A rows leg is described by its rows (each row's first and
last point in the order flown) and its spacing: the turns' points are maresim's choice, checked only to lie on
the half circle between two rows.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "src" / "maresim" / "missions"
#: docs/missions.md: a goto leg's tolerance when the file gives none (m).
GOTO_TOLERANCE = 2.0
#: docs/missions.md: a circle's direction when the file gives none.
CIRCLE_DIRECTION = "ccw"
#: The horizontal modes that fly a planned path or point (docs/missions.md); the others draw nothing.
PLANNED_MODES = ("line", "los", "circle", "goto", "waypoints", "rows")


def shipped_mission_files() -> list[Path]:
    """Every .toml under the package's missions folder, found by walking it."""
    return sorted(SHIPPED.rglob("*.toml"))


def mission_legs(path: Path) -> list[dict]:
    """The legs of a mission file, each part with the file's ``[defaults]`` merged in (the leg's own keys win;
    docs/missions.md, "[defaults]"). A default a part's mode lacks is kept too: the tests read only the keys
    of their mode."""
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    defaults = data.get("defaults", {})
    legs = []
    for leg in data["legs"]:
        merged = dict(leg)
        for part in ("vertical", "horizontal"):
            if part in leg:
                merged[part] = {**defaults.get(part, {}), **leg[part]}
        legs.append(merged)
    return legs


def rows_of(horizontal: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each row's (first, last) point in the order flown: row k lies k spacing to the right of the first
    (``first_turn`` starboard; left for port), which runs ``length`` from ``origin`` along ``heading_deg``
    (0 north, 90 east); the even rows are flown along the heading, the odd ones back."""
    heading = math.radians(horizontal["heading_deg"])
    along = np.array([math.cos(heading), math.sin(heading)])
    right = np.array([-math.sin(heading), math.cos(heading)])
    across = right if horizontal.get("first_turn", "starboard") == "starboard" else -right
    rows = []
    for k in range(horizontal["count"]):
        start = np.asarray(horizontal["origin"], float) + k * horizontal["spacing"] * across
        end = start + horizontal["length"] * along
        rows.append((start, end) if k % 2 == 0 else (end, start))
    return rows


def expected_plan(horizontal: dict | None) -> dict | None:
    """The plan of a leg's ``horizontal`` table: ``paths`` (point lists, north-east), ``circles`` ((centre,
    radius, direction or None for a boundary)), ``points`` (the marked ones) and ``rows`` (rows_of, for a rows
    leg, whose path is checked by check_rows_path); None for a mode that draws nothing."""
    mode = (horizontal or {}).get("mode", "velocity")
    if mode not in PLANNED_MODES:
        return None
    plan = {"paths": [], "circles": [], "points": [], "rows": None}
    if mode in ("line", "los"):
        plan["paths"] = [[horizontal["start"], horizontal["end"]]]
        plan["points"] = [horizontal["start"]]
    elif mode == "circle":
        plan["circles"] = [(horizontal["center"], horizontal["radius"],
                            horizontal.get("direction", CIRCLE_DIRECTION))]
        plan["points"] = [horizontal["center"]]
    elif mode == "goto":
        plan["circles"] = [(horizontal["target"], horizontal.get("tolerance", GOTO_TOLERANCE), None)]
        plan["points"] = [horizontal["target"]]
    elif mode == "waypoints":
        plan["paths"] = [horizontal["points"]]
        plan["points"] = horizontal["points"]
    else:
        plan["rows"] = rows_of(horizontal)
    return plan


def check_rows_path(path: np.ndarray, horizontal: dict, tolerance: float = 1e-9) -> list[int]:
    """Assert that ``path`` (n x 2, north-east) flies the rows of ``horizontal`` in order: it starts at row
    0's first point, passes each row's first and last point in turn and ends at the last row's end, and every
    point between row k's end and row k+1's first lies on the half circle of diameter ``spacing`` joining them,
    beyond the row's end. Returns the index in ``path`` of each row's first point."""
    rows, spacing = rows_of(horizontal), float(horizontal["spacing"])
    firsts, i = [], 0
    for k, (first, last) in enumerate(rows):
        assert np.max(np.abs(path[i] - first)) < tolerance, (k, path[i], first)
        assert np.max(np.abs(path[i + 1] - last)) < tolerance, (k, path[i + 1], last)
        firsts.append(i)
        if k + 1 == len(rows):
            assert i + 2 == len(path), "the path goes on after the last row"
            break
        following = rows[k + 1][0]
        j = i + 2 + int(np.argmin(np.max(np.abs(path[i + 2:] - following), axis=1)))
        assert np.max(np.abs(path[j] - following)) < tolerance, (k + 1, "row's first point not on the path")
        turn = path[i + 2:j]
        assert len(turn) >= 1, "no turn between two rows"
        centre = 0.5 * (last + following)
        forward = (last - first) / np.linalg.norm(last - first)
        assert np.max(np.abs(np.hypot(*(turn - centre).T) - 0.5 * spacing)) < tolerance
        assert np.all((turn - last) @ forward > 0.0), "a turn's point before the row's end"
        i = j
    return firsts
