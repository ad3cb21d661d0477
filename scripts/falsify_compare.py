"""Search against sampling: ``tscbench falsify`` with ``--method cmaes`` and ``--method random`` at
equal budgets over many seeds, on the test controllers of ``tests/falsify_controllers.py`` (a B
whose failure corner is 0.53 % of the space: smooth ``CornerB``, rugged ``RuggedB``).

    .venv/bin/python scripts/falsify_compare.py --seeds 10 --budget 50

Per (controller, method, objective): the share of seeds that found a counterexample within the
budget and the evaluations until the first one (median over the seeds that found one; a seed
that found none counts as "> budget"). Every run stops after the batch that found its first
counterexample (``--stop-at-first``), so "evaluations" counts whole batches up to it in
``evaluations`` and the index of the first counterexample in ``first``. Scenario zipper_v1 with the
scripted traffic (``--agents builtin``), 10 s episodes at a 0.04 s decision period
(``action_repeat=2``), the full declared space (12 dimensions). Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--seed-start", type=int, default=0, help="first seed (seeds seed-start .. seed-start + seeds - 1)")
    ap.add_argument("--seed-list", help="explicit seeds, comma-separated (instead of --seeds / --seed-start)")
    ap.add_argument("--budget", type=int, default=50)
    ap.add_argument("--controllers", default="CornerB,RuggedB")
    ap.add_argument("--configs", default="cmaes:atoms,random:atoms,cmaes:robustness",
                    help="method:objective pairs (comma-separated)")
    ap.add_argument("--episode-time", type=float, default=10.0)
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()

    from bench.falsify.search import FalsifyConfig, run_falsify

    rows = []
    for ctrl in args.controllers.split(","):
        for conf in args.configs.split(","):
            method, objective = conf.split(":")
            firsts, found, evals, wall = [], 0, 0, 0.0
            seeds = ([int(x) for x in args.seed_list.split(",")] if args.seed_list
                     else list(range(args.seed_start, args.seed_start + args.seeds)))
            for seed in seeds:
                cfg = FalsifyConfig(
                    scenario="zipper_v1", controller=f"tests/falsify_controllers.py:{ctrl}", budget=args.budget,
                    method=method, objective=objective, seed=seed, agents="builtin", workers=args.workers,
                    params={"episode_time": args.episode_time, "action_repeat": 2}, stop_at_first=True,
                )
                t0 = time.perf_counter()
                with tempfile.TemporaryDirectory() as out:
                    import contextlib
                    import io

                    with contextlib.redirect_stdout(io.StringIO()):
                        _, doc = run_falsify(cfg, out, quiet=True)
                wall += time.perf_counter() - t0
                evals += doc["evaluations"]
                if doc["first_counterexample"] is not None:
                    found += 1
                    firsts.append(doc["first_counterexample"] + 1)
                print(f"{ctrl} {method}:{objective} seed {seed}: first counterexample at "
                      f"{'-' if doc['first_counterexample'] is None else doc['first_counterexample'] + 1}"
                      f" ({doc['evaluations']} evaluations, best J {doc['best']['objective'] if doc['best'] else None})",
                      flush=True)
            med = statistics.median(firsts) if firsts else None
            rows.append((ctrl, method, objective, found, len(seeds), med, sorted(firsts), evals, wall))
    print()
    print("| controller | method | objective | seeds with a counterexample | evaluations to the first (median; found ones) |"
          " all firsts | episodes run | wall [s] |")
    print("|---|---|---|---|---|---|---|---|")
    for ctrl, method, objective, found, n, med, firsts, evals, wall in rows:
        print(f"| {ctrl} | {method} | {objective} | {found}/{n} ({100 * found / n:.0f} %) | "
              f"{'-' if med is None else f'{med:g}'} | {', '.join(map(str, firsts)) or '-'} | {evals} | {wall:.0f} |")
    print(f"\nbudget {args.budget} episodes per seed, seeds {args.seed_list or f'{args.seed_start}..{args.seed_start + args.seeds - 1}'}, zipper_v1 --agents builtin, "
          f"episode_time {args.episode_time:g} s, action_repeat 2")


if __name__ == "__main__":
    main()
