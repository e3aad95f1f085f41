"""Retargeting: a clip made for one skeleton, played by another.

Joints are matched by name (:func:`match_joints`): Mixamo's ``mixamorig:``
namespace is dropped, sides are read from ``_l``/``_r`` (any case),
``.L``/``.R``, ``Left``/``Right`` prefixes or suffixes and ``l_``/``r_``,
and common bone names are taken as synonyms (``UpLeg``, ``thigh`` and a
sided ``hip`` are the thigh; ``Leg``, ``knee``, ``shin``, ``calf`` the shin;
``Arm``, ``upperarm`` and, where no ``Arm`` exists, ``shoulder`` the upper
arm; ``Hips`` and ``pelvis`` the pelvis ...). A map given by hand overrides.

Rest-pose compensation (the world-space delta method of Blender's and
MotionBuilder's retargeters): for a matched pair, the source joint's world
rotation relative to its rest, ``D(t) = W_s(t) W_s,rest^-1``, is applied to the
target joint's rest, ``W_t(t) = D(t) W_t,rest``; the target's local rotation
``W_t,parent(t)^-1 W_t(t)`` (with the parent as actually posed, after its own
limits) becomes the joint's DOFs, clamped to its limits. Unmatched target
joints keep their rest local rotation; unmatched source joints (an extra
spine joint, a clavicle) are accounted for through the world rotations.
The two rests should be the same posture (both T-poses, say); their joint
frames, DOF orders and proportions may differ.

The root's travel is scaled by leg length (thigh to foot in the rests),
``p_t(t) = p_t,rest + (leg_t / leg_s)(p_s(t) - p_s,rest)``, so a smaller
character takes proportionally shorter steps and its feet stay planted.
"""

from __future__ import annotations

import re

import numpy as np

from ..errors import ValidationError
from ..rotations import euler_from_matrix
from .clip import BakedClip

_UNITS = {(1.0, 0.0, 0.0): 0, (0.0, 1.0, 0.0): 1, (0.0, 0.0, 1.0): 2}

# canonical bone -> names that mean it (lower case, no separators), first match wins per skeleton
_SYNONYMS = {
    "pelvis": ("hips", "pelvis", "hip"),
    "spine": ("spine", "spine0", "abdomen", "lowerback"),
    "chest": ("chest", "upperchest", "spine2", "spine1", "thorax"),
    "neck": ("neck", "neck1"),
    "head": ("head",),
    "clavicle": ("clavicle", "collar", "shoulder"),
    "upperarm": ("arm", "upperarm", "humerus", "shoulder"),
    "forearm": ("forearm", "lowerarm", "elbow"),
    "hand": ("hand", "wrist"),
    "thigh": ("upleg", "thigh", "upperleg", "femur", "hip"),
    "shin": ("leg", "lowerleg", "shin", "calf", "knee"),
    "foot": ("foot", "ankle"),
    "toe": ("toebase", "toe", "toes", "ball"),
}
_SIDED = {"clavicle", "upperarm", "forearm", "hand", "thigh", "shin", "foot", "toe"}
_SIDE_PATTERNS = [
    (re.compile(r"^(left|right)[\s_.\-]*(.+)$", re.I), 1, 2),
    (re.compile(r"^(.+?)[\s_.\-]*(left|right)$", re.I), 2, 1),
    (re.compile(r"^(.+?)[_.\-]([lr])$", re.I), 2, 1),
    (re.compile(r"^([lr])[_.\-](.+)$", re.I), 1, 2),
]


def split_name(name: str) -> tuple[str, str]:
    """``(side, base)`` of a joint name: side ``"L"``, ``"R"`` or ``""``, base lower case without
    separators or namespace (``"mixamorig:LeftUpLeg"`` -> ``("L", "upleg")``, ``"thigh.R"`` ->
    ``("R", "thigh")``, ``"hip_L"`` -> ``("L", "hip")``)."""
    n = re.sub(r"^.*:", "", name or "")
    n = re.sub(r"^mixamorig\d*_", "", n, flags=re.I)
    side = ""
    for pat, gs, gb in _SIDE_PATTERNS:
        m = pat.match(n)
        if m:
            side = m.group(gs)[0].upper()
            n = m.group(gb)
            break
    return side, re.sub(r"[^a-z0-9]", "", n.lower())


