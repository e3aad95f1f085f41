"""UsdSkel import benchmark (loaded by scripts/bench.py): reading and playing a character.

A character authored with usd-core (a random joint tree with rest rotations, a
quad-grid mesh with 4 influences per point, every joint animated at every
frame), then:

- warpanim: ``read_usd_skins`` + ``read_usd_anim`` + evaluate every frame's DOFs
  + FK + skin every frame's points (in chunks of 50 frames; one CPU core);
- peer: ``UsdSkel.BakeSkinning`` of the same file over the same frames (on an
  in-memory copy), the reference skinning that the tests compare against
  (multithreaded: it uses every core).

    .venv/bin/python scripts/bench.py usdskel_load        # 100 joints, 10k points, 100 frames
    .venv/bin/python scripts/bench.py usdskel_load_large  # the issue's 1,000 joints, 100k points, 1,000 frames
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

import bench


def _author(path: Path, joints: int, points: int, frames: int, seed=0) -> None:
    from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

    rng = np.random.default_rng(seed)
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    stage.SetTimeCodesPerSecond(24)
    stage.SetStartTimeCode(0)
    stage.SetEndTimeCode(frames - 1)
    UsdSkel.Root.Define(stage, "/Char")
    sk = UsdSkel.Skeleton.Define(stage, "/Char/Skel")
    parents = [-1] + [int(rng.integers(0, j)) for j in range(1, joints)]
    names = []
    for j, p in enumerate(parents):
        names.append(f"j{j}" if p < 0 else f"{names[p]}/j{j}")
    sk.CreateJointsAttr(names)

    def quats(n):
        q = rng.normal(size=(n, 4))
        q[:, 3] += 4.0  # small rotations
        return q / np.linalg.norm(q, axis=1, keepdims=True)

    def mats(q, t):
        x, y, z, w = q.T
        R = np.stack(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        ).transpose(2, 0, 1)
        m = np.zeros((len(q), 4, 4))
        m[:, :3, :3] = R.transpose(0, 2, 1)  # row-vector USD
        m[:, 3, :3] = t
        m[:, 3, 3] = 1
        return m

    rest_q = quats(joints)
    rest_t = rng.normal(0, 0.1, (joints, 3)) + [0, 0.2, 0]
    rest = mats(rest_q, rest_t)
    sk.CreateRestTransformsAttr(Vt.Matrix4dArray.FromNumpy(rest))
    topo = UsdSkel.Topology(names)
    sk.CreateBindTransformsAttr(UsdSkel.ConcatJointTransforms(topo, Vt.Matrix4dArray.FromNumpy(rest)))
    side = int(np.sqrt(points))
    xs = np.linspace(-1, 1, side)
    pts = np.array([(x, y, 0.0) for y in xs for x in xs], dtype=np.float32)
    a = (np.arange(side - 1)[None, :] + side * np.arange(side - 1)[:, None]).ravel()
    idx = np.stack([a, a + 1, a + side + 1, a + side], 1).ravel()
    mesh = UsdGeom.Mesh.Define(stage, "/Char/Body")
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(a), 4, dtype=np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(idx.astype(np.int32)))
    b = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    b.CreateSkeletonRel().SetTargets([sk.GetPath()])
    ji = rng.integers(0, joints, (len(pts), 4)).astype(np.int32)
    jw = rng.uniform(0.1, 1, (len(pts), 4)).astype(np.float32)
    jw /= jw.sum(1, keepdims=True)
    b.CreateJointIndicesPrimvar(False, 4).Set(Vt.IntArray.FromNumpy(ji.ravel()))
    b.CreateJointWeightsPrimvar(False, 4).Set(Vt.FloatArray.FromNumpy(jw.ravel()))
    anim = UsdSkel.Animation.Define(stage, "/Char/Skel/Anim")
    anim.CreateJointsAttr(names)
    ta, ra, sa = anim.CreateTranslationsAttr(), anim.CreateRotationsAttr(), anim.CreateScalesAttr()
    sa.Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * joints))
    for f in range(frames):
        ta.Set(Vt.Vec3fArray.FromNumpy((rest_t + rng.normal(0, 0.01, rest_t.shape)).astype(np.float32)), f)
        ra.Set(Vt.QuatfArray.FromNumpy(quats(joints).astype(np.float32)), f)
    UsdSkel.BindingAPI.Apply(sk.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    stage.GetRootLayer().Save()


def _ours(path: str, frames: int, device):
    from warpanim.io.usd_anim import read_usd_anim
    from warpanim.io.usd_skel_read import read_usd_skins

    (b,) = read_usd_skins(path, device=device)
    clip = read_usd_anim(path, b.skeleton)
    times = np.arange(frames) / clip.fps
    import warp as wp

    last = None
    sk, skin = b.skeleton, b.skin
    for s in range(0, frames, 50):  # points only, as BakeSkinning does for a mesh without normals
        dofs = clip.evaluate(times[s : s + 50])
        mats = skin.skinning_matrices(sk.fk_device(sk.as_dof_array(dofs)))
        pts = wp.empty((len(dofs), skin.num_vertices), dtype=wp.vec3, device=sk.device)
        skin.deform_device(mats, skin.morph_weight_array(None, len(dofs)), pts)
        last = pts.numpy()
    return b, last


def _peer(path: str, frames: int):
    from pxr import Gf, Sdf, Usd, UsdSkel

    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.TransferContent(Sdf.Layer.FindOrOpen(path))
    stage = Usd.Stage.Open(layer)
    assert UsdSkel.BakeSkinning(stage.Traverse(), Gf.Interval(0, frames - 1))
    return stage


def _case(name, joints, points, frames, device):
    with tempfile.TemporaryDirectory() as d:
        path = str(Path(d) / "char.usdc")
        t = time.perf_counter()
        _author(Path(path), joints, points, frames)
        authored = time.perf_counter() - t
        _ours(path, 2, device)  # compile the kernels outside the timing
        ours = bench.timeit(lambda: _ours(path, frames, device), repeat=3 if frames <= 100 else 1, warmup=0)
        peer = bench.timeit(lambda: _peer(path, frames), repeat=1, warmup=0)
        # the same last frame
        b, last = _ours(path, frames, device)
        from pxr import UsdGeom

        st = _peer(path, frames)
        ref = np.asarray(UsdGeom.Mesh(st.GetPrimAtPath("/Char/Body")).GetPointsAttr().Get(frames - 1))
        err = float(np.abs(last[-1] - ref[b.point_index]).max())
    return [
        bench.Row(
            name,
            f"read + play {joints} joints, {points // 1000}k points, {frames} frames",
            ours,
            peer,
            "UsdSkel.BakeSkinning",
            note=f"max error vs BakeSkinning {err:.1e} (model size 2); authoring {authored:.1f} s",
        )
    ]


@bench.case
def usdskel_load(device):
    """A 100-joint, 10k-point character with 100 frames: read and play vs UsdSkel.BakeSkinning."""
    return _case("usdskel_load", 100, 10_000, 100, device)


@bench.case
def usdskel_load_large(device):
    """The issue's 1,000 joints, 100k points, 1,000 frames (minutes on a loaded CPU)."""
    return _case("usdskel_load_large", 1000, 100_000, 1000, device)
