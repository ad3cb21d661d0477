"""``--lockstep K`` against ``K = 1`` in the same process: the episodes' CPU time per simulated second.

Run: ``python scripts/bench_lockstep.py [--episodes 8] [--episode-time 10] [--k 1 --k 8]``. For
each case (controller ``builtin:compliant`` or the bundled ``exec:`` example; scripted traffic or
the shipped checkpoints with their shield) it runs the same seeded zipper_v1 episodes with
:func:`bench.run.run_episodes` once per K (no report is written, start-up excluded: the bundle is
compiled before the first timing) and prints the CPU seconds of this process and of the
controller programs (``os.times`` of the waited children), the wall seconds, the simulated
seconds per CPU second and per wall second, and the ratio of the CPU rate to the first K's. The
machine this was written on is shared and loaded, so the CPU rates are the ones to read.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--episode-time", type=float, default=10.0, help="seconds per episode (default 10)")
    ap.add_argument("--k", type=int, action="append", help="lockstep K values (default: 1 and 8)")
    ap.add_argument("--case", type=int, action="append", help=f"only these cases (0-{len(CASES) - 1})")
    args = ap.parse_args()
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