def _canonical(skeleton) -> dict[tuple[str, str], int]:
    """``{(side, canonical bone): joint}`` for a skeleton (its file names when it has them)."""
    names = [o or n for o, n in zip(skeleton.original_names, skeleton.joint_names)]
    parts = [split_name(n) for n in names]
    have = {(s, b) for s, b in parts}
    out: dict = {}
    for canon, words in _SYNONYMS.items():
        for side in ("L", "R") if canon in _SIDED else ("",):
            for w in words:
                if canon == "upperarm" and w == "shoulder" and (side, "arm") in have:
                    continue  # Mixamo: Shoulder is the clavicle when an Arm exists
                if canon == "clavicle" and w == "shoulder" and (side, "arm") not in have:
                    continue
                if canon == "pelvis" and w == "hip" and side:
                    continue
                hits = [j for j, p in enumerate(parts) if p == (side, w)]
                if hits and (side, canon) not in out:
                    out[(side, canon)] = hits[0]
    for j, p in enumerate(parts):  # anything else by its own name
        out.setdefault(p, j)
    return out


def match_joints(source, target) -> dict[str, str]:
    """``{target joint name: source joint name}`` (``joint_names``) by name conventions."""
    cs, ct = _canonical(source), _canonical(target)
    used, out = set(), {}
    for key, jt in sorted(ct.items(), key=lambda kv: kv[1]):
        js = cs.get(key)
        tn = target.joint_names[jt]
        if js is not None and tn not in out and js not in used:
            out[tn] = source.joint_names[js]
            used.add(js)
    return out


def _about(axis, angle) -> np.ndarray:
    """Rotations ``[T, 3, 3]`` by ``angle`` ``[T]`` about the unit ``axis`` (Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    th = np.asarray(angle, dtype=np.float64)[:, None, None]
    return np.eye(3) + np.sin(th) * k + (1 - np.cos(th)) * (k @ k)


def fk64(skeleton, dofs) -> np.ndarray:
    """World matrices ``[T, J, 4, 4]`` in float64 (the FK of :mod:`warpanim.rig.skeleton`, on the host)."""
    d = skeleton.clamp(np.atleast_2d(dofs))
    T, J = len(d), skeleton.num_joints
    w = np.zeros((T, J, 4, 4))
    for j in range(J):
        m = _local64(skeleton, j, d)
        p = skeleton.parents[j]
        w[:, j] = w[:, p] @ m if p >= 0 else m
    return w


def _rest(skeleton, rest):
    if rest is None:
        r = skeleton.pose_dofs()
        r[skeleton.dof_kind == 0] = 0.0  # rotations at zero: the joints' offsets' posture
        return skeleton.clamp(r)
    r = np.asarray(rest, dtype=np.float64)
    if r.shape != (skeleton.num_dofs,):
        raise ValidationError(f"rest: expected {skeleton.num_dofs} DOF values, got shape {r.shape}")
    return skeleton.clamp(r)


def _joint_rotation_dofs(skeleton, j, R) -> tuple[list[int], np.ndarray]:
    """Joint j's rotation DOFs reproducing local rotations ``R`` ``[T, 3, 3]`` (before limits)."""
    rots = [k for k in range(skeleton.dof_start[j], skeleton.dof_start[j + 1]) if skeleton.dofs[k].kind == "rotate"]
    if not rots:
        return rots, np.zeros((len(R), 0))
    axes = [_UNITS.get(skeleton.dofs[k].axis) for k in rots]
    if len(rots) == 1:
        a = np.asarray(skeleton.dofs[rots[0]].axis)
        skew = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], 1) / 2
        return rots, np.arctan2(skew @ a, (np.trace(R, axis1=1, axis2=2) - 1) / 2)[:, None]
    if None not in axes and len(set(axes)) == len(axes) and len(axes) <= 3:
        full = axes + [3 - axes[0] - axes[1]] if len(axes) == 2 else axes
        return rots, euler_from_matrix(R, full)[:, : len(rots)]
    raise ValidationError(
        f"retarget: joint {skeleton.joint_names[j]}: cannot recover rotation DOFs "
        f"{[skeleton.dofs[k].name for k in rots]} (one axis, or two or three distinct coordinate axes)"
    )


def _leg_length(skeleton, world_rest) -> float | None:
    c = _canonical(skeleton)
    lengths = []
    for side in ("L", "R"):
        chain = [c.get((side, b)) for b in ("thigh", "shin", "foot")]
        if None not in chain:
            p = world_rest[chain, :3, 3]
            lengths.append(np.linalg.norm(p[1] - p[0]) + np.linalg.norm(p[2] - p[1]))
    return float(np.mean(lengths)) if lengths else None


