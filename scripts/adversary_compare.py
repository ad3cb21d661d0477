"""Adversarial lawful traffic against search (issue 22 item 4): ``tscbench falsify`` with
``--method adversarial --agents ADV`` (uniform points, traffic trained with an ``:adversary`` reward
term) beside ``--method cmaes`` and ``--method random`` (the default traffic: the shipped
checkpoints) at equal budgets, on the shipped example controller and the test controllers of
``tests/falsify_controllers.py``.

    .venv/bin/python scripts/adversary_compare.py --agents runs/adv-s0 --budget 44 --seeds 0,1

Per (controller, method): valid counterexample evaluations, distinct clusters, the evaluation of
the first counterexample (1-based; "-" none), the invalid share (episodes the traffic spoiled:
it caused a collision, left the road or entered the works: never counterexamples), the faulted
share, the lowest rule robustness and the lowest objective of the valid evaluations. Every run
uses its whole budget (no ``--stop-at-first``), so the invalid share is over the same number of
episodes for every method. zipper_v1, ``episode_time`` and ``action_repeat`` as given (default
25 s at 0.04 s per decision: long enough for the merge at the works), the full declared space.
Also the lowest per-atom robustness [m] of b's own literals of the rule (what the adversary is paid to
lower) and of CornerB's order atom, over the valid evaluations. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
import time

EXAMPLE = "exec:.venv/bin/python examples/zipper_b_controller.py"
#: b's own literals of zipper_rule (the adversary's target) and the order atom of CornerB's corner: their lowest
#: per-atom robustness [m] over the valid evaluations (unscaled, so comparable between runs, unlike J)
TARGET = ("NW: not overlaps(b, works)", "Q: right_lane.y_min < b.y", "Q: b.y < right_lane.y_max", "Q: b.x < a.x - 5")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--agents", required=True, help="the adversarial traffic's checkpoint folder")
    ap.add_argument("--seeds", default="0", help="comma-separated seeds")
    ap.add_argument("--budget", type=int, default=44)
    ap.add_argument("--controllers", default=f"{EXAMPLE},tests/falsify_controllers.py:CornerB")
    ap.add_argument("--methods", default="cmaes,random,adversarial")
    ap.add_argument("--episode-time", type=float, default=25.0)
    ap.add_argument("--action-repeat", type=int, default=2)
    ap.add_argument("--popsize", type=int, default=11)
    ap.add_argument("--keep", help="keep each run's outputs in KEEP/CONTROLLER-METHOD-sSEED (default: a temporary folder)")
    args = ap.parse_args()

    from bench.falsify.search import FalsifyConfig, run_falsify

    rows = []
    for ctrl in args.controllers.split(","):
        for method in args.methods.split(","):
            agg = {"cx": 0, "clusters": 0, "invalid": 0, "faulted": 0, "evals": 0, "firsts": [], "rob": [], "J": [],
                   "wall": 0.0, "reasons": {}, "atoms": {}}
            for seed in [int(s) for s in args.seeds.split(",")]:
                cfg = FalsifyConfig(
                    scenario="zipper_v1", controller=ctrl, budget=args.budget, method=method, seed=seed,
                    agents=args.agents if method == "adversarial" else None, popsize=args.popsize,
                    params={"episode_time": args.episode_time, "action_repeat": args.action_repeat},
                )
                t0 = time.perf_counter()
                name = f"{ctrl.split(':')[-1].split('/')[-1].replace(' ', '_')}-{method}-s{seed}"
                with tempfile.TemporaryDirectory() as tmp, contextlib.redirect_stdout(io.StringIO()):
                    _, doc = run_falsify(cfg, f"{args.keep}/{name}" if args.keep else tmp, quiet=True)
                agg["wall"] += time.perf_counter() - t0
                agg["evals"] += doc["evaluations"]
                agg["cx"] += doc["counterexample_evaluations"]
                agg["clusters"] += len(doc["clusters"])
                agg["invalid"] += doc["invalid"]
                agg["faulted"] += doc["faulted"]
                first = doc["first_counterexample"]
                agg["firsts"].append("-" if first is None else str(first + 1))
                rob = doc["best_robustness"].get("zipper_rule")
                if rob is not None:
                    agg["rob"].append(rob)
                if doc["best"]:
                    agg["J"].append(doc["best"]["objective"])
                for r in doc["evaluations_list"]:
                    for label in TARGET:
                        v = r["atoms"].get("zipper_rule", {}).get(label)
                        if v is not None and r["outcome"] != "invalid":
                            agg["atoms"][label] = min(agg["atoms"].get(label, v), v)
                    for why in r["invalid_reasons"]:
                        key = f"{why.get('kind', '?')} by {why.get('caused_by', '?')}"
                        agg["reasons"][key] = agg["reasons"].get(key, 0) + 1
                print(f"{ctrl} {method} seed {seed}: {doc['counterexample_evaluations']} counterexamples"
                      f" ({len(doc['clusters'])} clusters), first {agg['firsts'][-1]}, invalid {doc['invalid']},"
                      f" faulted {doc['faulted']}, best robustness {rob}, best J"
                      f" {doc['best']['objective'] if doc['best'] else None}", flush=True)
            rows.append((ctrl, method, agg))
    print()
    print("| controller | method | traffic | valid counterexamples / evaluations | clusters | first (per seed) |"
          " invalid (traffic at fault) | faulted | lowest rule robustness | lowest J | "
          + " | ".join(f"lowest {t}" for t in TARGET) + " | wall [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|" + "---|" * len(TARGET) + "---|")
    for ctrl, method, a in rows:
        n = max(a["evals"], 1)
        traffic = args.agents if method == "adversarial" else "shipped"
        reasons = ", ".join(f"{k} {v}" for k, v in sorted(a["reasons"].items()))
        print(f"| {ctrl.split(':')[-1] if 'falsify_controllers' in ctrl else ctrl} | {method} | {traffic} |"
              f" {a['cx']} / {a['evals']} | {a['clusters']} | {', '.join(a['firsts'])} |"
              f" {a['invalid']} ({100 * a['invalid'] / n:.0f} %){' ' + reasons if reasons else ''} | {a['faulted']} |"
              f" {min(a['rob']) if a['rob'] else '-':.4} | {min(a['J']) if a['J'] else '-':.4} | "
              + " | ".join(f"{a['atoms'][t]:.3f}" if t in a["atoms"] else "-" for t in TARGET) + f" | {a['wall']:.0f} |")
    print(f"\nbudget {args.budget} per seed, seeds {args.seeds}, zipper_v1, episode_time {args.episode_time:g} s,"
          f" action_repeat {args.action_repeat}, CMA-ES population {args.popsize}")


if __name__ == "__main__":
    main()
