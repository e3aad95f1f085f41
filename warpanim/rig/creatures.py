"""Creatures that ship with the package: a hexapod, a quadruped and a biped, built in code.

Each is a :class:`~warpanim.rig.skeleton.Skeleton` of course-style joints (a
free root, ball joints with limits, fixed end markers: so it writes to and
reads back from ``.skel`` exactly) and a :class:`~warpanim.rig.skin.Skin` of
capsules around the bones (:mod:`warpanim.rig.capsule_skin`), plus what a
walker needs: each leg's hip, knee and foot joints, its rest foothold in the
body frame and the direction its knee bends toward.

Frames: the body faces +Z, +Y is up, +X is the creature's left. Lengths in
metres (``scale`` multiplies them all), angles in radians. A knee is a ball
joint with two DOFs locked at 0 (``rotxlimit 0 0``): a hinge the ``.skel``
format can hold.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ValidationError
from .capsule_skin import Capsule, capsule_skin
from .skeleton import DOF, Joint, Skeleton, free_dofs


@dataclass
class Leg:
    """One leg: joint indices ``hip`` (ball), ``knee`` (hinge), ``foot`` (end marker, the IK end);
    ``home`` its foothold in the body (root) frame on the ground under a standing body (m);
    ``pole`` the body-frame direction from the hip the knee bends toward."""

    name: str
    hip: int
    knee: int
    foot: int
    home: np.ndarray
    pole: np.ndarray


@dataclass
class Creature:
    """A built-in character: ``skeleton``, ``skin``, ``legs``, its ``foot_radius`` and the body
    height over the ground when standing (``stand_height``, m), and the gaits it knows."""

    name: str
    skeleton: Skeleton
    skin: object
    legs: list
    foot_radius: float
    stand_height: float
    gaits: tuple
    step_height: float
    color: tuple = (0.8, 0.5, 0.2)
    extra: dict = field(default_factory=dict)

    @property
    def leg_names(self) -> tuple:
        return tuple(leg.name for leg in self.legs)

    def write_course_files(self, folder) -> tuple[Path, Path]:
        """Write ``NAME.skel`` and ``NAME.skin`` (the course's formats) into ``folder``."""
        from ..io.cse169_write import write_skel, write_skin

        folder = Path(folder)
        return write_skel(folder / f"{self.name}.skel", self.skeleton), write_skin(
            folder / f"{self.name}.skin", self.skin
        )

    def write_usd(self, path, animation=None, fps: float = 24.0):
        """Write the creature as UsdSkel (``/World/<Name>``), like any rig."""
        from ..io.usd_skel import write_usd_skel

        return write_usd_skel(path, self.skeleton, self.skin, animation=animation, fps=fps, name=self.name.title())


class _Builder:
    def __init__(self):
        self.joints: list[Joint] = []
        self.capsules: list[Capsule] = []

    def joint(self, name, parent, offset, dofs, box=0.05):
        b = np.abs(np.asarray(offset, float)).max() * 0.5 + box
        self.joints.append(Joint(name, parent, tuple(map(float, offset)), dofs, box=((-b,) * 3, (b,) * 3)))
        return len(self.joints) - 1

    def bone(self, joint, a, b, r):
        self.capsules.append(Capsule(joint, tuple(map(float, a)), tuple(map(float, b)), float(r)))


def ball(pose=(0.0, 0.0, 0.0), limits=((-1.0, 1.0),) * 3):
    return [DOF(n, float(pose[i]), float(limits[i][0]), float(limits[i][1])) for i, n in enumerate(("rx", "ry", "rz"))]


def hinge(axis: int, value: float, lo: float, hi: float):
    """A ball joint locked to one axis (0 x, 1 y, 2 z) within ``[lo, hi]``."""
    lim = [(0.0, 0.0)] * 3
    lim[axis] = (lo, hi)
    pose = [0.0] * 3
    pose[axis] = value
    return ball(pose, lim)


def _finish(name, b: _Builder, legs_spec, foot_radius, gaits, step_height, color, device, scale):
    sk = Skeleton(b.joints, device=device, source=f"warpanim.rig.creatures.{name}")
    skin = capsule_skin(sk, b.capsules)
    w = sk.fk(sk.pose_dofs())[0].astype(np.float64)
    legs = []
    for leg_name, hip, knee, foot, pole in legs_spec:
        legs.append(Leg(leg_name, hip, knee, foot, w[foot, :3, 3].copy(), np.asarray(pole, float)))
    ground = float(np.mean([leg.home[1] for leg in legs])) - foot_radius
    for leg in legs:
        leg.home[1] = ground
    return Creature(name, sk, skin, legs, foot_radius, -ground, gaits, step_height * scale, color)


def hexapod(scale: float = 1.0, device=None) -> Creature:
    """A six-legged insect: thorax (root), head, abdomen; legs L1-L3 / R1-R3 (1 front), each
    coxa-femur hip (ball), tibia knee (hinge about the body's long axis) and a foot."""
    s = scale
    b = _Builder()
    root = b.joint("thorax", -1, (0, 0, 0), free_dofs(), box=0.15 * s)
    b.bone(root, (0, 0, -0.16 * s), (0, 0.02 * s, 0.16 * s), 0.15 * s)
    head = b.joint("head", root, (0, 0.05 * s, 0.27 * s), ball(limits=((-0.4, 0.4), (-0.5, 0.5), (-0.3, 0.3))))
    b.bone(head, (0, 0, 0), (0, -0.02 * s, 0.08 * s), 0.1 * s)
    abd = b.joint("abdomen", root, (0, 0.04 * s, -0.2 * s), ball(limits=((-0.5, 0.5), (-0.4, 0.4), (-0.3, 0.3))))
    b.bone(abd, (0, 0, -0.05 * s), (0, 0.06 * s, -0.42 * s), 0.17 * s)
    l1, l2 = 0.26 * s, 0.40 * s
    legs = []
    for side, sx in (("L", 1.0), ("R", -1.0)):
        for i, z in enumerate((0.14, 0.0, -0.14)):
            n = f"{side}{i + 1}"
            hip = b.joint(
                f"hip_{n}",
                root,
                (sx * 0.13 * s, -0.02 * s, z * s),
                ball((0.0, -sx * 0.35 * (1 - i), sx * 0.6), ((-1.2, 1.2), (-1.4, 1.4), (-1.6, 1.6))),
            )
            b.bone(hip, (0, 0, 0), (sx * l1, 0, 0), 0.045 * s)
            knee = b.joint(
                f"knee_{n}", hip, (sx * l1, 0, 0), hinge(2, -sx * 1.9, *((-2.7, 0.0) if sx > 0 else (0.0, 2.7)))
            )
            b.bone(knee, (0, 0, 0), (sx * l2, 0, 0), 0.035 * s)
            foot = b.joint(f"foot_{n}", knee, (sx * l2, 0, 0), [])
            b.bone(foot, (0, 0, 0), (0, 0, 0), 0.04 * s)
            legs.append((n, hip, knee, foot, (sx * 0.6, 1.0, 0.0)))
    order = {n: k for k, n in enumerate(("L1", "L2", "L3", "R1", "R2", "R3"))}
    legs.sort(key=lambda x: order[x[0]])
    return _finish("hexapod", b, legs, 0.04 * s, ("tripod", "ripple", "wave"), 0.12, (0.85, 0.55, 0.12), device, s)


def quadruped(scale: float = 1.0, device=None) -> Creature:
    """A four-legged mammal: body (root), neck, head, two-joint tail; legs LF RF LH RH, each a hip
    (ball), a knee (hinge about X: fore knees bend forward, hind hocks back) and a foot."""
    s = scale
    b = _Builder()
    root = b.joint("body", -1, (0, 0, 0), free_dofs(), box=0.2 * s)
    b.bone(root, (0, 0, -0.36 * s), (0, 0.03 * s, 0.36 * s), 0.19 * s)
    neck = b.joint("neck", root, (0, 0.08 * s, 0.4 * s), ball((-0.6, 0, 0), ((-1.0, 0.5), (-0.6, 0.6), (-0.4, 0.4))))
    b.bone(neck, (0, 0, 0), (0, 0, 0.28 * s), 0.1 * s)
    head = b.joint("head", neck, (0, 0, 0.3 * s), ball((0.7, 0, 0), ((-0.3, 1.2), (-0.5, 0.5), (-0.3, 0.3))))
    b.bone(head, (0, 0.02 * s, 0), (0, -0.02 * s, 0.22 * s), 0.11 * s)
    t1 = b.joint("tail_1", root, (0, 0.08 * s, -0.42 * s), ball((0.9, 0, 0), ((-0.5, 1.5), (-0.8, 0.8), (-0.3, 0.3))))
    b.bone(t1, (0, 0, 0), (0, 0, -0.22 * s), 0.05 * s)
    t2 = b.joint("tail_2", t1, (0, 0, -0.22 * s), ball((-0.4, 0, 0), ((-1.0, 1.0), (-0.8, 0.8), (-0.3, 0.3))))
    b.bone(t2, (0, 0, 0), (0, 0, -0.2 * s), 0.035 * s)
    up, low = 0.32 * s, 0.34 * s
    legs = []
    for n, sx, sz in (("LF", 1, 1), ("RF", -1, 1), ("LH", 1, -1), ("RH", -1, -1)):
        fore = sz > 0
        hip = b.joint(
            f"hip_{n}",
            root,
            (sx * 0.13 * s, -0.06 * s, sz * 0.32 * s),
            ball((-0.5 if fore else 0.5, 0, 0), ((-1.5, 1.5), (-0.7, 0.7), (-0.7, 0.7))),
        )
        b.bone(hip, (0, 0, 0), (0, -up, 0), 0.075 * s)
        knee = b.joint(
            f"knee_{n}", hip, (0, -up, 0), hinge(0, 1.0 if fore else -1.0, *((0.0, 2.5) if fore else (-2.5, 0.0)))
        )
        b.bone(knee, (0, 0, 0), (0, -low, 0), 0.05 * s)
        foot = b.joint(f"foot_{n}", knee, (0, -low, 0), [])
        b.bone(foot, (0, 0, 0), (0, 0, 0.03 * s), 0.05 * s)
        legs.append((n, hip, knee, foot, (0.0, 0.0, 1.0) if fore else (0.0, 0.0, -1.0)))
    return _finish(
        "quadruped",
        b,
        legs,
        0.05 * s,
        ("walk", "trot", "pace", "canter", "rotary_gallop"),
        0.1,
        (0.55, 0.38, 0.25),
        device,
        s,
    )


def biped(scale: float = 1.0, device=None) -> Creature:
    """A two-legged humanoid: pelvis (root), spine, chest, neck, head, arms (shoulder, elbow, hand),
    legs L R (hip ball, knee hinge about X bending the shin back, ankle with a toe)."""
    s = scale
    b = _Builder()
    root = b.joint("pelvis", -1, (0, 0, 0), free_dofs(), box=0.15 * s)
    b.bone(root, (-0.08 * s, 0, 0), (0.08 * s, 0, 0), 0.12 * s)
    spine = b.joint("spine", root, (0, 0.1 * s, 0), ball(limits=((-0.6, 0.6), (-0.6, 0.6), (-0.4, 0.4))))
    b.bone(spine, (0, 0, 0), (0, 0.22 * s, 0), 0.12 * s)
    chest = b.joint("chest", spine, (0, 0.24 * s, 0), ball(limits=((-0.4, 0.4), (-0.4, 0.4), (-0.3, 0.3))))
    b.bone(chest, (-0.07 * s, 0.08 * s, 0), (0.07 * s, 0.08 * s, 0), 0.15 * s)
    neck = b.joint("neck", chest, (0, 0.24 * s, 0), ball(limits=((-0.5, 0.5), (-0.8, 0.8), (-0.4, 0.4))))
    b.bone(neck, (0, 0, 0), (0, 0.08 * s, 0), 0.05 * s)
    head = b.joint("head", neck, (0, 0.1 * s, 0), ball(limits=((-0.4, 0.4), (-0.6, 0.6), (-0.3, 0.3))))
    b.bone(head, (0, 0.06 * s, 0.01 * s), (0, 0.14 * s, 0.02 * s), 0.1 * s)
    for side, sx in (("L", 1.0), ("R", -1.0)):  # the legs' suffixes too
        sh = b.joint(
            f"shoulder_{side}",
            chest,
            (sx * 0.19 * s, 0.18 * s, 0),
            ball((0, 0, -sx * 1.3), ((-1.5, 1.5), (-1.5, 1.5), (-2.8, 2.8))),
        )
        b.bone(sh, (0, 0, 0), (sx * 0.28 * s, 0, 0), 0.045 * s)
        el = b.joint(
            f"elbow_{side}", sh, (sx * 0.28 * s, 0, 0), hinge(1, -sx * 0.3, *((-2.5, 0) if sx > 0 else (0, 2.5)))
        )
        b.bone(el, (0, 0, 0), (sx * 0.25 * s, 0, 0), 0.04 * s)
        hand = b.joint(f"hand_{side}", el, (sx * 0.25 * s, 0, 0), [])
        b.bone(hand, (0, 0, 0), (sx * 0.06 * s, 0, 0), 0.045 * s)
    legs = []
    for side, sx in (("L", 1.0), ("R", -1.0)):
        hip = b.joint(
            f"hip_{side}",
            root,
            (sx * 0.1 * s, -0.05 * s, 0),
            ball((-0.5, 0, 0), ((-1.6, 1.0), (-0.8, 0.8), (-0.6, 0.6))),
        )
        b.bone(hip, (0, 0, 0), (0, -0.42 * s, 0), 0.07 * s)
        knee = b.joint(f"knee_{side}", hip, (0, -0.42 * s, 0), hinge(0, 1.0, 0.0, 2.5))
        b.bone(knee, (0, 0, 0), (0, -0.42 * s, 0), 0.055 * s)
        ankle = b.joint(f"ankle_{side}", knee, (0, -0.42 * s, 0), ball(limits=((-0.8, 0.8), (-0.3, 0.3), (-0.3, 0.3))))
        b.bone(ankle, (0, -0.03 * s, -0.03 * s), (0, -0.03 * s, 0.13 * s), 0.045 * s)
        legs.append((side, hip, knee, ankle, (0.0, 0.0, 1.0)))
    return _finish("biped", b, legs, 0.075 * s, ("biped_walk", "biped_run"), 0.08, (0.3, 0.45, 0.75), device, s)


CREATURES = {"hexapod": hexapod, "quadruped": quadruped, "biped": biped}


def creature(name: str, scale: float = 1.0, device=None) -> Creature:
    """The built-in creature ``name`` (``hexapod``, ``quadruped`` or ``biped``)."""
    if name not in CREATURES:
        raise ValidationError(f"unknown creature {name!r}; built in: {', '.join(CREATURES)}")
    if not (math.isfinite(scale) and scale > 0):
        raise ValidationError(f"creature scale {scale} must be > 0")
    return CREATURES[name](scale, device=device)
