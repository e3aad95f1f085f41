"""Render the scene gallery's pictures: each shipped scene, run short, its last frame as a PNG.

    python scripts/gallery.py [SCENE ...] [--out docs/images/gallery] [--size 480x270]

Each scene runs through the ``warpanim`` command (``run`` then ``render``) with the
settings below, chosen so that a frame shows what the scene is about in a few
seconds of CPU time; a scene that fails or needs the course files when they are
absent is reported and skipped. docs/gallery.md shows the pictures that exist.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# scene: (frames, [--set KEY=VALUE ...])
SHORT = {
    "capes": (36, ["count=4"]),
    "cavity": (6, ["n=32"]),
    "crowd": (12, ["count=25"]),
    "dam_break": (24, ["spacing=0.06"]),
    "drape": (48, ["n=24"]),
    "flag": (48, []),
    "floating": (30, []),
    "fountain": (48, ["rate=1500"]),
    "gaits": (48, []),
    "hair": (36, ["strands=200"]),
    "jump": (40, []),
    "orbits": (48, ["bodies=600"]),
    "pile": (90, ["bodies=90", "cloth=false"]),
    "pour": (36, ["spacing=0.05", "capacity=2000"]),
    "ragdoll": (48, []),
    "reach": (48, []),
    "showcase": (48, []),
    "smoke": (24, ["n=24"]),
    "smoke2d": (48, ["nx=48"]),
    "tumble": (120, []),
    "wasp_pose": (24, []),
    "wasp_walk": (36, []),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenes", nargs="*", help="scenes to render (default: all)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "images" / "gallery"))
    ap.add_argument("--size", default="480x270")
    ap.add_argument("--timeout", type=float, default=300.0, help="seconds per scene")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env.setdefault("PYOPENGL_PLATFORM", "egl")
    failed = []
    cli = [sys.executable, "-m", "warpanim.cli"]
    for name in args.scenes or sorted(SHORT):
        frames, sets = SHORT.get(name, (24, []))
        with tempfile.TemporaryDirectory() as tmp:
            usd = Path(tmp) / f"{name}.usdc"
            run = [*cli, "run", name, "--frames", str(frames), "--out", str(usd), "--no-progress"]
            for s in sets:
                run += ["--set", s]
            png = out / f"{name}.png"
            try:
                for cmd in (run, [*cli, "render", str(usd), "--out", str(png), "--size", args.size]):
                    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=args.timeout)
                    if r.returncode:
                        raise RuntimeError(r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.returncode)
            except (RuntimeError, subprocess.TimeoutExpired) as exc:
                print(f"{name}: skipped ({exc})", flush=True)
                failed.append(name)
                continue
        print(f"{name}: wrote {png}", flush=True)
    if failed:
        print(f"not rendered: {', '.join(failed)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
