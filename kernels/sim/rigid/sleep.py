"""Islands and sleeping for rigid bodies (Box2D's and Bullet's scheme).

An island is a connected set of dynamic bodies, linked by this step's contact
pairs and by joints (static bodies and planes do not link). Each body keeps a sleep
timer (s): how long its speed ``|v| + |w| r`` (``r`` its bounding radius) has stayed
below the threshold. An island whose every body's timer exceeds the sleep time goes
to sleep as a whole: its velocities and momenta are zeroed, and the integrator and
the contact solver skip it (``awake = 0``). It wakes, again as a whole, when any of
its bodies is awake this step: a body that touches it while awake joins its island,
and a body pushed by a force other than gravity wakes in the integrator
(:func:`~warpanim.kernels.sim.rigid.bodies.body_velocities`).

The island pass runs in one thread (union-find in pair order, deterministic); the
timers are one thread per body.
"""

import warp as wp

from .arrays import BodyArrays
from .colour import PairManifolds

wp.set_module_options({"enable_backward": False})


@wp.func
def find_root(root: wp.array(dtype=wp.int32), i: int) -> int:
    r = i
    while root[r] != r:
        root[r] = root[root[r]]  # path halving
        r = root[r]
    return r


@wp.func
def unite(root: wp.array(dtype=wp.int32), a: int, b: int):
    ra = find_root(root, a)
    rb = find_root(root, b)
    if ra < rb:
        root[rb] = ra
    elif rb < ra:
        root[ra] = rb


@wp.kernel
def islands_wake(
    n: int, pair_count: int, man: PairManifolds, n_joints: int, jparent: wp.array(dtype=wp.int32),
    jchild: wp.array(dtype=wp.int32), bodies: BodyArrays, root: wp.array(dtype=wp.int32),
    flag: wp.array(dtype=wp.int32), timer: wp.array(dtype=float),
):  # fmt: skip
    """One thread: the islands of this step's contact pairs and the joints (``root[i]``:
    the island's lowest body), then every body of an island with an awake body is woken,
    and so is one a force woke (``awake = 2``, from the integrator); a woken body's timer
    restarts."""
    im = bodies.inv_mass
    for i in range(n):
        root[i] = i
        flag[i] = 0
    for p in range(pair_count):
        if man.ncon[p] > 0:
            a = man.a[p]
            b = man.b[p]
            if b >= 0:
                if im[a] > 0.0 and im[b] > 0.0:
                    unite(root, a, b)
    for j in range(n_joints):
        a = jparent[j]
        b = jchild[j]
        if a >= 0:
            if im[a] > 0.0 and im[b] > 0.0:
                unite(root, a, b)
    for i in range(n):
        r = find_root(root, i)
        root[i] = r
        if im[i] > 0.0 and bodies.awake[i] != 0:
            flag[r] = 1
    for i in range(n):
        if im[i] > 0.0:
            if bodies.awake[i] == 2 or (bodies.awake[i] == 0 and flag[root[i]] != 0):
                bodies.awake[i] = 1
                timer[i] = 0.0  # woken: a full sleep_time before it may sleep again


@wp.kernel
def sleep_timers(
    first: int, bodies: BodyArrays, radius: wp.array(dtype=float), never: wp.array(dtype=wp.int32),
    timer: wp.array(dtype=float), speed: float, dt: float,
):  # fmt: skip
    """An awake body's timer grows by ``dt`` while ``|v| + |w| r < speed`` (m/s), else restarts."""
    i = wp.tid() + wp.max(first, 0)
    if bodies.inv_mass[i] > 0.0 and bodies.awake[i] != 0:
        s = wp.length(bodies.v[i]) + wp.length(bodies.w[i]) * radius[i]
        if s < speed and never[i] == 0:
            timer[i] = timer[i] + dt
        else:
            timer[i] = 0.0


@wp.kernel
def sleep_islands(
    n: int, bodies: BodyArrays, root: wp.array(dtype=wp.int32), timer: wp.array(dtype=float),
    least: wp.array(dtype=float), sleep_time: float, P: wp.array(dtype=wp.vec3), L: wp.array(dtype=wp.vec3),
):  # fmt: skip
    """One thread: an awake island whose least timer reaches ``sleep_time`` (s) sleeps:
    ``awake = 0`` and its velocities and momenta zeroed."""
    im = bodies.inv_mass
    for i in range(n):
        least[i] = 1.0e30
    for i in range(n):
        if im[i] > 0.0 and bodies.awake[i] != 0:
            r = root[i]
            least[r] = wp.min(least[r], timer[i])
    for i in range(n):
        if im[i] > 0.0 and bodies.awake[i] != 0:
            if least[root[i]] >= sleep_time:
                bodies.awake[i] = 0
                bodies.v[i] = wp.vec3(0.0)
                bodies.w[i] = wp.vec3(0.0)
                P[i] = wp.vec3(0.0)
                L[i] = wp.vec3(0.0)
