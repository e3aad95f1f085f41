#!/usr/bin/env python3
"""warpanim's benchmark harness: each case times warpanim and its peer in one
process, on the same inputs, with compilation excluded, and prints min,
median and the ratio (peer time / warpanim time; > 1 means warpanim is faster).

    .venv/bin/python scripts/bench.py                 # every case
    .venv/bin/python scripts/bench.py particles_1m    # named cases
    .venv/bin/python scripts/bench.py --device cuda:0 # warpanim on a GPU (Warp peers too; the rest stay on the CPU)

Results go to bench/results.md (``--out`` to change), which the README links.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# The course files beside the team's checkout (the package itself never looks outside itself).
_SHARED_DATA = ROOT.parent / "shared" / "data" / "cse169"
if not os.environ.get("WARPANIM_CSE169_DATA") and (_SHARED_DATA / "wasp.skel").is_file():
    os.environ["WARPANIM_CSE169_DATA"] = str(_SHARED_DATA)
CASES = {}


def case(fn):
    CASES[fn.__name__] = fn
    return fn


def timeit(fn, repeat=7, warmup=1, sync=None):
    for _ in range(warmup):
        fn()
    if sync:
        sync()
    ts = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        if sync:
            sync()
        ts.append(time.perf_counter() - t)
    return min(ts), statistics.median(ts)


class Row:
    def __init__(self, name, what, ours, peer=None, peer_name="", unit="s", note=""):
        self.name, self.what, self.ours, self.peer, self.peer_name, self.unit, self.note = (
            name,
            what,
            ours,
            peer,
            peer_name,
            unit,
            note,
        )

    @property
    def ratio(self):
        return None if self.peer is None else self.peer[1] / self.ours[1]


def _fmt(t):
    if t is None:
        return "-"
    if t < 1e-3:
        return f"{t * 1e6:.1f} µs"
    if t < 1.0:
        return f"{t * 1e3:.2f} ms"
    return f"{t:.2f} s"


# -- particle cases ----------------------------------------------------------------
def _numpy_fountain_step(x, v, m, area, r, g, half_rho_cd, wind, dt, e, mu):
    """Vectorised float32 numpy of the same step: gravity + drag, symplectic Euler, ground contact."""
    u = v - wind
    f = m[:, None] * g - (half_rho_cd * area * np.linalg.norm(u, axis=1))[:, None] * u
    v += f / m[:, None] * dt
    x += v * dt
    pen = np.flatnonzero(x[:, 1] < r)
    if pen.size:
        vv = v[pen]
        vn = vv[:, 1].copy()
        x[pen, 1] = r
        hit = vn < 0
        jn = np.where(hit, -(1 + e) * vn, 0.0)
        vt_len = np.hypot(vv[:, 0], vv[:, 2])
        scale = np.where(vt_len > mu * jn, np.maximum(0, 1 - mu * jn / np.maximum(vt_len, 1e-30)), 0.0)
        scale = np.where(hit, scale, 1.0).astype(np.float32)
        x[pen, 0] += (scale - 1) * vv[:, 0] * dt  # same tangential position fix as the kernel
        x[pen, 2] += (scale - 1) * vv[:, 2] * dt
        vv[:, 0] *= scale
        vv[:, 2] *= scale
        vv[:, 1] = np.where(hit, -e * vn, vn)
        v[pen] = vv


@case
def particles_1m(device):
    """1M particles, gravity + drag + ground, one step (dt = 1/240 s)."""
    import warp as wp

    import warpanim as wa

    n, dt, steps, r = 1_000_000, 1 / 240, 10, 0.01
    rng = np.random.default_rng(0)
    x0 = rng.uniform([-5, 0, -5], [5, 1, 5], (n, 3)).astype(np.float32)
    v0 = rng.normal(0, 3, (n, 3)).astype(np.float32)

    def make():
        s = wa.ParticleSystem(x0, v0, mass=0.01, radius=r, device=device)
        s.add_force(wa.Gravity())
        s.add_force(wa.Drag(wind=(2.0, 0.0, 0.0)))
        s.add_constraint(wa.Ground(restitution=0.5, friction=0.3))
        return s

    args = (
        np.full(n, 0.01, np.float32),
        np.full(n, np.pi * r * r, np.float32),
        np.float32(r),
        np.array([0, -9.81, 0], np.float32),
        np.float32(0.5 * 1.225 * 0.47),
        np.array([2, 0, 0], np.float32),
        np.float32(dt),
        0.5,
        0.3,
    )
    # same inputs, same answer: 20 steps of each from the same start
    s = make()
    s.advance(dt * 20, substeps=20)
    x, v = x0.copy(), v0.copy()
    for _ in range(20):
        _numpy_fountain_step(x, v, *args)
    err = float(np.abs(s.positions() - x).max())
    s = make()
    ours = timeit(lambda: s.advance(dt * steps, substeps=steps), sync=lambda: wp.synchronize_device(s.device))
    ours = (ours[0] / steps, ours[1] / steps)
    peer = timeit(lambda: _numpy_fountain_step(x, v, *args), repeat=5)
    return [
        Row(
            "particles_1m",
            "1M particles: gravity + drag + ground, per step",
            ours,
            peer,
            "numpy (float32, vectorised)",
            note=f"same inputs: max deviation from numpy after 20 steps {err:.1e} m",
        )
    ]


@case
def nbody_4k(device):
    """N-body gravity (all pairs, softened) at 4,096 bodies, one step."""
    import warp as wp

    import warpanim as wa

    n, eps2 = 4096, 0.01**2
    rng = np.random.default_rng(1)
    x = rng.normal(0, 1, (n, 3)).astype(np.float32)
    m = rng.uniform(0.5, 1.5, n).astype(np.float32)
    s = wa.ParticleSystem(x, mass=m, radius=0.0, device=device)
    s.add_force(wa.NBodyGravity(G=1.0, softening=0.01))
    ours = timeit(lambda: s.advance(1e-4, substeps=1), repeat=5, sync=lambda: wp.synchronize_device(s.device))
    xv, vv = x.copy(), np.zeros_like(x)

    def numpy_step():
        f = np.empty_like(xv)
        for a in range(0, n, 1024):  # blocks keep the temporaries to 1024 x 4096
            d = xv[None, :, :] - xv[a : a + 1024, None, :]
            r2 = (d * d).sum(-1) + np.float32(eps2)
            inv = m[None, :] / (r2 * np.sqrt(r2))
            idx = np.arange(a, min(a + 1024, n))
            inv[idx - a, idx] = 0.0
            f[a : a + 1024] = m[a : a + 1024, None] * np.einsum("ij,ijk->ik", inv, d)
        vv[:] += f / m[:, None] * np.float32(1e-4)
        xv[:] += vv * np.float32(1e-4)

    peer = timeit(numpy_step, repeat=3)
    return [Row("nbody_4k", "N-body gravity, 4,096 bodies, per step", ours, peer, "numpy (float32, blocked all-pairs)")]


@case
def graph_capture(device):
    """Launch overhead: a 1k-particle fountain frame (8 substeps, 7 launches each) with and without a graph."""
    import warp as wp

    import warpanim as wa

    def make():
        s = wa.ParticleSystem.empty(1000, mass=0.002, radius=0.02, device=device)
        s.add_emitter(wa.Emitter(rate=400, speed=6, spread=0.2, lifetime=2.4))
        s.add_force(wa.Gravity())
        s.add_force(wa.Drag())
        s.add_constraint(wa.Ground(restitution=0.4, friction=0.3))
        return s

    a, b = make(), make()
    sync = lambda: wp.synchronize_device(a.device)  # noqa: E731
    plain = timeit(lambda: [b.advance(1 / 24, 8, graph=False) for _ in range(24)], sync=sync)
    graph = timeit(lambda: [a.advance(1 / 24, 8, graph=True) for _ in range(24)], sync=sync)
    per = lambda t: (t[0] / 24, t[1] / 24)  # noqa: E731
    return [
        Row(
            "graph_capture",
            "fountain frame, 1k particles x 8 substeps: graph replay vs launches",
            per(graph),
            per(plain),
            "same system, one launch at a time",
        )
    ]


@case
def cold_start(device):
    """`warpanim run fountain` to the first simulated frame, kernel cache empty vs full."""
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, WARP_CACHE_PATH=os.path.join(tmp, "warpcache"))
        exe = [
            sys.executable,
            "-m",
            "warpanim.cli",
            "run",
            "fountain",
            "--frames",
            "2",
            "--no-progress",
            "--device",
            device,
            "--out",
            os.path.join(tmp, "f.usdc"),
        ]

        def once():
            t = time.perf_counter()
            r = subprocess.run(exe, env=env, capture_output=True, text=True, check=True)
            wall = time.perf_counter() - t
            first = float(r.stdout.split("first simulated frame ")[1].split(" s")[0])
            return wall, first

        cold = once()
        warm = [once() for _ in range(3)]
    wmed = statistics.median(w[1] for w in warm)
    out.append(
        Row(
            "cold_start_empty_cache",
            "`warpanim run fountain`: start to first simulated frame, empty kernel cache",
            (cold[1], cold[1]),
            note=f"process wall {cold[0]:.2f} s",
        )
    )
    out.append(
        Row(
            "cold_start_full_cache",
            "same, kernel cache full (warm start)",
            (min(w[1] for w in warm), wmed),
            note=f"process wall {statistics.median(w[0] for w in warm):.2f} s",
        )
    )
    return out


# -- rigging cases -----------------------------------------------------------------
def _synthetic_skin(device, V=100_000, K=4, J=64, seed=0, width=None):
    from warpanim.rig import Joint, Skeleton, Skin, ball_dofs

    rng = np.random.default_rng(seed)
    joints = [
        Joint(f"j{i}", -1 if i == 0 else int(rng.integers(0, i)), tuple(rng.uniform(-0.3, 0.3, 3)), ball_dofs())
        for i in range(J)
    ]
    skel = Skeleton(joints, device=device)
    pts = rng.uniform(-1, 1, (V, 3))
    idx = np.argsort(rng.random((V, J)), axis=1)[:, :K]
    w = rng.uniform(0.1, 1, (V, K))
    w /= w.sum(1, keepdims=True)
    bind = skel.fk(np.zeros(skel.num_dofs))[0].astype(np.float64)
    tris = rng.integers(0, V, (V // 2, 3))
    return skel, Skin(skel, pts, (idx, w), tris, bind, width=width), rng.uniform(-1, 1, (1, skel.num_dofs))


@case
def skin_100k(device):
    """Skinning 100k vertices x 4 influences x 64 joints, one frame (W B^-1 included)."""
    import warp as wp
    from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

    from warpanim.io.usd_skel import write_usd_skel

    skel, skin, pose = _synthetic_skin(device)
    V, _J = skin.num_vertices, skel.num_joints
    world = skel.fk_device(skel.as_dof_array(pose))
    mats = skin.skinning_matrices(world)
    mw = skin.morph_weight_array(None, 1)
    P = wp.empty((1, V), dtype=wp.vec3, device=skel.device)
    N = wp.empty((1, V), dtype=wp.vec3, device=skel.device)
    sync = lambda: wp.synchronize_device(skel.device)  # noqa: E731

    def ours_points():
        skin.skinning_matrices(world, mats)
        skin.deform_device(mats, mw, P)

    def ours_both():
        skin.skinning_matrices(world, mats)
        skin.deform_device(mats, mw, P, N)

    t_pts = timeit(ours_points, repeat=20, sync=sync)
    t_both = timeit(ours_both, repeat=20, sync=sync)
    # the same rig through USD: UsdSkel.Cache -> SkinningQuery.ComputeSkinnedPoints (Pixar's C++, threaded)
    with tempfile.TemporaryDirectory() as tmp:
        path = write_usd_skel(os.path.join(tmp, "s.usdc"), skel, skin, animation=pose)
        stage = Usd.Stage.Open(str(path))
        cache = UsdSkel.Cache()
        cache.Populate(UsdSkel.Root(stage.GetPrimAtPath("/World/Character")), Usd.PrimDefaultPredicate)
        skel_q = cache.GetSkelQuery(UsdSkel.Skeleton(stage.GetPrimAtPath("/World/Character/Skeleton")))
        mesh = stage.GetPrimAtPath("/World/Character/Mesh")
        skin_q = cache.GetSkinningQuery(mesh)
        rest = UsdGeom.Mesh(mesh).GetPointsAttr().Get()
        xf = skel_q.ComputeSkinningTransforms(0)
        buf = Vt.Vec3fArray(rest)  # skinned in place, repeatedly: no copy inside the timing
        usd_p = timeit(lambda: skin_q.ComputeSkinnedPoints(xf, buf, 0), repeat=20)
        # normals through UsdSkel's LBS normal skinning (inverse-transpose joint matrices)
        idx = Vt.IntArray.FromNumpy(skin.joint_indices.reshape(-1))
        wts = Vt.FloatArray.FromNumpy(skin.joint_weights.reshape(-1).astype(np.float32))
        x3 = Vt.Matrix3dArray([m.ExtractRotationMatrix().GetInverse().GetTranspose() for m in xf])
        nbuf = Vt.Vec3fArray.FromNumpy(skin.rest_normals.astype(np.float32))
        usd_n = timeit(
            lambda: UsdSkel.SkinNormalsLBS(Gf.Matrix3d(1.0), x3, idx, wts, skin.influence_width, nbuf, False), repeat=20
        )
        out = Vt.Vec3fArray(rest)
        skin_q.ComputeSkinnedPoints(xf, out, 0)
        ours_points()
        err = float(np.abs(np.asarray(out) - P.numpy()[0]).max())
    usd_both = (usd_p[0] + usd_n[0], usd_p[1] + usd_n[1])
    # float32 numpy LBS, vectorised over vertices
    m34 = mats.numpy()[0]
    idx = skin.joint_indices
    w = skin.joint_weights.astype(np.float32)
    rp = skin.rest_points.astype(np.float32)

    def numpy_points():
        a = np.einsum("vk,vkij->vij", w, m34[idx], optimize=True)
        return np.einsum("vij,vj->vi", a[:, :, :3], rp) + a[:, :, 3]

    np_p = timeit(numpy_points, repeat=5)
    # the same data padded to 8 influences, the zero columns read too (the kernels normally skip
    # trailing all-zero columns, Skin.live_width): what reading padding would cost
    _, skin8, _ = _synthetic_skin(device, width=8)
    skin8._live = skin8.influence_width
    t8 = timeit(lambda: skin8.deform_device(mats, mw, P), repeat=20, sync=sync)
    return [
        Row(
            "skin_100k_usdskel",
            "skin 100k verts x 4 infl x 64 joints, points",
            t_pts,
            usd_p,
            "UsdSkel ComputeSkinnedPoints (C++, 2 threads)",
            note=f"max deviation {err:.1e}",
        ),
        Row(
            "skin_100k_usdskel_normals",
            "same, points + normals",
            t_both,
            usd_both,
            "UsdSkel ComputeSkinnedPoints + SkinNormalsLBS",
        ),
        Row("skin_100k_numpy", "same, points", t_pts, np_p, "numpy float32 (einsum)"),
        Row(
            "skin_100k_width8", "same data padded to 8 influences vs packed to 4", t_pts, t8, "warpanim, 8 columns read"
        ),
    ]


def _numpy_fk(parents, offsets, dofs):
    """Batched float32 numpy FK for a free-root ball-joint skeleton: [N, D] -> [N, J, 4, 4]."""
    n, J = dofs.shape[0], len(parents)
    W = np.zeros((n, J, 4, 4), np.float32)
    k = 0
    for j in range(J):
        t = np.broadcast_to(offsets[j].astype(np.float32), (n, 3)).copy()
        if parents[j] < 0:
            t += dofs[:, k : k + 3]
            k += 3
        x, y, z = dofs[:, k], dofs[:, k + 1], dofs[:, k + 2]
        k += 3
        cx, sx, cy, sy, cz, sz = np.cos(x), np.sin(x), np.cos(y), np.sin(y), np.cos(z), np.sin(z)
        L = np.zeros((n, 4, 4), np.float32)
        L[:, 0, 0], L[:, 0, 1], L[:, 0, 2] = cz * cy, cz * sy * sx - sz * cx, cz * sy * cx + sz * sx
        L[:, 1, 0], L[:, 1, 1], L[:, 1, 2] = sz * cy, sz * sy * sx + cz * cx, sz * sy * cx - cz * sx
        L[:, 2, 0], L[:, 2, 1], L[:, 2, 2] = -sy, cy * sx, cy * cx
        L[:, :3, 3] = t
        L[:, 3, 3] = 1
        W[:, j] = L if parents[j] < 0 else W[:, parents[j]] @ L
    return W


def _wasp(device):
    import warpanim as wa
    from warpanim.io.course_data import course_data_dir

    d = course_data_dir()
    skel = wa.read_skel(d / "wasp.skel", device=device)
    return skel, wa.read_skin(d / "wasp.skin", skel)


@case
def fk_10k_wasps(device):
    """FK for 10,000 wasp instances (23 joints, 72 DOFs) from a [N, D] DOF array."""
    import warp as wp

    skel, _ = _wasp(device)
    n = 10_000
    dofs = np.random.default_rng(0).uniform(-1, 1, (n, skel.num_dofs)).astype(np.float32)
    d = skel.as_dof_array(dofs)
    out = wp.empty((n, skel.num_joints), dtype=wp.mat44, device=skel.device)
    sync = lambda: wp.synchronize_device(skel.device)  # noqa: E731
    ours = timeit(lambda: skel.fk_device(d, out), repeat=10, sync=sync)
    peer = timeit(lambda: _numpy_fk(skel.parents, skel.offsets, dofs), repeat=5)
    err = float(np.abs(out.numpy() - _numpy_fk(skel.parents, skel.offsets, dofs)).max())
    rows = [
        Row(
            "fk_10k_wasps",
            "FK, 10,000 wasps x 23 joints",
            ours,
            peer,
            "numpy float32, batched over instances",
            note=f"max deviation {err:.1e}" + (", wasp-specialised kernel" if skel.use_fixed_kernel(n) else ""),
        )
    ]
    if skel.use_fixed_kernel(n):  # the generic kernel on the same batch (the same bits)
        skel.fixed_fk = False
        generic = timeit(lambda: skel.fk_device(d, out), repeat=10, sync=sync)
        skel.fixed_fk = True
        rows.append(Row("fk_10k_wasps_generic", "same, generic FK kernel", generic, peer, "numpy float32"))
    return rows


@case
def rig_1000_wasps(device):
    """Whole rig (DOF map + FK + blend shape + skin, points and normals) for 1,000 wasps."""
    import warp as wp

    import warpanim as wa

    skel, skin = _wasp(device)
    rng = np.random.default_rng(0)
    sel = np.arange(0, skin.num_vertices, 3)
    skin.add_morph(wa.Morph("bulge", skin.num_vertices, sel, rng.normal(0, 0.02, (len(sel), 3))))
    dm = wa.DofMap.identity(skel, morphs=["bulge"])
    rig = wa.Rig(skel, skin, dm)
    n = 1000
    x = rng.uniform(-1, 1, (n, rig.num_inputs))
    xin = wp.array(x, dtype=float, device=skel.device)
    ours = timeit(lambda: rig.evaluate_device(xin), repeat=10, sync=lambda: wp.synchronize_device(skel.device))
    m = skin.morphs[0]
    idx, w = skin.joint_indices, skin.joint_weights.astype(np.float32)
    binv = skin.bind_inverse.astype(np.float32)
    base = skin.rest_points.astype(np.float32)
    x32 = x.astype(np.float32)

    def numpy_rig():
        W = _numpy_fk(skel.parents, skel.offsets, x32[:, : skel.num_dofs])
        M = W @ binv
        p = np.broadcast_to(base, (n, *base.shape)).copy()
        p[:, m.indices] += x32[:, -1:, None] * m.dpos.astype(np.float32)
        A = np.einsum("vk,nvkij->nvij", w, M[:, idx][..., :3, :], optimize=True)
        return np.einsum("nvij,nvj->nvi", A[..., :3], p) + A[..., 3]

    peer = timeit(numpy_rig, repeat=3)
    err = float(np.abs(rig.evaluate_device(xin)["points"].numpy() - numpy_rig()).max())
    return [
        Row(
            "rig_1000_wasps",
            "rig eval, 1,000 wasps (694 verts, 1 morph)",
            ours,
            peer,
            "numpy float32 (FK + morph + LBS, points only)",
            note=f"warpanim also does normals; max deviation {err:.1e}",
        )
    ]


# -- animation cases ---------------------------------------------------------------
def _numpy_channels(clip, t):
    """Vectorised numpy evaluation of every channel at per-character times ``t [N]``:
    extrapolation, ``searchsorted`` for the span, Horner for the cubic (float32)."""
    from warpanim.anim.channel import EXTRAPOLATIONS

    out = np.empty((len(t), clip.num_channels), np.float32)
    t = t.astype(np.float32)
    for c, ch in enumerate(clip.channels):
        if ch.num_keys == 1:
            out[:, c] = ch.values[0]
            continue
        kt = ch.times.astype(np.float32)
        t0, t1 = kt[0], kt[-1]
        L = t1 - t0
        r = np.floor((t - t0) / L)
        u = (t - t0) - r * L
        before, after = t < t0, t > t1
        mode = np.where(
            before, EXTRAPOLATIONS.index(ch.extrapolate[0]), np.where(after, EXTRAPOLATIONS.index(ch.extrapolate[1]), 2)
        )
        tm = np.where(mode >= 2, t0 + u, np.clip(t, t0, t1))
        s = np.clip(np.searchsorted(kt, tm, side="right") - 1, 0, len(kt) - 2)
        co = ch.coef.astype(np.float32)[s]
        uu = (tm - kt[s]) / (kt[s + 1] - kt[s])
        v = ((co[:, 0] * uu + co[:, 1]) * uu + co[:, 2]) * uu + co[:, 3]
        v = np.where(mode == 3, v + r * (ch.values[-1] - ch.values[0]), v)
        out[:, c] = v
    return out


@case
def channels_10k(device):
    """Channel evaluation: 10,000 characters x 72 channels (wasp_walk) at per-character times."""
    import warp as wp

    import warpanim as wa
    from warpanim.io.course_data import course_data_dir

    clip = wa.read_anim(course_data_dir() / "wasp_walk.anim", device=device)
    n = 10_000
    rng = np.random.default_rng(0)
    t = rng.uniform(0, 4, n).astype(np.float32)
    tw = wp.array(t, dtype=float, device=clip.device)
    zero = wp.zeros(n, dtype=wp.int32, device=clip.device)
    out = wp.empty((n, clip.num_channels), dtype=float, device=clip.device)
    cache = wp.zeros((n, clip.num_channels), dtype=wp.int32, device=clip.device)
    sync = lambda: wp.synchronize_device(clip.device)  # noqa: E731
    ours = timeit(lambda: clip.packed.evaluate_device(tw, zero, out), repeat=20, sync=sync)
    cached = timeit(lambda: clip.packed.evaluate_device(tw, zero, out, span_cache=cache), repeat=20, sync=sync)
    peer = timeit(lambda: _numpy_channels(clip, t), repeat=10)
    clip.packed.evaluate_device(tw, zero, out)
    err = float(np.abs(out.numpy() - _numpy_channels(clip, t)).max())
    return [
        Row(
            "channels_10k",
            "10,000 characters x 72 channels, binary search",
            ours,
            peer,
            "numpy float32 (searchsorted + Horner)",
            note=f"max deviation {err:.1e}",
        ),
        Row(
            "channels_10k_cached",
            "same, cached span index (time moving forward)",
            cached,
            peer,
            "numpy float32 (searchsorted + Horner)",
        ),
    ]


@case
def crowd_pipeline(device):
    """The 1,000-wasp crowd per frame: player -> channels -> FK -> skin (points + normals)."""
    import warp as wp

    import warpanim as wa
    from warpanim.io.course_data import course_data_dir

    d = course_data_dir()
    skel = wa.read_skel(d / "wasp.skel", device=device)
    skin = wa.read_skin(d / "wasp.skin", skel)
    clip = wa.read_anim(d / "wasp_walk.anim", device=device)
    n = 1000
    player = wa.Player(clip, n)
    player.seek(np.random.default_rng(0).uniform(0, 4, n))
    player.set_speed(np.random.default_rng(1).uniform(0.7, 1.3, n))
    player.play()
    rig = wa.Rig(skel, skin)

    def frame():
        player.update(1 / 24)
        rig.evaluate_device(player.pose())

    sync = lambda: wp.synchronize_device(skel.device)  # noqa: E731
    ours = timeit(frame, repeat=20, sync=sync)
    chan = timeit(lambda: player.pose(), repeat=20, sync=sync)
    b = rig.evaluate_device(player.pose())
    fk = timeit(lambda: skel.fk_device(b["dofs"], b["world"]), repeat=20, sync=sync)
    sk = timeit(
        lambda: (
            skin.skinning_matrices(b["world"], b["mats"]),
            skin.deform_device(b["mats"], b["morphs"], b["points"], b["normals"]),
        ),
        repeat=20,
        sync=sync,
    )
    note = f"channels {_fmt(chan[1])}, FK {_fmt(fk[1])}, skin {_fmt(sk[1])}"
    return [Row("crowd_pipeline", "1,000 wasps per frame: player + channels + FK + skin (694 verts)", ours, note=note)]


def _usd_write_rows(device, scene, label, what, frames=10):
    """Time ``scene.write`` (device pose -> USD samples in the open stage), saves excluded.

    Every repeat rewrites the same time code, so that the in-memory layer does not
    grow (a baked crowd frame is 16 MB; a real run saves and drops it every 16 frames).
    """
    import warp as wp

    from warpanim.io.usd_cache import UsdCache

    with tempfile.TemporaryDirectory() as tmp:
        cache = UsdCache(Path(tmp) / f"{label}.usdc", fps=24, chunk_frames=10**6)
        scene.define(cache)
        t = timeit(lambda: scene.write(cache, 1), repeat=frames, warmup=2, sync=lambda: wp.synchronize_device(device))
        cache.close()
    return Row(label, what, t)


@case
def crowd_usd_write(device):
    """Per frame, the device pose to the written USD samples: the 1,000-wasp crowd (skel, baked) and one walking wasp."""
    from warpanim.scene import load_scene_module

    crowd = load_scene_module("crowd")
    walk = load_scene_module("wasp_walk")
    rows = []
    for mode, what in (
        ("skel", "1,000 wasps: pose -> FK -> joint samples of 1,000 SkelAnimations"),
        ("baked", "1,000 wasps: pose -> rig -> one baked Mesh (694k points + normals)"),
    ):
        scene = crowd.build(crowd.Config(count=1000, mode=mode, device=device))
        rows.append(_usd_write_rows(device, scene, f"crowd_usd_{mode}", what))
    scene = walk.build(walk.Config(fountain=False, cape=False, device=device))
    rows.append(
        _usd_write_rows(
            device, scene, "wasp_walk_usd", "one wasp: pose -> UsdSkel joint samples + baked Mesh", frames=30
        )
    )
    return rows


# -- cloth cases -------------------------------------------------------------------
def _warp_cloth_module(name):
    """Import one of Warp's shipped cloth benchmark modules (they live beside each other)."""
    import importlib

    import warp

    bdir = os.path.join(os.path.dirname(warp.__file__), "examples", "benchmarks")
    if bdir not in sys.path:
        sys.path.insert(0, bdir)
    # benchmark_cloth_warp calls wp.clear_kernel_cache() when imported, which would make
    # every later process recompile every kernel (minutes on a GPU node): skip that call
    clear, warp.clear_kernel_cache = warp.clear_kernel_cache, lambda *a, **k: None
    try:
        return importlib.import_module(name)
    finally:
        warp.clear_kernel_cache = clear


