"""Environment throughput: PettingZoo steps/s and batched vehicle-steps/s, with a highway-env ratio.

Run: ``python scripts/bench_env.py [--seconds 2]``. Monitors and rewards are included in every
number (they run inside each step). The anchor is ``scripts/anchors.py: bench_highway_env``
(highway-env's ``highway-v0`` set up like overtaking_v0: 2 lanes, one controlled and one other
vehicle, continuous actions, 50 Hz simulation and policy); it is optional (None when highway-env is
not installed). Ratios: PettingZoo steps/s over highway-env steps/s (target >= 100x), batched
vehicle-steps/s over highway-env's vehicle-steps/s (2 vehicles per step); target at B = 4096:
>= 2e6 vehicle-steps/s.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

# the sibling helper: `python scripts/bench_env.py` puts scripts/ first on sys.path
from anchors import bench_highway_env

import scenarios


def bench_pettingzoo(sid: str, seconds: float) -> float:
    """Env steps/s of the PettingZoo env (zero actions, auto reset)."""
    env = scenarios.make(sid)
    env.reset(seed=0)
    acts = {a: np.zeros(2, dtype=np.float32) for a in env.possible_agents}
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for _ in range(200):
            env.step({a: acts[a] for a in env.agents})
            if not env.agents:
                env.reset()
        n += 200
    return n / (time.perf_counter() - t0)


def bench_batched(sid: str, batch: int, seconds: float) -> float:
    """Vehicle-steps/s of the batched core (all roles external, random actions, masked resets)."""
    cls = scenarios.REGISTRY[sid]
    core = scenarios.make_batched(sid, batch)
    core.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, size=(16, batch, len(core.external), 2)) * np.array([2.0, 0.02])
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for k in range(16):
            r = core.step(acts[k])
            done = r.terminated | r.truncated
            if done.any():
                core.reset(mask=done)
        n += 16
    return n * batch * len(cls.roles) / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="measuring time per case [s]")
    ap.add_argument("--batches", type=int, nargs="*", default=[1, 64, 1024, 4096])
    ap.add_argument("--no-anchor", action="store_true", help="skip highway-env")
    args = ap.parse_args()
    res = None if args.no_anchor else bench_highway_env(args.seconds)
    hw = res["steps_per_s"] if res else None
    if hw is None:
        print("highway-env: not measured (pip install -r scripts/requirements-bench.txt)")
    else:
        print(f"highway-env highway-v0 (anchors.bench_highway_env): {hw:10.0f} steps/s = {2 * hw:10.0f} vehicle-steps/s")
    for sid in sorted(scenarios.REGISTRY):
        pz = bench_pettingzoo(sid, args.seconds)
        ratio = f"  ({pz / hw:.1f}x highway-env)" if hw else ""
        print(f"{sid:14s} PettingZoo: {pz:10.0f} steps/s{ratio}")
        for b in args.batches:
            vs = bench_batched(sid, b, args.seconds)
            ratio = f"  ({vs / (2 * hw):.0f}x highway-env)" if hw else ""
            print(f"{sid:14s} batched B={b:<5d} {vs:12.0f} vehicle-steps/s{ratio}")


if __name__ == "__main__":
    main()
