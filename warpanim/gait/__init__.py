"""Locomotion: gait patterns, heightfield terrain and the procedural walker."""

from .gait import BIPED_LEGS, HEXAPOD_LEGS, QUADRUPED_LEGS, Gait, preset, presets
from .terrain import Heightfield
from .walker import GaitSchedule, LegRig, Path, Walker, creature_walker, default_schedule, leg_rigs, wasp_walker

__all__ = [
    "BIPED_LEGS",
    "Gait",
    "GaitSchedule",
    "HEXAPOD_LEGS",
    "Heightfield",
    "LegRig",
    "Path",
    "QUADRUPED_LEGS",
    "Walker",
    "creature_walker",
    "default_schedule",
    "leg_rigs",
    "preset",
    "presets",
    "wasp_walker",
]
