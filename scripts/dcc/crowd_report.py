"""Which crowd export does Blender handle better? (run by scripts/dcc-crowd in the project's .venv)

    crowd_report.py OUT_DIR COUNT FRAMES

Writes the crowd scene three ways (skel with references, skel with instanceable
roots, baked), imports each in Blender (bpy, .venv-dcc) to time the import and
the per-frame evaluation of every mesh, and compares Blender's evaluated points
with warpanim's (scripts/dcc/check.py) at four frames on the same export of the
first 8 characters (the comparison rebuilds each character's rig, so it is kept
small). The table goes to ``bench/dcc_crowd.md``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(HERE))

import check  # noqa: E402

VARIANTS = [
    ("skel", False, "skel, referenced prototype (default)"),
    ("skel", True, "skel, instanceable roots"),
    ("baked", False, "baked points, one mesh"),
]


def main(argv) -> int:
    out, count, frames = Path(argv[0]), int(argv[1]), int(argv[2])
    out.mkdir(parents=True, exist_ok=True)
    bpy_python = str(ROOT / ".venv-dcc" / "bin" / "python")
    rows = []
    for mode, instanced, label in VARIANTS:
        tag = f"{mode}{'_instanced' if instanced else ''}"
        path, small = out / f"crowd_{count}_{tag}.usdc", out / f"crowd_8_{tag}.usdc"
        for n, p in ((count, path), (min(count, 8), small)):
            subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "warpanim.cli",
                    "run",
                    "crowd",
                    "--frames",
                    str(frames),
                    "--set",
                    f"count={n}",
                    "--set",
                    f"mode={mode}",
                    "--set",
                    f"instanced={str(instanced).lower()}",
                    "--out",
                    str(p),
                ],
                check=True,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
        perf = Path(str(path) + ".perf.json")
        with open(os.devnull, "w") as null:
            subprocess.run(
                [bpy_python, str(HERE / "crowd_blender.py"), str(perf), str(frames), str(path)],
                check=True,
                stdout=null,
                stderr=null,
            )
            subprocess.run(
                [
                    bpy_python,
                    str(HERE / "blender_dump.py"),
                    str(small) + ".blender.npz",
                    json.dumps(check.frames_of(small)),
                    str(small),
                ],
                check=True,
                stdout=null,
                stderr=null,
            )
        report = out / (small.name + ".report.json")
        ok = check.compare(report, [small])
        rep = json.loads(report.read_text())["files"][0]
        errs = [fr.get("max_error_relative", float("inf")) for p in rep["prims"] for fr in p["frames"].values()]
        p = json.loads(perf.read_text())
        rows.append(
            {
                "variant": label,
                "file_mb": path.stat().st_size / 1e6,
                "import_s": p["import_s"],
                "frame_ms": 1e3 * p["frame_s_median"],
                "objects": p["objects"],
                "vertices": p["evaluated_vertices"],
                "rss_mb": p["rss_after_mb"] - p["rss_before_import_mb"],
                "worst_error": max(errs) if errs else None,
                "pass": ok,
                "blender": p["blender"],
            }
        )
        print(f"{label}: {rows[-1]}", flush=True)
    lines = [
        "# Crowd export in Blender",
        "",
        f"Written by `scripts/dcc-crowd {count} {frames}`: the `crowd` scene with {count} wasps x {frames} frames, imported headless in Blender {rows[0]['blender']} (bpy, default import options).",
        "Evaluation = `frame_set` plus `evaluated_get().to_mesh()` of every mesh, median per frame; memory = Blender's resident memory after the frames minus before the import. Error = Blender's evaluated points vs warpanim's (the same export of the first 8 characters), relative to the model size, at four frames (pass: <= 1e-5).",
        "",
        "| variant | file | Blender import | per frame | objects | evaluated vertices | memory added | Blender vs warpanim |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        objs = ", ".join(f"{v} {k.lower()}" for k, v in sorted(r["objects"].items()))
        err = (
            "no matching object"
            if r["worst_error"] is None or r["worst_error"] == float("inf")
            else f"{r['worst_error']:.1e}"
        )
        lines.append(
            f"| {r['variant']} | {r['file_mb']:.1f} MB | {r['import_s']:.2f} s | {r['frame_ms']:.1f} ms | {objs} | {r['vertices']:,} | {r['rss_mb']:.0f} MB | {'PASS' if r['pass'] else 'FAIL'} ({err}) |"
        )
    dest = ROOT / "bench" / "dcc_crowd.md"
    tmp = dest.with_suffix(".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, dest)
    print(f"wrote {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