def retarget(
    clip, source, target, joint_map=None, fps: float | None = None, source_rest=None, target_rest=None
) -> BakedClip:
    """``clip`` (for ``source``) as a :class:`BakedClip` of ``target``'s DOFs (see the module docstring).

    Args:
        joint_map: ``{target joint: source joint}`` by ``joint_names`` (or the
            file's ``original_names``); default :func:`match_joints`. Entries given
            override the automatic ones; map a joint to None to leave it at rest.
        fps: sampling rate (default: a ``BakedClip``'s own, else 30).
        source_rest, target_rest: the matching rest postures as DOF values
            (default: each skeleton's pose with every rotation at 0, i.e. the
            posture its offsets draw: a BVH file's, the built-in creatures' T-pose).

    The result has ``clip.joint_map`` (the map used) and ``clip.travel_scale``
    (the leg-length ratio applied to the root's travel).
    """
    if clip.num_channels != source.num_dofs:
        raise ValidationError(f"retarget: the clip has {clip.num_channels} channels, the source {source.num_dofs} DOFs")
    auto = match_joints(source, target)
    index_s = {n: i for i, n in enumerate(source.joint_names)}
    index_s.update({o: i for i, o in enumerate(source.original_names) if o})
    index_t = {n: i for i, n in enumerate(target.joint_names)}
    index_t.update({o: i for i, o in enumerate(target.original_names) if o})
    pairs = {index_t[k]: index_s[v] for k, v in auto.items()}
    for k, v in (joint_map or {}).items():
        if k not in index_t:
            raise ValidationError(f"joint_map: the target has no joint {k!r}")
        if v is None:
            pairs.pop(index_t[k], None)
            continue
        if v not in index_s:
            raise ValidationError(f"joint_map: the source has no joint {v!r}")
        pairs[index_t[k]] = index_s[v]
    if isinstance(clip, BakedClip) and fps is None:
        times, frames, rate = clip.start + np.arange(clip.num_frames) / clip.fps, clip.frames, clip.fps
    else:
        rate = 30.0 if fps is None else float(fps)
        times = clip.start + np.arange(int(np.floor(clip.duration * rate + 1e-9)) + 1) / rate
        frames = clip.evaluate(times)
    T = len(times)
    ws = fk64(source, frames)
    rs, rt = _rest(source, source_rest), _rest(target, target_rest)
    ws_rest, wt_rest = fk64(source, rs)[0], fk64(target, rt)[0]
    leg_s, leg_t = _leg_length(source, ws_rest), _leg_length(target, wt_rest)
    scale = leg_t / leg_s if leg_s and leg_t else 1.0
    out = np.repeat(rt[None], T, 0)
    actual = np.zeros((T, target.num_joints, 4, 4))
    for j in range(target.num_joints):
        p = target.parents[j]
        parent_r = actual[:, p, :3, :3] if p >= 0 else np.repeat(np.eye(3)[None], T, 0)
        if j in pairs:
            s = pairs[j]
            delta = ws[:, s, :3, :3] @ ws_rest[s, :3, :3].T
            want = delta @ wt_rest[j, :3, :3]
            local = np.einsum("tba,tbc->tac", parent_r, want)
            rots, vals = _joint_rotation_dofs(target, j, local)
            if rots:
                vals = np.unwrap(vals, axis=0)
                vals += 2 * np.pi * np.round((rt[rots] - vals[0]) / (2 * np.pi))
                out[:, rots] = vals
            if p < 0:  # a root: its travel, scaled
                pos = wt_rest[j, :3, 3] + scale * (ws[:, s, :3, 3] - ws_rest[s, :3, 3])
                for k in range(target.dof_start[j], target.dof_start[j + 1]):
                    dof = target.dofs[k]
                    if dof.kind == "translate":
                        out[:, k] = (pos - target.offsets[j]) @ np.asarray(dof.axis)
        dj = slice(target.dof_start[j], target.dof_start[j + 1])
        out[:, dj] = np.clip(out[:, dj], target.dof_min[dj], target.dof_max[dj])
        # pose this joint as its DOFs (after limits) actually give, for its children
        m = _local64(target, j, out)
        actual[:, j] = actual[:, p] @ m if p >= 0 else m
    res = BakedClip(out, rate, times[0], name=f"{getattr(clip, 'name', 'clip')}_retargeted", device=target.device)
    res.joint_map = {target.joint_names[t]: source.joint_names[s] for t, s in sorted(pairs.items())}
    res.travel_scale = scale
    return res


def _local64(skeleton, j, dofs) -> np.ndarray:
    """Joint j's local matrices ``[T, 4, 4]`` for DOF values ``[T, D]`` (already clamped)."""
    T = len(dofs)
    r = np.repeat(np.eye(3)[None], T, 0)
    t = np.repeat(skeleton.offsets[j][None], T, 0).astype(np.float64)
    for k in range(skeleton.dof_start[j], skeleton.dof_start[j + 1]):
        dof = skeleton.dofs[k]
        if dof.kind == "rotate":
            r = _about(dof.axis, dofs[:, k]) @ r
        else:
            t = t + dofs[:, k : k + 1] * np.asarray(dof.axis)
    m = np.zeros((T, 4, 4))
    m[:, :3, :3], m[:, :3, 3], m[:, 3, 3] = r, t, 1.0
    return m
