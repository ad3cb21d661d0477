"""Evaluate trained agents on held-out test seeds, judged by the monitors (the rows of docs/results.md).

    .venv/bin/python scripts/eval_agents.py overtaking_v0 --agents agents/checkpoints/overtaking_v0 --param other_speed=10
    .venv/bin/python scripts/eval_agents.py zipper_v0 --agents agents/checkpoints/zipper_v0 --driver b=late --success-chart zipper_script

Every role with a checkpoint under ``--agents`` is driven by it (deterministic policy); the other
roles by ``--driver ROLE=SPEC`` (default: their scripted compliant driver). Prints one JSON line
with success rate (every rule chart completed, no collision / off-road / blocked area), collision
rate, verdict counts and mean episode time.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import scenarios  # noqa: E402
from agents.evaluate import TEST_SEED, evaluate, success_charts  # noqa: E402
from agents.policy import NumpyPolicy  # noqa: E402
from agents.train import TRAIN_PARAMS, _parse_value, parse_driver  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario")
    ap.add_argument("--agents", required=True, help="folder with <role>/policy.pt")
    ap.add_argument("--driver", action="append", default=[], metavar="ROLE=SPEC")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--success-chart", action="append", default=[], metavar="CHART",
                    help="a chart that must also be completed for a success (the rule charts always count)")
    args = ap.parse_args()
    sc = scenarios.get(args.scenario)
    base = Path(args.agents)
    policies = {r: NumpyPolicy.load(base / r).act for r in sc.roles if (base / r / "policy.pt").exists()}
    drivers = {}
    for item in args.driver:
        r, _, spec = item.partition("=")
        drivers[r] = parse_driver(args.scenario, r, spec)
        policies.pop(r, None)
    for r in sc.roles:  # the rest: their scripted compliant driver
        if r not in policies and r not in drivers:
            drivers[r] = parse_driver(args.scenario, r, "compliant")
    params = dict(TRAIN_PARAMS)
    for item in args.param:
        k, _, v = item.partition("=")
        params[k] = _parse_value(v)
    res = evaluate(args.scenario, policies, drivers, params, args.episodes, seed=TEST_SEED)
    charts = success_charts(sc, args.success_chart)
    out = {"scenario": args.scenario, "agents": sorted(policies), "drivers": args.driver, "params": args.param,
           "success_charts": list(charts), **res.summary(charts)}
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
