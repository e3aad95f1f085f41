"""The span cache: a player moving backwards through a many-key clip reads the right span."""

import numpy as np

from warpanim.anim import Channel, Clip, Player

# 8 uneven keys with curved values: a wrong span extrapolates the wrong line
KEYS = [(t, t * t, "linear", "linear") for t in (0.0, 0.4, 1.0, 1.3, 2.1, 2.5, 3.2, 4.0)]


def _clip():
    return Clip([Channel(KEYS), Channel([(t, -3 * v + 1, "smooth", "smooth") for t, v, *_ in KEYS])], device="cpu")


def test_reverse_playback_through_eight_keys_matches_the_float64_channel_every_frame():
    clip = _clip()
    chans = [Channel(KEYS), Channel([(t, -3 * v + 1, "smooth", "smooth") for t, v, *_ in KEYS])]
    p = Player(clip, count=3, loop=False)
    p.seek([4.0, 3.9, 2.0])
    p.set_speed([-1.0, -2.5, 1.7])  # backwards slow, backwards skipping spans, forwards
    p.play()
    worst = 0.0
    for _ in range(50):
        p.update(1 / 30)
        t = p.times().astype(np.float64)
        got = p.pose().numpy().astype(np.float64)
        want = np.stack([c.evaluate(t) for c in chans], axis=1)
        worst = max(worst, float(np.abs(got - want).max()))
    # measured 3.6e-6 (float32 of values up to 16); the missing times[g+1] <= t check is off by up to 63
    assert worst < 1e-5, worst