def _warp_cloth_grid():
    """The ``Cloth`` grid builder from Warp's ``benchmark_cloth.py``, unmodified.

    That script runs its benchmark when imported, so only its ``Cloth`` class
    definition is taken (with ``ast``) and executed.
    """
    import ast
    import types

    import warp

    path = os.path.join(os.path.dirname(warp.__file__), "examples", "benchmarks", "benchmark_cloth.py")
    tree = ast.parse(open(path).read())
    cls = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "Cloth")
    mod = types.ModuleType("warp_benchmark_cloth_grid")
    mod.np = np
    exec(compile(ast.Module(body=[cls], type_ignores=[]), path, "exec"), mod.__dict__)
    return mod


@case
def cloth_vs_warp(device):
    """Cloth substep vs Warp's shipped cloth benchmark (WpIntegrator) and its numpy backend."""
    import warp as wp

    import warpanim as wa

    bench_cloth = _warp_cloth_grid()
    wp_cloth = _warp_cloth_module("benchmark_cloth_warp")
    np_cloth = _warp_cloth_module("benchmark_cloth_numpy")
    rows = []
    dt, substeps = 1.0 / 60.0, 16
    for dim in (32, 64, 128):
        cloth = bench_cloth.Cloth(
            lower=(0.0, 0.0, 0.0),
            dx=dim,
            dy=dim,
            radius=0.1,
            stretch_stiffness=1000.0,
            bend_stiffness=1000.0,
            shear_stiffness=1000.0,
            mass=0.1,
            fix_corners=True,
        )
        theirs = wp_cloth.WpIntegrator(cloth, device)
        sync = lambda: wp.synchronize_device(device)  # noqa: E731
        t_theirs = timeit(lambda: theirs.simulate(dt, substeps), repeat=5, sync=sync)
        # warpanim on the same particles and springs, plus aerodynamic triangles and ground contact
        pinned = cloth.inv_masses == 0
        sysm = wa.ParticleSystem(cloth.positions, mass=0.1, radius=0.0, pinned=pinned, device=device)
        sysm.add_force(wa.Gravity())
        sysm.add_force(
            wa.SpringDampers(
                cloth.spring_indices.reshape(-1, 2),
                ks=cloth.spring_stiffness,
                kd=cloth.spring_damping,
                rest_length=cloth.spring_lengths,
            )
        )
        sysm.add_force(
            wa.AeroTriangles(np.asarray(cloth.triangles).reshape(-1, 3), wind=wa.ConstantWind((2.0, 0.0, 1.0)))
        )
        sysm.add_constraint(wa.Ground(height=-10.0, friction=0.5))
        t_graph = timeit(lambda: sysm.advance(dt, substeps, graph=True), repeat=5, sync=sync)
        t_plain = timeit(lambda: sysm.advance(dt, substeps, graph=False), repeat=5, sync=sync)
        same = wa.ParticleSystem(cloth.positions, mass=0.1, radius=0.0, pinned=pinned, device=device)
        same.add_force(wa.Gravity())
        same.add_force(
            wa.SpringDampers(
                cloth.spring_indices.reshape(-1, 2),
                ks=cloth.spring_stiffness,
                kd=cloth.spring_damping,
                rest_length=cloth.spring_lengths,
            )
        )
        t_same = timeit(lambda: same.advance(dt, substeps, graph=True), repeat=5, sync=sync)
        per = lambda t: (t[0] / substeps, t[1] / substeps)  # noqa: E731
        what = f"cloth {dim}x{dim} ({cloth.num_particles} particles, {cloth.num_springs} springs), per substep"
        rows.append(
            Row(
                f"cloth_{dim}_warp_same_work",
                what + ", springs + gravity only (Warp's work), graph",
                per(t_same),
                per(t_theirs),
                "Warp's benchmark_cloth_warp WpIntegrator",
            )
        )
        rows.append(
            Row(
                f"cloth_{dim}_warp",
                what + ", graph; ours adds aero + ground",
                per(t_graph),
                per(t_theirs),
                "Warp's benchmark_cloth_warp WpIntegrator",
            )
        )
        rows.append(
            Row(
                f"cloth_{dim}_warp_nograph",
                what + ", no graph",
                per(t_plain),
                per(t_theirs),
                "Warp's benchmark_cloth_warp WpIntegrator",
            )
        )
        np_int = np_cloth.NpIntegrator(
            bench_cloth.Cloth(
                lower=(0.0, 0.0, 0.0),
                dx=dim,
                dy=dim,
                radius=0.1,
                stretch_stiffness=1000.0,
                bend_stiffness=1000.0,
                shear_stiffness=1000.0,
                mass=0.1,
                fix_corners=True,
            )
        )
        t_np = timeit(lambda: np_int.simulate(dt, 4), repeat=3)
        rows.append(
            Row(
                f"cloth_{dim}_numpy",
                what + ", graph; ours adds aero + ground",
                per(t_graph),
                (t_np[0] / 4, t_np[1] / 4),
                "Warp's benchmark_cloth_numpy NpIntegrator",
            )
        )
        rows.append(
            Row(
                f"cloth_{dim}_numpy_same_work",
                what + ", springs + gravity only, graph",
                per(t_same),
                (t_np[0] / 4, t_np[1] / 4),
                "Warp's benchmark_cloth_numpy NpIntegrator",
            )
        )
    return rows


