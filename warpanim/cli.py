"""The ``warpanim`` command: run scenes, render and inspect USD files.

Exit status: 0 done; 1 the simulation went non-finite (the frames so far
kept as ``NAME.partial.usdc``), or for ``sweep``, any job failed (the manifest says
why); 2 bad input of any kind (an argument, a
``--set`` value, an output path that cannot be written, a file that does not
parse or that USD cannot read, an OS error), always one line on stderr naming
what and where, checked before anything is simulated or written; 3 a bug in
warpanim (a traceback, with a request to report it); 130/143 interrupted by
SIGINT/SIGTERM (complete frames kept as ``NAME.partial.usdc``, nothing else
left on disk).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

_START = time.perf_counter()

from .errors import Interrupted, SimulationError, WarpanimError  # noqa: E402

USD_SUFFIXES = (".usdc", ".usda", ".usd")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, status 2
        sys.stderr.write(f"warpanim: error: {message}\n")
        raise SystemExit(2)


def _positive_int(text):
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def _positive_float(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {v}")
    return v


def _device(text):
    from .scene import check_device

    try:
        check_device(text)
    except WarpanimError as exc:
        raise argparse.ArgumentTypeError(str(exc).removeprefix("device=")) from None
    return text


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("warpanim")
    except PackageNotFoundError:  # a source tree that was never installed
        from . import __version__

        return __version__


FRAMES_HELP = "frames to write, frame 0 included (default: the scene's `frames` setting)"
FPS_HELP = "frames per second of the cache (default: the scene's `fps`, usually 24)"
SUBSTEPS_HELP = "simulation steps per frame (default: the scene's `substeps`; 0 there means from its stability limit)"
DEVICE_HELP = "cpu, cuda or cuda:N (default: cuda:0 when present, else cpu)"


def _scene_epilog(scene: str | None) -> str | None:
    """The settings of ``scene`` for ``run SCENE --help``; None when it cannot be loaded (the run says why)."""
    if not scene:
        return None
    from .scene import load_scene_module
    from .scene_help import description, settings_table

    try:
        mod = load_scene_module(scene)
    except Exception:  # noqa: BLE001 - help must print; `run` itself reports the error in one line
        return None
    return f"{scene}: {description(mod)}\n\nscene settings (change with --set KEY=VALUE):\n" + settings_table(
        mod.Config
    )


def build_parser(scene: str | None = None) -> argparse.ArgumentParser:
    """The command line; ``scene`` (``run SCENE --help``) adds that scene's settings to run's help."""
    p = _Parser(prog="warpanim", description="Computer animation on NVIDIA Warp, with USD caches.")
    p.add_argument("--version", action="version", version=f"warpanim {_version()}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser(
        "run",
        help="run a scene into a USD cache",
        description="Run a scene into a USD cache. `warpanim run SCENE --help` lists SCENE's settings.",
        epilog=_scene_epilog(scene),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r.add_argument("scene", help="scene name (see `warpanim scenes`) or path to a scene .py")
    r.add_argument("--frames", type=_positive_int, help=FRAMES_HELP)
    r.add_argument("--fps", type=_positive_float, help=FPS_HELP)
    r.add_argument("--substeps", type=_positive_int, help=SUBSTEPS_HELP)
    r.add_argument("--device", type=_device, help=DEVICE_HELP)
    r.add_argument("--out", help="output .usdc/.usda (default out/SCENE.usdc)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a scene setting")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")

    d = sub.add_parser("render", help="render a USD file to a PNG or an MP4 (--grid: a sweep's folder to one PNG)")
    d.add_argument("usd", help="a USD file, or with --grid a sweep's output folder")
    d.add_argument("--out", required=True, help="OUT.png or OUT.mp4")
    d.add_argument("--frame", type=float, help="time code for a PNG (default: the last)")
    d.add_argument("--size", default=None, help="WxH (default 960x540; with --grid each tile's, default 320x180)")
    d.add_argument("--grid", action="store_true", help="a contact sheet: one frame of every job in the folder")
    d.add_argument("--first", action="store_true", help="with --grid: the first frame (default: the last)")
    d.add_argument("--columns", type=_positive_int, help="with --grid: tiles per row (default: about square)")

    i = sub.add_parser("info", help="summarise a USD file: prim counts by type, time range, the largest prims")
    i.add_argument("usd", help="a .usd, .usda, .usdc or .usdz file")
    i.add_argument(
        "--tree",
        nargs="?",
        type=_positive_int,
        const=0,
        default=None,
        metavar="DEPTH",
        help="list every prim (to DEPTH levels below the root, when given) instead of the summary",
    )
    i.add_argument("--largest", type=_positive_int, default=10, metavar="N", help="prims in the summary (default 10)")

    c = sub.add_parser("convert", help="convert course files (.skel [.skin] [.morph ...]) or a .bvh to UsdSkel")
    c.add_argument("files", nargs="+", metavar="FILE", help="SKEL [SKIN] [MORPH ...] [ANIM], or one BVH")
    c.add_argument(
        "--fps",
        type=_positive_float,
        default=None,
        help="sampling rate for an .anim clip (default 24) or a .bvh (default: the file's frame rate)",
    )
    c.add_argument("--scale", type=_positive_float, default=1.0, help="length scale for a .bvh (0.01: cm to m)")
    c.add_argument("--out", required=True, help="OUT.usdc or OUT.usda")
    c.add_argument("--name", default=None, help="character prim name (default: the .skel file's stem)")
    c.add_argument("--baked", action="store_true", help="also write a plain mesh with the skinned points")

    sub.add_parser("scenes", help="list the shipped scenes, each with its description")
    _add_sweep_parser(sub)
    return p


def _add_sweep_parser(sub) -> None:
    w = sub.add_parser(
        "sweep",
        help="run every combination of scene settings, locally or on Ray",
        description="Run every combination of scene settings, locally or on Ray. "
        "`warpanim run SCENE --help` lists SCENE's settings.",
    )
    w.add_argument("scene", help="scene name (see `warpanim scenes`) or path to a scene .py")
    w.add_argument("--param", action="append", default=[], metavar="KEY=V1,V2|A:B:N", help="a setting to sweep")
    w.add_argument("--seeds", type=_positive_int, help="also sweep seed=0..N-1")
    w.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a setting for every job")
    w.add_argument("--out", required=True, help="output folder: one JOB.usdc per job and manifest.json")
    w.add_argument("--backend", choices=("local", "ray"), default="local")
    w.add_argument("--address", help="Ray cluster address (default: start a local Ray)")
    w.add_argument(
        "--gpus-per-job",
        type=float,
        default=0.0,
        metavar="X",
        help="Ray num_gpus per job (with --backend ray; refused at once where the cluster has no GPU)",
    )
    w.add_argument("--workers", type=_positive_int, help="local processes (default: one per core)")
    w.add_argument("--frames", type=_positive_int, help=FRAMES_HELP)
    w.add_argument("--fps", type=_positive_float, help=FPS_HELP)
    w.add_argument("--substeps", type=_positive_int, help=SUBSTEPS_HELP)
    w.add_argument("--device", type=_device, help=DEVICE_HELP)
    w.add_argument("--no-progress", action="store_true", help="no progress bar")


def cmd_run(args) -> int:
    from .io.atomic import check_output
    from .scene import apply_overrides, check_config, check_substep_budget, load_scene_module, run_scene

    mod = load_scene_module(args.scene)
    cfg = mod.Config()
    cfg = apply_overrides(cfg, args.set)
    for key in ("frames", "fps", "substeps", "device"):
        val = getattr(args, key)
        if val is not None:
            setattr(cfg, key, val)
    check_config(cfg)
    name = getattr(mod, "__name__", args.scene).rsplit(".", 1)[-1].removeprefix("warpanim_scene_")
    out = args.out or f"out/{name}.usdc"
    check_output(out, USD_SUFFIXES)
    scene = mod.build(cfg)
    check_substep_budget(scene)
    first = {}
    path = run_scene(
        scene,
        out,
        progress=not args.no_progress,
        on_first_step=lambda: first.setdefault("t", time.perf_counter() - _START),
    )
    print(f"wrote {path} ({cfg.frames} frames; first simulated frame {first.get('t', 0):.2f} s after start)")
    return 0


def cmd_render(args) -> int:
    from .io.atomic import check_output
    from .io.info import open_stage
    from .render.view import parse_size, render_image, render_video

    check_output(args.out, (".png", ".mp4"))
    if args.frame is not None and not math.isfinite(args.frame):
        raise WarpanimError(f"--frame {args.frame}: must be a finite time code")
    if args.grid:  # a sweep's contact sheet (warpanim.render.contact_sheet)
        from .render.contact_sheet import render_contact_sheet

        if not args.out.lower().endswith(".png"):
            raise WarpanimError(f"--out {args.out}: --grid writes a .png")
        frame = args.frame if args.frame is not None else ("first" if args.first else "last")
        tile = parse_size(args.size or "320x180")
        print(f"wrote {render_contact_sheet(args.usd, args.out, frame=frame, tile=tile, columns=args.columns)}")
        return 0
    if args.first or args.columns:
        raise WarpanimError("--first and --columns go with --grid")
    size = parse_size(args.size or "960x540")
    open_stage(args.usd)  # a file USD cannot read is refused here, in one line
    out = args.out.lower()
    from .render.volume import has_volume, render_volume  # grid fluids: ray-marched densities, 2D slices

    if out.endswith((".png", ".mp4")) and has_volume(args.usd):
        print(f"wrote {render_volume(args.usd, args.out, frame=args.frame, size=size, progress=True)}")
        return 0
    if out.endswith(".png"):
        path = render_image(args.usd, args.out, frame=args.frame, size=size)
    elif out.endswith(".mp4"):
        path = render_video(args.usd, args.out, size=size, progress=True)
    else:
        raise WarpanimError(f"--out {args.out}: expected a .png or .mp4 path")
    print(f"wrote {path}")
    return 0


def cmd_info(args) -> int:
    from .io.info import describe, summarize

    if args.tree is not None:
        print(describe(args.usd, depth=args.tree or None))
    else:
        print(summarize(args.usd, largest=args.largest))
    return 0


def cmd_convert(args) -> int:
    from pathlib import Path

    from .io.atomic import check_output
    from .io.cse169 import read_morph, read_skel, read_skin
    from .io.usd_skel import write_usd_skel
    from .rig.skeleton import unique_names

    check_output(args.out, USD_SUFFIXES)
    files = [Path(f) for f in args.files]
    if any(f.suffix.lower() == ".bvh" for f in files):
        return _convert_bvh(args, files)
    args.fps = 24.0 if args.fps is None else args.fps
    anims = [f for f in files if f.suffix.lower() == ".anim"]
    files = [f for f in files if f.suffix.lower() != ".anim"]
    if len(anims) > 1:
        raise WarpanimError("convert: give at most one .anim clip")
    if not files:
        raise WarpanimError("convert: expected SKEL [SKIN] [MORPH ...] [ANIM]")
    kinds = [f.suffix.lower() for f in files]
    if kinds[0] != ".skel" or any(k not in (".skin", ".morph") for k in kinds[1:]) or kinds.count(".skin") > 1:
        raise WarpanimError(
            "convert: expected SKEL [SKIN] [MORPH ...] (.skel first, at most one .skin, morphs need the skin)"
        )
    if ".morph" in kinds and ".skin" not in kinds[1:2]:
        raise WarpanimError("convert: a .morph needs the .skin right after the .skel")
    skel = read_skel(files[0])
    skin = read_skin(files[1], skel) if len(files) > 1 else None
    for f in files[2:]:
        skin.add_morph(read_morph(f, skin))
    name = args.name or unique_names([files[0].stem])[0]
    clip = None
    if anims:
        from .io.cse169 import read_anim

        clip = read_anim(anims[0])
        if clip.num_channels != skel.num_dofs:
            raise WarpanimError(
                f"convert: {anims[0]} has {clip.num_channels} channels but {files[0]} has {skel.num_dofs} DOFs"
            )
    path = write_usd_skel(args.out, skel, skin, animation=clip, fps=args.fps, name=name, baked=args.baked)
    what = f"{skel.num_joints} joints, {skel.num_dofs} DOFs"
    if clip is not None:
        what += f", {clip.name} {clip.range[0]:g}..{clip.range[1]:g} s at {args.fps:g} fps"
    if skin is not None:
        what += f", {skin.num_vertices} vertices, {len(skin.triangles)} triangles, {skin.num_morphs} blend shapes"
    print(f"wrote {path} ({what})")
    return 0


def _convert_bvh(args, files) -> int:
    """``convert walk.bvh --out walk.usdc``: the BVH skeleton and clip as a UsdSkel character
    with a generated capsule skin (one capsule per bone, :func:`warpanim.rig.capsule_skin.bone_capsules`)."""
    from .io.bvh import read_bvh
    from .io.usd_skel import write_usd_skel
    from .rig.capsule_skin import bone_capsules, capsule_skin
    from .rig.skeleton import unique_names

    if len(files) != 1:
        raise WarpanimError("convert: a .bvh goes alone (it holds the skeleton and the clip)")
    skel, clip = read_bvh(files[0], scale=args.scale)
    caps = bone_capsules(skel)
    skin = capsule_skin(skel, caps) if caps else None
    fps = args.fps if args.fps is not None else clip.fps
    name = args.name or unique_names([files[0].stem])[0]
    path = write_usd_skel(args.out, skel, skin, animation=clip, fps=fps, name=name, baked=args.baked)
    what = f"{skel.num_joints} joints, {skel.num_dofs} DOFs, {clip.num_frames} frames at {fps:g} fps"
    if skin is not None:
        what += f", capsule skin of {skin.num_vertices} vertices"
    print(f"wrote {path} ({what})")
    return 0


def cmd_scenes(args) -> int:
    import importlib
    import shutil
    import textwrap

    from .scene import scene_names
    from .scene_help import description

    width = max(60, min(120, shutil.get_terminal_size((100, 24)).columns))
    for name in scene_names():
        text = description(importlib.import_module(f"warpanim.scenes.{name}"))
        lines = textwrap.wrap(text, width - 13) or [""]
        print(f"{name:12s} {lines[0]}")
        for line in lines[1:]:
            print(f"{'':12s} {line}")
    return 0


def cmd_sweep(args) -> int:
    """Exit status 1 when any job failed (each listed, the manifest says why), else 0."""
    from .batch import sweep

    if not args.param and args.seeds is None:
        raise WarpanimError("sweep: give at least one --param KEY=V1,V2,... or --seeds N")
    try:
        m = _sweep_call(sweep, args)
    except KeyboardInterrupt as exc:  # the complete jobs stay; the same command finishes the rest
        from pathlib import Path

        from .batch import Manifest

        signum = getattr(exc, "signum", 2)
        done = "no job complete"
        if (Path(args.out) / "manifest.json").is_file():
            man = Manifest.load(args.out)
            done = f"{man.count('done') + man.count('skipped')} of {len(man.jobs)} jobs complete in {args.out}"
        sys.stderr.write(
            f"warpanim: sweep interrupted by {'SIGTERM' if signum == 15 else 'SIGINT'}; {done}; "
            "run the same command again to finish the rest\n"
        )
        return 128 + signum
    for j in m.failed:
        sys.stderr.write(f"warpanim: job {j.id} failed: {j.error}\n")
    print(
        f"wrote {m.path} ({len(m.jobs)} jobs: {m.count('done')} done, {m.count('skipped')} already complete, "
        f"{m.count('failed')} failed; {m.wall_s:.1f} s)"
    )
    return 1 if m.failed else 0


def _sweep_call(sweep, args):
    return sweep(
        args.scene,
        args.param,
        args.out,
        seeds=args.seeds,
        sets=args.set,
        backend=args.backend,
        address=args.address,
        gpus_per_job=args.gpus_per_job,
        workers=args.workers,
        frames=args.frames,
        fps=args.fps,
        substeps=args.substeps,
        device=args.device,
        progress=not args.no_progress,
    )


COMMANDS = {
    "sweep": cmd_sweep,
    "run": cmd_run,
    "render": cmd_render,
    "info": cmd_info,
    "convert": cmd_convert,
    "scenes": cmd_scenes,
}


def _tf_line(exc) -> str:
    from .io.usd_cache import _tf_message

    return _tf_message(exc)


def _kept(exc) -> str:
    part = getattr(exc, "partial", None)
    return f"; {exc.frames_kept} complete frames kept in {part}" if part else ""


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _show_warning(message, category, filename, lineno, file=None, line=None):
    sys.stderr.write(f"warpanim: warning: {_one_line(message)}\n")


def _help_scene(argv) -> str | None:
    """SCENE of ``run SCENE ... --help`` (only then are the scene's settings loaded)."""
    if len(argv) >= 2 and argv[0] == "run" and ("-h" in argv or "--help" in argv) and not argv[1].startswith("-"):
        return argv[1]
    return None


def main(argv=None) -> int:
    """The command's error boundary: every expected failure is one line and a status (module docstring)."""
    import warnings

    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(_help_scene(argv)).parse_args(argv)
    from .io.atomic import terminate_as_interrupt

    old_show = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        with terminate_as_interrupt():
            return COMMANDS[args.command](args)
    except SimulationError as exc:
        sys.stderr.write(f"warpanim: simulation failed: {_one_line(exc)}{_kept(exc)}\n")
        return 1
    except WarpanimError as exc:
        sys.stderr.write(f"warpanim: error: {_one_line(exc)}{_kept(exc)}\n")
        return 2
    except KeyboardInterrupt as exc:
        signum = exc.signum if isinstance(exc, Interrupted) else 2
        name = "SIGTERM" if signum == 15 else "SIGINT"
        sys.stderr.write(f"warpanim: interrupted by {name}{_kept(exc) or '; nothing written'}\n")
        return 128 + signum
    except OSError as exc:
        where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
        sys.stderr.write(f"warpanim: error: {where}{_one_line(exc.strerror or exc)}\n")
        return 2
    except MemoryError:
        sys.stderr.write("warpanim: error: out of memory (try fewer particles, frames or a smaller size)\n")
        return 2
    except Exception as exc:  # noqa: BLE001 - USD errors are input errors; anything else is a bug
        if type(exc).__name__ == "ErrorException" and type(exc).__module__.startswith("pxr"):
            sys.stderr.write(f"warpanim: error: USD: {_one_line(_tf_line(exc))}\n")
            return 2
        import traceback

        traceback.print_exc()
        sys.stderr.write(
            "warpanim: internal error (a bug in warpanim, not in your input): please report it with the command line "
            "and the traceback above\n"
        )
        return 3
    finally:
        warnings.showwarning = old_show


if __name__ == "__main__":
    sys.exit(main())
