"""Where do trained A and C stop? Positions, speeds and lanes of A and C every 5 s (zipper_v1).

Drives A and C by the checkpoints in DIR (``DIR/a``, ``DIR/c``, e.g. a training snapshot) with
the compliant scripted B, in 8 worlds of one reset seed (the scenario's default spawn), and prints
x, v and y of A and C in the first 4 worlds every 5 s of the 40 s episode.

    .venv/bin/python experiments/zipper_probe.py runs/ct3/snapshots/120320
"""

from __future__ import annotations

import argparse

import numpy as np

import scenarios
from agents.train import parse_driver


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dir", help="folder with a/ and c/ checkpoints")
    ap.add_argument("--seed", type=int, default=9000)
    args = ap.parse_args()
    drv = {"b": parse_driver("zipper_v1", "b", "compliant"),
           "a": parse_driver("zipper_v1", "a", f"checkpoint:{args.dir}/a"),
           "c": parse_driver("zipper_v1", "c", f"checkpoint:{args.dir}/c")}
    core = scenarios.make_batched("zipper_v1", 8, drivers=drv, action_repeat=5, reward_period=1)
    core.reset(seed=args.seed)
    ia, ic = core.role_index["a"], core.role_index["c"]
    for t in range(core.max_steps):
        core.step(np.zeros((8, 0, 2)))
        if t % 50 == 49:
            def show(i):
                return (f"x={np.round(core.x[:4, i]).tolist()} v={np.round(core.v[:4, i], 1).tolist()}"
                        f" y={np.round(core.y[:4, i], 1).tolist()}")
            print(f"t={core.t[0]:5.1f}  a: {show(ia)}  |  c: {show(ic)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
