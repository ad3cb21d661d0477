"""How careful is the zipper traffic (a and c) around many kinds of b? The traffic engineer's harness.

    python experiments/traffic_eval.py --agents agents/checkpoints/zipper_v1 [--no-shield] [--episodes 20]
    python experiments/traffic_eval.py --agents reactive      # the scripted reactive a and c
    python experiments/traffic_eval.py --agents builtin       # the first version's scripted a and c

For each b behaviour (the compliant and the reference b, and each program of the *training*
distribution ``scenarios.zipper.training`` alone, with seeds the training never used; not the bench's
held-out stress suite) it runs ``--episodes`` seeded episodes (terminate_on_blocked=false) and
prints: collisions and those caused by a or c (``scenarios.safety.blame_collision``), phantom stops
of a and c (``scenarios.safety.phantom_stops``), near misses (< 2 m), rule + script satisfied, and
with a shielded checkpoint the share of a/c decisions the shield changed. ``--json PATH`` writes the
rows.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import scenarios
from scenarios import safety
from scenarios.drivers import DRIVERS
from scenarios.zipper.training import PROGRAMS, WideB
from tsc_core.evaluation.geometry import footprint_corners, rects_collide

SEED = 3_000_000  #: this harness's seeds (neither training, validation nor the test seeds)
LANES = ((-4.0, 0.0), (0.0, 4.0))
WORKS = (300.0, 360.0, 0.0, 4.0)


def traffic_drivers(spec: str, use_shield: bool, force_shield: bool = False) -> dict:
    from agents.policy import NumpyPolicy
    from agents.policy_drivers import PolicyDriver
    from agents.shield import ShieldedDriver, deploy

    if spec in ("builtin", "reactive"):
        name = "compliant" if spec == "builtin" else "reactive"
        return {r: DRIVERS["zipper_v1"][r][name] for r in "ac"}
    out = {}
    for r in "ac":
        pol = NumpyPolicy.load(Path(spec) / r)
        drv = PolicyDriver(pol, f"checkpoint:{spec}/{r}")
        out[r] = ShieldedDriver(drv) if force_shield else deploy(drv, pol.meta, use_shield)
    return out


def b_behaviours(reference: str) -> dict:
    from agents.policy import NumpyPolicy
    from agents.policy_drivers import PolicyDriver

    out = {"compliant": DRIVERS["zipper_v1"]["b"]["compliant"],
           "reference": PolicyDriver(NumpyPolicy.load(reference), "reference")}
    for k, p in enumerate(PROGRAMS):
        out[f"wide:{p}"] = WideB(seed=7 + k, weights={q: float(q == p) for q in PROGRAMS})
    return out


def run_one(b_driver, traffic: dict, episodes: int, seed: int) -> dict:
    sc = scenarios.get("zipper_v1")
    params = sc.params_cls.from_kwargs(action_repeat=5, terminate_on_blocked=False)
    for d in traffic.values():
        if hasattr(d, "reset_counts"):
            d.reset_counts()
    core = scenarios.ScenarioCore(sc, episodes, params, drivers={**traffic, "b": b_driver}, external=())
    core.reset(seed=seed)
    B, N = episodes, len(core.roles)
    rec = [core._buf[:, :4, :].copy()]
    alive = np.ones(B, dtype=bool)
    end = np.zeros(B, dtype=np.int64)
    coll = np.zeros(B, dtype=bool)
    verdict_ok = np.zeros(B, dtype=bool)
    script_done = np.zeros(B, dtype=bool)
    sc_col = core.chart_index["zipper_script"]
    k = 0
    while alive.any():
        res = core.step(None)
        k += 1
        rec.append(core._buf[:, :4, :].copy())
        st = core.monitors.status[:, sc_col]
        script_done |= alive & (st == 1)  # HOLDS: the script completed at some sample
        ended = alive & (res.terminated | res.truncated)
        if ended.any():
            v = core.verdicts()
            verdict_ok[ended] = (v["zipper_rule"] == "satisfied")[ended]
            coll[ended] = core.collision.any(axis=1)[ended]
            end[ended] = k
            alive &= ~ended
    arr = np.stack(rec)  # (T, B, 4, N)
    t_all = np.arange(len(rec)) * core.dt
    roles = core.roles
    fault = {"a": 0, "b": 0, "c": 0}
    rules: dict[str, int] = {}
    phantom = near = 0
    for w in range(B):
        e = end[w]
        states = {r: {"x": arr[: e + 1, w, 0, i], "y": arr[: e + 1, w, 1, i], "heading": arr[: e + 1, w, 2, i],
                      "v": arr[: e + 1, w, 3, i], "length": np.full(e + 1, 4.5), "width": np.full(e + 1, 1.8)}
                  for i, r in enumerate(roles)}
        t = t_all[: e + 1]
        if coll[w]:
            c = footprint_corners(arr[e, w, 0], arr[e, w, 1], arr[e, w, 2], 4.5, 1.8, 2.8)
            for i in range(N):
                for j in range(i + 1, N):
                    if rects_collide(c[i][None], c[j][None])[0]:
                        bl = safety.blame_collision(states, t, (roles[i], roles[j]), e, LANES)
                        fault[bl["caused_by"]] += 1
                        rules[bl["rule"]] = rules.get(bl["rule"], 0) + 1
        phantom += len(safety.phantom_stops(states, t, ["a", "c"], LANES, blocked=[WORKS]))
        near += len(safety.near_misses(states, t))
    out = {"episodes": B, "collisions": int(coll.sum()), "caused_by_a": fault["a"], "caused_by_c": fault["c"],
           "caused_by_b": fault["b"], "rules": rules, "phantom_stops": phantom, "near_misses": near,
           "rule_and_script": int((verdict_ok & script_done & ~coll).sum())}
    n_int = sum(getattr(d, "interventions", 0) for d in traffic.values())
    n_dec = sum(getattr(d, "decisions", 0) for d in traffic.values())
    if n_dec:
        out["shield_interventions"] = n_int
        out["shield_share"] = round(n_int / n_dec, 5)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--agents", default="agents/checkpoints/zipper_v1", help="checkpoint folder | builtin | reactive")
    ap.add_argument("--no-shield", action="store_true", help="run a shielded checkpoint without its shield")
    ap.add_argument("--shield", action="store_true", help="run any checkpoint with the RSS shield")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--reference", default="agents/checkpoints/zipper_v1/b")
    ap.add_argument("--only", action="append", help="behaviour name(s) to run")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args()
    traffic = traffic_drivers(args.agents, not args.no_shield, args.shield)
    rows = {}
    t0 = time.perf_counter()
    tot = {"collisions": 0, "caused_by_a": 0, "caused_by_c": 0, "phantom_stops": 0}
    for name, drv in b_behaviours(args.reference).items():
        if args.only and name not in args.only:
            continue
        r = rows[name] = run_one(drv, traffic, args.episodes, args.seed)
        for k in tot:
            tot[k] += r[k]
        extra = f" shield {r['shield_share']:.3%}" if "shield_share" in r else ""
        print(f"{name:16s} coll {r['collisions']:3d} (a {r['caused_by_a']}, c {r['caused_by_c']}, b {r['caused_by_b']})"
              f" phantom {r['phantom_stops']:3d} near {r['near_misses']:3d} rule+script {r['rule_and_script']:3d}/{r['episodes']}"
              f"{extra} {r['rules'] or ''}", flush=True)
    print(f"total: {tot} ({time.perf_counter() - t0:.0f} s)")
    if args.json:
        Path(args.json).write_text(json.dumps({"agents": args.agents, "shield": args.shield or not args.no_shield, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
