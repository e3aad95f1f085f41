"""Run inside Blender's Python (bpy): import USD files headless, dump evaluated geometry.

    python blender_dump.py OUT.npz FRAMES_JSON FILE.usd

Every mesh and point cloud is read through the depsgraph at each frame
(``evaluated_get``, ``to_mesh``, ``matrix_world``), in Blender's world
space (Z up), and so is every instance the depsgraph makes (a USD
PointInstancer's bodies). bpy prints to stdout, so the result goes to a file.
"""

import json
import sys

import bpy
import numpy as np


def main():
    out, frames, path = sys.argv[1], json.loads(sys.argv[2]), sys.argv[3]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.usd_import(filepath=path)  # Blender's default options: what an artist gets
    scene = bpy.context.scene
    data, meta = (
        {},
        {
            "blender": bpy.app.version_string,
            "fps": scene.render.fps,
            "frame_start": scene.frame_start,
            "frame_end": scene.frame_end,
            "objects": {},
        },
    )
    for f in frames:
        scene.frame_set(int(f))
        dg = bpy.context.evaluated_depsgraph_get()
        for obj in scene.objects:
            ev = obj.evaluated_get(dg)
            w = np.array(ev.matrix_world, dtype=np.float64)
            if obj.type == "MESH":
                me = ev.to_mesh()
                co = np.empty(len(me.vertices) * 3)
                me.vertices.foreach_get("co", co)
                ev.to_mesh_clear()
            elif obj.type == "CURVES":  # hair curves (BasisCurves)
                attr = ev.data.attributes.get("position")
                co = np.empty(0 if attr is None else len(attr.data) * 3)
                if attr is not None:
                    attr.data.foreach_get("vector", co)
            elif obj.type == "POINTCLOUD":
                attr = ev.data.attributes.get("position")  # absent while the cloud is empty
                co = np.empty(0 if attr is None else len(attr.data) * 3)
                if attr is not None:
                    attr.data.foreach_get("vector", co)
            else:
                data[f"{obj.name}@{f}@matrix"] = w
                continue
            co = co.reshape(-1, 3) @ w[:3, :3].T + w[:3, 3]
            data[f"{obj.name}@{f}"] = co
            meta["objects"][obj.name] = obj.type
        # instanced geometry (a USD PointInstancer): every instance's mesh in world space,
        # concatenated per instancing object, with the vertex count of each instance
        inst_pts, inst_counts = {}, {}
        for inst in dg.object_instances:
            if not inst.is_instance or inst.object is None or inst.object.type != "MESH":
                continue
            par = inst.parent.original.name if inst.parent is not None else "?"
            me = inst.object.data
            co = np.empty(len(me.vertices) * 3)
            me.vertices.foreach_get("co", co)
            m = np.array(inst.matrix_world, dtype=np.float64)
            inst_pts.setdefault(par, []).append(co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3])
            inst_counts.setdefault(par, []).append(len(me.vertices))
        for par, lst in inst_pts.items():
            data[f"{par}@{f}@inst_points"] = np.concatenate(lst)
            data[f"{par}@{f}@inst_counts"] = np.array(inst_counts[par])
    np.savez(out, **data)
    with open(out + ".json", "w") as fh:
        json.dump(meta, fh)


main()
