"""Rigid-body shape type constants (the contract between the body model and the
collision code): ``shape_type[i]`` of a :class:`~warpanim.sim.rigid.bodies.RigidBodyModel`.

Sizes (``shape_size[i]``, metres, body frame = centre of mass with principal axes):
sphere ``(r, 0, 0)``; box half-extents ``(hx, hy, hz)``; capsule ``(r, half_height, 0)``
and cylinder ``(r, half_height, 0)`` with their axis along body +y; a mesh's
vertices are in the body frame (``shape_mesh[i]`` is its ``wp.Mesh`` id).
"""

import warp as wp

SPHERE = wp.constant(0)
BOX = wp.constant(1)
CAPSULE = wp.constant(2)
CYLINDER = wp.constant(3)
MESH = wp.constant(4)

NAMES = {0: "sphere", 1: "box", 2: "capsule", 3: "cylinder", 4: "mesh"}
