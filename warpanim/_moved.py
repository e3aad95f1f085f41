"""Old module paths of the layout redesign, kept working for one release with a DeprecationWarning.

``import warpanim.sim.eulerian_solver`` (and ``from warpanim.kernels import sph_common``) find
the module at its new path through a finder on ``sys.meta_path``; a package that replaced a
module of the same name (``warpanim.sim.sph``, formerly one module) answers the old module's
other names through its ``__getattr__``. Each old path warns once, naming the new one.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings

MOVED = {
    "warpanim.kernels.anim": "warpanim.kernels.anim.blend",
    "warpanim.kernels.body_forces": "warpanim.kernels.sim.rigid.forces",
    "warpanim.kernels.channel": "warpanim.kernels.anim.channel",
    "warpanim.kernels.cloth": "warpanim.kernels.sim.particles.colliders",
    "warpanim.kernels.collide": "warpanim.kernels.sim.rigid.collide",
    "warpanim.kernels.collide_broad": "warpanim.kernels.sim.rigid.broad",
    "warpanim.kernels.contact": "warpanim.kernels.sim.particles.constraints",
    "warpanim.kernels.contact_solve": "warpanim.kernels.sim.rigid.contact",
    "warpanim.kernels.dfsph": "warpanim.kernels.sim.sph.dfsph",
    "warpanim.kernels.dofmap": "warpanim.kernels.rig.dofmap",
    "warpanim.kernels.emit": "warpanim.kernels.sim.particles.emitter",
    "warpanim.kernels.eulerian_advect": "warpanim.kernels.sim.grid.advect",
    "warpanim.kernels.eulerian_diffuse": "warpanim.kernels.sim.grid.diffuse",
    "warpanim.kernels.eulerian_forces": "warpanim.kernels.sim.grid.forces",
    "warpanim.kernels.eulerian_grid": "warpanim.kernels.sim.grid.mac",
    "warpanim.kernels.eulerian_mg": "warpanim.kernels.sim.grid.multigrid",
    "warpanim.kernels.eulerian_obstacle": "warpanim.kernels.sim.grid.obstacle",
    "warpanim.kernels.eulerian_ops": "warpanim.kernels.sim.grid.ops",
    "warpanim.kernels.eulerian_pcg": "warpanim.kernels.sim.grid.pcg",
    "warpanim.kernels.eulerian_project": "warpanim.kernels.sim.grid.project",
    "warpanim.kernels.eulerian_raymarch": "warpanim.kernels.render.volume",
    "warpanim.kernels.eulerian_wind": "warpanim.kernels.sim.coupling.grid_wind",
    "warpanim.kernels.forces": "warpanim.kernels.sim.particles.forces",
    "warpanim.kernels.gait": "warpanim.kernels.gait.walker",
    "warpanim.kernels.ik": "warpanim.kernels.ik.solve",
    "warpanim.kernels.ik_ccd": "warpanim.kernels.ik.ccd",
    "warpanim.kernels.ik_common": "warpanim.kernels.ik.common",
    "warpanim.kernels.implicit": "warpanim.kernels.sim.particles.implicit",
    "warpanim.kernels.joint_block": "warpanim.kernels.sim.rigid.joint_block",
    "warpanim.kernels.mc_tables": "warpanim.kernels.sim.geometry.mc_tables",
    "warpanim.kernels.neighbors": "warpanim.kernels.sim.sph.neighbors",
    "warpanim.kernels.parallel": "warpanim.kernels.parallel.native",
    "warpanim.kernels.particles": "warpanim.kernels.sim.particles.integrators",
    "warpanim.kernels.pcisph": "warpanim.kernels.sim.sph.pcisph",
    "warpanim.kernels.primitives": "warpanim.kernels.sim.geometry.primitives",
    "warpanim.kernels.rigid": "warpanim.kernels.sim.rigid.bodies",
    "warpanim.kernels.rigid_collide": "warpanim.kernels.sim.coupling.body_colliders",
    "warpanim.kernels.rigid_shapes": "warpanim.kernels.sim.rigid.shapes",
    "warpanim.kernels.skeleton": "warpanim.kernels.rig.skeleton",
    "warpanim.kernels.skin": "warpanim.kernels.rig.skin",
    "warpanim.kernels.skin_dq": "warpanim.kernels.rig.skin_dq",
    "warpanim.kernels.sph": "warpanim.kernels.sim.sph.fluid",
    "warpanim.kernels.sph_common": "warpanim.kernels.sim.sph.common",
    "warpanim.kernels.sph_rigid": "warpanim.kernels.sim.coupling.sph_rigid",
    "warpanim.kernels.statemachine": "warpanim.kernels.anim.statemachine",
    "warpanim.kernels.surface": "warpanim.kernels.sim.geometry.surface",
    "warpanim.kernels.two_bone": "warpanim.kernels.ik.two_bone",
    "warpanim.sim.aero": "warpanim.sim.cloth.aero",
    "warpanim.sim.body_forces": "warpanim.sim.rigid.forces",
    "warpanim.sim.cloth": "warpanim.sim.cloth.cloth",
    "warpanim.sim.collide": "warpanim.sim.rigid.collide",
    "warpanim.sim.colliders": "warpanim.sim.particles.colliders",
    "warpanim.sim.constraints": "warpanim.sim.particles.constraints",
    "warpanim.sim.contact": "warpanim.sim.rigid.contact",
    "warpanim.sim.dfsph": "warpanim.sim.sph.dfsph",
    "warpanim.sim.emitter": "warpanim.sim.particles.emitter",
    "warpanim.sim.eulerian": "warpanim.sim.grid.model",
    "warpanim.sim.eulerian_forces": "warpanim.sim.grid.forces",
    "warpanim.sim.eulerian_ops": "warpanim.sim.grid.ops",
    "warpanim.sim.eulerian_pcg": "warpanim.sim.grid.pcg",
    "warpanim.sim.eulerian_solver": "warpanim.sim.grid.solver",
    "warpanim.sim.field_wind": "warpanim.sim.coupling.grid_wind",
    "warpanim.sim.forces": "warpanim.sim.particles.forces",
    "warpanim.sim.hair": "warpanim.sim.cloth.hair",
    "warpanim.sim.implicit": "warpanim.sim.particles.implicit",
    "warpanim.sim.integrators": "warpanim.sim.particles.integrators",
    "warpanim.sim.joints": "warpanim.sim.rigid.joints",
    "warpanim.sim.mass": "warpanim.sim.rigid.mass",
    "warpanim.sim.neighbors": "warpanim.sim.sph.neighbors",
    "warpanim.sim.nozzle": "warpanim.sim.particles.nozzle",
    "warpanim.sim.particles": "warpanim.sim.particles.system",
    "warpanim.sim.pcisph": "warpanim.sim.sph.pcisph",
    "warpanim.sim.primitives": "warpanim.sim.geometry.primitives",
    "warpanim.sim.ragdoll": "warpanim.sim.rigid.ragdoll",
    "warpanim.sim.rigid": "warpanim.sim.rigid.bodies",
    "warpanim.sim.sph": "warpanim.sim.sph.fluid",
    "warpanim.sim.sph_kernels": "warpanim.sim.sph.smoothing",
    "warpanim.sim.sph_rigid": "warpanim.sim.coupling.sph_rigid",
    "warpanim.sim.surface": "warpanim.sim.geometry.surface",
}
# old modules whose name is now a package (served by the package's __getattr__, not the finder)
PACKAGES = frozenset(
    {
        "warpanim.kernels.anim",
        "warpanim.kernels.gait",
        "warpanim.kernels.ik",
        "warpanim.kernels.parallel",
        "warpanim.sim.cloth",
        "warpanim.sim.particles",
        "warpanim.sim.rigid",
        "warpanim.sim.sph",
    }
)
_warned: set[str] = set()


def _warn(old: str, new: str) -> None:
    if old not in _warned:
        _warned.add(old)
        warnings.warn(f"{old} moved to {new}; the old path goes in the next release", DeprecationWarning, stacklevel=3)


class _Alias(importlib.abc.Loader):
    def __init__(self, new: str):
        self.new = new

    def create_module(self, spec):
        _warn(spec.name, self.new)
        return importlib.import_module(self.new)

    def exec_module(self, module) -> None:
        """Nothing to run: ``create_module`` returned the new module, already executed."""


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        new = MOVED.get(name)
        if new is None or name in PACKAGES:
            return None
        return importlib.machinery.ModuleSpec(name, _Alias(new))


def install() -> None:
    if not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())


def old_module_attr(package: str, name: str):
    """``package.name`` where ``package`` replaced a module of the same name: the old module's
    attribute from its new home, with a DeprecationWarning; AttributeError otherwise."""
    new = MOVED.get(package)
    if new is not None and not name.startswith("__"):
        mod = importlib.import_module(new)
        if hasattr(mod, name):
            _warn(f"{package}.{name}", f"{new}.{name}")
            return getattr(mod, name)
    raise AttributeError(f"module {package!r} has no attribute {name!r}")
