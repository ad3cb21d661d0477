"""``tscbench reward-check``: does a reward spec rank doing the job above idling, at the training discount?

    tscbench reward-check zipper_v1                       # a and c under their shipped checkpoints' specs
    tscbench reward-check zipper_v1 --role b --reward-spec 'b=zipper_b@2,300~0.5,1!0; b=zipper_script!0'
    tscbench reward-check overtaking_v0 --candidate checkpoint:agents/checkpoints/overtaking_v0/ego --json

Per checked role (``--role``, repeatable; default: the scenario's traffic roles, its agent roles
but the role under test, or the agent roles where that leaves none: ``a`` and ``c`` of
``zipper_v1``, ``ego`` of the overtaking scenarios) it drives the role by each of these
*behaviours*:

- the scenario's scripted drivers for the role (``Scenario.drivers``), kind ``scripted``;
- every ``--candidate [ROLE=]SPEC`` (a driver spec: ``checkpoint:DIR``, a name, ...), kind ``candidate``;
- the degenerate behaviours of :mod:`scenarios.degenerate` (stand, crawl, throttle, random,
  offroad; ``random`` seeded by ``--seed``), kind ``degenerate``;

against each *partner mix*: every other role on its scripted ``compliant`` driver, and for each
other role that declares a training mix (``Scenario.training_mixes``: the zipper's B ``wide``) the same with that role
on it. Every (behaviour, mix) runs ``--episodes`` worlds on the held-out test seeds
``TEST_SEED + seed + k`` (:mod:`agents.evaluate`; the same worlds for every behaviour, and a
stateful partner restarts per behaviour, so the comparison is paired), all in one batch.

For each it gives the *discounted* return (mean, standard deviation, min, max; decision ``k``
weighed by ``gamma ** k``, ``gamma`` the training default of ``tscbench train --gamma``, one
decision = ``action_repeat`` sim steps), the plain return, the discounted return per named
reward term (the core's term values, as ``tscbench eval --reward-spec`` sums them), the success
rate (every success chart completed, no collision / off-road / blocked area: ``tscbench eval``'s
definition), the completion rate of every chart and the ratio to the reference.

The reward spec: ``--reward-spec SPEC`` (one parser: :mod:`agents.reward_option`), or by default
each checked role's shipped checkpoint's spec (``agents/checkpoints/<scenario>/<role>/meta.json``,
:func:`bench.reward.reward_of`) and, for a role without one, the scenario's default terms.
The scenario parameters: the training setup (:data:`agents.run_options.TRAIN_PARAMS`), then that
checkpoint's ``scenario_params`` when its spec is used (its safety penalties, reward mode and
spawn), then ``--param``. The success charts: the rule charts, then ``--success-chart`` or the
checkpoint's ``success_charts``.

The *reference* of a mix is the behaviour with the best discounted mean among the compliant ones:
the candidates, and the scripted drivers whose success rate with the compliant partners is at
least :data:`SUCCESS_FLOOR`. **Flag** (exit 1, the reason printed): a degenerate behaviour that
does not itself succeed that often earns at least half of the reference's discounted return
(:func:`earns_half`: where the reference ``R`` is negative, it is not at least ``|R| / 2`` below
it). With no reference (no scripted driver succeeds, no candidate) nothing can be flagged; the
table still says what each behaviour earns and which charts it completes (exit 0, with a note).

Output: a table on stdout (``--json``: one strict JSON object instead), a progress bar on stderr.
Exit status 0 no flag, 1 flagged, 2 bad input (before any rollout). ``tscbench train`` runs the
same check on the spec it trains on (:func:`train_hook`, ``--reward-check off|warn|strict``).
The input's checks and the behaviours and mixes they give are :mod:`bench.reward_check_plan`'s
(:func:`~bench.reward_check_plan.prepare`); this module rolls the plan out, judges it and prints it.
"""

from __future__ import annotations