@case
def cloth_self_collision(device):
    """Cost of opt-in self-collision (HashGrid repulsion) on a 64x64 cloth substep."""
    import warp as wp

    import warpanim as wa

    mesh = wa.ClothMesh.grid_mesh(64, 64, size=(2.0, 2.0), center=(0, 1.0, 0))

    def make(self_collide):
        s, springs = wa.make_cloth(mesh, radius=0.01, device=device)
        s.sub = wa.sim.cloth.cloth.stable_substeps(s, springs, 1 / 240)
        s.add_force(wa.Gravity())
        s.add_force(wa.AeroTriangles(mesh.triangles))
        if self_collide:
            s.add_force(wa.SelfCollision(thickness=0.02, stiffness=50.0))
        s.add_constraint(wa.Ground())
        return s

    sync = lambda: wp.synchronize_device(device)  # noqa: E731
    a, b = make(False), make(True)
    ta = timeit(lambda: a.advance(1 / 240, a.sub), repeat=5, sync=sync)
    tb = timeit(lambda: b.advance(1 / 240, b.sub), repeat=5, sync=sync)
    per = lambda t: (t[0] / a.sub, t[1] / a.sub)  # noqa: E731
    return [
        Row(
            "cloth_self_collision",
            "64x64 cloth substep with self-collision (HashGrid rebuild + repulsion; no graph)",
            per(tb),
            per(ta),
            "the same cloth without self-collision (graph)",
            note="ratio < 1: the cost of self-collision",
        )
    ]


