"""Graph-coloured Gauss-Seidel: the contact solver's sweeps split over threads.

The constraints are coloured so that no two of one colour move the same dynamic
body (Box2D v3's solver sets; static bodies and planes never conflict, they are
never written). A sweep then runs colour by colour, one thread per constraint of
the colour: the threads of a colour touch disjoint bodies, so the result does not
depend on how a colour is split over threads, and the same bits come out at any
thread count (and on CUDA). A contact "constraint" is a body pair's manifold (its
contacts are contiguous in the contact list and solved in list order by one
thread), so a box's four corner contacts on another box take one colour, not four.

Colouring is greedy in pair order (:func:`colour_pairs`, one thread: each pair takes
the lowest colour free on both its bodies, a bit per colour in each body's mask), so
it is the same on every run; pairs beyond ``MAX_COLOURS - 1`` colours go to the last,
overflow, set which one thread solves in order (:func:`solve_range`).
"""

import warp as wp

from .arrays import BodyArrays, ContactList, ContactRows, JointArrays, JointRows
from .contact import apply_impulse, contact_live, solve_contact, solve_joint
from .joint_block import solve_joint_block

wp.set_module_options({"enable_backward": False})

MAX_COLOURS = 64  # colour 63 is the overflow set (solved by one thread)
OVERFLOW = wp.constant(MAX_COLOURS - 1)


@wp.struct
class PairManifolds:
    """The collider's pairs as the coloured solver's constraints: pair p's contacts are
    ``[offset[p], offset[p] + ncon[p])`` of the contact list; ``order`` lists the pairs
    with contacts colour by colour, colour k being ``order[start[k]:start[k + 1]]``
    (``cursor``: scratch of the sort). The solver's rows (and a copy of the contacts) are
    stored in that colour order, pair p's at ``[row[p], row[p] + ncon[p])``, so a colour's
    threads read contiguous memory (:func:`fill_slots` maps each contact to its row)."""

    a: wp.array(dtype=wp.int32)
    b: wp.array(dtype=wp.int32)
    ncon: wp.array(dtype=wp.int32)
    offset: wp.array(dtype=wp.int32)
    colour: wp.array(dtype=wp.int32)
    order: wp.array(dtype=wp.int32)
    start: wp.array(dtype=wp.int32)
    cursor: wp.array(dtype=wp.int32)
    row: wp.array(dtype=wp.int32)


@wp.kernel
def clear_masks(first: int, mask: wp.array(dtype=wp.int64), level: wp.array(dtype=wp.int32)):
    i = wp.tid() + wp.max(first, 0)
    mask[i] = wp.int64(0)
    level[i] = 0


@wp.func
def lowest_free(m: wp.int64, lo: int) -> int:
    """The lowest colour ``>= lo`` whose bit is clear in ``m`` (``OVERFLOW`` if none)."""
    k = wp.min(lo, OVERFLOW)
    while k < OVERFLOW and ((m >> wp.int64(k)) & wp.int64(1)) != wp.int64(0):
        k += 1
    return k


@wp.kernel
def colour_pairs(
    pair_count: int, man: PairManifolds, normal: wp.array(dtype=wp.vec3), inv_mass: wp.array(dtype=float),
    awake: wp.array(dtype=wp.int32), mask: wp.array(dtype=wp.int64), level: wp.array(dtype=wp.int32), up: wp.vec3, support: int,
):  # fmt: skip
    """One thread: greedy colours of the pairs with contacts, in pair order, then the
    pairs listed colour by colour (a counting sort, stable) and ``start`` (``MAX_COLOURS + 1``
    entries; the host reads it to size the launches).

    ``support = 1``: a pair whose normal is within 60 degrees of ``up`` (one body rests on
    the other) takes a colour no lower than its lower body's ``level``, one above the
    colours of the pairs that hold that body up, so each sweep solves a stack from the
    ground up as the serial sweep does (plain red-black colouring of a stack lets support
    climb one box per sweep, and tall stacks drift). A level assigned after its pair is
    seen (a lower body listed later) is not waited for: the order degrades, never breaks."""
    for k in range(MAX_COLOURS + 1):
        man.start[k] = 0
    for p in range(pair_count):
        col = int(-1)
        a = man.a[p]
        b = man.b[p]
        da = inv_mass[a] > 0.0
        db = b >= 0
        if db:
            db = inv_mass[b] > 0.0
        live = (da and awake[a] != 0) or (db and awake[b] != 0)  # a sleeping island's pairs: no colour, not solved
        if man.ncon[p] > 0 and live:
            m = wp.int64(0)
            if da:
                m = m | mask[a]
            if db:
                m = m | mask[b]
            lo = int(0)
            upper = int(-1)
            if support != 0:
                ny = wp.dot(normal[man.offset[p]], up)  # normal from b to a
                if ny > 0.5:
                    upper = a
                    if db:
                        lo = level[b]
                elif ny < -0.5:
                    if db:
                        upper = b
                    if da:
                        lo = level[a]
            col = lowest_free(m, lo)
            if col < OVERFLOW:
                bit = wp.int64(1) << wp.int64(col)
                if da:
                    mask[a] = mask[a] | bit
                if db:
                    mask[b] = mask[b] | bit
                if upper >= 0:
                    level[upper] = wp.max(level[upper], col + 1)
            man.start[col + 1] = man.start[col + 1] + 1
        man.colour[p] = col
    for k in range(MAX_COLOURS):
        man.start[k + 1] = man.start[k + 1] + man.start[k]
    for k in range(MAX_COLOURS):
        man.cursor[k] = man.start[k]
    for p in range(pair_count):
        col = man.colour[p]
        if col >= 0:
            man.order[man.cursor[col]] = p
            man.cursor[col] = man.cursor[col] + 1
    r = int(0)
    for i in range(man.start[MAX_COLOURS]):
        p = man.order[i]
        man.row[p] = r
        r += man.ncon[p]
    for p in range(pair_count):  # pairs of sleeping islands: rows after every colour's
        if man.ncon[p] > 0 and man.colour[p] < 0:
            man.row[p] = r
            r += man.ncon[p]


