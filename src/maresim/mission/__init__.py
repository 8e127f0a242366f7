"""Missions: the file format (:mod:`.schema`) and its loading and checking (:mod:`.loading`)."""

from .loading import LoadedMission, load_mission, mission_from_dict, mission_problems, validate_mission
from .schema import (
    HORIZONTAL_MODES,
    VERTICAL_MODES,
    Current,
    Horizontal,
    HorizontalCircle,
    HorizontalGoto,
    HorizontalHeading,
    HorizontalLine,
    HorizontalVelocity,
    Leg,
    Mission,
    Plant,
    Scale,
    Start,
    Until,
    Vertical,
    VerticalDepth,
    VerticalHeave,
    VerticalPitch,
    VerticalVelocity,
)

__all__ = [
    "HORIZONTAL_MODES", "VERTICAL_MODES", "Current", "Horizontal", "HorizontalCircle", "HorizontalGoto",
    "HorizontalHeading", "HorizontalLine", "HorizontalVelocity", "Leg", "LoadedMission", "Mission", "Plant",
    "Scale", "Start", "Until", "Vertical", "VerticalDepth", "VerticalHeave", "VerticalPitch",
    "VerticalVelocity", "load_mission", "mission_from_dict", "mission_problems", "validate_mission",
]
