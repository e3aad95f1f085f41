"""warpanim's DCC check (run in the project's .venv; scripts/dcc-check drives it).

    check.py export OUT_DIR              write the reference set, print the files
    check.py compare REPORT.json FILE... validate each file with usd-core and
                                         compare Blender's dump (FILE.blender.npz)
                                         with what warpanim computes

What warpanim computes for a file: a Points or plain Mesh prim's own
time-sampled points; for a UsdSkel-bound mesh, warpanim's rig rebuilt from
the file (read_usd_skel + read_usd_anim, blend-shape weights from the
SkelAnimation) and skinned by warpanim's kernels. Blender's Z-up world is
turned back to USD's Y-up (metersPerUnit 1) before comparing; the tolerance
is 1e-5 of the model size.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
from pxr import Usd, UsdGeom, UsdSkel, UsdValidation

TOL = 1e-5
FROM_BLENDER = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # Blender (x, y, z) -> USD (x, z, -y)


def frames_of(path) -> list[int]:
    st = Usd.Stage.Open(str(path))
    t0, t1 = int(st.GetStartTimeCode()), int(st.GetEndTimeCode())
    return sorted({t0, t0 + (t1 - t0) // 3, t0 + 2 * (t1 - t0) // 3, t1})


def export(out_dir: Path) -> list[Path]:
    """The reference set: the wasp skinned and walking, the head with blend shapes, a crowd
    (skinned characters sharing a referenced prototype, and baked), a particle
    cache, a cloth mesh cache, hair curves, a marching-cubes mesh whose topology
    changes every frame, a rigid body as an Xform with time-sampled translate/orient
    (tumble), bodies through a PointInstancer, and the ragdoll hand-over (a skinned
    character driven first by a clip, then by bodies), and, where Blender is installed, a
    character authored in Blender and re-exported by warpanim (the export kinds that exist so far)."""
    import warpanim as wa
    from warpanim.io.course_data import course_data_dir
    from warpanim.scene import load_scene_module, run_scene

    out_dir.mkdir(parents=True, exist_ok=True)
    files = []
    try:
        d = course_data_dir()
    except Exception as exc:  # a user's clone: no course files
        print(f"dcc-check: {exc}; exporting the particle cache only", file=sys.stderr)
        d = None
    if d is not None:
        skel = wa.read_skel(d / "wasp.skel")
        skin = wa.read_skin(d / "wasp.skin", skel)
        files.append(
            wa.write_usd_skel(
                out_dir / "wasp_walk.usdc", skel, skin, animation=wa.read_anim(d / "wasp_walk.anim"), name="Wasp"
            )
        )
        head = wa.read_skel(d / "head.skel")
        face = wa.read_skin(d / "head_tex.skin", head)
        for m in ("head1", "head2"):
            face.add_morph(wa.read_morph(d / f"{m}.morph", face))
        T = 25
        w = np.stack([0.5 - 0.5 * np.cos(np.linspace(0, 2 * np.pi, T)), np.linspace(0, 1, T)], 1)
        poses = np.tile(head.pose_dofs(), (T, 1))
        poses[:, 4] = np.linspace(-0.5, 0.5, T)
        files.append(
            wa.write_usd_skel(
                out_dir / "head_blendshapes.usdc", head, face, animation=poses, morph_animation=w, name="Head"
            )
        )
        mod = load_scene_module("crowd")  # several characters in one file: referenced prototype, and baked
        files.append(
            run_scene(mod.build(mod.Config(frames=12, count=4, mode="skel", device="cpu")), out_dir / "crowd_skel.usdc")
        )
        files.append(
            run_scene(
                mod.build(mod.Config(frames=12, count=4, mode="baked", device="cpu")), out_dir / "crowd_baked.usdc"
            )
        )
        mod = load_scene_module("ragdoll")  # one skinned character: clip, then bodies through the skeleton
        files.append(
            run_scene(mod.build(mod.Config(frames=30, switch_time=0.3, device="cpu")), out_dir / "ragdoll.usdc")
        )
    if blender_python() is not None:
        files.append(_blender_authored(out_dir))
    mod = load_scene_module("fountain")
    files.append(run_scene(mod.build(mod.Config(frames=24, device="cpu")), out_dir / "particles.usdc"))
    mod = load_scene_module("flag")
    files.append(run_scene(mod.build(mod.Config(frames=24, nx=20, ny=14, device="cpu")), out_dir / "cloth.usdc"))
    mod = load_scene_module("hair")
    files.append(
        run_scene(mod.build(mod.Config(frames=24, strands=100, segments=8, device="cpu")), out_dir / "hair_curves.usdc")
    )
    mod = load_scene_module("dam_break")
    files.append(
        run_scene(mod.build(mod.Config(frames=12, spacing=0.08, device="cpu")), out_dir / "marching_cubes.usdc")
    )
    mod = load_scene_module("tumble")  # a rigid body: an Xform with time-sampled translate/orient
    files.append(run_scene(mod.build(mod.Config(frames=90, device="cpu")), out_dir / "rigid_xforms.usdc"))
    files.append(_body_instancer(out_dir / "rigid_instancer.usdc"))
    return files


def blender_python() -> Path | None:
    """The bpy Python of ``.venv-dcc`` (scripts/dcc-check installs it), or None."""
    py = Path(__file__).resolve().parents[2] / ".venv-dcc" / "bin" / "python"
    return py if py.exists() else None


def _blender_authored(out_dir: Path) -> Path:
    """A character authored in Blender: Blender's default USD export of a skinned armature
    (scripts/dcc/blender_armature.py: Z-up, SkelRoot scaled 0.5, rest rolls, quads and
    n-gons, faceVarying normals, keyed bones), read by warpanim (``read_usd_skins``,
    ``read_usd_anim``) and written back by warpanim; the check then imports that in Blender."""
    import subprocess

    from warpanim.io.usd_anim import read_usd_anim
    from warpanim.io.usd_skel import write_usd_skel
    from warpanim.io.usd_skel_read import read_usd_skins

    src = out_dir / "blender_authored_source.usda"
    script = Path(__file__).resolve().parent / "blender_armature.py"
    r = subprocess.run([str(blender_python()), str(script), "--", str(src), "0"], capture_output=True, text=True)
    if r.returncode != 0 or not src.exists():
        raise RuntimeError(f"Blender's export failed:\n{r.stdout[-2000:]}{r.stderr[-2000:]}")
    (b,) = read_usd_skins(src, device="cpu")
    clip = read_usd_anim(src, b.skeleton)
    dofs = clip.evaluate(np.arange(1, 13) / 24.0)
    return write_usd_skel(out_dir / "blender_authored.usdc", b.skeleton, b.skin, animation=dofs, fps=24.0, start=1)


def _body_instancer(path: Path) -> Path:
    """Mixed falling, spinning bodies written as one UsdGeomPointInstancer."""
    from warpanim.io.usd_cache import UsdCache
    from warpanim.sim.rigid.bodies import RigidBodyBuilder
    from warpanim.sim.rigid.forces import BodyGravity

    rng = np.random.default_rng(0)
    b = RigidBodyBuilder()
    for k in range(12):
        q = rng.normal(size=4)
        kw = dict(x=(k % 4 - 1.5, 2.0 + k // 4, 0.0), q=q / np.linalg.norm(q), w=rng.normal(size=3) * 2)
        [lambda: b.add_box((0.2, 0.1, 0.15), **kw), lambda: b.add_sphere(0.15, **kw),
         lambda: b.add_capsule(0.08, 0.15, **kw)][k % 3]()  # fmt: skip
    s = b.build(device="cpu")
    s.add_force(BodyGravity())
    with UsdCache(path, fps=24) as cache:
        track = cache.body_instancer("/World/Bodies", s)
        for f in range(24):
            if f:
                s.advance(1 / 24, 4)
            track.write(f, s.positions(), s.orientations())
            cache.end_frame(f)
    return path


def validate(path) -> list[dict]:
    """usd-core's validators (UsdValidation, the engine behind ``usdchecker``): every error."""
    reg = UsdValidation.ValidationRegistry()
    ctx = UsdValidation.ValidationContext(reg.GetOrLoadAllValidators())
    out = []
    for e in ctx.Validate(Usd.Stage.Open(str(path))):
        out.append({"type": str(e.GetType()).rsplit(".", 1)[-1], "name": str(e.GetName()), "message": e.GetMessage()})
    return out


