"""The stress suite: every stress behaviour a scenario declares against the traffic, and who
caused what.

    tscbench stress zipper_v1 [--agents DIR|builtin] [--no-shield|--shield] [--episodes N] [--seed S] [--out DIR] [--workers N]
                              [--reward-spec SPEC]

For each behaviour of ``Scenario.stress_behaviours`` (the zipper's: :mod:`scenarios.zipper.stress`) the bench runs ``N`` episodes
(episode ``k`` with seed ``S + k``, the same seeds for every behaviour) with the behaviour driving
the scenario's role under test and the traffic driven as by ``tscbench run`` (the shipped
checkpoints, ``--agents DIR`` or ``--agents builtin`` for the scripted drivers; checkpoints with
the shield their ``meta.json`` declares, none with ``--no-shield``, the RSS shield with ``--shield``:
:mod:`agents.shield`). Every episode is
judged as in the bench (:mod:`bench.validity`): collisions with their culprit, near misses
(footprints closer than 2 m without touching), phantom stops of the traffic, the rule charts'
and the script charts' verdicts, invalid episodes. The table has one row per behaviour:

===============  ==================================================================================
column           meaning
===============  ==================================================================================
episodes         episodes run
coll <role>      collisions the role under test caused (``coll b``)
coll traffic     collisions a traffic role caused (the traffic's fault: the target is 0)
near             near-miss events (< 2 m, not touching) involving a traffic role
phantom          phantom stops of the traffic (stood still >= 2 s with a free way: the target is 0)
<rule> s/v/vac   the rule chart's verdicts over all episodes: satisfied / violated / vacuous
<script> s/v/vac the script chart's verdicts (shown, judges nothing)
compliant        episodes in which the car under test complied (rule charts and event rule)
invalid          episodes the traffic spoiled (it caused a collision, left the road or the works)
faults           episodes in which the behaviour itself faulted (a bug in it)
===============  ==================================================================================

``stress.json`` (schema ``tscbench-stress/1``) is written atomically in ``--out``: ``meta`` (with
``reward_spec``: the reward whose ``returns`` each episode's detail gives for the role under test,
:mod:`bench.reward`),
``behaviours`` (per behaviour: the row's numbers and per episode its outcome, verdicts,
collisions with blame, near misses and phantom stops), ``totals``, ``exit_status``, and a
``run`` section (wall times, the only part that is not a pure function of the arguments).
Exit status: 0 when the traffic caused no collision and had no phantom stop in any episode,
5 otherwise, 2 on usage errors.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from bench.config import BenchConfig, BenchError, scenario_role
from bench.plan import plan_run
from bench.run import run_episodes
from tsc_core.io.atomic import atomic_write
from tsc_core.io.exitstatus import EXIT_INVALID, EXIT_OK, EXIT_USAGE
from tsc_core.io.strictjson import dumps_strict

__all__ = ["SCHEMA", "behaviour_row", "format_stress_table", "run_stress"]

SCHEMA = "tscbench-stress/1"
VERDICTS = ("satisfied", "violated", "vacuous")


def behaviour_row(records: list, role: str, rule: list[str], script: list[str]) -> dict:
    """The stress numbers of one behaviour from its episode records."""
    from bench.report.episode import episode_to_json

    eps = [episode_to_json(r, 0) for r in records]
    coll_by: dict[str, int] = {}
    detail = []
    for e in eps:
        colls = [{k: ev.get(k) for k in ("t", "entities", "caused_by", "other", "rule", "why")}
                 for ev in e["events"] if ev["kind"] == "collision"]
        for c in colls:
            if c["caused_by"] is not None:
                coll_by[c["caused_by"]] = coll_by.get(c["caused_by"], 0) + 1
        detail.append({
            "episode": e["episode"], "seed": e["seed"], "outcome": e["outcome"],
            "verdicts": {c: e["charts"][c]["verdict"] for c in rule + script if c in e["charts"]},
            "terminated_reason": e["terminated_reason"], "collisions": colls,
            "other_events": [{k: ev.get(k) for k in ("t", "kind", "entities", "caused_by")}
                             for ev in e["events"] if ev["kind"] != "collision"],
            "near_misses": e["near_misses"], "phantom_stops": e["phantom_stops"],
            "invalid_reasons": e["invalid_reasons"], "faults": e["faults"],
            **({"returns": e["returns"][role]} if role in (e.get("returns") or {}) else {}),
        })
    verdicts = {c: {v: sum(1 for e in eps if c in e["charts"] and e["charts"][c]["verdict"] == v) for v in VERDICTS}
                for c in rule + script}
    phantom: dict[str, int] = {}
    for e in eps:
        for s in e["phantom_stops"]:
            phantom[s["entity"]] = phantom.get(s["entity"], 0) + 1
    return {
        "episodes": len(eps),
        "collisions": sum(len(d["collisions"]) for d in detail),
        "collisions_caused_by": dict(sorted(coll_by.items())),
        "collisions_by_role_under_test": coll_by.get(role, 0),
        "collisions_by_traffic": sum(n for r, n in coll_by.items() if r != role),
        "near_misses": sum(len(e["near_misses"]) for e in eps),
        "phantom_stops": dict(sorted(phantom.items())),
        "phantom_stops_total": sum(phantom.values()),
        "verdicts": verdicts,
        "compliant": sum(1 for e in eps if e["compliant"]),
        "invalid": sum(1 for e in eps if e["outcome"] == "invalid"),
        "faulted": sum(1 for e in eps if e["faults"]),
        "episodes_detail": detail,
    }


def format_stress_table(doc: dict) -> str:
    """The per-behaviour table (plain text)."""
    meta = doc["meta"]
    role, rule, script = meta["role_under_test"], meta["rule_charts"], meta["script_charts"]
    head = ["behaviour", "episodes", f"coll {role}", "coll traffic", "near", "phantom"]
    head += [f"{c} s/v/vac" for c in rule] + [f"{c} s/v/vac" for c in script] + ["compliant", "invalid", "faults"]
    rows = []
    for name, b in doc["behaviours"].items():
        v = b["verdicts"]
        rows.append([name, str(b["episodes"]), str(b["collisions_by_role_under_test"]), str(b["collisions_by_traffic"]),
                     str(b["near_misses"]), str(b["phantom_stops_total"])]
                    + ["/".join(str(v[c][k]) for k in VERDICTS) for c in rule + script]
                    + [str(b["compliant"]), str(b["invalid"]), str(b["faulted"])])
    tot = doc["totals"]
    rows.append(["total", str(tot["episodes"]), str(tot["collisions_by_role_under_test"]),
                 str(tot["collisions_by_traffic"]), str(tot["near_misses"]), str(tot["phantom_stops_total"])]
                + [""] * (len(rule) + len(script)) + [str(tot["compliant"]), str(tot["invalid"]), str(tot["faulted"])])
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]

    def line(cells: list[str]) -> str:
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths))).rstrip()

    traffic = ", ".join(f"{r} by {d}" for r, d in meta["traffic"].items())
    out = [f"stress suite {meta['scenario']}: {role} driven by each behaviour, traffic: {traffic}; "
           f"{meta['episodes']} episode(s) each, seeds {meta['seed']}..{meta['seed'] + meta['episodes'] - 1}",
           line(head), "  ".join("-" * w for w in widths)]
    out += [line(r) for r in rows[:-1]] + ["  ".join("-" * w for w in widths), line(rows[-1])]
    word = ("PASS: the traffic caused no collision and made no phantom stop" if doc["exit_status"] == EXIT_OK else
            f"TRAFFIC MISBEHAVED: {tot['collisions_by_traffic']} collision(s) caused by the traffic, "
            f"{tot['phantom_stops_total']} phantom stop(s)")
    out.append(f"result: {word}, exit status {doc['exit_status']}")
    return "\n".join(out)


def run_stress(
    scenario: str,
    agents: str | None = None,
    episodes: int = 10,
    seed: int = 0,
    out: str | os.PathLike | None = "tscbench-stress",
    workers: int = 1,
    behaviours: list[str] | None = None,
    progress: bool = False,
    shield: str = "declared",
    reward_spec: str | None = None,
) -> dict:
    """Run the suite; returns the ``stress.json`` document (written to ``out/stress.json`` unless
    ``out`` is None). Raises :class:`~bench.config.BenchError` on bad arguments."""
    import scenarios
    from agents.argcheck import MAX_EPISODES, ArgError, OutLock, check_int, check_out_dir, check_seed

    try:
        check_int("--episodes", episodes, 1, MAX_EPISODES)
        check_seed("--seed", seed, episodes)
        check_int("--workers", workers, 1, 1024)
    except ArgError as exc:
        raise BenchError(str(exc)) from None
    try:  # the scenario declares its suite (Scenario.stress_behaviours: name -> controller spec)
        suite = dict(scenarios.get(scenario).stress_behaviours)
    except scenarios.UnknownScenario:
        suite = {}
    except KeyError as exc:  # an installed plugin that fails to load
        raise BenchError(str(exc.args[0])) from None
    if not suite:
        known = sorted(s for s, c in scenarios.REGISTRY.items() if c.stress_behaviours)
        raise BenchError(f"no stress behaviours for scenario {scenario!r} (known: {', '.join(known)})")
    names = list(suite) if not behaviours else list(behaviours)
    unknown = [n for n in names if n not in suite]
    if unknown:
        raise BenchError(f"unknown behaviour(s) {', '.join(unknown)} for {scenario} (known: {', '.join(suite)})")
    sc, role = scenario_role(BenchConfig(scenario=scenario, controller="", episodes=episodes, seed=seed, agents=agents))
    first = BenchConfig(scenario=scenario, controller=suite[names[0]], role=role, episodes=episodes, seed=seed,
                        agents=agents, shield=shield, workers=max(1, workers), reward_spec=reward_spec)
    # the suite's plan (a bad --reward-spec before the first episode): its one core serves every behaviour
    plan, built = plan_run(first)
    lock = None
    try:
        if out is not None:  # checked before the first episode: a bad --out loses nothing
            try:
                out = check_out_dir(out, "--out", files=("stress.json",))
                lock = OutLock(out, "stress").acquire()
            except ArgError as exc:
                raise BenchError(str(exc)) from None
        return _run_suite(plan, built, suite, names, out=out, progress=progress)
    finally:
        built.close()
        if lock is not None:
            lock.release()


def _run_suite(plan, built, suite, names, *, out, progress) -> dict:
    """The suite's behaviours one after another, each with the plan of the first and its controller
    (:func:`bench.plan.with_controller`: one scenario core for all); ``out/stress.json`` is rewritten as
    each finishes (``run.partial: true`` and ``run.behaviours_done`` until the last), and once more when
    the run stops early (a signal, an error), so what is done is kept."""
    from bench.plan import Built, with_controller

    cfg0, sc, role, described, reward = plan.cfg, plan.sc, plan.role, dict(plan.described), dict(plan.reward_meta)
    scenario, agents, shield, episodes, seed, workers = cfg0.scenario, cfg0.agents, cfg0.shield, cfg0.episodes, cfg0.seed, cfg0.workers
    core = built.core
    rule = list(sc.rule_charts)
    script = [c for c in getattr(sc, "script_charts", ()) if c not in rule]
    t0 = time.perf_counter()
    rows, walls = {}, {}
    meta = {"scenario": scenario, "role_under_test": role, "agents": agents or "default (shipped checkpoints)",
            "shield": shield, "traffic": described, "episodes": episodes, "seed": seed, "behaviours": names,
            "rule_charts": rule, "script_charts": script, "reward_spec": reward}

    def document(partial: bool) -> dict:
        keys = ("episodes", "collisions", "collisions_by_role_under_test", "collisions_by_traffic", "near_misses",
                "phantom_stops_total", "compliant", "invalid", "faulted")
        totals = {k: sum(r[k] for r in rows.values()) for k in keys}
        status = EXIT_OK if totals["collisions_by_traffic"] == 0 and totals["phantom_stops_total"] == 0 else EXIT_INVALID
        run = {"wall_s": round(time.perf_counter() - t0, 3), "behaviour_wall_s": dict(walls), "workers": workers}
        if partial:
            run.update(partial=True, behaviours_done=list(rows))
        return {"schema": SCHEMA, "meta": meta, "behaviours": dict(rows), "totals": totals, "exit_status": status,
                "run": run}

    def write(doc: dict) -> None:
        if out is None:
            return
        try:
            atomic_write(Path(out) / "stress.json", (dumps_strict(doc, indent=1) + "\n").encode("utf-8"))
        except OSError as exc:
            raise BenchError(f"cannot write {Path(out) / 'stress.json'}: {exc.strerror or exc}") from None

    done = False
    try:
        for i, name in enumerate(names):
            tb = time.perf_counter()
            records = run_episodes(plan, built=built) if i == 0 else run_episodes(with_controller(plan, suite[name]),
                                                                                   built=Built(core))
            rows[name] = behaviour_row(records, role, rule, script)
            walls[name] = round(time.perf_counter() - tb, 3)
            if i + 1 < len(names):
                write(document(partial=True))
            if progress:
                r = rows[name]
                print(f"{name}: {r['collisions_by_traffic']} traffic-caused collision(s), "
                      f"{r['collisions_by_role_under_test']} by {role}, {r['phantom_stops_total']} phantom stop(s) "
                      f"[{walls[name]:.1f} s]", file=sys.stderr, flush=True)
        done = True
    finally:
        if not done and rows:  # stopped early: keep the behaviours that finished
            try:
                write(document(partial=True))
            except BenchError:
                pass
    doc = document(partial=False)
    write(doc)
    return doc


def add_stress_arguments(p) -> None:
    p.add_argument("scenario", help="scenario id, e.g. zipper_v1")
    from agents.shield import add_shield_arguments

    p.add_argument("--agents", help="checkpoint folder for the traffic (<role>/policy.pt), or 'builtin' for its scripted compliant drivers (default: agents/checkpoints/<scenario>, the shipped agents)")
    add_shield_arguments(p)
    p.add_argument("--episodes", type=int, default=10, help="episodes per behaviour")
    p.add_argument("--seed", type=int, default=0, help="seed of episode 0 of every behaviour")
    p.add_argument("--out", default="tscbench-stress", help="folder for stress.json")
    p.add_argument("--workers", type=int, default=1, help="run each behaviour's episodes in N processes")
    p.add_argument("--behaviour", action="append", default=[], metavar="NAME",
                   help="run only this behaviour (repeatable) (default: all of the scenario's)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    from bench.run_cli import add_reward_argument

    add_reward_argument(p)


def cmd_stress(args) -> int:
    try:
        doc = run_stress(args.scenario, agents=args.agents, episodes=args.episodes, seed=args.seed, out=args.out,
                         workers=args.workers, behaviours=args.behaviour or None, progress=not args.quiet,
                         shield=args.shield, reward_spec=args.reward_spec)
    except BenchError as exc:
        print(f"tscbench stress: {exc}", file=sys.stderr)
        return EXIT_USAGE
    print(format_stress_table(doc))
    print(f"stress.json: {Path(args.out) / 'stress.json'}")
    return int(doc["exit_status"])
