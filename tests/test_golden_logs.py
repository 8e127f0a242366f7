"""Golden logs: every shipped mission flies exactly as it did when the hashes were written.

Catches any unintended change of behaviour anywhere in the loop (a reordered column, a changed
constant, a different random stream, a refactor that is not one); ``tests/golden.py`` says how to
regenerate the hashes when a change is meant to change flights.
"""

from __future__ import annotations

import json

import pytest

from golden import GOLDEN_FILE, VARIANTS, log_digest, mission_key, shipped_missions, variant_mission
from maresim.flight.mission_run import fly

GOLDEN = json.loads(GOLDEN_FILE.read_text())
CASES = [(path, variant) for path in shipped_missions() for variant in VARIANTS]


def test_every_shipped_mission_and_variant_has_a_golden_hash():
    """A mission added without its hashes (or hashes of a mission that is gone) fails here."""
    assert sorted(GOLDEN) == sorted(f"{mission_key(path)}:{variant}" for path, variant in CASES)


@pytest.mark.parametrize("path, variant", CASES, ids=[f"{mission_key(p)}:{v}" for p, v in CASES])
def test_log_matches_its_golden_hash(path, variant):
    assert log_digest(fly(variant_mission(path, variant)).log) == GOLDEN[f"{mission_key(path)}:{variant}"]
