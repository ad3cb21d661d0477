"""Discounted training returns of A and C in zipper_v1 under fixed behaviours (is the reward right?).

Before blaming the learner for a stall, check that the reward prefers the wanted behaviour: this
script drives A and C through the training env (``agents.torchrl_env.CoreEnv``, the chart reward
terms of the zipper rows in docs/results.md) with three fixed behaviours, for each scripted B:

- ``scripted``: the compliant scripted drivers (IDM on the right lane, C yields to B);
- ``brake``: full braking, steering as the scripted drivers (the stall the agents fall into);
- ``keep``: no acceleration command (keep speed), steering as the scripted drivers.

It prints the mean discounted return (gamma per decision) of A and C over the worlds.

    .venv/bin/python experiments/zipper_returns.py --worlds 16
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np
import torch
from tensordict import TensorDict

from agents.policy import from_vehicle_action
from agents.torchrl_env import ChartReward, CoreEnv
from agents.train import TRAIN_PARAMS, parse_driver
from scenarios.drivers import DRIVERS


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worlds", type=int, default=16)
    ap.add_argument("--gamma", type=float, default=0.99)
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--a", default="zipper_a@2,300~0.5,1", help="A's own chart term (see --chart-reward)")
    ap.add_argument("--c", default="zipper_c@2,300~0.5,1", help="C's own chart term")
    args = ap.parse_args()
    terms = {r: [replace(ChartReward.parse(spec), violated=0.0), ChartReward("zipper_script", violated=0.0)]
             for r, spec in (("a", args.a), ("c", args.c))}
    params = {**TRAIN_PARAMS, "reward_mode": "progress", "collision_penalty": 3, "offroad_penalty": 3,
              "blocked_penalty": 3, "terminate_on_blocked": False}
    scripted = {r: DRIVERS["zipper_v1"][r]["compliant"] for r in "ac"}
    print(f"{'B':10s} {'behaviour':9s} {'return A':>9s} {'return C':>9s} {'collided':>9s} {'off road':>9s}")
    for bspec in ("compliant", "late", "never", "cut_in"):
        for mode in ("scripted", "brake", "keep"):
            n = args.worlds
            env = CoreEnv("zipper_v1", n, ["a", "c"], drivers={"b": parse_driver("zipper_v1", "b", bspec)},
                          params=params, seed=args.seed, chart_rewards=terms, max_steer=0.1)
            env.reset()
            ret = {r: np.zeros(n) for r in "ac"}
            disc, alive = np.ones(n), np.ones(n, dtype=bool)
            collided, offroad = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
            for _ in range(env.core.max_steps):
                acts = {}
                for r in "ac":
                    u = from_vehicle_action(scripted[r].act_batch(env.core, r), env.vehicle_low, env.vehicle_high)
                    if mode == "brake":
                        u[:, 0] = -1.0
                    elif mode == "keep":
                        u[:, 0] = 0.0
                    acts[r] = {"action": torch.as_tensor(u, dtype=torch.float32)}
                nxt = env.step(TensorDict(acts, batch_size=[n]))["next"]
                for r in "ac":
                    ret[r] += alive * disc * nxt[r, "reward"].numpy()[:, 0]
                collided |= alive & env.core.collision.any(axis=1)
                offroad |= alive & env.core.offroad.any(axis=1)
                disc *= args.gamma
                alive &= ~nxt["done"].numpy()[:, 0]
                if not alive.any():
                    break
            print(f"{bspec:10s} {mode:9s} {ret['a'].mean():9.1f} {ret['c'].mean():9.1f} {collided.sum():9d} {offroad.sum():9d}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
