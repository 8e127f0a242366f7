"""The installed version of maresim (pyproject.toml's ``version``), recorded in every run's provenance and
in the files of records given in Python; ``maresim.__version__`` re-exports it."""

from __future__ import annotations

from importlib.metadata import version

__version__ = version("maresim")
