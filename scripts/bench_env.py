"""Environment throughput: PettingZoo steps/s and batched vehicle-steps/s, with a highway-env ratio.

Run: ``python scripts/bench_env.py [--seconds 2]``. Monitors and rewards are included in every
number (they run inside each step). The anchor is ``scripts/anchors.py: bench_highway_env``
(highway-env's ``highway-v0`` set up like overtaking_v0: 2 lanes, one controlled and one other
vehicle, continuous actions, 50 Hz simulation and policy); it is optional (None when highway-env is
not installed). Ratios: PettingZoo steps/s over highway-env steps/s (target >= 100x), batched
vehicle-steps/s over highway-env's vehicle-steps/s (2 vehicles per step); target at B = 4096:
>= 2e6 vehicle-steps/s.

Side by side: the PettingZoo rows take ``--rounds`` rounds, each measuring highway-env and then
every scenario for ``--seconds``, so each ratio pairs two numbers taken under the same load (the
machine may be shared); a row gives the median steps/s and the median of the per-round ratios, with
their range. The load average is printed before and after.
"""

from __future__ import annotations

import argparse
import os
import statistics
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


def _load() -> str:
    return "load average " + " ".join(f"{x:.2f}" for x in os.getloadavg())


def _span(values: list[float], fmt: str) -> str:
    return f"{format(statistics.median(values), fmt)} [{format(min(values), fmt)}-{format(max(values), fmt)}]"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="measuring time per case [s] (default: 2)")
    ap.add_argument("--rounds", type=int, default=3,
                    help="rounds of highway-env + every PettingZoo env, alternating (default: 3)")
    ap.add_argument("--batches", type=int, nargs="*", default=[1, 64, 1024, 4096],
                    help="batch sizes of the batched rows (default: 1 64 1024 4096; none: skip them)")
    ap.add_argument("--no-anchor", action="store_true", help="skip highway-env")
    args = ap.parse_args()
    if args.rounds < 1 or args.seconds <= 0:
        ap.error("--rounds must be >= 1 and --seconds > 0")
    print(_load())
    sids = sorted(scenarios.REGISTRY)
    hws: list[float] = []
    pzs: dict[str, list[float]] = {sid: [] for sid in sids}
    for _ in range(args.rounds):
        res = None if args.no_anchor else bench_highway_env(args.seconds)
        if res:
            hws.append(res["steps_per_s"])
        for sid in sids:
            pzs[sid].append(bench_pettingzoo(sid, args.seconds))
    hw = statistics.median(hws) if hws else None
    if args.no_anchor:
        print("highway-env: skipped (--no-anchor)")
    elif hw is None:
        print("highway-env: not measured (pip install -r scripts/requirements-bench.txt)")
    else:
        print(f"highway-env highway-v0 (anchors.bench_highway_env): {_span(hws, '.0f')} steps/s"
              f" = {2 * hw:.0f} vehicle-steps/s (median [range] of {len(hws)} rounds)")
    for sid in sids:
        pz = pzs[sid]
        ratio = f"  ({_span([p / h for p, h in zip(pz, hws)], '.1f')}x highway-env, same rounds)" if hws else ""
        print(f"{sid:14s} PettingZoo: {_span(pz, '.0f')} steps/s{ratio}")
    for sid in sids:
        for b in args.batches:
            vs = bench_batched(sid, b, args.seconds)
            ratio = f"  ({vs / (2 * hw):.0f}x highway-env)" if hw else ""
            print(f"{sid:14s} batched B={b:<5d} {vs:12.0f} vehicle-steps/s{ratio}")
    print(_load())


if __name__ == "__main__":
    main()