def expected(path, frames) -> dict:
    """``{prim path: {frame: [K, 3] world points}}`` as warpanim computes them."""
    from warpanim.io.usd_anim import read_usd_anim
    from warpanim.io.usd_skel import read_usd_skel

    stage = Usd.Stage.Open(str(path))
    out = {}
    protos = set()
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if prim.IsA(UsdGeom.PointInstancer):
            protos |= {str(t) for t in UsdGeom.PointInstancer(prim).GetPrototypesRel().GetTargets()}
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):  # instanced characters too
        name = str(prim.GetPath())
        if any(name == p or name.startswith(p + "/") for p in protos):
            continue  # a PointInstancer's prototype: compared through its instances
        if UsdGeom.Imageable(prim).ComputePurpose() == UsdGeom.Tokens.guide:
            continue  # guides (a ragdoll's physics boxes) are not imported by Blender's defaults
        per = {}
        skinned = prim.IsA(UsdGeom.Mesh) and prim.HasAPI(UsdSkel.BindingAPI)
        if skinned:  # the rig and clip once per character, not per frame
            root = UsdSkel.Root.Find(prim)
            skel, skin = read_usd_skel(path, device="cpu", root=str(root.GetPath()))
            clip = read_usd_anim(path, skel, root=str(root.GetPath()))
            anim = UsdSkel.Animation(
                stage.GetPrimAtPath(str(UsdSkel.BindingAPI(root.GetPrim()).GetAnimationSourceRel().GetTargets()[0]))
            )
        for f in frames:
            t = Usd.TimeCode(f)
            world = np.array(UsdGeom.XformCache(t).GetLocalToWorldTransform(prim), dtype=np.float64)
            if skinned:
                w = anim.GetBlendShapeWeightsAttr().Get(t) if skin.num_morphs else None
                dofs = clip.evaluate([(f - stage.GetStartTimeCode()) / clip.fps + clip.start])
                p, _ = skin.deform(skel.fk(dofs), None if w is None else np.asarray(w, dtype=np.float64)[None])
                p = p[0].astype(np.float64)
            elif prim.IsA(UsdGeom.PointInstancer):
                p = instancer_points(stage, prim, t)
            elif prim.IsA(UsdGeom.PointBased):
                v = UsdGeom.PointBased(prim).GetPointsAttr().Get(t)
                p = np.zeros((0, 3)) if v is None else np.asarray(v, dtype=np.float64)
            else:
                continue
            per[f] = p @ world[:3, :3] + world[3, :3]  # USD matrices are row-vector
        if per:
            out[name] = per
    return out


