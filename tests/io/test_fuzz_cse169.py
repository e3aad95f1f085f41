"""A seeded, time-bounded fuzzer for the course-format readers (.skel, .skin, .anim, .morph).

Each example mutates a real course file (or, without ``../shared``, a small
built-in file of the same format) at the token or byte level, or builds a
random token stream from the format's own vocabulary, and reads it. The
reader must either succeed or raise a :class:`~warpanim.errors.ParseError`
(a ``WarpanimError``) whose message starts ``file:line:`` with a line inside
the file; any other exception, or an example slower than ``SLOW_S``, fails.

The suite runs a bounded number of examples per format (about 15 s in all on
an idle machine); ``scripts/fuzz`` runs the same engine for a long campaign.
The same seed gives the same examples.
"""

from __future__ import annotations

import math
import os
import random
import re
import time
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from warpanim.errors import ParseError

SLOW_S = 5.0  # one example slower than this counts as a hang

# -- seed corpus -------------------------------------------------------------------
MINI_SKEL = """balljoint root {
\toffset 0 1 0
\tboxmin -0.1 -0.1 -0.1
\tboxmax 0.1 0.1 0.1
\trotxlimit -1 1
\tpose 0 0 0
\tballjoint tip {
\t\toffset 0 1 0
\t\tpose 0.1 0 0
\t}
}
"""
MINI_SKIN = """positions 4 {
0 0 0
1 0 0
0 1 0
0 0 1
}
normals 4 {
0 0 1
0 0 1
0 0 1
1 0 0
}
skinweights 4 {
1 0 1
1 1 1
2 0 0.5 1 0.5
1 1 1
}
triangles 2 {
0 1 2
0 2 3
}
bindings 2 {
matrix {
1 0 0
0 1 0
0 0 1
0 -1 0
}
matrix {
1 0 0
0 1 0
0 0 1
0 -2 0
}
}
"""
MINI_MORPH = """positions 2 {
1 1.1 0 0
3 0 0 1.2
}
normals 1 {
1 0 0 1
}
"""
MINI_ANIM = """animation {
\trange 0 2
\tnumchannels 2
\tchannel {
\t\textrapolate constant cycle
\t\tkeys 2 {
\t\t\t0 0 smooth smooth
\t\t\t1 1 linear 0.5
\t\t}
\t}
\tchannel {
\t\textrapolate cycle_offset bounce
\t\tkeys 1 {
\t\t\t0.5 2 flat flat
\t\t}
\t}
}
"""

VOCAB = {
    "skel": ["balljoint", "joint", "offset", "boxmin", "boxmax", "pose", "rotxlimit", "rotylimit", "rotzlimit"],
    "skin": [
        "positions",
        "normals",
        "texcoords",
        "skinweights",
        "triangles",
        "bindings",
        "matrix",
        "material",
        "texture",
    ],
    "morph": ["positions", "normals"],
    "anim": ["animation", "range", "numchannels", "channel", "extrapolate", "keys", "constant", "cycle", "smooth"],
}
NASTY = [
    "nan", "-nan", "inf", "-inf", "1e39", "-1e39", "1e400", "0", "-1", "1.5", "2147483648", "-2147483649",
    "99999999999999999999", "1e9", "{", "}", "{}", "0x10", "1_000", "\ufeff", "é", "\x00", "",
]  # fmt: skip


@dataclass
class Target:
    """One reader and the file it reads (``base`` bytes), with whatever it binds to."""

    kind: str
    name: str
    base: bytes
    read: object  # callable(path)


@dataclass
class Report:
    examples: int = 0
    parsed: int = 0
    refused: int = 0
    failures: list = field(default_factory=list)
    slowest: float = 0.0


