"""Golden logs: every shipped mission flies exactly as it did when the hashes were written.

Catches any unintended change of behaviour anywhere in the loop (a reordered column, a changed
constant, a different random stream, a refactor that is not one); ``tests/golden.py`` says how to
regenerate the hashes when a change is meant to change flights.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from golden import (GOLDEN_FILE, MISSIONS_ROOT, VARIANTS, differences, golden_entry, mission_key, shipped_missions,
                    variant_mission)
from maresim.flight.mission_run import fly

GOLDEN = json.loads(GOLDEN_FILE.read_text())
CASES = [(path, variant) for path in shipped_missions() for variant in VARIANTS]


def test_every_shipped_mission_and_variant_has_a_golden_hash():
    """A mission added without its hashes (or hashes of a mission that is gone) fails here."""
    assert sorted(GOLDEN) == sorted(f"{mission_key(path)}:{variant}" for path, variant in CASES)


@pytest.mark.parametrize("path, variant", CASES, ids=[f"{mission_key(p)}:{v}" for p, v in CASES])
def test_log_matches_its_golden_hash(path, variant):
    """The log's digest is the golden one; when it is not, the failure names the columns that differ."""
    flown, golden = golden_entry(fly(variant_mission(path, variant)).log), GOLDEN[f"{mission_key(path)}:{variant}"]
    assert flown["log"] == golden["log"], differences(flown, golden)


def test_a_changed_log_is_named_by_its_columns():
    """A log of the paper's line with one value of z moved by one ulp, a column added and two swapped: its digest
    differs from the flown one's and differences() names exactly z, the added column, then the reordering alone.
    Planted and caught: the columns' digests taken over the whole log (every column named) and over the column
    names only (z not named)."""
    from maresim.sim.log import TickLog

    log = fly(variant_mission(MISSIONS_ROOT / "paper" / "line.toml", "true_state")).log
    entry = golden_entry(log)
    data = log.data.copy()
    z = log.columns.index("z")
    data[len(data) // 2, z] = np.nextafter(data[len(data) // 2, z], np.inf)
    moved = golden_entry(TickLog(log.columns, data, log.categories))
    assert moved["log"] != entry["log"]
    assert differences(moved, entry) == "columns whose values differ: z"
    added = golden_entry(TickLog((*log.columns, "extra"), np.column_stack([log.data, log.data[:, 0]]), log.categories))
    assert differences(added, entry) == "columns added: extra"
    order = list(range(len(log.columns)))
    order[0], order[1] = 1, 0
    swapped = golden_entry(TickLog(tuple(log.columns[k] for k in order), log.data[:, order], log.categories))
    assert swapped["log"] != entry["log"] and differences(swapped, entry) == "the same columns in another order"
