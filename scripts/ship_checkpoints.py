"""Copy trained role checkpoints into ``agents/checkpoints/<scenario>/<role>/`` for shipping.

Adds to each checkpoint's metadata a ``smoke`` figure: the success rate on the first
``--smoke-episodes`` held-out test seeds with the drivers used in its final evaluation, which
``tests/test_checkpoints.py`` re-measures bit for bit.

    .venv/bin/python scripts/ship_checkpoints.py runs/ot-bc5/ego runs/zac-d2/a runs/zac-d2/c runs/zb-d2/b
    .venv/bin/python scripts/ship_checkpoints.py runs/tac-s0/a runs/tac-s0/c --shield a --shield c

``--shield ROLE`` declares the RSS safety layer (:mod:`agents.shield`) part of that role's deployment
(``config.deployment = {"shield": "rss"}``; the bench and the smoke figure then run it) and adds
``evaluation.final_shielded``: the final evaluation (the same held-out test seeds and drivers) with
the shield on; ``evaluation.final`` stays the learned policy alone.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from agents.policy import read_meta, write_numpy_twin
from agents.shipped import CHECKPOINTS, smoke_check


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="checkpoint folders (<run>/<role>)")
    ap.add_argument("--smoke-episodes", type=int, default=10)
    ap.add_argument("--shield", action="append", default=[], metavar="ROLE",
                    help="deploy ROLE with the RSS shield (repeatable)")
    args = ap.parse_args()
    copied = []
    for src in map(Path, args.runs):  # copy everything first: roles trained together are checked together
        meta = read_meta(src)
        dst = CHECKPOINTS / meta.scenario / meta.role
        dst.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src / "policy.pt", dst / "policy.pt")
        write_numpy_twin(dst)  # policy.npz: the bench loads the weights without torch
        data = json.loads((src / "meta.json").read_text())
        data["evaluation"].pop("during_training", None)  # kept in the run's log, not in the shipped file
        data["evaluation"]["smoke"] = None
        if meta.role in args.shield:
            data["config"]["deployment"] = {"shield": "rss"}
        (dst / "meta.json").write_text(json.dumps(data, indent=2) + "\n")
        copied.append((src, dst, data))
    for src, dst, data in copied:
        if data["config"].get("deployment"):
            n = data["evaluation"].get("final_episodes", 200)
            data["evaluation"]["final_shielded"] = smoke_check(dst, n)
            print(f"{dst}: with the shield, {n} test episodes: {data['evaluation']['final_shielded']}")
        smoke = smoke_check(dst, args.smoke_episodes)
        data["evaluation"]["smoke"] = smoke
        (dst / "meta.json").write_text(json.dumps(data, indent=2) + "\n")
        print(f"{src} -> {dst}: smoke {smoke}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