@wp.kernel
def fill_slots(first: int, pair_count: int, man: PairManifolds, slot: wp.array(dtype=wp.int32)):
    """Contact ``offset[p] + k`` (the collider's order) -> row ``row[p] + k`` (colour order)."""
    p = wp.tid() + wp.max(first, 0)
    if p < pair_count:
        o = man.offset[p]
        r = man.row[p]
        for k in range(man.ncon[p]):
            slot[o + k] = r + k


@wp.func
def warm_pair(p: int, man: PairManifolds, contacts: ContactList, rows: ContactRows, bodies: BodyArrays):
    o = man.row[p]
    for c in range(o, o + man.ncon[p]):
        J = contacts.normal[c] * rows.jn[c] + rows.jt[c]
        if wp.dot(J, J) > 0.0 and contact_live(contacts.body_a[c], contacts.body_b[c], bodies):
            apply_impulse(contacts.body_a[c], contacts.body_b[c], J, rows.r_a[c], rows.r_b[c], bodies)


@wp.func
def solve_pair(
    p: int, man: PairManifolds, contacts: ContactList, rows: ContactRows, rolling: float, bodies: BodyArrays
):
    o = man.row[p]
    for c in range(o, o + man.ncon[p]):
        solve_contact(c, contacts, rows, rolling, bodies)


@wp.kernel
def warm_colour(
    first: int, start: int, count: int, man: PairManifolds, contacts: ContactList, rows: ContactRows,
    bodies: BodyArrays,
):  # fmt: skip
    """The warm-start impulses of colour ``order[start:start + count]``, one thread per pair."""
    i = wp.tid() + wp.max(first, 0)
    if i < count:
        warm_pair(man.order[start + i], man, contacts, rows, bodies)


@wp.kernel
def solve_colour(
    first: int, start: int, count: int, man: PairManifolds, contacts: ContactList, rows: ContactRows,
    rolling: float, bodies: BodyArrays,
):  # fmt: skip
    """One Gauss-Seidel pass over colour ``order[start:start + count]``, one thread per pair."""
    i = wp.tid() + wp.max(first, 0)
    if i < count:
        solve_pair(man.order[start + i], man, contacts, rows, rolling, bodies)


@wp.kernel
def solve_range(
    start: int, end: int, iterations: int, warm: int, man: PairManifolds, contacts: ContactList,
    rows: ContactRows, rolling: float, bodies: BodyArrays,
):  # fmt: skip
    """``order[start:end]`` in one thread, in order, ``iterations`` times (``warm = 1``: their
    warm-start impulses instead). A range of whole colours run this way gives the same bits
    as the colours' split launches (within a colour no two pairs share a body, so the order
    inside it does not matter); the overflow set and colours too small to split run so,
    in one launch instead of one per colour."""
    for _it in range(iterations):
        for i in range(start, end):
            p = man.order[i]
            if warm != 0:
                warm_pair(p, man, contacts, rows, bodies)
            else:
                solve_pair(p, man, contacts, rows, rolling, bodies)


@wp.kernel
def clear_rolling(first: int, count: int, rows: ContactRows):
    c = wp.tid() + wp.max(first, 0)
    if c < count:
        rows.jr[c] = wp.vec2(0.0)


@wp.kernel
def solve_joint_colour(
    first: int, order: wp.array(dtype=wp.int32), start: int, count: int, use_bias: int, points: int,
    joints: JointArrays, jrows: JointRows, bodies: BodyArrays,
):  # fmt: skip
    """One pass over a colour of joints (no two share a dynamic body), one thread each."""
    i = wp.tid() + wp.max(first, 0)
    if i < count:
        solve_joint(order[start + i], joints, jrows, use_bias, points, bodies)


@wp.kernel
def solve_joint_block_once(n_joints: int, use_bias: int, joints: JointArrays, jrows: JointRows, bodies: BodyArrays):
    """The exact point block of every joint (one thread; :mod:`.joint_block`)."""
    solve_joint_block(n_joints, use_bias, joints, jrows, bodies)


@wp.kernel
def carry_joint_bias(first: int, jrows: JointRows):
    """No unbiased sweep ran: carry the whole point impulse to the next step's warm start."""
    j = wp.tid() + wp.max(first, 0)
    jrows.lam[j] = jrows.lam[j] + jrows.lam_b[j]
