"""Property-based fuzzing of the course-format readers with ``hypothesis``.

Hypothesis drives two kinds of input for each reader (.skel, .skin, .morph,
.anim): the mutations of ``test_fuzz_cse169`` applied to the real course files
(or the built-in mini files without ``../shared``), with hypothesis choosing
the random stream so failures shrink to a small case, and token streams drawn
from the format's own vocabulary, hostile numbers (nan, inf, 1e39, huge
integers) and braces. Every input must parse or raise a ``ParseError`` whose
message starts ``file:line:``; anything else, or an example slower than
``SLOW_S``, fails. ``derandomize=True`` keeps CI runs identical.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.io.test_fuzz_cse169 import NASTY, VOCAB, Report, _folder, check_one, mutate, targets

KINDS = ("skel", "skin", "morph", "anim")
_WORK = Path(tempfile.mkdtemp(prefix="warpanim-hypothesis-"))
_TARGETS: dict = {}

SETTINGS = settings(
    max_examples=120,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow],
    database=None,
)


def _target(kind: str):
    if not _TARGETS:
        _TARGETS.update({t.kind: t for t in targets(_folder())})
    return _TARGETS[kind]


def _assert_clean(kind: str, data: bytes) -> None:
    report = Report()
    check_one(_target(kind), _WORK / f"case.{kind}", data, report)
    assert not report.failures, report.failures[0][2]


@SETTINGS
@given(kind=st.sampled_from(KINDS), rng=st.randoms(use_true_random=False))
def test_hypothesis_mutations_of_real_files_parse_or_raise_parse_errors_naming_file_and_line(kind, rng):
    _assert_clean(kind, mutate(rng, _target(kind)))


def _token(kind: str):
    return st.one_of(
        st.sampled_from(VOCAB[kind] + NASTY + ["{", "}"]),
        st.integers(min_value=-(2**70), max_value=2**70).map(str),
        st.floats(allow_nan=True, allow_infinity=True, width=64).map(repr),
    )


@SETTINGS
@given(data=st.data(), kind=st.sampled_from(KINDS))
def test_hypothesis_token_streams_parse_or_raise_parse_errors_naming_file_and_line(data, kind):
    words = data.draw(st.lists(_token(kind), max_size=120))
    sep = data.draw(st.sampled_from([" ", "\n", "\r\n", "\t"]))
    _assert_clean(kind, sep.join(words).encode())


def test_the_hypothesis_harness_fails_on_a_reader_that_leaks_another_exception():
    from tests.io.test_fuzz_cse169 import Target

    def leaky(path):
        raise ValueError("not a ParseError")

    report = Report()
    check_one(Target("skel", "x.skel", b"", leaky), _WORK / "leak.skel", b"balljoint a { }", report)
    assert report.failures and "ValueError" in report.failures[0][2]
