"""The bench's per-step cost at ``K = 1``, the old paths against the new ones in one process.

Run: ``python scripts/bench_step_cost.py [--episodes 6] [--controller exec|builtin] [--agents builtin]``.
One :class:`bench.run.EpisodeRunner` (``zipper_v1``, the bundled ``exec:`` controller by default,
the shipped checkpoint traffic with its declared shield) runs the same seeded episodes twice each,
alternating the *old* and the *new* variant episode by episode (old, new, new, old, ...: a changing
load hits both alike); per variant it sums the bench process's CPU time, the controller program's
CPU time (``/proc/PID/stat``; the exec case) and the wall time of the episodes (the loop and the
episode's offline checks; no start-up, no report), and prints the ratios. The two variants' episode
records must be equal (``report.json``'s episode objects apart from the wall time), else it fails.

The old variant undoes, in this process, what stops 34 and 35 changed on the per-step path:

- ``write_ahead``: the exec program's next ``step`` written after the step's reward terms, records
  and the traffic's next actions (:attr:`bench.run.EpisodeRunner.write_ahead` False);
- ``encoder``: ``json.dumps`` with the protocol's options per message (a new encoder each call);
- ``shield``: each shielded follower computes the world's footprint extents itself;
- ``views`` (stop 35): the reward terms' single-world levels of :data:`BASE` (``git show``): every
  view tree evaluated recursively per sample, the tables read through ``_at`` (this replaces stop
  34's ``needed``, which that code includes);
- each of the further changes listed in :data:`OLD` (a function of this script that restores it).

``--only NAME`` (repeatable) undoes only those in the old variant (the others stay new), to see
what each one is worth. CPU time is the measure on a shared machine; wall times are printed too.
``--terms`` times the reward terms' ``compute_one`` inside whole episodes, old and new (stop 35).
``--parts N`` times each changed piece alone instead (old and new in tight loops on one mid-episode
state; the shield: its two followers of one step), which a loaded machine disturbs less.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXEC = "exec:python examples/zipper_b_controller.py"


def _old_encoder():
    import scenarios.protocol as proto

    class Dumps:  # json.dumps per call, as before
        @staticmethod
        def encode(msg):
            return json.dumps(msg, separators=(",", ":"), ensure_ascii=True, allow_nan=False)

    new = proto._LINE
    proto._LINE = Dumps()
    return lambda: setattr(proto, "_LINE", new)


def _old_write_ahead():
    from bench.run import EpisodeRunner

    EpisodeRunner.write_ahead = False
    return lambda: setattr(EpisodeRunner, "write_ahead", True)


def _old_shield():
    import numpy as np

    import agents.shield as shield
    from scenarios.follower import lane_leader_one, rss_brake_one

    new = shield.rss_response_one

    def rss_response_one(world, i, state, accel, lanes=shield.LANES, standstill_gap=0.0):
        x, y, h, v = state
        length, width = world.length[0].tolist(), world.width[0].tolist()
        if not sum(map(abs, x + y + h + v + length + width)) + abs(accel) < 1e100:
            return None
        head = world.heading
        cos, sin = np.cos(head).tolist()[0], np.sin(head).tolist()[0]
        gap, j = lane_leader_one(x, y, cos, sin, length, width, i, lanes)
        out, hit = rss_brake_one(gap, v[i], v[j if j > 0 else 0], accel, standstill_gap=standstill_gap)
        return out, hit and out < accel

    shield.rss_response_one = rss_response_one
    return lambda: setattr(shield, "rss_response_one", new)


#: the tree before stop 35's changes (the old variants below load its modules)
BASE = "ce2c368"


def _base_module(name: str):
    """Module ``name`` (``scenarios.reward_terms``) as it was at :data:`BASE` (``git show``), loaded
    beside the current one (its relative imports resolve to the current package)."""
    import importlib.util
    import subprocess
    import sys
    import tempfile

    key = f"{name}__base"
    if key in sys.modules:
        return sys.modules[key]
    src = subprocess.check_output(["git", "show", f"{BASE}:{name.replace('.', '/')}.py"], cwd=ROOT, text=True)
    path = Path(tempfile.mkdtemp(prefix="step_cost_")) / (name.rsplit(".", 1)[1] + ".py")
    path.write_text(src)
    spec = importlib.util.spec_from_file_location(key, path)
    mod = importlib.util.module_from_spec(spec)
    mod.__package__ = name.rsplit(".", 1)[0]
    sys.modules[key] = mod
    spec.loader.exec_module(mod)
    return mod


def _old_views(runner):
    """The reward terms' single-world levels as at :data:`BASE` (view trees evaluated recursively,
    every view of a chart per sample, tables read through ``_at``)."""
    from scenarios.reward_terms import RewardTerms

    old = _base_module("scenarios.reward_terms").RewardTerms
    rt = runner.core._rt
    names = ("_init_one", "_levels_one", "compute_one")
    new = {n: vars(RewardTerms)[n] for n in names}
    for n in names:
        setattr(RewardTerms, n, vars(old)[n])
    rt._init_one()

    def undo():
        for n in names:
            setattr(RewardTerms, n, new[n])
        rt._init_one()
    return undo


#: name -> a function that restores the old path in this process and returns its undo
OLD = {"write_ahead": _old_write_ahead, "encoder": _old_encoder, "shield": _old_shield, "views": _old_views}
NEEDS_RUNNER = {"views"}


def parts(n: int) -> None:
    """``--parts``: each changed piece alone, old and new in tight loops (alternating, best of 5 rounds
    of ``n`` calls), on the state of a mid-episode step of the checkpoint traffic: process CPU per call."""
    import numpy as np

    import agents.shield as shield
    from bench.config import BenchConfig
    from bench.plan import build_core, plan_run
    from scenarios.protocol import encode_plain

    plan, built = plan_run(BenchConfig(scenario="zipper_v1", controller="builtin:compliant", episodes=1))
    built.close()
    core = build_core(plan)
    core.reset(seed=1)
    a = np.zeros((1, 1, 2))
    for _ in range(300):
        core.step_world(a)
    state = core._state_view.tolist()
    runner = type("R", (), {"core": core})()
    msg = {"type": "step", "episode": 0, "t": float(core.t[0]), "observation": core.observation("b").tolist(),
           "state": core.world_state(0)}
    flags = core._S.F[:, 0].tolist()
    rt = core._rt
    level = rt._level.copy()

    def terms():
        rt._level = level
        rt.compute_one(core, flags)

    def shield_pair():  # the two shielded followers (a, c) of one step's state, as drive_ahead asks them
        shield.EXTENTS_CACHE.clear()
        st = [list(r) for r in state]
        for i in (0, 2):
            shield.rss_response_one(core, i, st, 1.0)

    cases = [("encoder", lambda: encode_plain(msg)), ("shield", shield_pair), ("views", terms)]
    print(f"{'piece':12s} {'old us':>8s} {'new us':>8s} {'new/old':>8s}")
    for name, fn in cases:
        best = {"old": float("inf"), "new": float("inf")}
        for _ in range(5):
            for variant in ("old", "new"):
                undo = (OLD[name](runner) if name in NEEDS_RUNNER else OLD[name]()) if variant == "old" else None
                try:
                    fn()
                    c0 = time.process_time()
                    for _ in range(n):
                        fn()
                    best[variant] = min(best[variant], (time.process_time() - c0) / n)
                finally:
                    if undo:
                        undo()
        print(f"{name:12s} {best['old'] * 1e6:8.2f} {best['new'] * 1e6:8.2f} {best['new'] / best['old']:8.3f}")


def terms_in_episodes(episodes: int) -> None:
    """``--terms``: :meth:`scenarios.reward_terms.RewardTerms.compute_one` timed inside whole episodes
    (``builtin:compliant``, the checkpoint traffic), the old (:func:`_old_views`) and the new variant
    alternating episode by episode: process CPU per call (its cost depends on the monitors' states,
    which one mid-episode state of ``--parts`` does not show)."""
    from bench.config import BenchConfig
    from bench.run import EpisodeRunner
    from scenarios.reward_terms import RewardTerms

    runner = EpisodeRunner(BenchConfig(scenario="zipper_v1", controller="builtin:compliant", episodes=episodes))
    acc, calls, cur = {"old": 0.0, "new": 0.0}, {"old": 0, "new": 0}, ["new"]

    def timed(fn):
        def compute_one(self, core, flags):
            c0 = time.process_time()
            out = fn(self, core, flags)
            acc[cur[0]] += time.process_time() - c0
            calls[cur[0]] += 1
            return out
        return compute_one

    runner.run(0)
    recs = {}
    try:
        for k in range(1, episodes + 1):
            for variant in ("old", "new") if k % 2 else ("new", "old"):
                undo = _old_views(runner) if variant == "old" else None
                keep = vars(RewardTerms)["compute_one"]
                RewardTerms.compute_one = timed(keep)
                cur[0] = variant
                try:
                    recs[variant] = _record_json(runner.run(k))
                finally:
                    RewardTerms.compute_one = keep
                    if undo:
                        undo()
            if recs["old"] != recs["new"]:
                raise SystemExit(f"episode {k}: the old and the new variant's records differ")
    finally:
        runner.close()
    for v in acc:
        print(f"{v:4s} {acc[v] / calls[v] * 1e6:7.1f} us per compute_one ({calls[v]} calls)")
    print(f"new / old {acc['new'] / acc['old']:.3f} (records equal: yes)")


def _child_cpu(runner) -> float:
    """CPU seconds of the runner's exec program so far (0 where there is none)."""
    proc = getattr(runner.controller, "_proc", None)
    if proc is None:
        return 0.0
    try:
        fields = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _record_json(rec) -> dict:
    from bench.report.episode import episode_to_json

    doc = episode_to_json(rec)
    doc.pop("wall_s", None)
    return doc


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=6, help="episodes per variant (default: 6; 40 s each)")
    ap.add_argument("--controller", choices=["exec", "builtin"], default="exec")
    ap.add_argument("--agents", default=None, help="traffic (default: the shipped checkpoints; 'builtin': scripted)")
    ap.add_argument("--only", action="append", choices=sorted(OLD), help="undo only these in the old variant")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--parts", type=int, default=0, metavar="N",
                    help="instead: each changed piece alone, old and new, N calls per round (e.g. 2000)")
    ap.add_argument("--terms", action="store_true",
                    help="instead: the reward terms' compute_one timed inside --episodes episodes, old and new")
    args = ap.parse_args()
    os.chdir(ROOT)  # (the exec spec's path is relative to the checkout)
    if args.terms:
        print("load average " + " ".join(f"{x:.2f}" for x in os.getloadavg()))
        terms_in_episodes(args.episodes)
        print("load average " + " ".join(f"{x:.2f}" for x in os.getloadavg()))
        return
    if args.parts:
        print("load average " + " ".join(f"{x:.2f}" for x in os.getloadavg()))
        parts(args.parts)
        return
    from bench.config import BenchConfig
    from bench.run import EpisodeRunner

    controller = EXEC if args.controller == "exec" else "builtin:compliant"
    cfg = BenchConfig(scenario="zipper_v1", controller=controller, episodes=args.episodes, seed=args.seed,
                      agents=args.agents)
    runner = EpisodeRunner(cfg)
    undo_names = args.only or list(OLD)
    totals = {v: {"cpu": 0.0, "kid": 0.0, "wall": 0.0, "sim": 0.0} for v in ("old", "new")}
    print("load average " + " ".join(f"{x:.2f}" for x in os.getloadavg()), f"; old variant undoes: {', '.join(undo_names)}")
    runner.run(0)  # warm-up (the program's start, the caches)
    try:
        for k in range(args.episodes):
            order = ("old", "new") if k % 2 == 0 else ("new", "old")
            recs = {}
            for variant in order:
                undos = [OLD[n](runner) if n in NEEDS_RUNNER else OLD[n]() for n in undo_names] if variant == "old" else []
                try:
                    c0, w0, k0 = time.process_time(), time.perf_counter(), _child_cpu(runner)
                    rec = runner.run(k)
                    cpu, wall, kid = time.process_time() - c0, time.perf_counter() - w0, _child_cpu(runner) - k0
                finally:
                    for u in undos:
                        u()
                tot = totals[variant]
                tot["cpu"] += cpu
                tot["kid"] += kid
                tot["wall"] += wall
                tot["sim"] += float(rec.t[-1])
                recs[variant] = _record_json(rec)
            if recs["old"] != recs["new"]:
                raise SystemExit(f"episode {k}: the old and the new variant's records differ")
    finally:
        runner.close()
    print(f"{'variant':8s} {'sim s':>7s} {'bench CPU s':>11s} {'program CPU s':>13s} {'wall s':>7s}"
          f" {'us CPU/step':>11s} {'sim-s/CPU-s':>11s} {'sim-s/wall-s':>12s}")
    steps = {}
    for v, tot in totals.items():
        steps[v] = tot["sim"] / 0.02  # decisions (dt = 0.02 s)
        cpu = tot["cpu"] + tot["kid"]
        print(f"{v:8s} {tot['sim']:7.0f} {tot['cpu']:11.2f} {tot['kid']:13.2f} {tot['wall']:7.2f}"
              f" {tot['cpu'] / steps[v] * 1e6:11.0f} {tot['sim'] / cpu:11.1f} {tot['sim'] / tot['wall']:12.1f}")
    o, n = totals["old"], totals["new"]
    print(f"new / old: bench CPU {n['cpu'] / o['cpu']:.3f}, bench + program CPU {(n['cpu'] + n['kid']) / (o['cpu'] + o['kid']):.3f},"
          f" wall {n['wall'] / o['wall']:.3f} (records equal: yes)")
    print("load average " + " ".join(f"{x:.2f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
