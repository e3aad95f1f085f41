"""Animation: keyframe channels, clips, the player, pose blending, state machines."""

from .blend import CrossDissolve, MirrorMap, add, additive, clamp, combine, lerp, mirror, scale, subtract
from .channel import Channel
from .clip import BakedClip, Clip, ClipSet
from .player import Player
from .statemachine import BlendState, StateMachine, StateMachineInstances, run_script

__all__ = [
    "BakedClip",
    "BlendState",
    "StateMachine",
    "StateMachineInstances",
    "run_script",
    "Channel",
    "Clip",
    "ClipSet",
    "CrossDissolve",
    "MirrorMap",
    "Player",
    "add",
    "additive",
    "clamp",
    "combine",
    "lerp",
    "mirror",
    "scale",
    "subtract",
]