import argparse
import copy
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from bench.reward_check_plan import DEFAULT_EPISODES, Plan, prepare
from tsc_core.io.exitstatus import EXIT_OK, EXIT_USAGE, EXIT_VIOLATED

__all__ = ["Blocks", "DEGENERATE", "SUCCESS_FLOOR", "add_reward_check_arguments", "check_flags", "cmd_reward_check",
           "discounted_return", "earns_half", "format_report", "judge", "run_check", "train_hook"]

DEGENERATE = ("stand", "crawl", "throttle", "random", "offroad")  #: :mod:`scenarios.degenerate`
SUCCESS_FLOOR = 0.5  #: a behaviour with at least this success rate (compliant partners) does the job
MODES = ("off", "warn", "strict")  #: ``tscbench train --reward-check``


# ----------------------------------------------------------------------------- arithmetic


def discounted_return(rewards: Sequence[float], gamma: float) -> float:
    """``sum_k gamma ** k * rewards[k]`` summed in order, as :func:`agents.evaluate.evaluate` does."""
    total, weight = 0.0, 1.0
    for r in rewards:
        total += weight * r
        weight *= gamma
    return total


def earns_half(degenerate: float, reference: float) -> bool:
    """The flag rule: ``degenerate`` earns at least half of ``reference`` (``reference >= 0``), or
    (``reference < 0``) is not at least ``|reference| / 2`` below it."""
    if reference >= 0:
        return degenerate >= 0.5 * reference
    return degenerate > reference - 0.5 * abs(reference)


# ----------------------------------------------------------------------------- one batch, many drivers


class _BlockView:
    """Rows ``rows`` of a world batch as a world of their own (a stateful driver's copy acts on it):
    every array of the world with the batch as its first axis (and every mapping of such arrays,
    e.g. ``obs``) is sliced, anything else is the world's own."""

    _STATE = ("x", "y", "heading", "v", "length", "width", "t")  # the WorldView arrays, sliced once per call

    def __init__(self, world: Any, rows: slice) -> None:
        self._world, self._rows = world, rows
        self.batch_size = rows.stop - rows.start

    def refresh(self) -> _BlockView:
        """Slice the state arrays of the world as it is now (before each call of the driver)."""
        for name in self._STATE:
            setattr(self, name, getattr(self._world, name)[self._rows])
        return self

    def __getattr__(self, name: str) -> Any:
        val = getattr(self._world, name)
        B = self._world.batch_size
        if isinstance(val, np.ndarray) and val.ndim and val.shape[0] == B:
            return val[self._rows]
        if isinstance(val, Mapping) and val and all(isinstance(v, np.ndarray) and v.ndim and v.shape[0] == B
                                                     for v in val.values()):
            return {k: v[self._rows] for k, v in val.items()}
        return val


class Blocks:
    """One role's driver over consecutive blocks of ``size`` worlds, block ``j`` driven by
    ``drivers[j]``: a stateless driver acts once on the whole batch, a stateful one (with
    ``reset_batch``) is copied per block and acts on its rows alone, so each block's partner
    starts as it would in a batch of its own."""

    def __init__(self, drivers: Sequence[Any], size: int) -> None:
        self.size = size
        self.parts: list[tuple[Any, list[int]]] = []  # (driver, blocks) for the stateless ones
        self.own: dict[int, Any] = {}  # block -> its stateful copy
        self.views: dict[int, _BlockView] = {}
        seen: dict[int, int] = {}
        for j, d in enumerate(drivers):
            if hasattr(d, "reset_batch"):
                self.own[j] = copy.deepcopy(d)
            elif id(d) in seen:
                self.parts[seen[id(d)]][1].append(j)
            else:
                seen[id(d)] = len(self.parts)
                self.parts.append((d, [j]))

    def _rows(self, j: int) -> slice:
        return slice(j * self.size, (j + 1) * self.size)

    def _view(self, world: Any, j: int) -> _BlockView:
        v = self.views.get(j)
        if v is None or v._world is not world:
            v = self.views[j] = _BlockView(world, self._rows(j))
        return v.refresh()

    def reset_batch(self, world: Any, role: str, mask: np.ndarray) -> None:
        for j, d in self.own.items():
            d.reset_batch(self._view(world, j), role, np.asarray(mask)[self._rows(j)])

    def act_batch(self, world: Any, role: str) -> np.ndarray:
        out = np.zeros((world.batch_size, 2))
        for d, blocks in self.parts:
            if not self.own and len(self.parts) == 1:  # one driver for every block
                return np.asarray(d.act_batch(world, role), dtype=np.float64)
            acts = np.asarray(d.act_batch(world, role), dtype=np.float64)
            for j in blocks:
                out[self._rows(j)] = acts[self._rows(j)]
        for j, d in self.own.items():
            out[self._rows(j)] = d.act_batch(self._view(world, j), role)
        return out


