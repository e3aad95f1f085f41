"""Forward + backward against forward alone for a particle rollout (issue 29's speed check).

    python scripts/bench_grad.py [--count 1000000] [--steps 10] [--device cpu]

Runs N particles under gravity, drag and the ground (``toi``) for ``steps`` steps:
``advance`` (in place, captured, thread-split), ``rollout`` without a tape,
``rollout`` recorded on a ``wp.Tape`` and its ``backward``; prints the times per
step, the ratios and the memory a stored step holds.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import warp as wp

import warpanim as wa


def build(n, device, requires_grad):
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (n, 3)) + [0.0, 1.5, 0.0]
    v = rng.normal(size=(n, 3))
    s = wa.ParticleSystem(x, v, mass=0.1, radius=0.01, device=device, requires_grad=requires_grad)
    s.add_force(wa.Gravity())
    s.add_force(wa.Drag(density=1.225, cd=0.47))
    s.add_constraint(wa.Ground(restitution=0.5, friction=0.2, toi=True))
    return s


def timed(fn, repeat=3):
    best = float("inf")
    for _ in range(repeat):
        wp.synchronize()
        t = time.perf_counter()
        fn()
        wp.synchronize()
        best = min(best, time.perf_counter() - t)
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--count", type=int, default=1_000_000)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--device", default=None)
    a = ap.parse_args()
    dev = wa.resolve_device(a.device)
    n, steps, dt = a.count, a.steps, 1.0 / 240.0

    plain = build(n, dev, False)
    plain.advance(dt, steps)  # capture once
    t_adv = timed(lambda: plain.advance(dt, steps))

    fwd = build(n, dev, False)
    fwd.rollout(dt, 1)  # compile
    t_roll = timed(lambda: fwd.rollout(dt, steps))

    grad = build(n, dev, True)
    g = wp.ones(n, dtype=wp.vec3, device=dev)
    with wp.Tape() as tape:  # compile the forward and the adjoint kernels
        st = grad.rollout(dt, 1)
    tape.backward(grads={st[-1].x: g})
    tape.reset()

    def recorded():
        with wp.Tape() as t:
            s = grad.rollout(dt, steps)
        recorded.tape, recorded.states = t, s

    t_tape = timed(recorded, repeat=1)
    t_back = timed(lambda: recorded.tape.backward(grads={recorded.states[-1].x: g}), repeat=1)
    seed = np.ones((n, 3), dtype=np.float32)
    every = max(1, steps // 4)
    t_ckpt = timed(lambda: grad.rollout_gradient(dt, steps, lambda final: (seed, None), every=every), repeat=1)
    s = recorded.states[-1]
    step_bytes = sum(
        getattr(s, f).capacity + (getattr(s, f).grad.capacity if getattr(s, f).grad is not None else 0)
        for f in ("x", "v", "f", "alive", "age", "status")
    )
    print(f"{n} particles, {steps} steps of {dt:.4g} s on {dev}")
    print(f"  advance (in place, graph)   {1e3 * t_adv / steps:8.2f} ms/step")
    print(f"  rollout (forward, no tape)  {1e3 * t_roll / steps:8.2f} ms/step")
    print(f"  rollout on a tape           {1e3 * t_tape / steps:8.2f} ms/step")
    print(f"  backward                    {1e3 * t_back / steps:8.2f} ms/step")
    print(
        f"  forward+backward / forward  {(t_tape + t_back) / t_roll:8.2f}x  (vs advance: {(t_tape + t_back) / t_adv:.2f}x)"
    )
    print(f"  rollout_gradient, every {every:<3d}  {1e3 * t_ckpt / steps:8.2f} ms/step (forward, re-run, backward)")
    print(f"  memory per stored step      {step_bytes / 1e6:8.1f} MB ({step_bytes / n:.0f} B/particle)")


if __name__ == "__main__":
    main()
