"""Benchmark: what the bench's returns per reward term cost per episode, in the same run.

For each scenario, bench episodes of the role under test driven by ``builtin:compliant`` (the
traffic: the shipped checkpoints) run under two reward specs, interleaved episode by episode
(the same seeds): the default (each checkpoint's own spec, :mod:`bench.reward`; for
``zipper_v1`` the shaped A and C terms with robustness and hold bonuses) and ``--reward-spec ''``
(every role on the scenario's plain default terms, what the bench's core paid before). The two
runs give the same episodes (the reward judges nothing; checked here). Also timed: the per-step
summing of the terms alone (:meth:`bench.reward.EpisodeReturns.add`). Prints per scenario
the best-of wall time per episode both ways, their ratio, and the summing's cost per step.

    .venv/bin/python scripts/bench_reward_spec.py [--episodes 3] [--scenario zipper_v1]
"""

from __future__ import annotations

import argparse
import time


def main(argv: list[str] | None = None) -> int:
    import scenarios
    from bench.config import BenchConfig
    from bench.reward import EpisodeReturns
    from bench.run import EpisodeRunner

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=3, help="episodes per scenario and spec [3]")
    ap.add_argument("--scenario", action="append", help="scenario id (repeatable) [every registered one]")
    args = ap.parse_args(argv)
    print(f"{'scenario':<24} {'default spec [ms]':>18} {'plain defaults [ms]':>20} {'ratio':>6} {'summing [us/step]':>18}")
    for sid in args.scenario or scenarios.ids():
        runners = {spec: EpisodeRunner(BenchConfig(scenario=sid, controller="builtin:compliant", reward_spec=spec))
                   for spec in (None, "")}
        best = dict.fromkeys(runners, float("inf"))
        try:
            for k in range(args.episodes):
                recs = {}
                for spec, runner in runners.items():
                    t0 = time.perf_counter()
                    recs[spec] = runner.run(k)
                    best[spec] = min(best[spec], time.perf_counter() - t0)
                a, b = recs[None], recs[""]
                assert (a.t == b.t).all() and {c: r.verdict for c, r in a.charts.items()} == {
                    c: r.verdict for c, r in b.charts.items()}, f"{sid} episode {k}: the reward spec changed the episode"
            core = runners[None].core
            acc = EpisodeReturns(core)
            n = 20000
            t0 = time.perf_counter()
            for _ in range(n):
                acc.add(core)
            per_step = (time.perf_counter() - t0) / n
        finally:
            for runner in runners.values():
                runner.close()
        print(f"{sid:<24} {1e3 * best[None]:>18.1f} {1e3 * best['']:>20.1f} {best[None] / best['']:>6.2f}"
              f" {1e6 * per_step:>18.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