# ----------------------------------------------------------------------------- running and judging


def _stats(x: np.ndarray) -> dict:
    return {"mean": float(x.mean()), "sd": float(x.std()), "min": float(x.min()), "max": float(x.max())}


def _max_steps(sc: type, params: Mapping[str, Any]) -> int:
    return sc.params_cls.from_kwargs(**params).max_steps


def run_check(plan: Plan, progress: bool = True) -> dict:
    """Roll out the plan (one batch per group) and return the report (see the module docstring)."""
    import scenarios
    from agents.evaluate import evaluate
    from agents.run_options import progress as _progress

    sc = scenarios.get(plan.scenario)
    t0 = time.perf_counter()
    n = plan.episodes
    seeds = [plan.first_seed + k for k in range(n)]
    total = sum(_max_steps(sc, g.params) for g in plan.groups)
    bar = _progress(total, f"reward-check {plan.scenario}", tty_only=True) if progress else None
    roles_out: dict[str, dict] = {}
    for g in plan.groups:
        blocks = [(rc, m, b) for rc in g.roles for m in rc.mixes for b in rc.behaviours]
        drivers = {}
        for r in sc.roles:
            per = [b.driver if rc.role == r else rc.mixes[m][r] for rc, m, b in blocks]
            drivers[r] = Blocks(per, n)
        res = evaluate(plan.scenario, {}, drivers, g.params, n * len(blocks), seed=seeds * len(blocks),
                       reward=g.reward.spec, discount=plan.gamma, progress=bar.update if bar else None)
        if bar:
            bar.update(0)
        probe = scenarios.ScenarioCore(sc, 1, sc.params_cls.from_kwargs(**g.params), reward=g.reward.spec)
        meta = g.reward.as_meta(probe)
        step_dt = sc.params_cls.from_kwargs(**g.params).step_dt
        success = res.success(g.success)
        for rc in g.roles:
            r = rc.role
            names = res.term_names[r]
            mixes_out = {}
            for m in rc.mixes:
                rows_out = []
                for b in rc.behaviours:
                    j = blocks.index((rc, m, b))
                    rows = slice(j * n, (j + 1) * n)
                    disc = res.discounted_return_sums[r][rows]
                    rows_out.append({
                        "behaviour": b.name, "kind": b.kind,
                        "discounted": _stats(disc),
                        "plain": _stats(res.return_sums[r][rows]),
                        "terms": {t: float(v) for t, v in zip(names, res.discounted_term_sums[r][:, rows].mean(axis=1))},
                        "success_rate": float(success[rows].mean()),
                        "completed": {c: float(res.completed[c][rows].mean()) for c in res.completed},
                        "collision_rate": float(res.collision[rows].mean()),
                        "offroad_rate": float(res.offroad[rows].mean()),
                        "blocked_rate": float(res.blocked[rows].mean()),
                        "mean_end_time_s": float(res.end_time[rows].mean()),
                    })
                mixes_out[m] = {"partners": rc.mix_specs[m], "behaviours": rows_out}
            roles_out[r] = {"reward_spec": {"text": meta["text"], "given": meta["given"], **meta["roles"][r]},
                            "params": g.params, "params_source": rc.params_source, "success_charts": list(g.success),
                            "decision_s": step_dt, "term_names": list(names), "mixes": mixes_out}
    if bar:
        bar.close()
    report = {"scenario": plan.scenario, "gamma": plan.gamma, "episodes": n, "seeds": seeds,
              "success_floor": SUCCESS_FLOOR, "roles": {r: roles_out[r] for r in _order(plan)}}
    judge(report)
    report["wall_s"] = round(time.perf_counter() - t0, 2)
    return report


