"""Scenes: a configured simulation that yields frames into a USD cache.

A scene module in ``scenes/`` (installed as ``warpanim.scenes``) defines a
``Config`` dataclass deriving from :class:`SceneConfig` and
``build(cfg) -> Scene``. :func:`run_scene` drives any scene.
"""

from __future__ import annotations

import abc
import contextlib
import dataclasses
import importlib
import importlib.util
import math
import pkgutil
import re
import types
import typing
from pathlib import Path

from .errors import ConfigError, SimulationError

FLOAT32_MAX = 3.4028234663852886e38


@dataclasses.dataclass
class SceneConfig:
    """Settings every scene has.

    frames: count (>= 1); fps: frames/s (> 0); substeps per frame (>= 1, or 0
    where the scene's default is 0: from its stability limit); device: ``cpu``,
    ``cuda`` or ``cuda:N`` (None: the default device); seed (>= 0);
    max_substeps: the substep budget per frame, above which a run stops before
    it starts instead of crawling (a stiff spring can ask for 100k a frame).

    Every field of a scene's ``Config`` is checked by :func:`check_config`
    from its annotation (finite numbers within float32, integers, booleans,
    strings, tuples of numbers); a field may add ``metadata={"min": a, "max": b,
    "choices": (...)}`` for a range or a set of values.
    """

    frames: int = 120  # frames to write; frame 0 is the initial state
    fps: float = 24.0  # frames per second of the cache, frames/s
    substeps: int = 8  # simulation steps per frame
    device: str | None = None  # cpu, cuda or cuda:N; None: cuda:0 when present, else cpu
    seed: int = 0  # random seed (emitters, jitter, layouts)
    max_substeps: int = 4096  # substep budget per frame; a run asking for more stops before it starts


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
    ``NAME.partial.EXT`` (the output path itself is never half-written); any
    exception leaving here carries ``partial`` (that path, or None) and
    ``frames_kept``. The configuration, the substep budget and the output path
    are checked before the file is opened.
    """
    check_config(scene.cfg)
    frames = scene.cfg.frames if frames is None else frames
    if not isinstance(frames, int) or isinstance(frames, bool) or frames < 1:
        raise ConfigError(f"frames: must be an integer >= 1, got {frames!r}")
    check_substep_budget(scene)
    from .io.atomic import check_output, raise_if_interrupted
    from .io.usd_cache import FORMATS, UsdCache  # usd-core only where files are written

    check_output(out, FORMATS, what="output")
    it = range(frames)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc=scene.name, unit="frame")
    cache = UsdCache(out, fps=scene.cfg.fps)
    try:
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
                raise_if_interrupted()  # a signal whose exception Python dropped (raised in a __del__)
                if f == min(1, frames - 1) and on_first_step is not None:
                    on_first_step()
    except BaseException as exc:
        with contextlib.suppress(AttributeError, TypeError):  # an exception type without a __dict__
            exc.partial = cache.partial  # where the complete frames went (None: no frame was complete)
            exc.frames_kept = 0 if cache.last_frame is None else cache.last_frame + 1
        raise
    return cache.path


def check_substep_budget(scene: Scene) -> None:
    """Refuse a scene whose substeps per frame (``scene.substeps`` when it chose them, else
    ``cfg.substeps``) exceed ``cfg.max_substeps``: such a run would take hours, not minutes."""
    cfg = scene.cfg
    n = getattr(scene, "substeps", None) or cfg.substeps
    budget = getattr(cfg, "max_substeps", None)
    if budget is not None and isinstance(n, int) and n > budget:
        raise ConfigError(
            f"{scene.name}: {n} substeps a frame exceed the budget max_substeps={budget}; "
            "use fewer substeps (or softer springs) or raise it with --set max_substeps=N"
        )


# -- configuration ---------------------------------------------------------------
_CUDA = re.compile(r"cuda(?::(\d+))?")


def check_device(device) -> None:
    """Refuse a device that is not ``cpu``, ``cuda`` or ``cuda:N`` of an existing GPU."""
    if device is None or device == "cpu":
        return
    m = _CUDA.fullmatch(device) if isinstance(device, str) else None
    if m is None:
        raise ConfigError(f"device={device!r}: expected cpu, cuda or cuda:N")
    import warp as wp

    wp.init()
    count = wp.get_cuda_device_count()
    k = int(m.group(1) or 0)
    if k >= count:
        have = f"CUDA devices cuda:0..cuda:{count - 1}" if count else "no CUDA device"
        raise ConfigError(f"device={device}: this machine has {have}; use cpu")


def _split_optional(kind):
    """``(inner, optional)`` for ``X | None`` / ``Optional[X]``; ``(kind, False)`` otherwise."""
    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        rest = [a for a in typing.get_args(kind) if a is not type(None)]
        if len(rest) == 1:
            return rest[0], len(rest) < len(typing.get_args(kind))
    return kind, False


def _tuple_items(kind, n: int) -> list:
    """The element annotation of each of ``n`` values of a tuple annotation (numbers if bare)."""
    args = typing.get_args(kind)
    if not args:
        return [float] * n
    if args[-1] is Ellipsis:
        return [args[0]] * n
    return list(args)


def _check_value(name: str, value, kind, meta) -> object:
    """Refuse ``value`` unless it fits the annotation ``kind`` (and ``meta``'s min/max/choices)."""
    kind, optional = _split_optional(kind)
    if value is None and optional:
        return None
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{name}={value!r}: expected true or false")
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{name}={value!r}: expected an integer")
    elif kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{name}={value!r}: expected a number")
        if not math.isfinite(value):
            raise ConfigError(f"{name}={value}: must be a finite number")
        if abs(value) > FLOAT32_MAX:
            raise ConfigError(f"{name}={value:g}: overflows float32, the device precision")
    elif kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{name}={value!r}: expected a string")
    elif kind is tuple or typing.get_origin(kind) is tuple:
        if not isinstance(value, (tuple, list)):
            raise ConfigError(f"{name}={value!r}: expected a tuple")
        items = _tuple_items(kind, len(value))
        if len(items) != len(value):
            raise ConfigError(f"{name}={value!r}: expected {len(items)} values, got {len(value)}")
        for k, (v, sub) in enumerate(zip(value, items)):
            _check_value(f"{name}[{k}]", v, sub, {})
    if "choices" in meta and value not in meta["choices"]:
        raise ConfigError(f"{name}={value!r}: expected one of {', '.join(map(str, meta['choices']))}")
    if "min" in meta and value < meta["min"]:
        raise ConfigError(f"{name}={value!r}: must be >= {meta['min']}")
    if "max" in meta and value > meta["max"]:
        raise ConfigError(f"{name}={value!r}: must be <= {meta['max']}")
    return value


def config_types(cfg) -> dict:
    """Each field's resolved annotation (``from __future__ import annotations`` leaves strings)."""
    try:
        return typing.get_type_hints(type(cfg))
    except Exception:  # noqa: BLE001 - an annotation that cannot be resolved is then checked by value only
        return {}


def check_config(cfg: SceneConfig) -> SceneConfig:
    """Check every field of a scene's ``Config`` by its annotation, then the settings every scene has.

    Raises :class:`ConfigError` naming the field and value. Runs before a
    scene is built or any file is opened, so a bad value costs nothing.
    """
    if not dataclasses.is_dataclass(cfg):
        raise ConfigError(f"{type(cfg).__name__}: a scene Config must be a dataclass")
    hints = config_types(cfg)
    for f in dataclasses.fields(cfg):
        kind = hints.get(f.name)
        if kind is not None:
            _check_value(f.name, getattr(cfg, f.name), kind, f.metadata)
    if cfg.frames < 1:
        raise ConfigError(f"frames={cfg.frames}: must be >= 1")
    if not cfg.fps > 0:
        raise ConfigError(f"fps={cfg.fps}: must be > 0")
    default = next((f.default for f in dataclasses.fields(cfg) if f.name == "substeps"), None)
    if cfg.substeps < (0 if default == 0 else 1):
        auto = " (0 picks them from the stability limit)" if default == 0 else ""
        raise ConfigError(f"substeps={cfg.substeps}: must be >= {0 if default == 0 else 1}{auto}")
    if cfg.max_substeps < 1:
        raise ConfigError(f"max_substeps={cfg.max_substeps}: must be >= 1")
    if cfg.substeps > cfg.max_substeps:
        raise ConfigError(
            f"substeps={cfg.substeps}: more than the budget max_substeps={cfg.max_substeps} a frame "
            "(raise it with --set max_substeps=N if you mean it)"
        )
    if cfg.seed < 0:
        raise ConfigError(f"seed={cfg.seed}: must be >= 0")
    check_device(cfg.device)
    return cfg


_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


def _convert(name: str, text: str, kind):
    """Parse ``--set name=text`` for a field annotated ``kind``; the value is then checked by :func:`check_config`."""
    inner, optional = _split_optional(kind)
    if optional and text.lower() == "none":
        return None
    try:
        if inner is bool:
            if text.lower() in _TRUE + _FALSE:
                return text.lower() in _TRUE
            raise ValueError(text)
        if inner is int:
            return int(text)
        if inner is float:
            return float(text)
        if inner is str:
            return text
        if inner is tuple or typing.get_origin(inner) is tuple:
            parts = [t.strip() for t in text.split(",")]
            items = _tuple_items(inner, len(parts))
            return tuple(_convert(f"{name}[{k}]", t, sub) for k, (t, sub) in enumerate(zip(parts, items)))
    except ValueError:
        want = {bool: "bool (true or false)", int: "int", float: "float"}.get(inner, str(inner))
        raise ConfigError(f"--set {name}={text}: expected {want}") from None
    raise ConfigError(f"--set {name}: unsupported setting type {kind}")


def apply_overrides(cfg: SceneConfig, pairs) -> SceneConfig:
    """Return ``cfg`` with ``key=value`` strings applied; unknown keys are an error."""
    fields = {f.name: f for f in dataclasses.fields(cfg)}
    hints = config_types(cfg)
    changes = {}
    for pair in pairs or ():
        if "=" not in pair:
            raise ConfigError(f"--set {pair}: expected key=value")
        key, text = pair.split("=", 1)
        key = key.strip()
        if key not in fields:
            raise ConfigError(f"--set {key}: unknown setting; this scene has {', '.join(sorted(fields))}")
        changes[key] = _convert(key, text.strip(), hints.get(key, fields[key].type))
        _check_value(f"--set {key}", changes[key], hints.get(key, fields[key].type), fields[key].metadata)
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
