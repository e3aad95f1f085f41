"""The course-format fuzzer (:mod:`tests.io.test_fuzz_cse169`) on the BVH reader: mutated BVH
files (tokens, bytes, truncations, random streams of BVH words) either read or raise a
:class:`~warpanim.errors.ParseError` naming ``file:line`` inside the file; nothing else, no hang."""

from __future__ import annotations

import os
import random

from tests.io import test_fuzz_cse169 as F
from tests.io.test_bvh import _bvh_text
from warpanim.io.bvh import read_bvh

F.VOCAB.setdefault(
    "bvh",
    ["HIERARCHY", "ROOT", "JOINT", "End", "Site", "OFFSET", "CHANNELS", "MOTION", "Frames:", "Frame", "Time:",
     "Xposition", "Yrotation", "Zrotation", "6", "3"],
)  # fmt: skip


def test_mutated_bvh_files_raise_only_parse_errors_naming_file_and_line(tmp_path):
    target = F.Target("bvh", "walk.bvh", _bvh_text("ZXY", frames=4).encode(), lambda p: read_bvh(p, device="cpu"))
    rng = random.Random(30)
    report = F.Report()
    budget = float(os.environ.get("WARPANIM_FUZZ_SECONDS", "6"))
    import time

    deadline = time.perf_counter() + budget
    for k in range(600):
        F.check_one(target, tmp_path / f"case{k % 4}.bvh", F.mutate(rng, target), report)
        if time.perf_counter() > deadline:
            break
    shown = "\n".join(f"{why}\n  input head: {data[:160]!r}" for _, data, why in report.failures[:5])
    assert not report.failures, f"{len(report.failures)} of {report.examples} examples failed:\n{shown}"
    assert report.examples >= 40
    assert report.refused > report.examples // 4 and report.parsed > 0
