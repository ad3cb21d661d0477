"""Phantom stops and collisions of checkpoint traffic against a *training* driver of B (issue 21).

The stress suite (``tscbench stress``) measures the traffic against held-out behaviours of B. This
experiment asks the question one step earlier: does the traffic make phantom stops on the very
distribution it was trained on? If it does, more held-out behaviours will not help; the reward or
the training has to change. It rolls the checkpoints of ``a`` and ``c`` out in a batch of worlds
against a scripted or training driver of ``b`` (default ``wide``: :mod:`scenarios.zipper.training`),
at the training setup (``action_repeat`` 5) plus ``--param``, and counts per world the bench's phantom
stops (:func:`scenarios.safety.phantom_stops`: ``v < 1 m/s`` for at least 2 s with a free way) and the
worlds that ended in a collision. The trace is sampled once per decision (0.1 s), as the charts are.

Usage::

    python experiments/training_mix_phantoms.py runs/ctp-s0 --episodes 100
    python experiments/training_mix_phantoms.py runs/ctp-s0 --driver wide --param episode_time=60 --where
    python experiments/training_mix_phantoms.py runs/cws-s0 --program early --stop-prob 1 --param episode_time=40

Prints one line ``AGENTS vs b=DRIVER: P phantom stops in N episodes (W worlds) {...} [(role, 10-s bin), ...]``
and, with ``--where``, each stop with the positions and speeds at its start and the reward terms the
stopping car was paid during it (the checkpoints' own reward spec).
"""

from __future__ import annotations

import argparse
import collections
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("agents", help="checkpoint folder with a/policy.pt and c/policy.pt (zipper_v1)")
    ap.add_argument("--driver", default="wide", help="driver of b: a scripted or training driver name (default: wide)")
    ap.add_argument("--episodes", type=int, default=100, help="worlds, one batch (default: 100)")
    ap.add_argument("--seed", type=int, default=777000, help="seed of world 0 (default: 777000)")
    ap.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                    help="scenario parameter on top of the training setup (repeatable)")
    ap.add_argument("--where", action="store_true", help="print every stop with positions and the terms paid")
    ap.add_argument("--program", help="instead of --driver: the wide mix's b restricted to this program"
                                      " (scenarios.zipper.training.PROGRAMS), e.g. early")
    ap.add_argument("--stop-prob", type=float, help="with --program: the probability of a stop for good (default: 0.15)")
    args = ap.parse_args(argv)

    import numpy as np

    import scenarios
    from agents.policy import NumpyPolicy
    from agents.run_options import TRAIN_PARAMS, param_values, parse_driver
    from bench.reward import reward_of
    from scenarios.blame import scenario_geometry
    from scenarios.lateral import LANE_OFFSET, ROAD_POSITION, action_centres, steer_offsets
    from scenarios.safety import phantom_stops

    sid, traffic = "zipper_v1", ("a", "c")
    cls = scenarios.get(sid)
    n = args.episodes
    pols = {r: NumpyPolicy.load(Path(args.agents) / r) for r in traffic}
    spec = reward_of(cls, None, {r: Path(args.agents) / r for r in traffic}).spec
    params = cls.params_cls.from_kwargs(**{**TRAIN_PARAMS, **param_values(args.param)})
    if args.program:
        from scenarios.zipper.training import PROGRAMS, WideB

        if args.program not in PROGRAMS:
            ap.error(f"--program {args.program!r}: not a program of the wide mix (known: {', '.join(PROGRAMS)})")
        b_driver = WideB(seed=3, weights={p: float(p == args.program) for p in PROGRAMS},
                         stop_prob=0.15 if args.stop_prob is None else args.stop_prob)
        args.driver = f"wide:{args.program} (stop for good {b_driver.stop_prob:g})"
    else:
        b_driver = parse_driver(sid, "b", args.driver)
    core = scenarios.ScenarioCore(cls, n, params, drivers={"b": b_driver},
                                  external=traffic, reward=spec)
    core.reset(seed=args.seed)
    lanes, blocked = scenario_geometry(core.regions, cls.blocked_regions, cls.lanes)
    maps = (LANE_OFFSET, ROAD_POSITION)  # the [accel, offset] actions, steered as agents.evaluate does
    lateral = [[j for j, r in enumerate(traffic) if pols[r].meta.action_map == m] for m in maps]
    centres = [action_centres(cls, m, sid) if rows else None for m, rows in zip(maps, lateral)]
    fields = ("x", "y", "heading", "v", "length", "width")
    rec, paid = [{f: np.array(getattr(core.state, f)) for f in fields}], []
    alive, end, crashed = np.ones(n, bool), np.zeros(n, int), np.zeros(n, bool)
    k = 0
    while alive.any():
        acts = np.stack([pols[r].act(core.obs[r]) for r in traffic], axis=1)
        for rows, cen in zip(lateral, centres):
            if rows:
                steer_offsets(core, acts, traffic, rows, cen)
        res = core.step(acts)
        k += 1
        rec.append({f: np.array(getattr(core.state, f)) for f in fields})
        paid.append(np.array(core.term_values))
        ended = alive & (res.terminated | res.truncated)
        crashed |= ended & core.collision.any(axis=1)
        end[ended] = k
        alive &= ~ended
    dt = params.dt * params.action_repeat
    roles = core.roles
    per_role, per_bin, worlds = collections.Counter(), collections.Counter(), 0
    lines = []
    for b in range(n):
        m = end[b] + 1
        states = {r: {f: np.array([rec[i][f][b, j] for i in range(m)]) for f in fields} for j, r in enumerate(roles)}
        stops = phantom_stops(states, np.arange(m) * dt, list(traffic), lanes, blocked)
        worlds += bool(stops)
        for s in stops:
            per_role[s["entity"]] += 1
            per_bin[(s["entity"], int(s["t"] // 10) * 10)] += 1
            if args.where:
                i = int(round(s["t"] / dt))
                e = min(i + int(round(s["duration"] / dt)), len(paid))
                rows = core.term_rows(s["entity"])
                terms = {nm: round(float(sum(paid[q][rows][kk, b] for q in range(i, e))), 2)
                         for kk, nm in enumerate(core.term_names(s["entity"]))}
                where = " ".join(f"{r}: x={states[r]['x'][i]:.0f} y={states[r]['y'][i]:.1f} v={states[r]['v'][i]:.1f}"
                                 for r in roles)
                lines.append(f"  world {b}: {s['entity']} stops at t = {s['t']:.1f} s for {s['duration']:.1f} s; {where};"
                             f" paid {terms}")
    print(f"{args.agents} vs b={args.driver}: {sum(per_role.values())} phantom stops in {n} episodes ({worlds} worlds)"
          f" {dict(sorted(per_role.items()))} {sorted(per_bin.items())}; {int(crashed.sum())} worlds ended in a collision")
    for line in lines:
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
