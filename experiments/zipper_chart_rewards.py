"""Does a reward spec rank the zipper traffic's behaviours right? (issue 21, before training)

Drives A and C through the training env (``agents.torchrl_env.CoreEnv`` with ``reward=SPEC``, the
training parameters of the chart-taught runs) with fixed behaviours and prints, per B driver and
behaviour, the mean discounted return (gamma per decision, one decision = 5 sim steps) of A and C,
its split over the reward terms, and how many worlds collided, left the road or completed the
script. Behaviours (A and C do the same thing):

- ``reactive``: the scripted reactive drivers (IDM behind the lane-band leader, RSS braking, C
  yields to B): the compliant reference. Used here only to measure, never to train.
- ``stand``: full braking at once (steering as the reactive drivers: lane kept).
- ``crawl``: speed held at 2 m/s (steering as the reactive drivers).
- ``throttle``: full acceleration (steering as the reactive drivers).
- ``random``: seeded uniform normalised actions (0 = keep speed, straight on).
- ``leave``: full right steering, keep speed.

    .venv/bin/python experiments/zipper_chart_rewards.py --worlds 32 --spec "$SPEC"

A row is flagged ``<-- >= half`` when a degenerate behaviour earns at least half of the reactive
return (or, for a negative reactive return, is not at least |R| / 2 below it).
"""

from __future__ import annotations

import argparse

import numpy as np
import torch
from tensordict import TensorDict

from agents.policy import from_vehicle_action
from agents.torchrl_env import CoreEnv
from agents.train import TRAIN_PARAMS, parse_driver
from scenarios.drivers import DRIVERS

BEHAVIOURS = ("reactive", "stand", "crawl", "throttle", "random", "leave")
#: Run ct1's reward spec (docs/results.md, "Chart-taught A and C (issue 21)"; ct2 and ct3: @10,300).
SPEC = ("a=zipper_a@2,300~0.5,1:delta!0; a=zipper_script:delta!0; a=zipper_safe_a:cost; "
        "c=zipper_c@2,300~0.5,1:delta!0; c=zipper_script:delta!0; c=zipper_safe_c:cost")
PARAMS = {"reward_mode": "progress", "collision_penalty": 10, "offroad_penalty": 10, "blocked_penalty": 10,
          "terminate_on_blocked": False, "spawn_spread": 0.5}


def run(spec: str, bspec: str, mode: str, n: int, seed: int, gamma: float) -> dict:
    env = CoreEnv("zipper_v1", n, ["a", "c"], drivers={"b": parse_driver("zipper_v1", "b", bspec)},
                  params={**TRAIN_PARAMS, **PARAMS}, seed=seed, reward=spec, max_steer=0.1)
    env.reset()
    core = env.core
    scripted = {r: DRIVERS["zipper_v1"][r]["reactive"] for r in "ac"}
    rng = np.random.default_rng(seed + 12345)
    names = {r: env.term_names(r) for r in "ac"}
    ret = {r: np.zeros(n) for r in "ac"}
    split = {r: np.zeros((n, len(names[r]))) for r in "ac"}
    disc, alive = np.ones(n), np.ones(n, dtype=bool)
    collided, offroad = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    script = np.zeros(n, dtype=bool)  # zipper_script accepted at some sample before the world ended
    for _ in range(core.max_steps):
        acts = {}
        for r in "ac":
            u = from_vehicle_action(scripted[r].act_batch(core, r), env.vehicle_low, env.vehicle_high)
            v = core.v[:, core.role_index[r]]
            if mode == "stand":
                u[:, 0] = -1.0
            elif mode == "crawl":
                a = np.clip(2.0 * (2.0 - v), env.vehicle_low[0], env.vehicle_high[0])
                u[:, 0] = from_vehicle_action(np.stack([a, np.zeros(n)], 1), env.vehicle_low, env.vehicle_high)[:, 0]
            elif mode == "throttle":
                u[:, 0] = 1.0
            elif mode == "random":
                u = rng.uniform(-1.0, 1.0, size=(n, 2))
            elif mode == "leave":
                u[:, 0], u[:, 1] = 0.0, -1.0
            acts[r] = {"action": torch.as_tensor(u, dtype=torch.float32)}
        nxt = env.step(TensorDict(acts, batch_size=[n]))["next"]
        for r in "ac":
            ret[r] += alive * disc * nxt[r, "reward"].numpy()[:, 0]
            split[r] += (alive * disc)[:, None] * nxt[r, "reward_terms"].numpy()
        collided |= alive & core.collision.any(axis=1)
        offroad |= alive & core.offroad.any(axis=1)
        script |= alive & (core.verdicts()["zipper_script"] == "satisfied")
        disc *= gamma
        alive &= ~nxt["done"].numpy()[:, 0]
        if not alive.any():
            break
    return {"ret": {r: float(ret[r].mean()) for r in "ac"},
            "split": {r: dict(zip(names[r], split[r].mean(0).round(2).tolist())) for r in "ac"},
            "collided": int(collided.sum()), "offroad": int(offroad.sum()),
            "script": int(script.sum())}


def flagged(x: float, best: float) -> bool:
    return x >= best / 2 if best > 0 else x > best - abs(best) / 2


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worlds", type=int, default=32)
    ap.add_argument("--gamma", type=float, default=0.99)
    ap.add_argument("--seed", type=int, default=7000, help="reset seed (held out: training uses 0-99)")
    ap.add_argument("--spec", default=SPEC, help="the reward spec (tscbench train --reward-spec)")
    ap.add_argument("--b", action="append", default=None, help="B drivers (default: compliant and wide)")
    ap.add_argument("--split", action="store_true", help="print the per-term split")
    args = ap.parse_args()
    print(f"spec: {args.spec}")
    worst = 0
    for bspec in args.b or ["compliant", "wide"]:
        rows = {m: run(args.spec, bspec, m, args.worlds, args.seed, args.gamma) for m in BEHAVIOURS}
        best = rows["reactive"]["ret"]
        print(f"\nB = {bspec}  ({args.worlds} worlds, gamma {args.gamma} per decision)")
        print(f"{'behaviour':9s} {'return A':>9s} {'ratio A':>8s} {'return C':>9s} {'ratio C':>8s} "
              f"{'collided':>8s} {'off road':>8s} {'script':>6s}")
        for m, row in rows.items():
            flags = [r for r in "ac" if m != "reactive" and flagged(row["ret"][r], best[r])]
            worst += bool(flags)
            ratio = {r: row["ret"][r] / best[r] if best[r] else float("nan") for r in "ac"}
            print(f"{m:9s} {row['ret']['a']:9.2f} {ratio['a']:8.2f} {row['ret']['c']:9.2f} {ratio['c']:8.2f} "
                  f"{row['collided']:8d} {row['offroad']:8d} {row['script']:6d}" + (f"  <-- >= half ({', '.join(flags)})" if flags else ""))
            if args.split:
                for r in "ac":
                    print(f"    {r}: {row['split'][r]}")
    return 1 if worst else 0


if __name__ == "__main__":
    raise SystemExit(main())
