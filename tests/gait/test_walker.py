"""The procedural walker: planted stance feet, feet on the ground per gait, gait blends, terrain, paths."""

import math

import numpy as np
import pytest

from warpanim.errors import ValidationError
from warpanim.gait.terrain import Heightfield
from warpanim.gait.walker import GaitSchedule, Path, creature_walker, wasp_walker
from warpanim.rig.creatures import creature

DT = 1 / 30


def run(wk, frames):
    """Foot ends [F, N, L, 3] from FK, stance [F, N, L] and IK errors [F, N, L] per frame."""
    ends, st, err = [], [], []
    for _ in range(frames):
        wk.step(DT)
        ends.append(wk.foot_ends())
        st.append(wk.stance())
        err.append(wk.ik_error())
    return np.array(ends), np.array(st), np.array(err)


def stance_drift(ends, st):
    """Largest move of a foot end between two frames in which it is planted (m)."""
    both = st[1:] & st[:-1]
    return float(np.linalg.norm(np.diff(ends, axis=0), axis=-1)[both].max())


@pytest.fixture(scope="module")
def hills():
    return Heightfield.hills(size=30, amplitude=0.12, seed=3, device="cpu")


@pytest.mark.parametrize("gait,least", [("tripod", 3), ("wave", 5)])
def test_hexapod_stance_feet_stay_planted_on_hills(hills, gait, least):
    c = creature("hexapod", device="cpu")
    wk = creature_walker(c, gaits=gait, terrain=hills, count=3, start=[(0, 0, 0), (2, 0, 1.0), (-2, 1, -2.0)])
    speed = 0.4 if gait == "tripod" else 0.12
    wk.command(speed, [0.0, 0.3, -0.2])
    ends, st, err = run(wk, 150)
    assert stance_drift(ends, st) < 2.5e-6  # measured 6.1e-7 (tripod), 8.2e-7 (wave)
    assert st.sum(-1).min() >= least
    assert err.max() < 1e-4
    # straight on at the command's speed, reached at max_accel: sum of min(a k dt, v) dt
    travelled = np.sum(np.minimum(wk.max_accel * DT * np.arange(1, 151), speed)) * DT
    assert np.linalg.norm(wk.xz[0]) == pytest.approx(travelled, rel=1e-9)
    # planted feet are on the ground
    feet = wk.feet()[st[-1]]
    assert np.abs(feet[:, 1] - hills.height(feet[:, 0], feet[:, 2])).max() < 1e-5


def test_speed_change_blends_walk_into_trot_without_a_pop():
    c = creature("quadruped", device="cpu")
    wk = creature_walker(c, blend_time=1.0)
    names, offs, ends_all, st_all = [], [], [], []
    for f in range(150):
        wk.command(0.5 if f < 45 else 1.2)
        wk.step(DT)
        names.append(wk.gait_names()[0])
        offs.append(wk.offsets[0].copy())
        ends_all.append(wk.foot_ends())
        st_all.append(wk.stance())
    ends, st = np.array(ends_all), np.array(st_all)
    assert names[40] == "walk" and names[-1] == "trot"
    walk, trot = wk.schedule.gaits[0], wk.schedule.gaits[1]
    # half way through the blend the offsets are half way round
    k = names.index("trot")  # the speed crosses the walk's 0.8 m/s at max_accel
    assert abs(k - (45 + (0.8 - 0.5) / (wk.max_accel * DT))) <= 1
    mid = offs[k + 14]
    assert np.allclose(np.mod(mid - walk.blend(trot, 15 / 30).offsets + 0.5, 1) - 0.5, 0, atol=1e-9)
    assert np.allclose(offs[-1], trot.offsets + np.round(offs[-1] - trot.offsets), atol=1e-9)
    # feet move continuously: no frame-to-frame jump larger than a fast swing covers
    step = np.linalg.norm(np.diff(ends, axis=0), axis=-1)
    steady = step[110:].max()  # the steady trot's fastest swing per frame; accelerating may swing faster, never jump
    assert step[k - 2 : k + 30].max() < 1.5 * steady, (step[k - 2 : k + 30].max(), steady)
    assert stance_drift(ends, st) < 1.6e-6  # measured 5.4e-7


