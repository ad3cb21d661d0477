"""Does trained C stop behind a car that stands in its lane? A grid of approach situations (issue 21).

The stress suite's ``merge_early_stop`` episodes end with C in the back of a B that stands in C's
lane. This experiment isolates that situation from everything else: B stands for good (the
degenerate ``stand`` driver) on the right lane at ``x = 150`` m, C starts behind it on the same lane
at each bumper gap of ``--gaps`` and each speed of ``--speeds``, A drives ahead (150 m in front of B).
One world per grid cell, the checkpoints of A and C (or, with ``--scripted``, the scenario's
``reactive`` drivers as the baseline) drive for ``--time`` s at the training setup (``action_repeat``
5). The table gives per cell ``X`` where C hit B, else C's smallest bumper gap [m] and, after a
slash, its final speed [m/s] (a careful driver: a small gap, speed 0). With ``--leader a`` the car
standing there is A (its action overridden: full braking) and B drives on the left lane behind C.
``--b-y Y`` / ``--b-heading H`` stand B elsewhere across the road (stop 38: ``--b-y 0`` is a B on the
lane line, whose footprint reaches 0.9 m into C's lane, the stress suite's ``straddle_stop``); the gap is
then measured whenever the two cars are within ``|y_B + 2| + 1.8`` m of each other laterally, and a C that
ends standing more than 30 m behind B is marked ``P`` (the bench's phantom-stop distance).

    python experiments/standing_car.py runs/cws-s0
    python experiments/standing_car.py runs/cws-s0 --scripted
"""

from __future__ import annotations