@case
def cloth_implicit(device):
    """Stiff cloth per frame: semi-implicit backward Euler at large steps vs symplectic Euler at its stability limit."""
    import warp as wp

    import warpanim as wa

    mesh = wa.ClothMesh.grid_mesh(48, 48, size=(1.0, 1.0), center=(0, 1.0, 0), axes="xy")
    frame = 1 / 60

    def make(integrator):
        s, springs = wa.make_cloth(
            mesh,
            ks=(2.0e4, 5.0e3, 500.0),
            kd=(0.5, 0.2, 0.05),
            pinned=[48 * 47, 48 * 48 - 1],
            integrator=integrator,
            cg_iterations=20,
            device=device,
        )
        s.add_force(wa.Gravity())
        s.add_force(wa.AeroTriangles(mesh.triangles, wind=wa.ConstantWind((3.0, 0.0, 1.0))))
        s.add_constraint(wa.Ground(height=0.0))
        return s, springs

    ex, sp = make("symplectic")
    n_ex = wa.sim.cloth.cloth.stable_substeps(ex, sp, frame)
    im, _ = make("implicit")
    n_im = 2
    sync = lambda: wp.synchronize_device(device)  # noqa: E731
    t_ex = timeit(lambda: ex.advance(frame, n_ex), repeat=5, sync=sync)
    t_im = timeit(lambda: im.advance(frame, n_im), repeat=5, sync=sync)
    for _ in range(60):  # one more simulated second: the large step stays stable
        im.advance(frame, n_im)
    stable = bool(np.all(np.isfinite(im.positions())))
    gain = (frame / n_im) / wa.stability_limit(ex, sp)[0]
    what = f"48x48 stiff cloth (k_s 2e4 N/m) + aero + ground, per 1/60 s frame: implicit {n_im} steps x 20 CG iterations (step {gain:.0f}x the explicit limit, stable over 1 s: {stable})"
    return [Row("cloth_implicit", what, t_im, t_ex, f"symplectic Euler, {n_ex} substeps (0.8 of its limit), graph")]


