"""Where feet land: a walker's swing ends at the foothold it lands on, and a planted foot sits at
its home under the body half way through its stance (the foothold is advanced by half a stance)."""

import numpy as np

from warpanim.gait.walker import creature_walker
from warpanim.rig.creatures import creature

DT = 1 / 30


def test_on_a_straight_walk_each_planted_foot_averages_its_home_over_the_stance():
    c = creature("hexapod", device="cpu")
    wk = creature_walker(c, gaits="tripod", start=[(0, 0, 0)])
    wk.command(0.4)
    off, st, feet = [], [], []
    for f in range(240):
        wk.step(DT)
        if f >= 60:  # at the command's speed (0.4 m/s)
            off.append(wk.feet()[0] - wk._world_homes()[0])
            st.append(wk.stance()[0])
            feet.append(wk.feet()[0])
    off, st, feet = np.array(off), np.array(st), np.array(feet)
    # a swing ends where the foot lands: the touchdown frame moves the foot no more than a swing frame does
    step = np.linalg.norm(np.diff(feet, axis=0), axis=-1)
    touchdown = st[1:] & ~st[:-1]
    # measured 3.6 mm (the min-jerk swing's last frame); a swing aimed without the half stance snaps 81 mm
    assert step[touchdown].max() < 0.011, step[touchdown].max()
    # the body moves steadily under a planted foot: over whole stances the mean of foot - home is 0
    worst = 0.0
    for leg in range(off.shape[1]):
        s = st[:, leg]
        starts = np.flatnonzero(s[1:] & ~s[:-1]) + 1
        ends = np.flatnonzero(s[:-1] & ~s[1:]) + 1
        ends = ends[ends > starts[0]]
        for a, b in zip(starts, ends):
            # sampled at frame ends, the stance's frames lag its middle by half a frame: v dt / 2 along +z
            m = off[a:b, leg][:, [0, 2]].mean(0) - [0.0, 0.4 * DT / 2]
            worst = max(worst, float(np.abs(m).max()))
    # measured 3.5e-7 m (float32 positions 1-3 m from the origin); without the half stance feet land 8 cm off
    assert worst < 1e-6, worst
