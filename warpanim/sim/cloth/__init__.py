"""Cloth and hair: spring-damper meshes, aerodynamic triangles and wind (CSE169 review, "Cloth")."""

from .aero import AeroTriangles, ConstantWind, FieldWind, GustWind
from .cloth import ClothMesh, check_step, make_cloth, stability_limit
from .hair import make_hair

__all__ = [
    "AeroTriangles",
    "ClothMesh",
    "ConstantWind",
    "FieldWind",
    "GustWind",
    "check_step",
    "make_cloth",
    "make_hair",
    "stability_limit",
]


def __getattr__(name):  # the old module warpanim.sim.cloth: its other names, with a DeprecationWarning
    from ..._moved import old_module_attr

    return old_module_attr(__name__, name)