# -- SPH cases ---------------------------------------------------------------------
@case
def sph_vs_warp(device):
    """WCSPH substep vs Warp's shipped example_sph.py (Example, stage_path=None), same particles and h."""
    import importlib.util

    import warp as wp

    import warpanim as wa
    from warpanim.sim.sph.fluid import SPHFluid

    path = os.path.join(os.path.dirname(wp.__file__), "examples", "core", "example_sph.py")
    spec = importlib.util.spec_from_file_location("warp_example_sph", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    with wp.ScopedDevice(device):
        ex = mod.Example(stage_path=None)
    n, h = ex.n, ex.smoothing_length
    sync = lambda: wp.synchronize_device(device)  # noqa: E731
    steps = 4

    def theirs():
        for _ in range(steps):
            ex.grid.build(ex.x, ex.smoothing_length)
            wp.launch(
                mod.compute_density,
                dim=ex.n,
                inputs=[ex.grid.id, ex.x, ex.rho, ex.density_normalization, ex.smoothing_length],
                device=device,
            )
            wp.launch(
                mod.get_acceleration,
                dim=ex.n,
                inputs=[
                    ex.grid.id,
                    ex.x,
                    ex.v,
                    ex.rho,
                    ex.a,
                    ex.isotropic_exp,
                    ex.base_density,
                    ex.gravity,
                    ex.pressure_normalization,
                    ex.viscous_normalization,
                    ex.smoothing_length,
                ],
                device=device,
            )
            wp.launch(
                mod.apply_bounds,
                dim=ex.n,
                inputs=[ex.x, ex.v, ex.damping_coef, ex.width, ex.height, ex.length],
                device=device,
            )
            wp.launch(mod.kick, dim=ex.n, inputs=[ex.v, ex.a, ex.dt], device=device)
            wp.launch(mod.drift, dim=ex.n, inputs=[ex.x, ex.v, ex.dt], device=device)

    t_theirs = timeit(theirs, repeat=5, sync=sync)
    x0 = ex.x.numpy()
    # the same particles, the same support radius (so the same neighbours), warpanim's WCSPH + walls
    with warnings_off():
        sysm = wa.ParticleSystem(x0, mass=ex.particle_mass, radius=0.0, device=device)
        sysm.set_solver(SPHFluid(h=h, rho0=1.0, max_speed=10.0))
    sysm.add_force(wa.Gravity())
    sysm.add_constraint(wa.Box((0, 0, 0), (ex.width, ex.height, ex.length), friction=0.0))
    dt = ex.dt
    t_ours = timeit(lambda: sysm.advance(dt * steps, steps), repeat=5, sync=sync)
    from warpanim.sim.sph.neighbors import neighbor_lists

    st, nb = neighbor_lists(sysm.positions(), h, "hashgrid", device=device)
    per = lambda t: (t[0] / steps, t[1] / steps)  # noqa: E731
    return [
        Row(
            "sph_62k_warp",
            f"WCSPH substep, {n} particles, h = {h} ({len(nb) / n:.1f} neighbours each)",
            per(t_ours),
            per(t_theirs),
            "Warp's example_sph.py Example",
            note="ours: Tait EOS + artificial and Laplacian viscosity + NaN check",
        )
    ]


@case
def pcisph_cost(device):
    """PCISPH and DFSPH (incompressible, 0.1% tolerance) substep cost and iterations vs WCSPH, on a dam break."""

    import warp as wp

    import warpanim as wa
    from warpanim.sim.sph.dfsph import DFSPHFluid
    from warpanim.sim.sph.fluid import box_boundary, calibrated_mass, lattice
    from warpanim.sim.sph.pcisph import PCISPHFluid

    d, dt, dt_df = 0.03, 1.5e-3, 2.25e-3  # DFSPH: 0.3 d / v_max; at 3 ms impact particles spike here
    h = 2 * d
    x = lattice((0, 0, 0), (0.5, 0.8, 0.6), d)
    wall = box_boundary((0, 0, 0), (1.6, 1.2, 0.6), d / 2)

    def make(solver):
        s = wa.ParticleSystem(x, mass=calibrated_mass(d, h, 1000.0), radius=0.5 * d, device=device)
        s.add_force(wa.Gravity())
        if solver == "pcisph":
            f = s.set_solver(PCISPHFluid(h, d, dt, max_speed=4.0, boundary=wall, boundary_spacing=d / 2))
        elif solver == "dfsph":
            f = s.set_solver(DFSPHFluid(h, d, dt_df, max_speed=4.0, boundary=wall, boundary_spacing=d / 2))
        else:
            f = s.set_solver(wa.SPHFluid(h, 1000.0, max_speed=4.0, spacing=d, boundary=wall, boundary_spacing=d / 2))
        s.add_constraint(wa.Box((0, 0, 0), (1.6, 2.0, 0.6), friction=0.0))
        return s, f

    sync = lambda: wp.synchronize_device(device)  # noqa: E731
    sp, fp = make("pcisph")
    sw, fw = make("wcsph")
    hw = fw.max_step()
    for _ in range(20):  # let the column start falling
        sp.step(dt)
    its = []

    def pci():
        sp.step(dt)
        its.append(fp.iterations)

    t_p = timeit(pci, repeat=10, sync=sync)
    t_w = timeit(lambda: sw.step(hw), repeat=10, sync=sync)
    sd, fd = make("dfsph")
    for _ in range(10):
        sd.step(dt_df)
    its_d = []

    def dfs():
        sd.step(dt_df)
        its_d.append((fd.iterations, fd.divergence_iterations))

    t_d = timeit(dfs, repeat=10, sync=sync)
    stable = bool(np.all(np.isfinite(sd.positions())) and fd.density_error <= fd.tolerance)
    note = f"{len(x)} particles; PCISPH dt {dt * 1e3:.2f} ms, {np.mean(its):.1f} iterations/step to 0.1%; WCSPH CFL dt {hw * 1e3:.2f} ms"
    di, dv = np.mean(its_d, 0)
    note_d = f"DFSPH dt {dt_df * 1e3:.2f} ms, {di:.1f} density + {dv:.1f} divergence iterations/step to 0.1%, converged: {stable}"
    per_sim_second = (t_p[1] / dt, t_w[1] / hw, t_d[1] / dt_df)
    return [
        Row("pcisph_substep", "PCISPH substep (dam break) vs a WCSPH substep", t_p, t_w, "warpanim WCSPH", note=note),
        Row(
            "pcisph_per_sim_second",
            "cost per simulated second: PCISPH vs WCSPH (ratio > 1: PCISPH cheaper)",
            (per_sim_second[0], per_sim_second[0]),
            (per_sim_second[1], per_sim_second[1]),
            "warpanim WCSPH",
        ),
        Row("dfsph_substep", "DFSPH substep (dam break) vs a WCSPH substep", t_d, t_w, "warpanim WCSPH", note=note_d),
        Row(
            "dfsph_per_sim_second",
            "cost per simulated second: DFSPH vs WCSPH (ratio > 1: DFSPH cheaper)",
            (per_sim_second[2], per_sim_second[2]),
            (per_sim_second[1], per_sim_second[1]),
            "warpanim WCSPH",
        ),
    ]


class warnings_off:
    def __enter__(self):
        import warnings

        self._c = warnings.catch_warnings()
        self._c.__enter__()
        warnings.simplefilter("ignore")

    def __exit__(self, *a):
        self._c.__exit__(*a)


@case
def neighbor_search(device):
    """Neighbour search at 100k points: the course's spatial hash vs wp.HashGrid (build + the same
    counting query, launched single-threaded as Warp ships it) vs scipy's cKDTree."""
    import warp as wp
    from scipy.spatial import cKDTree

    from warpanim.kernels.sim.sph import neighbors as K
    from warpanim.sim.sph.neighbors import SpatialHash, grid_query

    n = 100_000
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1, (n, 3)).astype(np.float32)
    h = (30 / (n * 4 / 3 * np.pi)) ** (1 / 3)  # about 30 neighbours each
    xw = wp.array(x, dtype=wp.vec3, device=device)
    counts = wp.zeros(n, dtype=wp.int32, device=device)
    dummy = wp.zeros(1, dtype=wp.int32, device=device)
    sync = lambda: wp.synchronize_device(device)  # noqa: E731
    dim = int(round(n ** (1 / 3)))
    grid = wp.HashGrid(dim, dim, dim, device=device)

    def hashgrid(xq, hq):  # the peer: Warp's grid and one plain launch of the counting query
        grid.build(xq, hq)
        wp.launch(K.grid_lists, n, inputs=[0, grid.id, xq, hq, dummy, dummy, 1, counts], device=device)

    def hashgrid_ours(xq, hq):  # the same grid, warpanim's launch (split over CPU threads)
        grid.build(xq, hq)
        grid_query(grid, xq, hq, counts, device=device)

    sh = SpatialHash(n, h, device=device)

    def spatial(s, xq, hq):
        s.build(xq)
        s.query(hq, counts)

    t_grid = timeit(lambda: hashgrid(xw, h), repeat=5, sync=sync)
    t_grid_ours = timeit(lambda: hashgrid_ours(xw, h), repeat=5, sync=sync)
    t_hash = timeit(lambda: spatial(sh, xw, h), repeat=5, sync=sync)
    t_kd = timeit(lambda: cKDTree(x).query_ball_point(x, h, return_length=True), repeat=3)
    rows = [
        Row(
            "neighbors_hashgrid",
            "100k uniform points, ~30 neighbours: build + count all pairs, wp.HashGrid (warpanim's launch)",
            t_grid_ours,
            t_kd,
            "scipy cKDTree (build + query_ball_point)",
        ),
        Row(
            "neighbors_spatialhash",
            "same, the course's spatial hash (primes, radix-sorted compact buckets)",
            t_hash,
            t_kd,
            "scipy cKDTree (build + query_ball_point)",
        ),
        Row(
            "neighbors_hash_vs_grid",
            "uniform: course's spatial hash vs wp.HashGrid",
            t_hash,
            t_grid,
            "wp.HashGrid (build + query, one plain launch)",
        ),
    ]
    # a thin splash sheet in a large domain: HashGrid's fixed table collides, the course's hash does not
    xs = rng.uniform([0, 0, 0], [10, 0.05, 10], (n, 3)).astype(np.float32)
    hs = (30 * 5.0 / (n * 4 / 3 * np.pi)) ** (1 / 3)
    xsw = wp.array(xs, dtype=wp.vec3, device=device)
    sh2 = SpatialHash(n, hs, device=device)
    rows.append(
        Row(
            "neighbors_sheet_hash_vs_grid",
            "100k points in a thin sheet of a 10 m domain: course's spatial hash vs wp.HashGrid",
            timeit(lambda: spatial(sh2, xsw, hs), repeat=5, sync=sync),
            timeit(lambda: hashgrid(xsw, hs), repeat=5, sync=sync),
            "wp.HashGrid (build + query, one plain launch)",
        )
    )
    return rows