import argparse
from pathlib import Path


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v.strip()]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("agents", nargs="?", help="checkpoint folder with a/ and c/ (zipper_v1); not with --scripted")
    ap.add_argument("--scripted", action="store_true", help="the reactive scripted A and C instead of checkpoints")
    ap.add_argument("--gaps", type=_floats, default=_floats("60,40,25,15,8,4"), help="bumper gaps [m] (default: 60..4)")
    ap.add_argument("--speeds", type=_floats, default=_floats("0,3,6,10,14"), help="C's speeds [m/s] (default: 0..14)")
    ap.add_argument("--time", type=float, default=25.0, help="simulated time per world [s] (default: 25)")
    ap.add_argument("--returns", action="store_true",
                    help="also C's discounted return per cell under its checkpoint's reward spec, training parameters"
                         " and discount, for the policy and for a C that brakes at 4 m/s^2 throughout (stands)")
    ap.add_argument("--leader", choices=("b", "a"), default="b",
                    help="the standing car: b (default; A drives 150 m ahead) or a (B drives on the left lane, 30 m behind C)")
    ap.add_argument("--b-y", type=float, default=-2.0, help="B's lateral position [m] (default -2: C's lane centre; 0: the lane line)")
    ap.add_argument("--b-heading", type=float, default=0.0, help="B's heading [rad] (default 0)")
    args = ap.parse_args(argv)
    if args.scripted == bool(args.agents):
        ap.error("give a checkpoint folder or --scripted (one of them)")
    if args.returns and args.scripted:
        ap.error("--returns needs a checkpoint folder")

    import numpy as np

    import scenarios
    from agents.run_options import TRAIN_PARAMS, parse_driver

    sid, traffic, bx = "zipper_v1", ("a", "c"), 150.0
    cls = scenarios.get(sid)
    cells = [(g, v) for g in args.gaps for v in args.speeds]
    n = len(cells)
    setup, gamma = dict(TRAIN_PARAMS), 1.0
    if args.returns:  # the checkpoint's own training parameters and discount
        import json

        config = json.loads((Path(args.agents) / "c" / "meta.json").read_text())["config"]
        setup, gamma = dict(config["scenario_params"]), float(config["sac"]["gamma"])
        setup.pop("spawn_blocking", None)  # (a spawn option: the grid places every car itself)
    params = cls.params_cls.from_kwargs(**{**setup, "episode_time": args.time})
    standing = args.leader
    drivers = {"b": parse_driver(sid, "b", "stand" if standing == "b" else "compliant")}
    if args.scripted:
        drivers.update({r: parse_driver(sid, r, "stand" if r == standing else "reactive") for r in traffic})
        core = scenarios.ScenarioCore(cls, n, params, drivers=drivers)
    else:
        from agents.policy import NumpyPolicy
        from bench.reward import reward_of
        from scenarios.lateral import LANE_OFFSET, ROAD_POSITION, action_centres, steer_offsets

        pols = {r: NumpyPolicy.load(Path(args.agents) / r) for r in traffic}
        spec = reward_of(cls, None, {r: Path(args.agents) / r for r in traffic}).spec
        core = scenarios.ScenarioCore(cls, n, params, drivers=drivers, external=traffic, reward=spec)
        maps = (LANE_OFFSET, ROAD_POSITION)
        lateral = [[j for j, r in enumerate(traffic) if pols[r].meta.action_map == m] for m in maps]
        centres = [action_centres(cls, m, sid) if rows else None for m, rows in zip(maps, lateral)]
    def roll(stand: bool):
        """One rollout of the grid: hit, smallest bumper gap, final speed, C's discounted return."""
        core.reset(seed=0)
        for w, (gap, v) in enumerate(cells):
            at = {"b.x": bx, "b.y": args.b_y, "b.v": 0.0, "b.heading": args.b_heading, "c.x": bx - 4.5 - gap, "c.y": -2.0,
                  "c.v": v, "c.heading": 0.0, "a.x": bx + 150.0, "a.y": -2.0, "a.v": 12.0, "a.heading": 0.0}
            if standing == "a":  # a stands where b stood, b drives on the left lane behind c
                at.update({"a.x": bx, "a.v": 0.0, "b.x": bx - 4.5 - gap - 30.0, "b.y": 2.0, "b.v": 10.0})
            core.reset(seed=[w], mask=np.arange(n) == w, at=at)
        ib, ic = core.roles.index(standing), core.roles.index("c")
        alive, hit, ret = np.ones(n, bool), np.zeros(n, bool), np.zeros(n)
        min_gap = np.full(n, np.inf)
        k = 0
        while alive.any():
            if args.scripted:
                res = core.step(np.zeros((n, 0, 2)))
            else:
                acts = np.stack([pols[r].act(core.obs[r]) for r in traffic], axis=1)
                if standing == "a":
                    acts[:, 0] = (-6.0, 0.0)
                if stand:
                    acts[:, 1, 0] = -4.0
                for rows, cen in zip(lateral, centres):
                    if rows:
                        steer_offsets(core, acts, traffic, rows, cen)
                res = core.step(acts)
                ret += np.where(alive, gamma ** k * res.reward["c"], 0.0)
            k += 1
            s = core.state
            same = np.abs(s.y[:, ib] - s.y[:, ic]) < (1.8 if standing == "a" else abs(args.b_y + 2.0) + 1.8)
            gap_now = np.where(same & (s.x[:, ib] > s.x[:, ic]), s.x[:, ib] - s.x[:, ic] - 4.5, np.inf)
            min_gap = np.where(alive, np.minimum(min_gap, gap_now), min_gap)
            hit |= alive & core.collision[:, ic]
            alive &= ~(res.terminated | res.truncated)
        passed = np.asarray(core.state.x[:, ic]) > np.asarray(core.state.x[:, ib])
        return hit, min_gap, np.asarray(core.state.v[:, ic]).copy(), ret, passed

    hit, min_gap, v_end, ret, passed = roll(False)
    who = "scripted reactive A and C" if args.scripted else args.agents
    where = "in its lane" if standing == "a" or args.b_y == -2.0 else f"at y = {args.b_y:g} m, heading {args.b_heading:g}"
    print(f"{who}: C behind {standing.upper()} standing {where} (t <= {args.time:g} s); X = C hit it, else min gap [m] / final v [m/s]"
          "; P = C stands more than 30 m behind it; > = C ends ahead of it")
    print("gap \\ v  " + "".join(f"{v:>11g}" for v in args.speeds))
    k = 0
    for g in args.gaps:
        row = []
        for _ in args.speeds:
            phantom = not hit[k] and v_end[k] < 1.0 and min_gap[k] > 30.0
            gap = "past" if passed[k] and not np.isfinite(min_gap[k]) else f"{min_gap[k]:.1f}"
            row.append("X" if hit[k] else f"{'>' if passed[k] else ''}{'P ' if phantom else ''}{gap}/{v_end[k]:.1f}")
            k += 1
        print(f"{g:>7g}  " + "".join(f"{c:>11}" for c in row))
    if args.returns:
        ret_stand = roll(True)[3]
        print(f"C's discounted return (gamma {gamma:g}), policy / standing: per gap, the mean over the speeds")
        for j, g in enumerate(args.gaps):
            row = slice(j * len(args.speeds), (j + 1) * len(args.speeds))
            print(f"{g:>7g}  {ret[row].mean():9.1f} / {ret_stand[row].mean():9.1f}")
    print(f"collisions: {int(hit.sum())} of {n}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