def instancer_points(stage, prim, t) -> np.ndarray:
    """A PointInstancer's instances as USD places them (``ComputeInstanceTransformsAtTime``),
    each prototype mesh's points transformed, concatenated in instance order (instancer space)."""
    inst = UsdGeom.PointInstancer(prim)
    targets = inst.GetPrototypesRel().GetTargets()
    proto = [np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath(p)).GetPointsAttr().Get(t), dtype=np.float64) for p in targets]
    idx = np.asarray(inst.GetProtoIndicesAttr().Get(t))
    xf = inst.ComputeInstanceTransformsAtTime(t, t)
    parts = []
    for i, m in zip(idx, xf):
        M = np.array(m, dtype=np.float64)
        parts.append(proto[i] @ M[:3, :3] + M[3, :3])
    return np.concatenate(parts) if parts else np.zeros((0, 3))


def _instances_error(want: np.ndarray, got: np.ndarray, counts: np.ndarray, want_counts: list) -> float:
    """Max point error between USD's and Blender's instances, pairing each USD instance
    with the Blender instance of the same vertex count whose centroid is nearest."""
    if sorted(counts.tolist()) != sorted(want_counts):
        return np.inf
    gs = np.split(got, np.cumsum(counts)[:-1])
    ws = np.split(want, np.cumsum(want_counts)[:-1])
    free = list(range(len(gs)))
    worst = 0.0
    for w in ws:
        c = w.mean(0)
        k = min((j for j in free if len(gs[j]) == len(w)), key=lambda j: np.linalg.norm(gs[j].mean(0) - c))
        free.remove(k)
        worst = max(worst, float(np.abs(gs[k] - w).max()))
    return worst


def _match(path, per, frames, objects, used, blender):
    """Blender's object for a prim: same leaf name (Blender adds .001 to repeats), same point
    counts, and of those the closest at the last frame."""
    leaf = path.rsplit("/", 1)[-1]
    cands = [o for o in objects if (o == leaf or o.startswith(leaf + ".")) and o not in used]
    best, best_err = None, np.inf
    f = frames[-1]
    for o in cands:
        got = blender[f"{o}@{f}"] if f"{o}@{f}" in blender.files else None
        if got is None or got.shape != per[f].shape:
            continue
        err = float(np.abs(got @ FROM_BLENDER.T - per[f]).max()) if len(got) else 0.0
        if err < best_err:
            best, best_err = o, err
    if best is not None:
        used.add(best)
    return best