# -- surface cases -----------------------------------------------------------------
@case
def marching_cubes(device):
    """Marching cubes on a noisy-sphere field at 64^3 and 128^3 vs scikit-image and Warp's IsoSurfaceMarchingCubes."""
    import warp as wp
    from skimage import measure

    from warpanim.sim.geometry.surface import MarchingCubes

    rows = []
    for n in (64, 128):
        x = np.linspace(-1.2, 1.2, n)
        X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
        f = (np.sqrt(X**2 + Y**2 + Z**2) - 1.0 + 0.05 * np.sin(7 * X) * np.sin(5 * Y) * np.sin(6 * Z)).astype(
            np.float32
        )
        mc = MarchingCubes((x[0],) * 3, x[1] - x[0], f.shape, device=device)
        fw = wp.array(f, dtype=float, device=device)
        sync = lambda: wp.synchronize_device(device)  # noqa: E731
        ours = timeit(lambda: mc.extract_device(fw, 0.0), repeat=10, sync=sync)
        sk = timeit(lambda: measure.marching_cubes(f, 0.0), repeat=5)
        import warp.geometry

        with wp.ScopedDevice(device):
            warp_mc = warp.geometry.IsoSurfaceMarchingCubes(n, n, n, (x[0],) * 3, (x[-1],) * 3)
        p, _, t = mc.extract(f, 0.0)
        v, fs, _, _ = measure.marching_cubes(f, 0.0)
        note = f"ours {len(p)} verts {len(t)} tris, scikit-image {len(v)} / {len(fs)}"
        rows.append(
            Row(
                f"mc_{n}_skimage",
                f"marching cubes {n}^3, welded mesh + normals",
                ours,
                sk,
                "scikit-image measure.marching_cubes (Lewiner)",
                note=note,
            )
        )
        tw = timeit(lambda: warp_mc.surface(fw, 0.0), repeat=5, sync=sync)
        rows.append(
            Row(f"mc_{n}_warp", f"marching cubes {n}^3", ours, tw, "Warp's warp.geometry.IsoSurfaceMarchingCubes")
        )
    return rows