def targets(folder: Path | None) -> list[Target]:
    """The readers with their base files: the course's when ``folder`` has them, else the built-in ones."""
    from warpanim.io.cse169 import read_anim, read_morph, read_skel, read_skin

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if folder is not None and (folder / "tube.skin").is_file():
            skel_text = (folder / "wasp.skel").read_bytes()
            tube = read_skel(folder / "tube.skel", device="cpu")
            skin_text = (folder / "tube.skin").read_bytes()
            head = read_skin(folder / "head_tex.skin", read_skel(folder / "head.skel", device="cpu"))
            morph_text = (folder / "head1.morph").read_bytes()
            anim_text = (folder / "wasp_walk.anim").read_bytes()
            bound_skel, bound_skin, names = tube, head, ("wasp.skel", "tube.skin", "head1.morph", "wasp_walk.anim")
        else:
            import tempfile

            d = Path(tempfile.mkdtemp(prefix="warpanim-fuzz-"))
            (d / "mini.skel").write_text(MINI_SKEL)
            (d / "mini.skin").write_text(MINI_SKIN)
            bound_skel = read_skel(d / "mini.skel", device="cpu", root="ball")
            bound_skin = read_skin(d / "mini.skin", bound_skel)
            skel_text, skin_text = MINI_SKEL.encode(), MINI_SKIN.encode()
            morph_text, anim_text = MINI_MORPH.encode(), MINI_ANIM.encode()
            names = ("mini.skel", "mini.skin", "mini.morph", "mini.anim")
    return [
        Target("skel", names[0], skel_text, lambda p: read_skel(p, device="cpu")),
        Target("skin", names[1], skin_text, lambda p: read_skin(p, bound_skel)),
        Target("morph", names[2], morph_text, lambda p: read_morph(p, bound_skin)),
        Target("anim", names[3], anim_text, lambda p: read_anim(p, device="cpu")),
    ]


# -- mutations ---------------------------------------------------------------------
_SPLIT = re.compile(rb"(\s+)")


def _token_mutation(rng: random.Random, data: bytes, kind: str) -> bytes:
    parts = _SPLIT.split(data)  # words at even indices, whitespace at odd
    words = [i for i in range(0, len(parts), 2) if parts[i]]
    if not words:
        return data
    for _ in range(rng.choice((1, 1, 1, 2, 3, 8))):
        i = rng.choice(words)
        op = rng.random()
        if op < 0.45:
            parts[i] = rng.choice(NASTY + VOCAB[kind]).encode()
        elif op < 0.6:
            parts[i] = b""
        elif op < 0.7:
            parts[i] = parts[rng.choice(words)]
        elif op < 0.8:
            parts[i] = parts[i] + b" " + parts[i]
        elif op < 0.9:
            try:
                v = float(parts[i])
            except ValueError:
                parts[i] = parts[i][: rng.randrange(len(parts[i]) + 1)]
            else:
                near = (v * 1e6, -v, v + 0.5, v * 1e40, (round(v) + 1) if math.isfinite(v) else v)
                parts[i] = repr(rng.choice(near)).encode()
        else:
            j = rng.choice(words)
            parts[i], parts[j] = parts[j], parts[i]
    return b"".join(parts)


def _byte_mutation(rng: random.Random, data: bytes) -> bytes:
    b = bytearray(data)
    op = rng.random()
    if op < 0.35:
        return bytes(b[: rng.randrange(len(b) + 1)])  # truncated
    if op < 0.55:
        for _ in range(rng.randrange(1, 8)):
            if b:
                b[rng.randrange(len(b))] = rng.randrange(256)
        return bytes(b)
    if op < 0.7:
        at = rng.randrange(len(b) + 1)
        return bytes(b[:at] + rng.choice((b"\xef\xbb\xbf", b"\r", b"\r\n", b"\x00", b"\xff\xfe", b"{", b"}")) + b[at:])
    if op < 0.85:  # drop or repeat a line
        lines = bytes(b).split(b"\n")
        k = rng.randrange(len(lines))
        if rng.random() < 0.5:
            del lines[k]
        else:
            lines.insert(k, lines[k])
        return b"\n".join(lines)
    # nest: wrap the text in more joint/channel blocks, or add a deep chain
    depth = rng.choice((3, 50, 300, 3000))
    return b"balljoint d {\n" * depth + bytes(b) + b"}\n" * depth