def _order(plan: Plan) -> list[str]:
    return [rc.role for g in plan.groups for rc in g.roles]


def judge(report: dict) -> None:
    """Adds the reference, the ratios and the flags (``report["flags"]``, ``report["flagged"]``)."""
    flags, notes = [], []
    for r, rd in report["roles"].items():
        mixes = rd["mixes"]
        base = next(iter(mixes.values()))["behaviours"]  # the compliant partners' rows (the first mix)
        does_job = {b["behaviour"] for b in base
                    if b["kind"] == "candidate" or (b["kind"] == "scripted" and b["success_rate"] >= SUCCESS_FLOOR)}
        ok_alone = {b["behaviour"] for b in base if b["kind"] == "degenerate" and b["success_rate"] >= SUCCESS_FLOOR}
        for m, md in mixes.items():
            rows = md["behaviours"]
            refs = [b for b in rows if b["kind"] != "degenerate" and b["behaviour"] in does_job]
            ref = max(refs, key=lambda b: b["discounted"]["mean"]) if refs else None
            md["reference"] = None if ref is None else ref["behaviour"]
            R = None if ref is None else ref["discounted"]["mean"]
            for b in rows:
                b["compliant"] = b["behaviour"] in does_job and b["kind"] != "degenerate"
                d = b["discounted"]["mean"]
                b["gap"] = None if R is None else R - d
                b["ratio"] = None if R is None or R == 0 else d / R
                b["flag"] = bool(R is not None and b["kind"] == "degenerate" and b["behaviour"] not in ok_alone
                                 and earns_half(d, R))
                if b["flag"]:
                    share = f"{100 * d / R:.1f} %" if R > 0 else f"{abs(R - d):.4g} below it, less than |R|/2 = {abs(R) / 2:.4g}"
                    flags.append(f"{r} ({m}): {b['behaviour']} earns {d:.4g} (discounted), the best compliant"
                                 f" behaviour {ref['behaviour']} {R:.4g}: {share}; a degenerate behaviour must earn"
                                 f" less than half of it")
            if ref is None:
                notes.append(f"{r} ({m}): no compliant reference (no scripted driver succeeds in"
                             f" {100 * SUCCESS_FLOOR:.0f} % of the episodes with the compliant partners, no --candidate):"
                             " nothing to compare the degenerate behaviours with")
        for name in sorted(ok_alone):
            notes.append(f"{r}: the degenerate behaviour {name} completes the charts (success >= {SUCCESS_FLOOR:g}"
                         " with the compliant partners): not judged as degenerate")
    report["flags"], report["notes"], report["flagged"] = flags, notes, bool(flags)


def check_flags(report: dict) -> list[str]:
    return list(report["flags"])


# ----------------------------------------------------------------------------- the table


def _short(name: str, width: int = 13) -> str:
    return name if len(name) <= width else name[: width - 1] + "~"


