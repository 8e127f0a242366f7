"""Missions shipped with maresim: ``default.toml`` is the tour that ``maresim run`` flies with no file."""

from pathlib import Path

DEFAULT_MISSION = Path(__file__).with_name("default.toml")
#: The missions of the paper's experiments (section IV); the repository links them as missions/paper/.
PAPER_MISSIONS = Path(__file__).with_name("paper")
