"""Locomotion: gait patterns, foot trajectories, terrain and the procedural walker."""

from .gait import BIPED_LEGS, HEXAPOD_LEGS, QUADRUPED_LEGS, Gait, preset, presets

__all__ = ["BIPED_LEGS", "Gait", "HEXAPOD_LEGS", "QUADRUPED_LEGS", "preset", "presets"]
