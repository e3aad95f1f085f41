"""Blender 5.0.1 (bpy): build a skinned armature the way an artist would and export it with
Blender's default USD exporter.   python blender_armature.py -- OUT.usda SCALE_KEY(0|1)

Z-up, a SkelRoot moved, turned and scaled by 0.5, bones with rest rotations and rolls,
a quad tube with n-gon caps and faceVarying normals, keyed bone rotations, root location,
and (SCALE_KEY=1) a keyed non-uniform bone scale. Used by scripts/dcc/check.py (the
Blender-authored character of the DCC check) and tests/io/test_usd_skel_read_blender.py.
"""

import sys

import bpy

out, scale_key = sys.argv[-2], sys.argv[-1] == "1"
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps = 24
scene.frame_start, scene.frame_end = 1, 12
arm_data = bpy.data.armatures.new("Rig")
arm = bpy.data.objects.new("Rig", arm_data)
scene.collection.objects.link(arm)
arm.location = (0.5, -1.0, 0.25)
arm.rotation_euler = (0.3, 0.0, 0.6)
arm.scale = (0.5, 0.5, 0.5)
bpy.context.view_layer.objects.active = arm
bpy.ops.object.mode_set(mode="EDIT")
names = ["Root", "Mid", "Tip"]
heads = [(0, 0, 0), (0.1, 0.2, 1.0), (0.0, -0.2, 2.0)]
tails = [(0.1, 0.2, 1.0), (0.0, -0.2, 2.0), (0.2, 0.0, 3.0)]
prev = None
for k in range(3):
    b = arm_data.edit_bones.new(names[k])
    b.head, b.tail, b.roll = heads[k], tails[k], 0.4 * (k + 1)
    if prev is not None:
        b.parent, b.use_connect = prev, True
    prev = b
bpy.ops.object.mode_set(mode="OBJECT")
bpy.ops.mesh.primitive_cylinder_add(vertices=8, radius=0.3, depth=3.0, location=(0, 0, 1.5), end_fill_type="NGON")
body = bpy.context.active_object
body.name = "Body"
groups = [body.vertex_groups.new(name=n) for n in names]
for v in body.data.vertices:
    f = min(max((body.matrix_world @ v.co).z, 0.0), 2.0 - 1e-6)
    a = int(f)
    groups[a].add([v.index], 1.0 - (f - a), "REPLACE")
    groups[a + 1].add([v.index], f - a, "REPLACE")
body.parent = arm
body.matrix_parent_inverse = arm.matrix_world.inverted()
body.modifiers.new("Armature", "ARMATURE").object = arm
keys = (
    (1, (0, 0, 0), (0, 0, 0), (1, 1, 1)),
    (6, (0.6, 0.2, 0.4), (0.1, 0.2, 0.0), (1, 1.5, 0.8)),
    (12, (-0.4, 0.9, 0.1), (0.0, 0.3, -0.1), (1, 1, 1)),
)
for frame, rot, loc, sc in keys:
    for k, n in enumerate(names):
        p = arm.pose.bones[n]
        p.rotation_mode = "XYZ"
        p.rotation_euler = tuple(r * (k + 1) * 0.7 for r in rot)
        p.keyframe_insert("rotation_euler", frame=frame)
        if k == 0:
            p.location = loc
            p.keyframe_insert("location", frame=frame)
        if k == 1 and scale_key:
            p.scale = sc
            p.keyframe_insert("scale", frame=frame)
bpy.ops.wm.usd_export(filepath=out, export_animation=True, export_armatures=True, export_normals=True)
