"""Scenes: a configured simulation that yields frames into a USD cache.

A scene module in ``scenes/`` (installed as ``warpanim.scenes``) defines a
``Config`` dataclass deriving from :class:`SceneConfig` and
``build(cfg) -> Scene``. :func:`run_scene` drives any scene.
"""

from __future__ import annotations

import abc
import dataclasses
import importlib
import importlib.util
import pkgutil
from pathlib import Path

from .errors import ConfigError, SimulationError


@dataclasses.dataclass
class SceneConfig:
    """Settings every scene has. frames: count; fps: frames/s; substeps per frame."""

    frames: int = 120
    fps: float = 24.0
    substeps: int = 8
    device: str | None = None
    seed: int = 0


class Scene(abc.ABC):
    """A simulation with a fixed set of USD prims.

    ``define(cache)`` creates the prims and static geometry, ``advance(frame)``
    steps the simulation from ``frame - 1`` to ``frame``, and
    ``write(cache, frame)`` samples the state into the cache.
    """

    name = "scene"

    def __init__(self, cfg: SceneConfig):
        self.cfg = cfg

    @property
    def frame_dt(self) -> float:
        return 1.0 / self.cfg.fps

    @abc.abstractmethod
    def define(self, cache) -> None:
        """Create this scene's prims in ``cache``."""

    @abc.abstractmethod
    def advance(self, frame: int) -> None:
        """Simulate from ``frame - 1`` to ``frame``."""

    @abc.abstractmethod
    def write(self, cache, frame: int) -> None:
        """Write the state at ``frame`` to ``cache``."""


def run_scene(scene: Scene, out, frames: int | None = None, progress: bool = False, on_first_step=None) -> Path:
    """Run ``scene`` for ``frames`` frames (default ``cfg.frames``) into the USD file ``out``.

    Frame 0 is the initial state; ``on_first_step`` is called once the first
    simulated frame (frame 1, or 0 for a one-frame run) is written. A :class:`SimulationError` is re-raised with
    the frame added, after the frames written so far are kept as
    ``NAME.partial.EXT`` (the output path itself is never half-written).
    """
    frames = scene.cfg.frames if frames is None else frames
    if frames < 1:
        raise ConfigError(f"frames: must be >= 1, got {frames}")
    it = range(frames)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc=scene.name, unit="frame")
    from .io.usd_cache import UsdCache  # usd-core only where files are written

    cache = UsdCache(out, fps=scene.cfg.fps)
    with cache:
        scene.define(cache)
        for f in it:
            if f:
                try:
                    scene.advance(f)
                except SimulationError as exc:
                    raise SimulationError(f"frame {f}: {exc}", step=exc.step, index=exc.index) from None
            scene.write(cache, f)
            cache.end_frame(f)
            if f == min(1, frames - 1) and on_first_step is not None:
                on_first_step()
    return cache.path


# -- configuration ---------------------------------------------------------------
def _convert(name: str, text: str, kind):
    try:
        if kind in (int, "int"):
            return int(text)
        if kind in (float, "float"):
            return float(text)
        if kind in (bool, "bool"):
            low = text.lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError(text)
        if kind in (str, "str", "str | None"):
            return None if text.lower() == "none" else text
        if str(kind).startswith("tuple"):
            return tuple(float(t) for t in text.split(","))
    except ValueError:
        raise ConfigError(f"--set {name}={text}: expected {kind if isinstance(kind, str) else kind.__name__}") from None
    raise ConfigError(f"--set {name}: unsupported setting type {kind}")


def apply_overrides(cfg: SceneConfig, pairs) -> SceneConfig:
    """Return ``cfg`` with ``key=value`` strings applied; unknown keys are an error."""
    fields = {f.name: f for f in dataclasses.fields(cfg)}
    changes = {}
    for pair in pairs or ():
        if "=" not in pair:
            raise ConfigError(f"--set {pair}: expected key=value")
        key, text = pair.split("=", 1)
        key = key.strip()
        if key not in fields:
            raise ConfigError(f"--set {key}: unknown setting; this scene has {', '.join(sorted(fields))}")
        changes[key] = _convert(key, text.strip(), fields[key].type)
    return dataclasses.replace(cfg, **changes)


# -- discovery -------------------------------------------------------------------
def scene_names() -> list[str]:
    """Names of the scenes shipped in ``warpanim.scenes``."""
    from . import scenes

    return sorted(m.name for m in pkgutil.iter_modules(scenes.__path__) if not m.name.startswith("_"))


def load_scene_module(name_or_path: str):
    """Import a shipped scene by name, or any scene module by file path."""
    p = Path(name_or_path)
    if p.suffix == ".py":
        if not p.is_file():
            raise ConfigError(f"{p}: no such scene file")
        spec = importlib.util.spec_from_file_location(f"warpanim_scene_{p.stem}", p)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
    else:
        if name_or_path not in scene_names():
            raise ConfigError(f"unknown scene {name_or_path!r}; available: {', '.join(scene_names())}")
        mod = importlib.import_module(f"warpanim.scenes.{name_or_path}")
    if not hasattr(mod, "build") or not hasattr(mod, "Config"):
        raise ConfigError(f"{name_or_path}: a scene module needs Config and build(cfg)")
    return mod
