"""maresim: simulation and control of the MARES autonomous underwater vehicle.

The Python API (docs/api.md)::

    import maresim
    r = maresim.fly(maresim.load_mission("missions/paper/line.toml"), seed=3, gains={"line": {"K_pd": 0.2}})
    r.log, r.summary, r.status, r.save("runs/x")
    long = maresim.run("missions/survey.toml", "runs/survey")   # streamed to its folder; long.read_log(["z"], legs=[2])
    heavy = maresim.fly("paper/line", vehicle=maresim.load_vehicle("mares", overrides={"rigid_body.mass": 35.0}))
    again = maresim.open_run("runs/survey")                       # a run folder as a FlightResult

The names of the API (``_API``) are imported on first use, so that ``import maresim`` (and the command line)
does not load the compiled simulation before it is needed.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from .version import __version__

if TYPE_CHECKING:
    from .api import (
        FlightResult, Gains, Simulation, Vehicle, fly, load_gains, load_mission, load_vehicle, open_run, run,
    )
    from .api import Comparison, compare
    from .api import Identification, identify
    from .campaign.tune import TuneResult, tune

_API = ("FlightResult", "Gains", "Simulation", "Vehicle", "fly", "load_gains", "load_mission", "load_vehicle",
        "open_run", "run",
        "Comparison", "compare", "Identification", "identify")
#: Names imported from their own modules on first use (not through maresim.api).
_LAZY = {"tune": "maresim.campaign.tune", "TuneResult": "maresim.campaign.tune"}


def __getattr__(name: str) -> Any:
    if name in _API:
        from . import api

        return getattr(api, name)
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'maresim' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_API, *_LAZY])


__all__ = ["__version__", *_API, *_LAZY]
