"""``--lockstep K`` against ``K = 1`` in the same process: the episodes' CPU time per simulated second.

Run: ``python scripts/bench_lockstep.py [--episodes 8] [--episode-time 10] [--k 1 --k 8]``. For
each case (controller ``builtin:compliant`` or the bundled ``exec:`` example; scripted traffic or
the shipped checkpoints with their shield) it runs the same seeded zipper_v1 episodes with
:func:`bench.run.run_episodes` once per K (no report is written, start-up excluded: the bundle is
compiled before the first timing) and prints the CPU seconds of this process and of the
controller programs (``os.times`` of the waited children), the wall seconds, the simulated
seconds per CPU second and per wall second, and the ratio of the CPU rate to the first K's. The
machine this was written on is shared and loaded, so the CPU rates are the ones to read. ``--core``:
only the core's own CPU per world-step, K = 8 single-world cores against one batched core of 8 worlds.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from bench.config import BenchConfig
from bench.run import run_episodes

EXAMPLE = f"exec:{sys.executable} examples/zipper_b_controller.py"
CASES = [("builtin:compliant", "builtin"), ("builtin:compliant", None), (EXAMPLE, "builtin"), (EXAMPLE, None)]


def measure(controller: str, agents: str | None, episodes: int, episode_time: float, k: int) -> dict:
    cfg = BenchConfig(scenario="zipper_v1", controller=controller, episodes=episodes, seed=0, agents=agents,
                      params={"episode_time": episode_time}, lockstep=k)
    c0, ch0, w0 = time.process_time(), os.times(), time.perf_counter()
    recs = run_episodes(cfg)
    c1, ch1, w1 = time.process_time(), os.times(), time.perf_counter()
    kids = (ch1.children_user + ch1.children_system) - (ch0.children_user + ch0.children_system)
    sim = sum(float(r.t[-1]) for r in recs)
    return {"sim": sim, "cpu": c1 - c0, "kids": kids, "wall": w1 - w0}


def core_costs(steps: int = 300, K: int = 8) -> None:
    """CPU per world-step of the zipper core alone (no controller, no records): ``K`` single-world cores
    stepped one after the other (the scalar path, as the interleaved lockstep runs them) against one
    batched core of ``K`` worlds (numpy over the batch, as the lockstep before stop 32 ran them)."""
    from bench.plan import build_core, plan_run

    for agents in (None, "builtin"):
        plan, built = plan_run(BenchConfig(scenario="zipper_v1", controller="builtin:compliant", episodes=1, agents=agents))
        built.close()
        one, many = build_core(plan), build_core(plan, batch_size=K)
        a1, aK = np.zeros((1, 1, 2)), np.zeros((K, 1, 2))
        for _ in range(2):  # the second round is printed (the first warms the caches and the memo)
            one.reset(seed=0)
            c0 = time.process_time()
            for _ in range(K * steps):
                one.step_world(a1)
            t1 = (time.process_time() - c0) / (K * steps)
            many.reset(seed=list(range(K)))
            c0 = time.process_time()
            for _ in range(steps):
                many.step(aK)
            tK = (time.process_time() - c0) / (K * steps)
        print(f"core alone, {'checkpoint' if agents is None else 'scripted'} traffic: B = 1 {1e6 * t1:6.0f} us per world-step,"
              f" B = {K} {1e6 * tK:6.0f} us per world-step (x {tK / t1:.2f})", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--episode-time", type=float, default=10.0, help="seconds per episode (default 10)")
    ap.add_argument("--k", type=int, action="append", help="lockstep K values (default: 1 and 8)")
    ap.add_argument("--case", type=int, action="append", help=f"only these cases (0-{len(CASES) - 1})")
    ap.add_argument("--core", action="store_true", help="only the core's CPU per world-step: B = 1 against B = 8")
    args = ap.parse_args()
    if args.core:
        core_costs()
        return
    ks = args.k or [1, 8]
    measure("builtin:compliant", "builtin", 1, 1.0, 1)  # compile the bundle, import what the runs need
    print(f"load average {os.getloadavg()[0]:.1f}")
    for i, (controller, agents) in enumerate(CASES):
        if args.case and i not in args.case:
            continue
        base = None
        for k in ks:
            r = measure(controller, agents, args.episodes, args.episode_time, k)
            rate = r["sim"] / (r["cpu"] + r["kids"])
            base = base or rate
            print(f"{controller.split(':')[0]:8s} {'scripted' if agents else 'checkpoint':10s} K={k:2d}: sim {r['sim']:5.0f} s"
                  f"  bench CPU {r['cpu']:6.2f} s  controllers CPU {r['kids']:5.2f} s  wall {r['wall']:6.1f} s"
                  f"  sim-s/CPU-s {rate:6.1f}  sim-s/wall-s {r['sim'] / r['wall']:6.1f}  x K={ks[0]}: {rate / base:5.2f}"
                  f"  load {os.getloadavg()[0]:.1f}", flush=True)


if __name__ == "__main__":
    main()
