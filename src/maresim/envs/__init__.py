"""maresim's gymnasium adapter (docs/envs.md): importing it registers ``maresim/Mares-v0``.

    import gymnasium, maresim.envs
    env = gymnasium.make("maresim/Mares-v0", mission="my_mission.toml", action="references", line=[[0, 0], [200, 0]])

Needs the ``gym`` extra (``pip install "maresim[gym]"``, gymnasium >= 1.0). Without importing this module first,
``gymnasium.make("maresim.envs:maresim/Mares-v0", ...)`` imports it for you.
"""

from __future__ import annotations

try:
    import gymnasium
except ImportError as error:  # pragma: no cover - exercised only without the extra
    raise ImportError('maresim.envs needs gymnasium: pip install "maresim[gym]"') from error

from .mares_env import (ACTION_NAMES, NAVIGATION_NAMES, OBSERVATION, OBSERVATION_INDEX, OBSERVATION_NAMES,
                        OBSERVATION_UNITS, PATH_NAMES, MaresEnv, open_water)

#: The id under which the env is registered.
ENV_ID = "maresim/Mares-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="maresim.envs.mares_env:MaresEnv")

__all__ = ["ENV_ID", "MaresEnv", "open_water", "ACTION_NAMES", "NAVIGATION_NAMES", "OBSERVATION", "OBSERVATION_INDEX",
           "OBSERVATION_NAMES", "OBSERVATION_UNITS", "PATH_NAMES"]