def test_body_height_and_tilt_follow_a_slope():
    slope = 0.2
    x = np.linspace(-10, 10, 41)
    terrain = Heightfield(np.tile(slope * x, (41, 1)), (-10, -10), 0.5, device="cpu")
    c = creature("quadruped", device="cpu")
    wk = creature_walker(c, terrain=terrain, start=[(0, 0, 0)])
    wk.command(0.6)
    run(wk, 60)
    up = wk.rot[0][:, 1]
    want = np.array([-slope, 1.0, 0.0]) / math.hypot(slope, 1.0)
    assert np.dot(up, want) > math.cos(math.radians(0.5))
    ground = terrain.height(wk.pos[0, 0], wk.pos[0, 2])
    assert wk.pos[0, 1] - ground == pytest.approx(c.stand_height / math.hypot(slope, 1.0), abs=0.02)


def test_walker_follows_a_curved_path():
    path = Path.curve([(0, 0), (1.5, 1.5), (3, 1)], samples=200)
    c = creature("hexapod", device="cpu")
    wk = creature_walker(c, start=[(0, 0, math.pi / 4)])
    wk.follow(path, 0.5, lookahead=0.6)
    far = 0.0
    for _ in range(270):
        wk.step(DT)
        s = path.closest(wk.xz)
        far = max(far, float(np.linalg.norm(path.at(s) - wk.xz)))
    assert far < 0.15
    assert np.linalg.norm(wk.xz[0] - path.points[-1]) < 0.3


def test_biped_walks_with_planted_feet():
    c = creature("biped", device="cpu")
    wk = creature_walker(c)
    wk.command(1.0, 0.2)
    ends, st, err = run(wk, 90)
    assert stance_drift(ends, st) < 1e-6 and st.sum(-1).min() >= 1  # measured 3.2e-7


def test_course_wasp_walks_tripod_and_wave(cse169):
    import warpanim as wa

    sk = wa.read_skel(cse169 / "wasp.skel", device="cpu")
    skin = wa.read_skin(cse169 / "wasp.skin", sk)
    terrain = Heightfield.hills(amplitude=0.1, device="cpu")
    for gait, least, speed in (("tripod", 3, 0.4), ("wave", 5, 0.15)):
        wk = wasp_walker(sk, skin, gait, terrain=terrain)
        wk.command(speed, 0.1)
        ends, st, err = run(wk, 120)
        assert stance_drift(ends, st) < 4e-6  # measured 1.0e-6 and 1.3e-6
        assert st.sum(-1).min() >= least
        assert np.linalg.norm(wk.xz[0]) > 0.5 * speed * 120 * DT
        # it walks head first: the wasp's head (-Z of its root) leads
        w = sk.fk(wk.dofs.numpy())[0]
        head = w[sk.joint_names.index("head"), :3, 3] - w[0, :3, 3]
        heading = np.array([math.sin(wk.yaw[0]), 0, math.cos(wk.yaw[0])])
        assert np.dot(head, heading) > 0.3


def test_bad_walker_input_is_refused():
    c = creature("hexapod", device="cpu")
    wk = creature_walker(c)
    with pytest.raises(ValidationError, match="finite"):
        wk.command(float("nan"))
    with pytest.raises(ValidationError, match="dt"):
        wk.step(0.0)
    with pytest.raises(ValidationError, match="set_gait"):
        wk.set_gait("gallop")
    with pytest.raises(ValidationError, match="start must be 2 finite"):
        creature_walker(c, count=2, start=[(0, 0, 0)])
    with pytest.raises(ValidationError, match="differ from the legs"):
        creature_walker(c, gaits="trot")
    with pytest.raises(ValidationError, match="not finite"):
        Heightfield([[0.0, np.nan], [0.0, 0.0]])
    with pytest.raises(ValidationError, match="increase"):
        GaitSchedule([("walk", 1.0), ("trot", 0.5)])
    with pytest.raises(ValidationError, match="Path"):
        Path([(0, 0)])
