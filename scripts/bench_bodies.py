"""Rigid-body cases of scripts/bench.py (bodies; contacts and piles
are in the contact area's file): free bodies tumbling under gravity, warpanim's
RigidBodySolver against MuJoCo on the same bodies (free joints, contacts off)."""

from __future__ import annotations

import numpy as np

import bench


def _bodies(n, seed=0):
    rng = np.random.default_rng(seed)
    h = rng.uniform(0.05, 0.2, (n, 3))
    x = np.column_stack([rng.uniform(-20, 20, n), rng.uniform(5, 50, n), rng.uniform(-20, 20, n)])
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w = rng.normal(0, 3, (n, 3))
    v = rng.normal(0, 1, (n, 3))
    return h, x, q, v, w


def _mujoco_model(h, x, q, v, w, dt):
    import mujoco

    parts = []
    for k in range(len(h)):
        hx, hy, hz = h[k]
        m = 1000.0 * 8 * hx * hy * hz
        ixx, iyy, izz = m / 3 * (hy**2 + hz**2), m / 3 * (hx**2 + hz**2), m / 3 * (hx**2 + hy**2)
        parts.append(
            f'<body pos="{x[k, 0]} {x[k, 1]} {x[k, 2]}" quat="{q[k, 3]} {q[k, 0]} {q[k, 1]} {q[k, 2]}"><freejoint/>'
            f'<inertial pos="0 0 0" mass="{m}" diaginertia="{ixx} {iyy} {izz}"/>'
            f'<geom type="box" size="{hx} {hy} {hz}" contype="0" conaffinity="0"/></body>'
        )
    xml = (
        f'<mujoco><size memory="256M"/><option timestep="{dt}" gravity="0 -9.81 0"><flag contact="disable"/></option>'
        f"<worldbody>{''.join(parts)}</worldbody></mujoco>"
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    qvel = np.zeros((len(h), 6))
    qvel[:, :3] = v
    qvel[:, 3:] = np.einsum("nji,nj->ni", _rot(q), w)  # MuJoCo's free-joint angular velocity is in the body frame
    data.qvel[:] = qvel.reshape(-1)
    return mujoco, model, data


def _rot(q):
    from warpanim.sim.rigid.bodies import quat_to_matrix

    return quat_to_matrix(q)


@bench.case
def bodies_free_10k(device):
    """10k free boxes tumbling under gravity, one step (dt = 1/240 s): RigidBodySolver vs MuJoCo."""
    import warp as wp

    from warpanim.sim.rigid.bodies import RigidBodyBuilder
    from warpanim.sim.rigid.forces import BodyGravity

    n, dt, steps = 10_000, 1 / 240, 20
    h, x, q, v, w = _bodies(n)
    mujoco, model, data = _mujoco_model(h, x, q, v, w, dt)  # ImportError when mujoco is absent: skipped

    def make():
        b = RigidBodyBuilder()
        for k in range(n):
            b.add_box(h[k], density=1000.0, x=x[k], q=q[k], v=v[k], w=w[k])
        s = b.build(device=device)
        s.add_force(BodyGravity())
        return s

    s = make()
    s.advance(dt * steps, substeps=steps)
    mujoco.mj_forward(model, data)
    for _ in range(steps):
        mujoco.mj_step(model, data)
    mj_x = data.qpos.reshape(n, 7)[:, :3]
    err = float(np.abs(s.positions() - mj_x).max())
    s = make()
    ours = bench.timeit(lambda: s.advance(dt * steps, substeps=steps), sync=lambda: wp.synchronize_device(s.device))
    ours = (ours[0] / steps, ours[1] / steps)

    def mj():
        for _ in range(steps):
            mujoco.mj_step(model, data)

    peer = bench.timeit(mj, repeat=5)
    peer = (peer[0] / steps, peer[1] / steps)
    return [
        bench.Row(
            "bodies_free_10k",
            "10k free boxes tumbling under gravity, per step",
            ours,
            peer,
            f"MuJoCo {mujoco.__version__} (CPU, free joints, contacts off)",
            note=f"same inputs: centres of mass agree with MuJoCo to {err:.1e} m after {steps} steps",
        )
    ]
