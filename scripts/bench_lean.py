"""The lean ``B = 1`` path against the batched code at ``B = 1``, in the same run, per scenario.

Run: ``python scripts/bench_lean.py [--steps 300] [--repeats 30]``. For every registered scenario
two PettingZoo envs take the same seeded random actions, one on the lean path (the default at
``B = 1``: :mod:`scenarios.lean`, :mod:`tsc_core.evaluation.letters_one`) and one with the lean path switched
off (``env.core._lean = None``: :func:`scenarios.sample.compute` and the batched letters). Printed:
microseconds per env step and per sample evaluation (the core's ``_compute``), each the minimum
over ``--repeats`` blocks of ``--steps`` calls of process CPU time (robust to other load on the
machine, unlike wall-clock steps/s), and the ratio batched / lean. Both paths give the same results
bit for bit (``tests/test_lean_step.py``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import scenarios


def _per_call_us(fn, calls: int, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        for _ in range(calls):
            fn()
        best = min(best, time.process_time() - t0)
    return best / calls * 1e6


def bench(sid: str, calls: int, repeats: int, lean: bool) -> tuple[float, float]:
    """(us per env step, us per sample evaluation) of one env on the lean or the batched path."""
    env = scenarios.make(sid)
    if not lean:
        env.core._lean = None
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    table = rng.uniform(-1, 1, (256, 2)).astype(np.float32) * np.float32(2.0)
    k = [0]

    def step() -> None:
        i = k[0] = (k[0] + 1) % 256
        env.step({a: table[(i + j) % 256] for j, a in enumerate(env.agents)})
        if not env.agents:
            env.reset()

    core = env.core
    step_us = _per_call_us(step, calls, repeats)
    sample_us = _per_call_us(lambda: core._compute(core._buf, core._S), calls, repeats)
    return step_us, sample_us


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=300, help="calls per timed block [300]")
    ap.add_argument("--repeats", type=int, default=30, help="timed blocks; the minimum is reported [30]")
    args = ap.parse_args()
    print(f"{'scenario':24s} {'step batched':>13s} {'step lean':>10s} {'ratio':>6s}   "
          f"{'sample batched':>15s} {'sample lean':>12s} {'ratio':>6s}   [us, process CPU time]")
    for sid in sorted(scenarios.REGISTRY):
        sb, cb = bench(sid, args.steps, args.repeats, lean=False)
        sl, cl = bench(sid, args.steps, args.repeats, lean=True)
        print(f"{sid:24s} {sb:13.1f} {sl:10.1f} {sb / sl:5.2f}x   {cb:15.1f} {cl:12.1f} {cb / cl:5.2f}x")


if __name__ == "__main__":
    main()