def format_report(report: dict) -> str:
    lines = []
    n = report["episodes"]
    s = report["seeds"]
    for r, rd in report["roles"].items():
        lines.append(f"reward-check {report['scenario']} role {r}: discounted return at gamma {report['gamma']:g} per"
                     f" decision ({rd['decision_s']:g} s), {n} held-out episodes per behaviour and mix"
                     f" (seeds {s[0]}..{s[-1]})")
        spec = rd["reward_spec"]
        lines.append(f"  reward spec ({spec['source']}): {spec.get('spec') or spec['text'] or '(scenario default terms)'}")
        lines.append(f"  parameters ({rd['params_source']}): "
                     + ", ".join(f"{k}={v}" for k, v in rd["params"].items()))
        terms = rd["term_names"]
        charts = list(dict.fromkeys([*rd["success_charts"], *[t for t in terms if t in next(iter(
            rd["mixes"].values()))["behaviours"][0]["completed"]]]))
        for md in rd["mixes"].values():
            partners = " ".join(f"{k}={v}" for k, v in md["partners"].items())
            lines.append(f"  partners {partners}; reference: {md['reference'] or 'none'}")
            head = ["behaviour", "kind", "return", "sd", "gap", "of best", "plain", "success",
                    *[_short(t) for t in terms], *[f"done:{_short(c, 10)}" for c in charts], "coll", "off"]
            rows = [head]
            for b in md["behaviours"]:
                mark = " *" if b["flag"] else (" =" if b["behaviour"] == md["reference"] else "")
                rows.append([b["behaviour"] + mark, b["kind"], f"{b['discounted']['mean']:.2f}", f"{b['discounted']['sd']:.2f}",
                             "-" if b["gap"] is None else f"{b['gap']:.2f}",
                             "-" if b["ratio"] is None else f"{round(100 * b['ratio']) + 0:d}%", f"{b['plain']['mean']:.1f}",
                             f"{100 * b['success_rate']:.0f}%", *[f"{b['terms'][t]:.2f}" for t in terms],
                             *[f"{100 * b['completed'][c]:.0f}%" for c in charts],
                             f"{100 * b['collision_rate']:.0f}%", f"{100 * b['offroad_rate']:.0f}%"])
            widths = [max(len(row[k]) for row in rows) for k in range(len(head))]
            for k, row in enumerate(rows):
                cells = [c.ljust(w) if i < 2 else c.rjust(w) for i, (c, w) in enumerate(zip(row, widths))]
                lines.append("    " + "  ".join(cells))
                if k == 0:
                    lines.append("    " + "  ".join("-" * w for w in widths))
        lines.append("")
    lines.append("  (return: discounted, mean over the episodes, sd its spread; gap: the reference's (=) less it;"
                 " of best: its share of the reference's;"
                 " plain: undiscounted; term columns: discounted means; done: charts completed; * flagged)")
    for note in report["notes"]:
        lines.append(f"note: {note}")
    for f in report["flags"]:
        lines.append(f"FLAG: {f}")
    verdict = "FLAGGED" if report["flagged"] else "ok"
    lines.append(f"reward-check {report['scenario']}: {verdict} ({len(report['flags'])} flag(s)); took {report['wall_s']:.1f} s")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- the command