def _row_line(r, threads=None):
    """One table line; ``r.ours1`` (when set) is the same case timed with CPU launches on one thread."""
    peer = "-" if r.peer is None else f"{_fmt(r.peer[0])} / {_fmt(r.peer[1])}"
    ratio = "-" if r.ratio is None else f"{r.ratio:.1f}x"
    ours1 = getattr(r, "ours1", None)
    one = "-" if ours1 is None else f"{_fmt(ours1[0])} / {_fmt(ours1[1])}"
    ratio1 = getattr(r, "ratio1", None)
    ratio1 = "-" if ratio1 is None else f"{ratio1:.1f}x"
    what = r.what + (f" ({r.note})" if r.note else "")
    return (
        f"| {r.name} | {what} | {one} | {_fmt(r.ours[0])} / {_fmt(r.ours[1])} | {r.peer_name or '-'} | {peer} "
        f"| {ratio1} | {ratio} |"
    )


def _widen(line: str) -> str:
    """A line stored before the 1-thread column existed, widened with '-' cells: it was timed
    when every CPU launch ran on one thread, so its times go in the 1-thread columns."""
    cells = line.strip().strip("|").split(" | ")
    if len(cells) == 6:
        cells = cells[:3] + ["-"] + cells[3:5] + [cells[5], "-"]
    return "| " + " | ".join(c.strip() for c in cells) + " |"


