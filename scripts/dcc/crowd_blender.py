"""Run inside Blender's Python (bpy): how well does Blender handle a crowd file?

    python crowd_blender.py OUT.json FRAMES FILE.usd

Times the USD import, then the evaluation of every mesh at each of FRAMES
frames through the depsgraph (``frame_set``, ``evaluated_get``, ``to_mesh``),
and records the object counts, evaluated vertex totals, the resident
memory added and the evaluated points of every mesh at the last frame (world
space, Blender's Z up) for the comparison with warpanim.
"""

import json
import resource
import sys
import time

import bpy
import numpy as np


def rss_mb() -> float:
    """Resident memory now (Linux /proc), MB."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) / 1024.0


def main():
    out, frames, path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    rss0 = rss_mb()
    t0 = time.perf_counter()
    bpy.ops.wm.usd_import(filepath=path)
    t_import = time.perf_counter() - t0
    scene = bpy.context.scene
    kinds = {}
    for obj in scene.objects:
        kinds[obj.type] = kinds.get(obj.type, 0) + 1
    per_frame, verts = [], 0
    last = {}
    for f in range(1, frames + 1):
        t0 = time.perf_counter()
        scene.frame_set(f)
        dg = bpy.context.evaluated_depsgraph_get()
        verts = 0
        for obj in scene.objects:
            if obj.type != "MESH":
                continue
            ev = obj.evaluated_get(dg)
            me = ev.to_mesh()
            verts += len(me.vertices)
            if f == frames:
                co = np.empty(len(me.vertices) * 3)
                me.vertices.foreach_get("co", co)
                w = np.array(ev.matrix_world, dtype=np.float64)
                last[obj.name] = (co.reshape(-1, 3) @ w[:3, :3].T + w[:3, 3]).tolist()
            ev.to_mesh_clear()
        per_frame.append(time.perf_counter() - t0)
    rss1 = rss_mb()
    report = {
        "file": path,
        "blender": bpy.app.version_string,
        "import_s": t_import,
        "frame_s_median": float(np.median(per_frame[1:] if len(per_frame) > 1 else per_frame)),
        "frames": frames,
        "objects": kinds,
        "evaluated_vertices": verts,
        "rss_after_mb": rss1,
        "rss_before_import_mb": rss0,
        "last_frame_points": last,
    }
    with open(out, "w") as fh:
        json.dump(report, fh)


main()
