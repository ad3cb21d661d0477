"""Pick a run's snapshot by validation on its own training distribution (issue 21, stop 34).

Training keeps the policy with the best validation success against the compliant B, which says
nothing about a B that stops in C's lane. This script rolls every snapshot of a run (``DIR/snapshots/
STEP/{a,c}``, from ``--min-step`` on, and the kept ``DIR/{a,c}``) out against two B drivers *of the
training mix* (:mod:`scenarios.zipper.training`), on validation seeds that no reported figure uses
(``--seed``, default 555000; the reported training-mix figures use 777000 and the stress suite its own
behaviours, none of them in training): the wide mix (phantom stops) and its ``early`` program with a
stop for good (collision worlds), each via ``experiments/training_mix_phantoms.py``. The snapshot
with the fewest collision worlds plus phantom stops wins (ties: the later step); ``--copy OUT``
copies its ``a/`` and ``c/`` there. Selection sees no stress behaviour, no probe and no test seed.

    .venv/bin/python experiments/select_snapshot.py runs/cwk-s1 --copy runs/cwk-s1-sel
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
from pathlib import Path

TOOL = Path(__file__).with_name("training_mix_phantoms.py")


def _count(folder: Path, extra: list[str], seed: int, episodes: int) -> tuple[int, int]:
    out = subprocess.run([sys.executable, str(TOOL), str(folder), "--episodes", str(episodes), "--seed", str(seed),
                          *extra], capture_output=True, text=True, check=True).stdout
    stops = re.search(r"(\d+) phantom stops", out)
    coll = re.search(r"(\d+) worlds ended in a collision", out)
    if not (stops and coll):
        raise SystemExit(f"{folder}: unexpected output of {TOOL.name}: {out[-500:]}")
    return int(stops.group(1)), int(coll.group(1))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", help="a training run's folder (a/, c/, snapshots/)")
    ap.add_argument("--min-step", type=int, default=200000, help="the first snapshot considered (default: 200000)")
    ap.add_argument("--episodes", type=int, default=50, help="worlds per driver (default: 50)")
    ap.add_argument("--seed", type=int, default=555000, help="validation seed of world 0 (default: 555000)")
    ap.add_argument("--copy", metavar="OUT", help="copy the chosen snapshot's a/ and c/ into OUT")
    args = ap.parse_args(argv)
    run = Path(args.run)
    cands = sorted((int(p.name), p) for p in (run / "snapshots").iterdir() if p.name.isdigit() and int(p.name) >= args.min_step)
    if not any((folder / "c" / "policy.npz").read_bytes() == (run / "c" / "policy.npz").read_bytes() for _, folder in cands):
        cands.append((10**12, run))  # the kept policy, where it is not one of the snapshots
    rows = []
    for step, folder in cands:
        stops, wide_coll = _count(folder, ["--param", "episode_time=60"], args.seed, args.episodes)
        early_stops, early_coll = _count(folder, ["--program", "early", "--stop-prob", "1", "--param", "episode_time=40"],
                                         args.seed, args.episodes)
        score = stops + wide_coll + early_stops + early_coll
        name = "kept" if step == 10**12 else str(step)
        rows.append((score, step, name, folder))
        print(f"{name:>8}: wide {stops} phantom stops, {wide_coll} collision worlds; early {early_stops} phantom stops,"
              f" {early_coll} collision worlds; score {score}", flush=True)
    best = min(rows, key=lambda r: (r[0], -r[1]))
    print(f"chosen: {best[2]} (score {best[0]})")
    if args.copy:
        out = Path(args.copy)
        for r in ("a", "c"):
            shutil.copytree(best[3] / r, out / r, dirs_exist_ok=True)
        print(f"copied to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
