"""Gait presets: the documented duty factors and phases, feet on the ground, blends, bad input."""

import numpy as np
import pytest

from warpanim.errors import ValidationError
from warpanim.gait.gait import Gait, preset, presets


def test_presets_have_the_documented_duty_factors_and_offsets():
    g = presets()
    walk = g["walk"]
    assert walk.duty == 0.75
    assert [walk.offset(k) for k in ("LH", "LF", "RH", "RF")] == [0.0, 0.25, 0.5, 0.75]
    assert g["trot"].duty == 0.5 and g["trot"].offset("LF") == g["trot"].offset("RH") == 0.0
    assert g["trot"].offset("RF") == g["trot"].offset("LH") == 0.5
    assert g["pace"].offset("LF") == g["pace"].offset("LH") == 0.0 and g["pace"].offset("RF") == 0.5
    assert g["canter"].offset("RH") == g["canter"].offset("LF")
    gal = g["rotary_gallop"]
    assert [gal.offset(k) for k in ("LH", "RH", "RF", "LF")] == sorted(gal.offset(k) for k in gal.legs)
    assert g["tripod"].duty == pytest.approx(1 / 2)
    assert g["ripple"].duty == pytest.approx(2 / 3)
    assert g["wave"].duty == pytest.approx(5 / 6)
    tri = g["tripod"]
    assert {tri.offset(k) for k in ("L1", "R2", "L3")} == {0.0} and {tri.offset(k) for k in ("R1", "L2", "R3")} == {0.5}


def test_phase_is_zero_at_each_feet_touch_down():
    walk = preset("walk")
    for leg, off in zip(walk.legs, walk.offsets):
        ph = walk.phase(off * walk.period)[walk.legs.index(leg)]
        assert min(ph, 1 - ph) < 1e-12
    # a quarter cycle later LH has 0.25 of the cycle behind it
    assert walk.phase(0.25 * walk.period)[walk.legs.index("LH")] == pytest.approx(0.25)


@pytest.mark.parametrize("name,least,stance_mean", [("tripod", 3, 3.0), ("ripple", 4, 4.0), ("wave", 5, 5.0)])
def test_hexapod_gaits_keep_their_feet_down(name, least, stance_mean):
    g = preset(name)
    t = np.linspace(0, 3 * g.period, 30001)
    down = g.stance(t).sum(-1)
    assert down.min() >= least
    assert down.mean() == pytest.approx(stance_mean, abs=0.01)
    assert down.mean() / 6 == pytest.approx(g.duty, abs=0.01)


def test_each_leg_is_down_for_its_duty_fraction():
    for g in presets().values():
        t = np.linspace(0, g.period, 20000, endpoint=False)
        assert np.allclose(g.stance(t).mean(0), g.duty, atol=1e-3)


def test_blend_moves_offsets_the_short_way_round():
    walk, trot = preset("walk"), preset("trot")
    half = walk.blend(trot, 0.5)
    assert half.duty == pytest.approx(0.625)
    # LF: walk 0.25 -> trot 0.0 goes down by 0.25; RF: 0.75 -> 0.5; LH 0 -> 0.5 either way (+0.5 here: -0.5 wraps)
    assert half.offset("LF") == pytest.approx(0.125)
    assert half.offset("RF") == pytest.approx(0.625)
    end = walk.blend(trot, 1.0)
    assert np.allclose(np.mod(end.offsets - trot.offsets + 0.5, 1) - 0.5, 0, atol=1e-12)
    with pytest.raises(ValidationError, match="legs differ"):
        walk.blend(preset("tripod"), 0.5)


@pytest.mark.parametrize("duty", [0.0, 1.0, -0.2, 1.5, float("nan")])
def test_duty_factor_outside_zero_one_is_refused(duty):
    with pytest.raises(ValidationError, match="duty factor"):
        Gait("bad", 1.0, duty, ("A", "B"), [0.0, 0.5])


def test_other_bad_gaits_are_refused():
    with pytest.raises(ValidationError, match="period"):
        Gait("bad", 0.0, 0.5, ("A",), [0.0])
    with pytest.raises(ValidationError, match="offsets for"):
        Gait("bad", 1.0, 0.5, ("A", "B"), [0.0])
    with pytest.raises(ValidationError, match="unknown gait"):
        preset("moonwalk")
