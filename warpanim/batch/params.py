"""Sweep parameters: ``--param`` specs, their Cartesian product, and the jobs' ids.

A spec is ``key=v1,v2,...`` (a list; ``;`` separates values instead when a
value holds commas, as a tuple setting's ``x,y,z`` does) or ``key=a:b:n``
(``n`` evenly spaced numbers from ``a`` to ``b``, both included, as
``numpy.linspace``). Values stay text until :func:`plan_jobs` converts and
checks them against the scene's ``Config`` exactly as ``warpanim run --set``
does (:func:`warpanim.scene.apply_overrides`, :func:`warpanim.scene.check_config`),
so an unknown key or a bad value is refused before any job starts.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
from pathlib import Path

from ..errors import ConfigError

_SAFE = re.compile(r"[^A-Za-z0-9.+-]+")


@dataclasses.dataclass(frozen=True)
class Job:
    """One scene variant: ``sets`` are its ``--set key=value`` texts, ``params`` the checked values."""

    id: str
    sets: tuple[str, ...]
    params: dict
    output: str
    frames: int


def _number_text(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 2**53 else repr(float(x))


def parse_param(spec) -> tuple[str, list[str]]:
    """``"key=v1,v2"`` / ``"key=a:b:n"`` -> ``(key, [value texts])``; a ``(key, values)`` pair passes through
    (values a list of numbers/strings/tuples, or one spec string)."""
    if isinstance(spec, tuple) and len(spec) == 2:
        key, values = spec
        if isinstance(values, str):
            return parse_param(f"{key}={values}")
        values = list(values) if isinstance(values, (list, tuple, range)) else [values]
        texts = []
        for v in values:
            if isinstance(v, bool):
                texts.append("true" if v else "false")
            elif isinstance(v, (int, float)):
                texts.append(_number_text(v))
            elif isinstance(v, (tuple, list)):
                texts.append(",".join(_number_text(x) if isinstance(x, (int, float)) else str(x) for x in v))
            else:
                texts.append(str(v))
        return _checked(str(key), texts, f"{key}={values!r}")
    text = str(spec)
    if "=" not in text:
        raise ConfigError(f"--param {text}: expected key=v1,v2,... or key=start:stop:count")
    key, rest = (s.strip() for s in text.split("=", 1))
    if not key:
        raise ConfigError(f"--param {text}: missing the setting's name before '='")
    if not rest:
        raise ConfigError(f"--param {text}: no values after '='")
    if ":" in rest and "," not in rest and ";" not in rest:
        parts = rest.split(":")
        if len(parts) != 3:
            raise ConfigError(f"--param {text}: a range is start:stop:count (three numbers)")
        try:
            a, b = float(parts[0]), float(parts[1])
            n = int(parts[2])
        except ValueError:
            raise ConfigError(f"--param {text}: a range is start:stop:count, e.g. 2:10:5") from None
        if not (math.isfinite(a) and math.isfinite(b)):
            raise ConfigError(f"--param {text}: start and stop must be finite numbers")
        if n < 1:
            raise ConfigError(f"--param {text}: count must be >= 1, got {n}")
        if n == 1 and a != b:
            raise ConfigError(f"--param {text}: count 1 needs start == stop")
        values = [_number_text(a + (b - a) * k / (n - 1)) if n > 1 else _number_text(a) for k in range(n)]
        return _checked(key, values, text)
    sep = ";" if ";" in rest else ","
    return _checked(key, [v.strip() for v in rest.split(sep)], text)


def _checked(key: str, values: list[str], text: str) -> tuple[str, list[str]]:
    if any(v == "" for v in values):
        raise ConfigError(f"--param {text}: an empty value")
    if len(set(values)) != len(values):
        dup = next(v for v in values if values.count(v) > 1)
        raise ConfigError(f"--param {text}: the value {dup} is repeated")
    return key, values


def job_id(pairs) -> str:
    """A file-name-safe id from ``(key, text)`` pairs: ``wind=2.5 seed=1`` -> ``wind-2.5_seed-1``."""
    return "_".join(f"{k}-{_SAFE.sub('~', v).strip('~') or '~'}" for k, v in pairs) or "job"


def expand(params, seeds: int | None = None) -> list[list[tuple[str, str]]]:
    """The Cartesian product of the parameters (and ``seed=0..seeds-1``), first parameter slowest."""
    axes = [parse_param(p) for p in params]
    keys = [k for k, _ in axes]
    if len(set(keys)) != len(keys):
        dup = next(k for k in keys if keys.count(k) > 1)
        raise ConfigError(f"--param {dup}: given twice; list all its values in one --param")
    if seeds is not None:
        if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
            raise ConfigError(f"--seeds {seeds!r}: must be an integer >= 1")
        if "seed" in keys:
            raise ConfigError("--seeds and --param seed=... both set the seed; use one")
        axes.append(("seed", [str(s) for s in range(seeds)]))
    return [list(zip([k for k, _ in axes], combo)) for combo in itertools.product(*[v for _, v in axes])]


def plan_jobs(mod, params, out_dir, seeds=None, sets=(), overrides=None) -> list[Job]:
    """Every job of a sweep of scene module ``mod``, each checked as ``warpanim run --set`` checks it.

    ``sets`` are ``key=value`` texts every job gets; ``overrides`` sets
    ``frames``/``fps``/``substeps``/``device`` (the ``run`` flags) on every job.
    Raises :class:`~warpanim.errors.ConfigError` naming the job and setting.
    """
    from ..io.atomic import check_output
    from ..scene import apply_overrides, check_config

    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise ConfigError(f"--out {out_dir}: is a file, not a folder")
    base = [str(s) for s in sets or ()]
    swept = {p.split("=", 1)[0].strip() for p in base if "=" in p}
    jobs, seen = [], set()
    for pairs in expand(params, seeds):
        clash = swept & {k for k, _ in pairs}
        if clash:
            raise ConfigError(f"--set {sorted(clash)[0]}: also swept by --param; give it in one place")
        job_sets = tuple(base + [f"{k}={v}" for k, v in pairs])
        jid = job_id(pairs)
        try:
            cfg = apply_overrides(mod.Config(), job_sets)
            for key, val in (overrides or {}).items():
                if val is not None:
                    setattr(cfg, key, val)
            check_config(cfg)
        except ConfigError as exc:
            raise ConfigError(f"--param {' '.join(f'{k}={v}' for k, v in pairs)}: {exc}") from None
        if jid in seen:
            raise ConfigError(f"--param: two jobs map to the file name {jid}.usdc; use distinct values")
        seen.add(jid)
        out = out_dir / f"{jid}.usdc"
        check_output(out, (".usdc",))
        values = {k: getattr(cfg, k) for k, _ in pairs}
        values = {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}
        jobs.append(Job(jid, job_sets, values, str(out), int(cfg.frames)))
    return jobs