def _random_stream(rng: random.Random, kind: str) -> bytes:
    toks = VOCAB[kind] + NASTY + ["{", "}", "{", "}"] + [str(rng.randrange(-3, 300)) for _ in range(8)]
    toks += [f"{rng.uniform(-10, 10):.3f}" for _ in range(8)]
    return " ".join(rng.choice(toks) for _ in range(rng.randrange(1, 200))).encode()


def mutate(rng: random.Random, target: Target) -> bytes:
    r = rng.random()
    if r < 0.55:
        return _token_mutation(rng, target.base, target.kind)
    if r < 0.9:
        return _byte_mutation(rng, target.base)
    return _random_stream(rng, target.kind)


# -- the campaign ------------------------------------------------------------------
def check_one(target: Target, path: Path, data: bytes, report: Report) -> None:
    path.write_bytes(data)
    lines = data.count(b"\n") + 1
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            target.read(path)
        report.parsed += 1
    except ParseError as exc:
        report.refused += 1
        msg = str(exc)
        if not (msg.startswith(f"{path}:{exc.line}: ") and 0 <= exc.line <= lines + 1 and "\n" not in msg):
            report.failures.append((target.kind, data, f"ParseError without a good file:line: {msg!r}"))
    except Exception as exc:  # noqa: BLE001 - anything else is the bug we hunt
        tb = traceback.format_exception_only(type(exc), exc)[-1].strip()
        report.failures.append((target.kind, data, f"{type(exc).__name__} (not a ParseError): {tb[:300]}"))
    dt = time.perf_counter() - t0
    report.slowest = max(report.slowest, dt)
    if dt > SLOW_S:
        report.failures.append((target.kind, data, f"took {dt:.1f} s (a hang?)"))
    report.examples += 1


def campaign(folder, workdir: Path, seed: int, examples: int, seconds: float) -> Report:
    """Run up to ``examples`` examples per format (round robin), stopping after ``seconds``."""
    rng = random.Random(seed)
    report = Report()
    tgts = targets(folder)
    deadline = time.perf_counter() + seconds
    for k in range(examples):
        for t in tgts:
            check_one(t, workdir / f"case{k % 4}.{t.kind}", mutate(rng, t), report)
        if time.perf_counter() > deadline:
            break
    return report


def _folder():
    from tests.conftest import COURSE_DATA

    return COURSE_DATA


@pytest.mark.parametrize("seed", [169])
def test_mutated_course_files_raise_only_parse_errors_naming_file_and_line(tmp_path, seed):
    budget = float(os.environ.get("WARPANIM_FUZZ_SECONDS", "15"))
    report = campaign(_folder(), tmp_path, seed, examples=800, seconds=budget)
    shown = "\n".join(f"{k}: {why}\n  input head: {data[:120]!r}" for k, data, why in report.failures[:5])
    assert not report.failures, f"{len(report.failures)} of {report.examples} examples failed:\n{shown}"
    assert report.examples >= 40, "the fuzzer ran too few examples to mean anything"
    assert report.refused > report.examples // 4, "the mutations hardly ever broke the files: the fuzzer is toothless"
    assert report.parsed > 0, "no mutated file parsed: the mutations are all fatal, the readers barely exercised"


def test_builtin_corpus_is_fuzzed_too_so_a_clone_without_course_files_runs_it(tmp_path):
    report = campaign(None, tmp_path, seed=7, examples=60, seconds=5)
    assert not report.failures, report.failures[:3]
    assert report.refused > 0 and report.parsed > 0


def test_fuzzer_flags_a_reader_that_leaks_a_non_parse_error(tmp_path):
    def leaky(path):
        raise ValueError("cannot convert float NaN to integer")

    report = Report()
    check_one(Target("skel", "x.skel", b"", leaky), tmp_path / "x.skel", b"balljoint {", report)
    assert len(report.failures) == 1 and "ValueError (not a ParseError)" in report.failures[0][2]
