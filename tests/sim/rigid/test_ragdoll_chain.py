"""A ragdoll of a 200-joint skeleton (beyond the exact joint block's 64): the joints are
solved per joint, colour by colour, and the chain falls, coils on the ground and comes
to rest with every joint closed."""

import numpy as np

import warpanim as wa
from warpanim.sim.rigid.forces import BodyGravity
from warpanim.sim.rigid.ragdoll import ragdoll_from_skel


def _chain_skel(n: int) -> str:
    """n + 1 links of 8 cm, each bent a little from its parent (so it coils as it lands)."""
    out = []
    for k in range(n + 1):
        off = "offset 0 0 0" if k == 0 else "offset 0 0.08 0"
        pose = "" if k == 0 else f"pose {0.25 * np.sin(0.37 * k):.3f} 0 {0.3 * np.cos(0.23 * k):.3f}"
        out.append(f"balljoint j{k} {{ {off} boxmin -0.02 0 -0.02 boxmax 0.02 0.08 0.02 {pose}")
    out.append("}" * (n + 1))
    return "\n".join(out)


def test_a_200_joint_chain_ragdoll_falls_and_comes_to_rest_with_closed_joints(tmp_path):
    path = tmp_path / "chain.skel"
    path.write_text(_chain_skel(200))
    sk = wa.read_skel(path, device="cpu")
    low = sk.bounds(sk.pose_dofs())[0][0, 1]
    P = np.eye(4)
    P[1, 3] = 0.3 - low
    rd = ragdoll_from_skel(sk, placement=P, device="cpu")
    assert rd.joints.count == 200
    assert rd.solver.direct == 0  # past the block's size: per-joint colours
    rd.system.add_force(BodyGravity())
    y0 = rd.system.positions()[:, 1].max()
    speeds = []
    for _ in range(4 * 30):
        rd.system.advance(1 / 30, 8)
        speeds.append(np.abs(rd.system.state.body_v.numpy()).max())
    assert rd.system.positions()[:, 1].max() < 0.5 * y0  # it fell
    assert max(speeds[-15:]) < 0.05  # at rest over the last half second
    assert rd.anchor_gaps().max() < 1e-4
    assert rd.system.positions()[:, 1].min() > 0.0
