"""Keyframe channels: Hermite spans, tangent rules, extrapolation, editing, the batched kernel."""

import math

import numpy as np
import pytest

from warpanim.anim import Channel, Clip
from warpanim.anim.channel import HERMITE
from warpanim.errors import ValidationError

UNEVEN = [(0.0, 1.0), (0.3, 2.5), (1.5, -1.0), (1.9, 0.5), (4.0, 3.0)]


def _keys(rule_in, rule_out):
    return [(t, v, rule_in, rule_out) for t, v in UNEVEN]


def test_hermite_spans_hit_end_values_and_tangents_and_match_the_basis_matrix():
    ch = Channel(_keys("smooth", "smooth"))
    eps = 1e-7
    for s in range(ch.num_keys - 1):
        t0, t1 = ch.times[s], ch.times[s + 1]
        p0, p1 = ch.values[s], ch.values[s + 1]
        dt = t1 - t0
        np.testing.assert_allclose(ch.coef[s], HERMITE @ [p0, p1, dt * ch.v_out[s], dt * ch.v_in[s + 1]], rtol=1e-15)
        assert ch.evaluate(t0) == pytest.approx(p0, abs=1e-12)
        assert ch.evaluate(t1 - 1e-12) == pytest.approx(p1, abs=1e-9)
        assert ch.evaluate(t0 + eps, derivative=True) == pytest.approx(ch.v_out[s], abs=1e-5)
        assert ch.evaluate(t1 - eps, derivative=True) == pytest.approx(ch.v_in[s + 1], abs=1e-5)


def _sides(ch, k, eps=1e-9):
    """(incoming, outgoing) slope at key k, from the spans either side."""
    tin = ch.evaluate(ch.times[k] - eps, derivative=True) if k > 0 else None
    tout = ch.evaluate(ch.times[k] + eps, derivative=True) if k < ch.num_keys - 1 else None
    return tin, tout


def test_every_tangent_rule_on_uneven_spacing():
    t, p = np.array(UNEVEN).T
    flat = Channel(_keys("flat", "flat"))
    lin = Channel(_keys("linear", "linear"))
    smooth = Channel(_keys("smooth", "smooth"))
    fixed = Channel(_keys(0.75, -2.0))
    for k in range(len(t)):
        i, o = _sides(flat, k)
        assert (i is None or abs(i) < 1e-5) and (o is None or abs(o) < 1e-5)
        i, o = _sides(lin, k)
        if k > 0:
            assert i == pytest.approx((p[k] - p[k - 1]) / (t[k] - t[k - 1]), abs=1e-5)
        if k < len(t) - 1:
            assert o == pytest.approx((p[k + 1] - p[k]) / (t[k + 1] - t[k]), abs=1e-5)
        i, o = _sides(smooth, k)
        if 0 < k < len(t) - 1:
            expect = (p[k + 1] - p[k - 1]) / (t[k + 1] - t[k - 1])
            assert i == pytest.approx(expect, abs=1e-5) and o == pytest.approx(expect, abs=1e-5)
        i, o = _sides(fixed, k)
        assert i is None or i == pytest.approx(0.75, abs=1e-5)
        assert o is None or o == pytest.approx(-2.0, abs=1e-5)
    # smooth falls back to linear at the ends
    assert _sides(smooth, 0)[1] == pytest.approx((p[1] - p[0]) / (t[1] - t[0]), abs=1e-5)
    assert _sides(smooth, 4)[0] == pytest.approx((p[4] - p[3]) / (t[4] - t[3]), abs=1e-5)
    # linear-linear keys make straight spans
    mid = 0.5 * (t[1] + t[2])
    assert lin.evaluate(mid) == pytest.approx(0.5 * (p[1] + p[2]), abs=1e-12)


@pytest.mark.parametrize("periods", [1, 3, 10])
def test_extrapolation_modes_far_outside_the_range(periods):
    keys = _keys("smooth", "smooth")
    t0, t1 = 0.0, 4.0
    L = t1 - t0
    delta = UNEVEN[-1][1] - UNEVEN[0][1]
    probe = np.linspace(t0 + 0.01, t1 - 0.01, 37)
    base = Channel(keys).evaluate(probe)
    cyc = Channel(keys, ("cycle", "cycle"))
    off = Channel(keys, ("cycle_offset", "cycle_offset"))
    bounce = Channel(keys, ("bounce", "bounce"))
    for k in (periods, -periods):
        np.testing.assert_allclose(cyc.evaluate(probe + k * L), base, atol=1e-9)
        np.testing.assert_allclose(
            off.evaluate(probe + k * L), base + k * delta, atol=1e-9
        )  # the value span once per repeat
        # bounce: odd repeats run backwards, even repeats forwards
        mirrored = Channel(keys).evaluate(t0 + t1 - probe)
        np.testing.assert_allclose(bounce.evaluate(probe + k * L), mirrored if k % 2 else base, atol=1e-9)
    lin = Channel(keys, ("linear", "linear"))
    x = periods * L
    assert lin.evaluate(t1 + x) == pytest.approx(UNEVEN[-1][1] + lin.v_out[-1] * x, abs=1e-9)
    assert lin.evaluate(t0 - x) == pytest.approx(UNEVEN[0][1] - lin.v_in[0] * x, abs=1e-9)
    const = Channel(keys)
    assert const.evaluate(t1 + x) == UNEVEN[-1][1] and const.evaluate(t0 - x) == UNEVEN[0][1]


