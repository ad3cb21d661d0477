"""The probe worlds of ``tscbench train --keep traffic+probe`` for any checkpoint folder (issue 21, stop 39).

``zipper_v1``'s probe (``scenarios.zipper.training.standing_probe``): B stands for good in C's lane
anywhere before the works, C comes up behind it from a gap it can stop in, A drives ahead. For each
folder with ``a/`` and ``c/`` (or ``--scripted``: the scenario's reactive A and C, the baseline) this
prints what the keep rule counts there (``agents.evaluate.probe_metrics``): the worlds that A or C
ended (a collision, off the road, in the works) and their phantom stops, at the checkpoint's own
training parameters (episode time, action repeat) or ``--time``.

    python experiments/probe_worlds.py runs/cwN-s8 agents/checkpoints/zipper_v1 --scripted
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="*", help="checkpoint folders with a/ and c/ (zipper_v1)")
    ap.add_argument("--scripted", action="store_true", help="also the scripted reactive A and C")
    ap.add_argument("--episodes", type=int, default=100, help="probe worlds (default 100, as the trainer)")
    ap.add_argument("--time", type=float, default=None, help="episode time [s] (default: the checkpoint's, 60 for --scripted)")
    args = ap.parse_args(argv)
    if not args.folders and not args.scripted:
        ap.error("give checkpoint folders, --scripted, or both")

    from agents.evaluate import probe_metrics
    from agents.policy import NumpyPolicy
    from scenarios.lateral import LANE_OFFSET, ROAD_POSITION

    sid, roles = "zipper_v1", ("a", "c")
    for folder in map(Path, args.folders):
        pols = {r: NumpyPolicy.load(folder / r) for r in roles}
        params = dict(json.loads((folder / "c" / "meta.json").read_text())["config"].get("scenario_params") or {})
        if args.time is not None:
            params["episode_time"] = args.time
        lateral = {"lane_offset": [r for r in roles if pols[r].meta.action_map == LANE_OFFSET],
                   "road_position": [r for r in roles if pols[r].meta.action_map == ROAD_POSITION]}
        m = probe_metrics(sid, {r: pols[r].act for r in roles}, params, args.episodes, lateral=lateral)
        print(f"{folder}: {m['traffic/probe_caused']} of {args.episodes} worlds ended by A or C, "
              f"{m['traffic/probe_stops']} phantom stops ({params.get('episode_time', 40):g} s)")
    if args.scripted:  # the same worlds with the scenario's reactive drivers for a and c
        t = 60.0 if args.time is None else args.time
        m = probe_metrics(sid, {}, {"episode_time": t, "action_repeat": 5}, args.episodes,
                          traffic={"a": "reactive", "c": "reactive"})
        print(f"scripted reactive A and C: {m['traffic/probe_caused']} of {args.episodes} worlds ended by A or C, "
              f"{m['traffic/probe_stops']} phantom stops ({t:g} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