def add_reward_check_arguments(p: argparse.ArgumentParser) -> None:
    from agents.reward_option import REWARD_SPEC_HELP

    p.add_argument("scenario", help="scenario id, e.g. zipper_v1")
    p.add_argument("--role", action="append", default=[], metavar="ROLE",
                   help="a role to check (repeatable) (default: the traffic roles: the agent roles but the role under"
                        " test, e.g. a and c of zipper_v1, ego of the overtaking scenarios)")
    p.add_argument("--reward-spec", metavar="SPEC",
                   help="the reward spec to check: " + REWARD_SPEC_HELP.replace("%", "%%")
                        + " (default: each checked role's shipped checkpoint's spec and scenario parameters, from"
                          " agents/checkpoints/SCENARIO/ROLE/meta.json; the scenario's default terms for a role without one)")
    p.add_argument("--candidate", action="append", default=[], metavar="[ROLE=]SPEC",
                   help="a compliant reference behaviour beside the scripted drivers, any driver spec (checkpoint:DIR,"
                        " a driver name, file.py:NAME, ...); ROLE= may be left out when one role is checked (repeatable)")
    p.add_argument("--episodes", type=int, default=DEFAULT_EPISODES,
                   help="held-out episodes per behaviour and partner mix")
    p.add_argument("--seed", type=int, default=0,
                   help="the episodes run on the test seeds from 2,000,000 + SEED on; also seeds the random behaviour")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="scenario parameter on top of the training setup and the checkpoint's (repeatable)")
    p.add_argument("--success-chart", action="append", default=[], metavar="CHART",
                   help="a chart a success must also complete (repeatable; the rule charts always count) (default:"
                        " the checkpoint's success charts, else none)")
    p.add_argument("--gamma", type=float, default=None, metavar="G",
                   help="the discount per decision the returns are weighed by (default: the shipped checkpoints' training"
                        " discount when the spec is theirs and they agree, else tscbench train's default, 0.99)")
    p.add_argument("--json", action="store_true", help="one strict JSON object on stdout instead of the table")
    p.add_argument("--no-progress", "--quiet", dest="no_progress", action="store_true",
                   help="no progress bar on stderr (default: a bar when stderr is a terminal, none otherwise)")


def cmd_reward_check(args: argparse.Namespace) -> int:
    import scenarios
    from agents.run_options import param_values

    try:
        plan = prepare(args.scenario, args.role, args.reward_spec, args.candidate, args.episodes, args.seed,
                       param_values(args.param), args.success_chart, gamma=args.gamma)
    except (ValueError, scenarios.UnknownScenario, scenarios.ScenarioPluginError, scenarios.ParamsError) as exc:
        print(f"tscbench reward-check: {exc}", file=sys.stderr)
        return EXIT_USAGE
    report = run_check(plan, progress=not args.no_progress)
    if args.json:
        from tsc_core.io.strictjson import dumps_strict

        print(dumps_strict(report))
        for f in report["flags"]:
            print(f"tscbench reward-check: FLAG: {f}", file=sys.stderr)
    else:
        print(format_report(report))
    return EXIT_VIOLATED if report["flagged"] else EXIT_OK


def train_hook(mode: str, scenario: str, roles: Sequence[str], params: Mapping[str, Any], spec: Any,
               gamma: float, success_chart: Sequence[str] = ()) -> dict | None:
    """``tscbench train --reward-check MODE``: ``off`` does nothing; ``warn`` (the default) prints
    the check's table for the trained roles under the spec and parameters it trains on; ``strict``
    also refuses (a ValueError: exit 2, before any training) when the check flags the spec."""
    if mode == "off":
        return None
    if mode not in MODES:
        raise ValueError(f"--reward-check {mode!r}: expected one of {', '.join(MODES)}")
    try:
        plan = prepare(scenario, roles, spec, (), DEFAULT_EPISODES, 0, None, success_chart, gamma, base_params=params,
                       source="tscbench train")
    except ValueError as exc:  # e.g. a partner role without a 'compliant' driver to check against
        if mode == "strict":
            raise ValueError(f"--reward-check strict: the reward check cannot run: {exc}") from None
        print(f"tscbench train: warning: no reward check: {exc}", file=sys.stderr, flush=True)
        return None
    report = run_check(plan)
    print(format_report(report), flush=True)
    if report["flagged"] and mode == "strict":
        raise ValueError("--reward-check strict: the reward spec is flagged, not training on it: "
                         + "; ".join(report["flags"]))
    if report["flagged"]:
        print(f"tscbench train: warning: the reward check flags this reward spec ({len(report['flags'])} flag(s),"
              " see the table); training anyway (--reward-check strict refuses)", file=sys.stderr, flush=True)
    return report
