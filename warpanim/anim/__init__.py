"""Animation: keyframe channels, clips, the player, pose blending, state machines."""

from .blend import CrossDissolve, MirrorMap, add, additive, clamp, combine, lerp, mirror, scale, subtract
from .channel import Channel
from .clip import Animation, BakedClip, Clip, ClipSet
from .player import Player, PlayerState
from .retarget import match_joints, retarget
from .root_motion import RootMotionPlayer, RootTrack, extract_root_motion, root_motion_pose
from .rotation_blend import BlendLayer, blend_poses, slerp
from .statemachine import BlendState, StateMachine, StateMachineInstances, StateMachineState, run_script

__all__ = [
    "Animation",
    "BakedClip",
    "BlendLayer",
    "BlendState",
    "StateMachine",
    "StateMachineInstances",
    "StateMachineState",
    "run_script",
    "Channel",
    "Clip",
    "ClipSet",
    "CrossDissolve",
    "MirrorMap",
    "Player",
    "PlayerState",
    "RootMotionPlayer",
    "RootTrack",
    "add",
    "additive",
    "blend_poses",
    "clamp",
    "combine",
    "extract_root_motion",
    "lerp",
    "match_joints",
    "mirror",
    "retarget",
    "root_motion_pose",
    "scale",
    "slerp",
    "subtract",
]
