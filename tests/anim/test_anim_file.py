"""The course's .anim reader: wasp_walk against an independent float64 reference; bad files."""

import numpy as np
import pytest

from warpanim.errors import ParseError
from warpanim.io.cse169 import read_anim, read_skel


def _reference(path, times):
    """A separate reader + evaluator: Hermite basis functions, no shared code."""
    toks = open(path).read().replace("{", " { ").replace("}", " } ").split()
    i = toks.index("channel")
    channels = []
    while i < len(toks) and toks[i] == "channel":
        i += 1
        if toks[i] != "{":
            i += 1
        i += 1
        ex = ("constant", "constant")
        keys = []
        while toks[i] != "}":
            if toks[i] == "extrapolate":
                ex = (toks[i + 1], toks[i + 2])
                i += 3
            elif toks[i] == "keys":
                n = int(toks[i + 1])
                i += 3
                for _ in range(n):
                    keys.append((float(toks[i]), float(toks[i + 1]), toks[i + 2], toks[i + 3]))
                    i += 4
                i += 1
        i += 1
        channels.append((ex, keys))
    out = np.zeros((len(times), len(channels)))
    for c, (ex, keys) in enumerate(channels):
        t = np.array([k[0] for k in keys])
        p = np.array([k[1] for k in keys])
        n = len(keys)

        def slope(k, side):
            rule = keys[k][2] if side == 0 else keys[k][3]
            if n == 1 or rule == "flat":
                return 0.0
            if rule not in ("linear", "smooth"):
                return float(rule)  # a fixed number
            if rule == "smooth" and 0 < k < n - 1:
                return (p[k + 1] - p[k - 1]) / (t[k + 1] - t[k - 1])
            if (side == 0 and k > 0) or k == n - 1:
                return (p[k] - p[k - 1]) / (t[k] - t[k - 1])
            return (p[k + 1] - p[k]) / (t[k + 1] - t[k])

        for m, x in enumerate(times):
            if n == 1:
                out[m, c] = p[0]
                continue
            L = t[-1] - t[0]
            shift = 0.0
            rule = ex[0] if x < t[0] else ex[1] if x > t[-1] else None
            if rule == "constant":
                out[m, c] = p[0] if x < t[0] else p[-1]
                continue
            if rule == "linear":
                out[m, c] = p[0] + slope(0, 0) * (x - t[0]) if x < t[0] else p[-1] + slope(n - 1, 1) * (x - t[-1])
                continue
            if rule in ("cycle", "cycle_offset", "bounce"):
                r = np.floor((x - t[0]) / L)
                u = x - t[0] - r * L
                x = t[0] + u
                if rule == "cycle_offset":
                    shift = r * (p[-1] - p[0])
                if rule == "bounce" and r % 2:
                    x = t[-1] - u
            s = min(max(np.searchsorted(t, x, side="right") - 1, 0), n - 2)
            h = t[s + 1] - t[s]
            u = (x - t[s]) / h
            h00, h10, h01, h11 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u, -2 * u**3 + 3 * u**2, u**3 - u**2
            out[m, c] = h00 * p[s] + h10 * h * slope(s, 1) + h01 * p[s + 1] + h11 * h * slope(s + 1, 0) + shift
    return out


def test_wasp_walk_at_1000_times_matches_an_independent_float64_reference(cse169):
    clip = read_anim(cse169 / "wasp_walk.anim", device="cpu")
    skel = read_skel(cse169 / "wasp.skel")
    assert clip.num_channels == skel.num_dofs == 72 and clip.range == (0.0, 4.0)
    times = np.linspace(-6.0, 14.0, 1000)
    ref = _reference(cse169 / "wasp_walk.anim", times)
    got = clip.evaluate(times)
    np.testing.assert_allclose(got, ref, atol=2e-5 * max(1.0, np.abs(ref).max()))
    np.testing.assert_allclose(np.stack([c.evaluate(times) for c in clip.channels], 1), ref, atol=1e-9)
    # the walk moves the root forward one stride per cycle (cycle_offset on root z)
    assert clip.evaluate([8.0])[0, 2] - clip.evaluate([0.0])[0, 2] == pytest.approx(-0.9 * 4, abs=1e-4)


ANIM = """animation {{
  range 0 2
  numchannels {n}
  channel {{
    extrapolate {ex} constant
    keys {k} {{
      0 0 smooth smooth
      {t} 1 {rule} linear
    }}
  }}
}}
"""


@pytest.mark.parametrize(
    "kw,line,needle",
    [
        (dict(t="-1"), 8, "key 1: time -1 is not after key 0's time 0"),
        (dict(k=3), 9, "keys: count says 3 but the block ends after 2"),
        (dict(k=1), 8, "keys: more values than the count 1"),
        (dict(rule="wiggly"), 8, "unknown tangent rule 'wiggly'"),
        (dict(ex="repeat"), 5, "unknown extrapolation 'repeat'"),
        (dict(n=2), 3, "numchannels says 2 but the file has 1 channels"),
    ],
)
def test_bad_anim_files_give_line_numbered_errors(tmp_path, kw, line, needle):
    args = dict(n=1, ex="constant", k=2, t="1", rule="smooth")
    args.update(kw)
    f = tmp_path / "bad.anim"
    f.write_text(ANIM.format(**args))
    with pytest.raises(ParseError) as info:
        read_anim(f)
    assert needle in str(info.value)
    assert info.value.line == line, str(info.value)