def merge_thread_runs(one, many):
    """Rows of the all-cores run, each given the 1-thread run's time (``ours1``) and ratio (``ratio1``,
    against the peer timed in the 1-thread run, so each ratio compares one process's numbers)."""
    by_name = {r.name: r for r in one}
    for r in many:
        o = by_name.get(r.name)
        if o is not None:
            r.ours1 = o.ours
            r.ratio1 = o.ratio
    return many


def write_results(rows_by_case, path, device_name):
    """Write the table; cases not run this time keep their earlier lines.

    The lines of each case are kept in ``<path>.json`` keyed by case, so running
    one case (``bench.py rigid_pile``) updates its rows and leaves the rest.
    """
    import json

    store = path.with_suffix(".json")
    kept = json.loads(store.read_text()) if store.is_file() else {}
    stamp = f"{time.strftime('%Y-%m-%d')}, {device_name}"
    for name, rows in rows_by_case.items():
        kept[name] = {"when": stamp, "lines": [_row_line(r) for r in rows]}
    threads_note = os.environ.get("WARPANIM_BENCH_THREADS_NOTE", "")
    lines = [
        "# warpanim benchmarks",
        "",
        f"Written by `scripts/bench.py`; last run {stamp}; host CPU: {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores; peers run in the same process (Warp's own on the warpanim device, the rest on the CPU).",
        "Times are min / median over repeats, compile excluded. Ratio = peer median / warpanim median (> 1: warpanim is faster).",
        "Each CPU case runs twice: with warpanim's CPU launches on 1 thread, then on all cores (`WARPANIM_CPU_THREADS`, "
        f"warpanim.parallel){threads_note}; each run times its peer again in the same process, and each ratio uses its own run's peer. "
        "A row with '-' under all cores was timed before CPU launches were split (one thread).",
        "",
        "| case | what | warpanim 1 thread (min / median) | warpanim all cores (min / median) | peer "
        "| peer (min / median) | ratio 1 thread | ratio all cores |",
        "|---|---|---|---|---|---|---|---|",
    ]
    if device_name.startswith("cuda"):  # a device table: its one warpanim column is the card
        card = os.environ.get("WARPANIM_BENCH_CARD", device_name)
        lines[2] = f"Written by `scripts/bench.py`; last run {stamp}; peers run in the same process."
        lines[4] = (
            f"Device table: every warpanim time is on {card} (the 'all cores' column); Warp's own peers ran "
            "on the same card in the same call, numpy/scikit-image peers on that machine's CPU. "
            "Rerun with `scripts/gpu_run OUT_DIR` on a CUDA machine."
        )
    order = [c for c in CASES if c in kept] + [c for c in kept if c not in CASES]
    for name in order:
        lines.extend(_widen(line) for line in kept[name]["lines"])
    path.parent.mkdir(parents=True, exist_ok=True)
    for target, text in ((store, json.dumps(kept, indent=1) + "\n"), (path, "\n".join(lines) + "\n")):
        tmp = target.with_suffix(".tmp")
        tmp.write_text(text)
        os.replace(tmp, target)


def _load_area_cases():
    """Import ``scripts/bench_<area>.py``: each registers more cases with ``@bench.case``.

    An area (rigid bodies, IK, grid fluids) keeps its cases in its own file, so
    bench.py does not grow without bound; the table still comes out as one.
    """
    import importlib

    sys.modules.setdefault("bench", sys.modules[__name__])
    here = str(Path(__file__).resolve().parent)
    if here not in sys.path:
        sys.path.insert(0, here)
    for f in sorted(Path(here).glob("bench_*.py")):
        importlib.import_module(f.stem)


def main(argv=None):
    _load_area_cases()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cases", nargs="*", help=f"cases to run (default all): {', '.join(CASES)}")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results.md"))
    ap.add_argument(
        "--threads",
        default="1,all",
        help="CPU thread counts to time each case at: '1,all' (default: both columns), 'all' or '1'",
    )
    args = ap.parse_args(argv)
    unknown = [c for c in args.cases if c not in CASES]
    if unknown:
        ap.error(f"unknown case(s) {', '.join(unknown)}; choose from {', '.join(CASES)}")
    import warp as wp

    import warpanim  # noqa: F401  (sets Warp's log level)
    from warpanim import parallel

    dev = wp.get_device(args.device)
    counts = [parallel.usable_cores() if t == "all" else int(t) for t in args.threads.split(",")]
    if not dev.is_cpu:
        counts = [parallel.threads()]
    os.environ["WARPANIM_BENCH_THREADS_NOTE"] = f"; all cores = {parallel.usable_cores()} here"
    rows = {}
    failed = []
    for name in args.cases or CASES:
        print(f"== {name}: {CASES[name].__doc__.splitlines()[0]}", flush=True)
        runs = []
        try:
            for t in counts:
                with parallel.using_threads(t):
                    if len(counts) > 1:
                        print(f"   ({t} thread{'s' if t > 1 else ''})", flush=True)
                    runs.append(list(CASES[name](args.device)))
        except ImportError as exc:  # a peer library absent on this machine (e.g. a bare GPU node)
            print(f"   skipped: {exc}", flush=True)
            continue
        except Exception as exc:  # one failing case must not lose the others' rows (a long GPU run)
            import traceback

            traceback.print_exc()
            print(f"   FAILED: {type(exc).__name__}: {exc}", flush=True)
            failed.append(name)
            continue
        rows[name] = merge_thread_runs(runs[0], runs[-1]) if len(runs) > 1 and counts[0] == 1 else runs[-1]
        for r in rows[name]:
            peer = "" if r.peer is None else f"  peer {_fmt(r.peer[0])} / {_fmt(r.peer[1])}  ratio {r.ratio:.1f}x"
            print(f"   {r.name:28s} warpanim {_fmt(r.ours[0])} / {_fmt(r.ours[1])}{peer} {r.note}", flush=True)
        if not dev.is_cpu:  # a long device run keeps what it measured if it is cut short
            write_results(rows, Path(args.out), f"{dev.alias} ({dev.name})")
    write_results(rows, Path(args.out), f"{dev.alias} ({dev.name})")
    print(f"wrote {args.out}")
    if failed:
        print(f"failed cases: {', '.join(failed)}", flush=True)
    if Path(args.out).resolve() == (ROOT / "bench" / "results.md").resolve():
        update_readme(Path(args.out))


def update_readme(results: Path) -> None:
    """Copy the results table into every page with the bench markers (docs/benchmarks.md, README.md
    if it has them) and refill every quoted figure (``<!-- bench:ROW:COLUMN -->``) from results.json."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("docs_figures", Path(__file__).resolve().parent / "docs_figures.py")
    docs_figures = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(docs_figures)

    figures = docs_figures.load_results(results.with_suffix(".json"))
    docs_figures.TABLE = results
    for page in docs_figures.doc_files():
        if docs_figures.fill(page, figures):
            print(f"updated {page.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
