"""Rigid-body benchmark cases (registered into scripts/bench.py).

- ``rigid_pile_1k`` / ``rigid_pile_10k``: N spheres and boxes (half each, 0.1 m)
  dropped in a lattice onto the ground, ms per step (dt = 1/240 s, 10 solver
  iterations) after a warm-up that puts them in contact; against MuJoCo (CPU,
  the same scene as an MJCF string, PGS with 10 iterations) and PyBullet
  (DIRECT, 10 solver iterations, free bodies as btRigidBody through
  ``useMaximalCoordinates``), each in this process on the same lattice.
- ``rigid_broad_10k``: the hash-grid broad phase against the O(N^2) brute force
  at 10,000 bodies (same pairs; see tests/sim/rigid/test_collide.py).
"""

from __future__ import annotations

import numpy as np

import bench

DT = 1 / 240
ITERS = 10
R = 0.1  # sphere radius = box half-extent (m)


def _lattice(n: int, seed: int = 0):
    """Body centres (Y up), kinds (0 sphere, 1 box) and yaw angles of a lattice pile."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n / 8)))  # about 8 layers
    spacing = 2.3 * R
    k = np.arange(n)
    layer, rem = np.divmod(k, side * side)
    ix, iz = np.divmod(rem, side)
    x = np.stack([(ix - side / 2) * spacing, R + 0.02 + layer * spacing, (iz - side / 2) * spacing], 1)
    x[:, [0, 2]] += rng.uniform(-0.02, 0.02, (n, 2))  # not perfectly stacked: they tumble into a pile
    return x, k % 2, rng.uniform(0, np.pi, n)


def _ours(n: int, device: str):
    import warp as wp

    from warpanim.sim.rigid.bodies import RigidBodyBuilder
    from warpanim.sim.rigid.contact import ContactSolver
    from warpanim.sim.rigid.forces import BodyGravity

    x, kind, yaw = _lattice(n)
    b = RigidBodyBuilder()
    for i in range(n):
        q = (0.0, np.sin(yaw[i] / 2), 0.0, np.cos(yaw[i] / 2))
        if kind[i] == 0:
            b.add_sphere(R, x=x[i], q=q, friction=0.5)
        else:
            b.add_box((R, R, R), x=x[i], q=q, friction=0.5)
    s = b.build(device=device)
    s.add_force(BodyGravity())
    s.add_constraint(ContactSolver(iterations=ITERS, plane_friction=0.5))
    return s, lambda steps: s.advance(DT * steps, substeps=steps), lambda: wp.synchronize_device(s.device)


def _mujoco(n: int):
    import mujoco

    x, kind, yaw = _lattice(n)
    geoms = []
    for i in range(n):
        px, py, pz = x[i][0], -x[i][2], x[i][1]  # Y up -> Z up
        quat = f"{np.cos(yaw[i] / 2):.6f} 0 0 {np.sin(yaw[i] / 2):.6f}"  # wxyz, about z (up)
        g = f'type="sphere" size="{R}"' if kind[i] == 0 else f'type="box" size="{R} {R} {R}"'
        geoms.append(
            f'<body pos="{px:.5f} {py:.5f} {pz:.5f}" quat="{quat}"><freejoint/>'
            f'<geom {g} density="1000" friction="0.5 0.005 0.0001"/></body>'
        )
    xml = (
        f'<mujoco><option timestep="{DT}" solver="PGS" iterations="{ITERS}" gravity="0 0 -9.81"/>'
        f'<size memory="2G"/><worldbody><geom type="plane" size="0 0 1" friction="0.5 0.005 0.0001"/>'
        + "".join(geoms)
        + "</worldbody></mujoco>"
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)

    def step(steps):
        for _ in range(steps):
            mujoco.mj_step(model, data)

    return step, lambda: int(data.ncon)


def _pybullet(n: int):
    import pybullet as p

    cid = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81, physicsClientId=cid)
    p.setPhysicsEngineParameter(fixedTimeStep=DT, numSolverIterations=ITERS, physicsClientId=cid)
    plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
    ground = p.createMultiBody(0, plane, physicsClientId=cid)
    p.changeDynamics(ground, -1, lateralFriction=0.5, physicsClientId=cid)
    sph = p.createCollisionShape(p.GEOM_SPHERE, radius=R, physicsClientId=cid)
    box = p.createCollisionShape(p.GEOM_BOX, halfExtents=[R, R, R], physicsClientId=cid)
    x, kind, yaw = _lattice(n)
    m_s, m_b = 1000 * 4 / 3 * np.pi * R**3, 1000 * 8 * R**3
    for i in range(n):
        pos = [x[i][0], -x[i][2], x[i][1]]
        orn = [0, 0, np.sin(yaw[i] / 2), np.cos(yaw[i] / 2)]
        body = p.createMultiBody(
            m_s if kind[i] == 0 else m_b, sph if kind[i] == 0 else box, basePosition=pos, baseOrientation=orn,
            useMaximalCoordinates=True, physicsClientId=cid,
        )  # fmt: skip
        p.changeDynamics(body, -1, lateralFriction=0.5, physicsClientId=cid)

    def step(steps):
        for _ in range(steps):
            p.stepSimulation(physicsClientId=cid)

    return step, lambda: p.disconnect(cid)


def _pile_rows(n: int, device: str, warm: int, steps: int, repeat: int):
    s, ours_step, sync = _ours(n, device)
    ours_step(warm)
    sync()
    t_ours = bench.timeit(lambda: ours_step(steps), repeat=repeat, sync=sync)
    ours = (t_ours[0] / steps, t_ours[1] / steps)
    contacts = s.solver.stages[0].count
    rows = []
    try:
        mj_step, mj_ncon = _mujoco(n)
        mj_step(warm)
        t = bench.timeit(lambda: mj_step(steps), repeat=repeat)
        rows.append(
            bench.Row(
                f"pile_{n}_vs_mujoco",
                f"{n} bodies, 1 step",
                ours,
                (t[0] / steps, t[1] / steps),
                "MuJoCo",
                note=f"contacts: ours {contacts}, mujoco {mj_ncon()}",
            )  # fmt: skip
        )
    except ImportError:
        pass
    try:
        pb_step, pb_close = _pybullet(n)
        pb_step(warm)
        t = bench.timeit(lambda: pb_step(steps), repeat=repeat)
        pb_close()
        rows.append(bench.Row(f"pile_{n}_vs_pybullet", f"{n} bodies, 1 step", ours, (t[0] / steps, t[1] / steps),
                              "PyBullet"))  # fmt: skip
    except ImportError:
        pass
    if not rows:
        raise ImportError("neither mujoco nor pybullet is installed (pip install '.[bench]')")
    return rows


@bench.case
def rigid_pile_1k(device):
    """1,000 spheres and boxes piling on the ground: ms per step vs MuJoCo and PyBullet."""
    return _pile_rows(1000, device, warm=60, steps=20, repeat=5)


@bench.case
def rigid_pile_10k(device):
    """10,000 spheres and boxes piling on the ground: ms per step vs MuJoCo and PyBullet."""
    return _pile_rows(10_000, device, warm=30, steps=5, repeat=3)


@bench.case
def rigid_broad_10k(device):
    """Broad phase at 10,000 bodies: hash grid vs brute force (the same pairs)."""
    import warp as wp

    from warpanim.sim.rigid.collide import Collider

    s, _, sync = _ours(10_000, device)
    grid, brute = Collider(margin=0.01), Collider(margin=0.01, broad="brute")
    grid.bind(s.model)
    brute.bind(s.model)
    grid.find_pairs(s.model, s.state)
    brute.find_pairs(s.model, s.state)
    same = {tuple(p) for p in grid.pairs()} == {tuple(p) for p in brute.pairs()}
    t_grid = bench.timeit(lambda: grid.find_pairs(s.model, s.state), repeat=7, sync=sync)
    t_brute = bench.timeit(lambda: brute.find_pairs(s.model, s.state), repeat=3, sync=sync)
    wp.synchronize_device(s.device)
    return [
        bench.Row(
            "broad_10k_vs_brute",
            "10k bodies, pairs",
            t_grid,
            t_brute,
            "brute force O(N^2)",
            note=f"{grid.pair_count} pairs, same set: {same}",
        )  # fmt: skip
    ]
