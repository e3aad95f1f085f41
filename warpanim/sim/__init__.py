"""Physics on one simulation core (:mod:`warpanim.sim.core`: Model, State, Solver, System), one
folder per domain: :mod:`~warpanim.sim.particles`, :mod:`~warpanim.sim.cloth`,
:mod:`~warpanim.sim.rigid`, :mod:`~warpanim.sim.sph`, :mod:`~warpanim.sim.grid`,
:mod:`~warpanim.sim.geometry` and :mod:`~warpanim.sim.coupling` (the only one that joins two).

The public names are listed once, in :mod:`warpanim` (``warpanim.ParticleSystem``);
``warpanim.sim.<name>`` resolves the same names.
"""


def __getattr__(name: str):
    import importlib

    import warpanim

    if name in ("particles", "cloth", "rigid", "sph", "grid", "geometry", "coupling", "core"):
        return importlib.import_module(f"{__name__}.{name}")
    if name in warpanim.EXPORTS and warpanim.EXPORTS[name].startswith("warpanim.sim."):
        return getattr(warpanim, name)
    raise AttributeError(f"module 'warpanim.sim' has no attribute {name!r}")
