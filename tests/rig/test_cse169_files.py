"""The course's files parse; malformed ones fail naming the file and line."""

import numpy as np
import pytest

from warpanim.errors import ParseError
from warpanim.io.cse169 import read_morph, read_skel, read_skin


def test_every_course_file_parses(cse169):
    for name in ("test", "tube", "wasp", "head", "chain"):
        assert read_skel(cse169 / f"{name}.skel").num_joints > 0
    tube = read_skin(cse169 / "tube.skin", read_skel(cse169 / "tube.skel"))
    assert (tube.num_vertices, len(tube.triangles)) == (240, 456)
    wasp = read_skin(cse169 / "wasp.skin", read_skel(cse169 / "wasp.skel"))
    assert (wasp.num_vertices, len(wasp.triangles)) == (694, 1236)
    head = read_skin(cse169 / "head_tex.skin", read_skel(cse169 / "head.skel"))
    assert head.texcoords.shape == (3078, 2)
    assert head.materials == [{"name": "face", "texture": "head.bmp", "first_triangle": 0}]
    m1 = read_morph(cse169 / "head1.morph", head)  # CRLF line ends
    m2 = read_morph(cse169 / "head2.morph", head)
    assert m1.num_entries >= 259 and m2.num_entries >= 223 and m1.name == "head1"


SKEL_OK = "balljoint root {\n  offset 0 0 0\n  balljoint a {\n    offset 0 1 0\n  }\n}\n"


@pytest.mark.parametrize(
    "text,line,needle",
    [
        ("balljoint root {\n  offset 0 0 0\n  balljoint a {\n    offset 0 1 0\n  }\n", 5, "missing its '}'"),
        ("balljoint root {\n  offset 0 0 0\n  twist 1 2 3\n}\n", 3, "unknown keyword 'twist'"),
        ("balljoint root {\n  offset 0 zero 0\n}\n", 2, "expected a number after offset, got 'zero'"),
        ("balljoint root {\n  rotxlimit 1 -1\n}\n", 2, "min 1.0 is above max -1.0"),
        ("offset 0 0 0\n", 1, "expected 'balljoint' or 'joint'"),
    ],
)
def test_malformed_skel_names_file_and_line(tmp_path, text, line, needle):
    f = tmp_path / "bad.skel"
    f.write_text(text)
    with pytest.raises(ParseError) as info:
        read_skel(f)
    assert info.value.line == line and needle in str(info.value)
    assert str(info.value).startswith(f"{f}:{line}: ")


def _skin_text(weights="1 0 1\n1 1 1\n1 1 1\n", npos=3, tris="0 1 2\n", ntris=1, nbind=2):
    return (
        f"positions {npos} {{\n0 0 0\n1 0 0\n0 1 0\n}}\n"
        f"skinweights 3 {{\n{weights}}}\n"
        f"triangles {ntris} {{\n{tris}}}\n"
        f"bindings {nbind} {{\n" + "matrix { 1 0 0 0 1 0 0 0 1 0 0 0 }\n" * nbind + "}\n"
    )


@pytest.mark.parametrize(
    "kwargs,line,needle",
    [
        (dict(weights="1 0 1\n1 2 1\n1 1 1\n"), 8, "vertex 1: joint index 2 but the skeleton has 2 joints"),
        (dict(npos=4), 5, "positions: count says 4 but the block ends after 3"),
        (dict(npos=2), 4, "positions: more values than the count 2"),
        (dict(weights="1 0 1\n1 1 x\n1 1 1\n"), 8, "expected a weight, got 'x'"),
        (dict(tris="0 1 5\n"), 12, "triangle 0: vertex index [0, 1, 5] out of range [0, 3)"),
        (dict(nbind=1), 14, "bindings: 1 matrices but the skeleton has 2 joints"),
        (dict(weights="1 0 1\n1 1 0\n1 1 1\n"), 8, "vertex 1: weights sum to 0"),
    ],
)
def test_malformed_skin_names_file_and_line(tmp_path, kwargs, line, needle):
    (tmp_path / "s.skel").write_text(SKEL_OK)
    skel = read_skel(tmp_path / "s.skel")
    f = tmp_path / "bad.skin"
    f.write_text(_skin_text(**kwargs))
    with pytest.raises(ParseError) as info:
        read_skin(f, skel)
    assert needle in str(info.value)
    assert info.value.line == line, str(info.value)


def test_truncated_skin_and_unknown_section_name_the_line(tmp_path):
    (tmp_path / "s.skel").write_text(SKEL_OK)
    skel = read_skel(tmp_path / "s.skel")
    f = tmp_path / "cut.skin"
    f.write_text(_skin_text()[:-30])
    with pytest.raises(ParseError, match="unexpected end of file"):
        read_skin(f, skel)
    f.write_text("colors 3 {\n}\n")
    with pytest.raises(ParseError, match=r"cut.skin:1: unknown keyword 'colors'"):
        read_skin(f, skel)


def test_weights_off_by_more_than_1e4_are_normalised_with_a_counting_warning(tmp_path):
    (tmp_path / "s.skel").write_text(SKEL_OK)
    skel = read_skel(tmp_path / "s.skel")
    f = tmp_path / "w.skin"
    f.write_text(_skin_text(weights="2 0 0.3 1 0.3\n1 1 1\n2 0 2 1 2\n"))
    with pytest.warns(UserWarning, match="normalised the skin weights of 2 vertices"):
        skin = read_skin(f, skel)
    np.testing.assert_allclose(skin.joint_weights.sum(1), 1.0)
    np.testing.assert_allclose(skin.joint_weights[0, :2], [0.5, 0.5])
    with pytest.raises(ParseError, match=r"w.skin:7: vertex 0: weights sum to 0.6, not 1 \(2 vertices in all\)"):
        read_skin(f, skel, normalize=False)


def test_morph_index_past_the_end_names_the_line(tmp_path):
    (tmp_path / "s.skel").write_text(SKEL_OK)
    skel = read_skel(tmp_path / "s.skel")
    (tmp_path / "ok.skin").write_text(_skin_text())
    skin = read_skin(tmp_path / "ok.skin", skel)
    f = tmp_path / "bad.morph"
    f.write_text("positions 2 {\r\n0 0 0 1\r\n3 1 1 1\r\n}\r\n")
    with pytest.raises(ParseError, match=r"bad.morph:3: positions: vertex index 3 but the skin has 3 vertices"):
        read_morph(f, skin)