def test_kernel_matches_the_float64_channel_for_every_mode_and_derivative():
    chans = [
        Channel(_keys(r, r), (a, b))
        for r in ("flat", "linear", "smooth", 1.3)
        for a, b in (("constant", "linear"), ("cycle", "cycle_offset"), ("bounce", "bounce"))
    ]
    chans.append(Channel([(2.0, 7.0)], ("cycle", "linear")))
    clip = Clip(chans, device="cpu")
    t = np.linspace(-45, 50, 2001)
    got = clip.evaluate(t)
    der = clip.evaluate(t, derivative=True)
    # the derivative jumps at keys with unequal in/out slopes: compare away from them
    phase = np.mod(t, 4.0)
    away = np.min(np.abs(phase[:, None] - np.array([0.0, 0.3, 1.5, 1.9, 4.0])[None]), axis=1) > 1e-3
    for c, ch in enumerate(chans):
        np.testing.assert_allclose(got[:, c], ch.evaluate(t), atol=2e-4 * max(1, np.abs(ch.evaluate(t)).max()))
        np.testing.assert_allclose(der[away, c], ch.evaluate(t[away], derivative=True), atol=5e-3)


def test_derivative_matches_finite_differences():
    ch = Channel(_keys("smooth", "smooth"), ("cycle_offset", "bounce"))
    t = np.linspace(-9.1, 13.3, 500)
    t = t[np.min(np.abs(np.subtract.outer(t % 4.0, [0.0, 0.3, 1.5, 1.9, 4.0])), axis=1) > 1e-3]
    h = 1e-6
    fd = (ch.evaluate(t + h) - ch.evaluate(t - h)) / (2 * h)
    np.testing.assert_allclose(ch.evaluate(t, derivative=True), fd, atol=1e-4)


def test_single_key_channel_is_constant_whatever_its_extrapolation():
    ch = Channel([(1.0, 4.2, "linear", "linear")], ("linear", "cycle_offset"))
    np.testing.assert_array_equal(ch.evaluate([-100, 1, 100]), [4.2, 4.2, 4.2])
    np.testing.assert_array_equal(ch.evaluate([-100, 100], derivative=True), [0, 0])


def test_keys_out_of_order_are_refused_naming_channel_and_key():
    with pytest.raises(ValidationError, match=r"hip\.rx key 2: time 0.2 is not after key 1's time 0.5"):
        Channel([(0, 0), (0.5, 1), (0.2, 3)], name="hip.rx")
    with pytest.raises(ValidationError, match="key 1: time 0 is not after"):
        Channel([(0, 0), (0, 1)])
    with pytest.raises(ValidationError, match="unknown tangent rule 'bumpy'"):
        Channel([(0, 0, "bumpy", "flat")])
    with pytest.raises(ValidationError, match="unknown extrapolation 'wrap'"):
        Channel([(0, 0)], ("wrap", "constant"))


def test_editing_recomputes_only_the_affected_spans_and_equals_a_fresh_build():
    keys = [(float(i), math.sin(i), "smooth", "smooth") for i in range(40)]
    ch = Channel(keys)
    before = ch.coef.copy()
    k = ch.insert_key(20.5, 3.0)
    assert k == 21 and len(ch.recomputed_spans) <= 5
    fresh = Channel(keys[:21] + [(20.5, 3.0, "smooth", "smooth")] + keys[21:])
    np.testing.assert_allclose(ch.coef, fresh.coef, atol=1e-12)
    np.testing.assert_array_equal(ch.coef[:15], before[:15])  # far spans untouched
    ch.move_key(21, value=-1.0)
    keys2 = keys[:21] + [(20.5, -1.0, "smooth", "smooth")] + keys[21:]
    np.testing.assert_allclose(ch.coef, Channel(keys2).coef, atol=1e-12)
    ch.delete_key(21)
    np.testing.assert_allclose(ch.coef, Channel(keys).coef, atol=1e-12)
    ch.set_tangents(10, tin="flat", tout="flat")
    keys3 = list(keys)
    keys3[10] = (10.0, math.sin(10), "flat", "flat")
    np.testing.assert_allclose(ch.coef, Channel(keys3).coef, atol=1e-12)
    with pytest.raises(ValidationError, match="not after"):
        ch.move_key(5, time=7.5)
    np.testing.assert_allclose(ch.coef, Channel(keys3).coef, atol=1e-12)  # a refused edit changes nothing


def test_baking_reports_its_error_against_the_curves_and_it_shrinks_with_rate():
    clip = Clip([Channel(_keys("smooth", "smooth"))], device="cpu")
    e = [clip.bake(fps).max_error for fps in (10, 30, 120)]
    assert e[0] > e[1] > e[2] > 0
    assert e[0] / e[2] > 50  # linear interpolation error falls as 1/fps^2
    b = clip.bake(30)
    frames_t = b.start + np.arange(len(b.frames)) / 30
    np.testing.assert_allclose(b.evaluate(frames_t), clip.evaluate(frames_t), atol=1e-6)
