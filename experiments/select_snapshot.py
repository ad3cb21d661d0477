"""Choose a finished run's policy again, from its snapshots, by ``tscbench train --keep traffic``'s rule
(issue 21, stop 37; stop 34 first tried a similar rule on two fixed B programs).

A run trained with ``--keep success`` (the default) keeps the policy of the best validation success,
which saturates where some training worlds cannot complete the script (``spawn_blocking``): then it
keeps an early policy. ``--keep traffic`` keeps the policy with the fewest phantom stops of the
trained roles plus worlds that ended in a collision, off the road or in a blocked area that one of
them caused (the bench's blame, ``scenarios.blame``), against the run's own
*training* drivers (``--driver``, from the checkpoint's meta) at its training parameters, on the
validation seeds ``agents.evaluate.TRAFFIC_SEED + k``, plus the validation worlds without a success
(the snapshot's own figure, against the evaluation drivers), the later step of tied ones:
``agents.evaluate.traffic_metrics``. This script applies that rule to every snapshot
``DIR/snapshots/STEP/{roles}`` of a run (from ``--min-step`` on). It rolls them out in numpy (float64)
where the trainer uses torch (float32), so a world on a knife's edge can come out differently. It sees
no stress behaviour, no test seed and no held-out B. ``--copy OUT`` copies the chosen snapshot's role
folders there.

``--probe`` applies ``--keep traffic+probe`` (stop 39): the score also counts the phantom stops and
the caused worlds in the scenario's probe worlds (``agents.evaluate.probe_metrics``).
``--recorded`` takes the traffic part of each snapshot's score from the run's own ``eval.json``
(what the trainer measured in torch at that step) and rolls out only the probe worlds, so the choice
differs from the trainer's only where a probe world comes out differently in float64.

    .venv/bin/python experiments/select_snapshot.py runs/cwG-s0 --copy runs/cwG-s0-sel
    .venv/bin/python experiments/select_snapshot.py runs/cwN-s8 --probe --recorded
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", help="a training run's folder (its role folders and snapshots/)")
    ap.add_argument("--min-step", type=int, default=0, help="the first snapshot considered (default: all)")
    ap.add_argument("--episodes", type=int, default=None,
                    help="validation worlds (default: the run's --eval-episodes, as the trainer)")
    ap.add_argument("--copy", metavar="OUT", help="copy the chosen snapshot's role folders into OUT")
    ap.add_argument("--probe", action="store_true", help="the rule of --keep traffic+probe (adds the probe worlds)")
    ap.add_argument("--probe-episodes", type=int, default=100, help="probe worlds (default 100, as the trainer)")
    ap.add_argument("--recorded", action="store_true",
                    help="the traffic part from the run's eval.json (the trainer's own figures); roll out the probe only")
    args = ap.parse_args(argv)

    import scenarios
    from agents.evaluate import TRAFFIC_SEED, evaluate, probe_metrics, traffic_metrics
    from agents.policy import NumpyPolicy
    from agents.train import role_drivers
    from scenarios.lateral import LANE_OFFSET, ROAD_POSITION

    run = Path(args.run)
    snaps = run / "snapshots"
    if not snaps.is_dir():
        raise SystemExit(f"{run}: no snapshots/ folder (a run of tscbench train keeps one per evaluation)")
    cands = sorted((int(p.name), p) for p in snaps.iterdir() if p.name.isdigit() and int(p.name) >= args.min_step)
    if not cands:
        raise SystemExit(f"{snaps}: no snapshot at or after step {args.min_step}")
    roles = sorted(p.name for p in cands[0][1].iterdir() if (p / "meta.json").is_file())
    meta = json.loads((cands[0][1] / roles[0] / "meta.json").read_text())
    cfg = meta["config"]
    scenario, params = meta["scenario"], cfg["scenario_params"]
    episodes = args.episodes or int(cfg["sac"]["eval_episodes"])
    others = tuple(r for r in scenarios.get(scenario).roles if r not in roles)
    recorded = {}
    if args.recorded:
        evals = json.loads((run / "eval.json").read_text())["during_training"]
        recorded = {int(e["env_steps"]): e for e in evals if "traffic_score" in e}
    rows = []
    for step, folder in cands:
        pols = {r: NumpyPolicy.load(folder / r) for r in roles}
        lateral = {"lane_offset": [r for r in roles if pols[r].meta.action_map == LANE_OFFSET],
                   "road_position": [r for r in roles if pols[r].meta.action_map == ROAD_POSITION]}
        val = json.loads((folder / roles[0] / "meta.json").read_text())["evaluation"]["validation"]
        if args.recorded:
            if step not in recorded:
                raise SystemExit(f"{run}/eval.json: no traffic score at step {step} (was it trained with --keep traffic?)")
            m = {k: v for k, v in recorded[step].items() if k.startswith("traffic")}
            # the traffic rule's own part (a traffic+probe run's recorded score also holds its probe)
            m["traffic_score"] = -float(m["traffic/phantom_stops"] + m["traffic/caused_worlds"] + m["traffic/missed_successes"])
        else:
            drivers = role_drivers(scenario, [f"{r}={s}" for r, s in cfg["drivers"].items()], "--driver", others)
            res = evaluate(scenario, {r: pols[r].act for r in roles}, drivers, params, episodes, seed=TRAFFIC_SEED,
                           phantom_roles=roles, **lateral)
            m = traffic_metrics(res, val)
        line = (f"{step:>8}: {m['traffic/phantom_stops']} phantom stops, {m['traffic/caused_worlds']} worlds ended by the"
                f" trained roles ({m['traffic/failed_worlds']} ended in an event) of {episodes}; validation success"
                f" {val['success_rate']:.2f} ({m['traffic/missed_successes']} missed)")
        score = float(m["traffic_score"])
        if args.probe:
            p = probe_metrics(scenario, {r: pols[r].act for r in roles}, params, args.probe_episodes, lateral=lateral)
            score -= p["traffic/probe_stops"] + p["traffic/probe_caused"]
            line += f"; probe: {p['traffic/probe_stops']} phantom stops, {p['traffic/probe_caused']} caused of {args.probe_episodes}"
        rows.append((score, step, folder))
        print(f"{line}; score {score:.0f}", flush=True)
    best = max(rows, key=lambda r: (r[0], r[1]))
    print(f"chosen: {best[1]} (score {best[0]:.0f})")
    if args.copy:
        out = Path(args.copy)
        for r in roles:
            shutil.copytree(best[2] / r, out / r, dirs_exist_ok=True)
        print(f"copied to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
