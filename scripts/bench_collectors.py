"""Collection throughput of ``tscbench train``: one collector in this process against ``--collector-workers N``.

Run: ``python scripts/bench_collectors.py [--scenario overtaking_v0] [--workers 2] [--num-envs 16] [--batches 20] [--rounds 4]``.

Both collectors are built as :func:`agents.sac.train` builds them (:func:`agents.collectors.build`:
``Collector`` over one ``CoreEnv`` of ``--num-envs`` worlds, or ``MultiSyncCollector`` over N
workers with ``num_envs / N`` worlds each), with the untrained SAC actors of the scenario's agent
roles as the policy (exploring, as in training; no uniform-random phase) and ``decisions_per_batch``
16. Each round collects ``--batches`` batches with each, alternating which goes first, so that a
ratio pairs two numbers taken under the same load. Printed per collector: sim steps per second of
wall time (median and range over the rounds) and the CPU seconds per 1,000 sim steps summed over
this process and the worker processes (``/proc/PID/stat``; the CPU cost, which the machine's load
does not move much). The ratio is the N-worker rate over the in-process rate, per round.

On a machine shared with other jobs the wall rates say what the extra processes buy at that load;
the CPU figures say what they cost.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time


def _cpu_s(pids: list[int]) -> float:
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for pid in pids:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        total += (int(fields[11]) + int(fields[12])) / tick  # utime, stime
    return total


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--scenario", default="overtaking_v0")
    ap.add_argument("--workers", type=int, default=2, help="worker processes of the second collector (default: 2)")
    ap.add_argument("--num-envs", type=int, default=16, help="worlds in all, as tscbench train's default (default: 16)")
    ap.add_argument("--batches", type=int, default=20, help="batches per collector and round (default: 20)")
    ap.add_argument("--rounds", type=int, default=4, help="alternating rounds (default: 4)")
    args = ap.parse_args()

    import torch
    from tensordict.nn import TensorDictSequential

    import scenarios
    from agents.collectors import CollectorPlan, CoreEnvFactory, build
    from agents.run_options import TRAIN_PARAMS
    from agents.sac import Learner, SACConfig

    torch.set_num_threads(1)
    torch.manual_seed(0)
    sc = scenarios.get(args.scenario)
    roles = tuple(sc.agent_roles)
    make_env = CoreEnvFactory(args.scenario, roles, params=dict(TRAIN_PARAMS))
    repeat = TRAIN_PARAMS["action_repeat"]
    cfg = SACConfig(num_envs=args.num_envs)
    env = make_env(args.num_envs, 0)
    learners = [Learner.build(r, env.observation_spec[r, "observation"].shape[-1], -torch.ones(2).numpy(),
                              torch.ones(2).numpy(), cfg, env.full_action_spec_unbatched[r, "action"]) for r in roles]
    policy = TensorDictSequential(*[lr.actor for lr in learners])
    fpb = args.num_envs * cfg.decisions_per_batch
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} cores)")
    print(f"{args.scenario} ({'+'.join(roles)}): {args.num_envs} worlds, {fpb} decisions x {repeat} sim steps per batch;"
          f" {args.batches} batches x {args.rounds} rounds")
    one = build(env, make_env, policy, cfg, fpb, -1, 0)
    many = build(make_env(args.num_envs, 0), make_env, policy, cfg, fpb, -1, 0, CollectorPlan(args.workers))
    its = {"in-process": iter(one), f"{args.workers} workers": iter(many)}
    pids = {"in-process": [os.getpid()], f"{args.workers} workers": [os.getpid(), *(p.pid for p in many.procs)]}
    for it in its.values():  # warm up: worker start-up, first resets
        for _ in range(2):
            next(it)
    rates: dict[str, list[float]] = {k: [] for k in its}
    cpu: dict[str, list[float]] = {k: [] for k in its}
    steps = args.batches * fpb * repeat
    for k in range(args.rounds):
        order = list(its) if k % 2 == 0 else list(its)[::-1]
        for name in order:
            c0, t0 = _cpu_s(pids[name]), time.perf_counter()
            for _ in range(args.batches):
                next(its[name])
            rates[name].append(steps / (time.perf_counter() - t0))
            cpu[name].append((_cpu_s(pids[name]) - c0) / steps * 1000)
    one.shutdown()
    many.shutdown()
    for name in its:
        v, c = rates[name], cpu[name]
        print(f"{name:12s} {statistics.median(v):9.0f} sim steps/s (range {min(v):.0f} - {max(v):.0f}),"
              f" CPU {statistics.median(c):.3f} s per 1,000 sim steps")
    a, b = list(its)
    ratios = [y / x for x, y in zip(rates[a], rates[b])]
    print(f"ratio {b} / {a} (sim steps/s): {statistics.median(ratios):.2f} (range {min(ratios):.2f} - {max(ratios):.2f})")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