def _instancer_object(path, frames, blender, used):
    """Blender's instancing object for a PointInstancer prim: same leaf name, with instances."""
    leaf = path.rsplit("/", 1)[-1]
    for key in blender.files:
        o = key.split("@")[0]
        if key.endswith("@inst_points") and (o == leaf or o.startswith(leaf + ".")) and o not in used:
            if all(f"{o}@{f}@inst_points" in blender.files for f in frames):
                used.add(o)
                return o
    return None


def compare(report_path: Path, files: list[Path]) -> bool:
    report, ok_all = {"tolerance_relative": TOL, "files": []}, True
    for path in files:
        frames = frames_of(path)
        entry = {"file": str(path), "frames": frames, "validation_errors": validate(path), "prims": []}
        dump = Path(str(path) + ".blender.npz")
        blender = np.load(dump) if dump.exists() else None
        meta = json.loads(Path(str(dump) + ".json").read_text()) if dump.exists() else {}
        entry["blender"] = meta.get("blender")
        ok = not [e for e in entry["validation_errors"] if e["type"] == "Error"]
        if blender is None:
            entry["problem"] = "no Blender dump"
            ok = False
        else:
            used = set()
            objects = sorted({k.split("@")[0] for k in blender.files if not k.endswith("@matrix")})
            for name, per in expected(path, frames).items():
                all_pts = np.concatenate([per[f] for f in frames if len(per[f])] or [np.zeros((1, 3))])
                size = max(float(np.linalg.norm(all_pts.max(0) - all_pts.min(0))), 1e-6)
                obj = _match(name, per, frames, objects, used, blender)
                row = {"prim": name, "blender_object": obj, "size": size, "frames": {}}
                inst_obj = _instancer_object(name, frames, blender, used)
                if inst_obj is not None:
                    row["blender_object"] = inst_obj
                    st = Usd.Stage.Open(str(path))
                    prim = st.GetPrimAtPath(name)
                    inst = UsdGeom.PointInstancer(prim)
                    targets = inst.GetPrototypesRel().GetTargets()
                    for f in frames:
                        t = Usd.TimeCode(f)
                        sizes = [len(UsdGeom.Mesh(st.GetPrimAtPath(p)).GetPointsAttr().Get(t)) for p in targets]
                        want_counts = [sizes[i] for i in inst.GetProtoIndicesAttr().Get(t)]
                        got = blender[f"{inst_obj}@{f}@inst_points"] @ FROM_BLENDER.T
                        err = _instances_error(per[f], got, blender[f"{inst_obj}@{f}@inst_counts"], want_counts)
                        row["frames"][f] = {"points": len(per[f]), "instances": len(want_counts),
                                            "max_error_relative": err / size}  # fmt: skip
                        ok &= err / size <= TOL
                    entry["prims"].append(row)
                    continue
                for f in frames:
                    key = f"{obj}@{f}"
                    if obj is None or key not in blender.files:
                        row["frames"][f] = {"problem": "Blender has no such object"}
                        ok = False
                        continue
                    got = blender[key] @ FROM_BLENDER.T
                    want = per[f]
                    if got.shape != want.shape:
                        row["frames"][f] = {"problem": f"Blender has {len(got)} points, warpanim {len(want)}"}
                        ok = False
                        continue
                    err = float(np.abs(got - want).max() / size) if len(want) else 0.0
                    row["frames"][f] = {"points": len(want), "max_error_relative": err}
                    ok &= err <= TOL
                entry["prims"].append(row)
        entry["pass"] = bool(ok)
        ok_all &= ok
        report["files"].append(entry)
    report["pass"] = bool(ok_all)
    report_path.parent.mkdir(parents=True, exist_ok=True)
    report_path.write_text(json.dumps(report, indent=2))
    return ok_all


def main(argv):
    if argv[0] == "export":
        for f in export(Path(argv[1])):
            print(f)
        return 0
    if argv[0] == "frames":
        print(json.dumps(frames_of(argv[1])))
        return 0
    if argv[0] == "compare":
        ok = compare(Path(argv[1]), [Path(f) for f in argv[2:]])
        rep = json.loads(Path(argv[1]).read_text())
        for e in rep["files"]:
            worst = max(
                (fr.get("max_error_relative", np.inf) for p in e["prims"] for fr in p["frames"].values()), default=None
            )
            print(
                f"{'PASS' if e['pass'] else 'FAIL'} {e['file']}: {len(e['validation_errors'])} validation errors, worst relative error {worst}"
            )
        return 0 if ok else 1
    raise SystemExit(f"unknown command {argv[0]}")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
