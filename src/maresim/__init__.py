"""maresim: simulation and control of the MARES autonomous underwater vehicle.

The Python API (docs/api.md)::

    import maresim
    r = maresim.fly(maresim.load_mission("missions/paper/line.toml"), seed=3, gains={"line": {"K_pd": 0.2}})
    r.log, r.summary, r.status, r.save("runs/x")
    long = maresim.run("missions/survey.toml", "runs/survey")   # streamed to its folder; long.read_log(["z"], legs=[2])

``load_mission``, ``fly``, ``run``, ``Simulation`` and ``FlightResult`` are imported on first use, so that ``import maresim``
(and the command line) does not load the compiled simulation before it is needed.
"""

from __future__ import annotations

from importlib.metadata import version as _version
from typing import TYPE_CHECKING, Any

#: The installed version (pyproject.toml).
__version__ = _version("maresim")

if TYPE_CHECKING:
    from .api import FlightResult, Simulation, fly, load_mission, run

_API = ("FlightResult", "Simulation", "fly", "load_mission", "run")


def __getattr__(name: str) -> Any:
    if name in _API:
        from . import api

        return getattr(api, name)
    raise AttributeError(f"module 'maresim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API])


__all__ = ["FlightResult", "Simulation", "__version__", "fly", "load_mission", "run"]
