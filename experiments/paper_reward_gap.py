"""How often does the paper's memoryless reward (Eq. 3) pay out for a trace the monitor rejects?

Eq. 3 pays 1 whenever the view of the last node (E) holds at the current sample, whatever came
before; the monitor accepts only traces that pass through A, B, C, D, E in order. This script
rolls out populations of overtaking_v0 episodes (Other parked) and counts the episodes in which
Eq. 3 paid its full reward (1) at some sample although the chart never held:

- ``random``: uniform random normalised actions (zero-centred map), redrawn every 0.1 s;
- ``noisy lane keeping``: drive straight at 10-14 m/s with steering noise;
- ``centre-line pass``: keep the rear axle at y = -0.05 m (right lane by the chart, the footprint
  straddling the centre line) and drive past Other: B, D, E hold in turn, C never does;
- the trained agents in ``--checkpoint`` folders, if given.

    .venv/bin/python experiments/paper_reward_gap.py [--episodes 500] [--checkpoint agents/checkpoints/overtaking_v0/ego]
"""

from __future__ import annotations

import argparse

import numpy as np

from agents.evaluate import TEST_SEED, evaluate
from agents.policy import to_vehicle_action

LOW, HIGH = np.array([-6.0, -0.5]), np.array([3.0, 0.5])
PARAMS = {"action_repeat": 5, "reward_period": 1}


def random_policy(seed: int):
    rng = np.random.default_rng(seed)
    return lambda obs: to_vehicle_action(rng.uniform(-1, 1, (len(obs), 2)), LOW, HIGH)


def lane_policy(y_target: float, v_target: float, steer_noise: float, seed: int):
    rng = np.random.default_rng(seed)
    def act(obs: np.ndarray) -> np.ndarray:
        # observation: margins ..., ego.heading, ego.v; margin[right_lane.y_min < ego.y] = ego.y + 4
        y = obs[:, 1] - 4.0
        heading, v = obs[:, -2], obs[:, -1]
        steer = np.clip(-0.3 * (y - y_target) - 1.5 * heading, -0.5, 0.5)
        steer = steer + rng.normal(0.0, steer_noise, len(obs))
        accel = np.clip(0.8 * (v_target - v), -6.0, 3.0)
        return np.stack([accel, np.clip(steer, -0.5, 0.5)], axis=1)

    return act


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=500)
    ap.add_argument("--checkpoint", action="append", default=[])
    args = ap.parse_args()
    populations = {
        "random actions": random_policy(0),
        "noisy lane keeping": lane_policy(-2.0, 12.0, 0.08, 1),
        "centre-line pass": lane_policy(-0.05, 12.0, 0.0, 2),
    }
    if args.checkpoint:
        from agents.policy import NumpyPolicy

        for path in args.checkpoint:
            populations[f"trained {path}"] = NumpyPolicy.load(path).act
    print(f"overtaking_v0, Other parked, {args.episodes} episodes per population (seeds {TEST_SEED}+k)")
    print(f"{'population':<48} {'Eq.3 paid 1':>11} {'monitor ok':>10} {'paid, rejected':>15}")
    for name, pol in populations.items():
        res = evaluate("overtaking_v0", {"ego": pol}, None, PARAMS, episodes=args.episodes, seed=TEST_SEED)
        paid = res.paper_max["overtaking"] >= 1.0
        ok = res.completed["overtaking"]
        bad = paid & ~ok
        print(f"{name:<48} {paid.sum():>11d} {ok.sum():>10d} {bad.sum():>8d} ({bad.mean():6.1%})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
