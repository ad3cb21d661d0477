"""``tscbench falsify``: search a scenario's declared parameter space for the situations where the
controller under test breaks its rule (docs/falsify.md).

    tscbench falsify zipper_v0 --controller "exec:python examples/zipper_b_controller.py" --budget 200

Every evaluation is one bench episode (:class:`agents.bench.EpisodeRunner`, the same code as
``tscbench run``) at a point of the space (:mod:`scenarios.space`): the searched parameters come
from the optimiser, ``--fix`` ones are fixed, the rest are the space's constants. The optimiser
minimises the objective of :mod:`agents.falsify_objective` (normalised per-atom robustness by
default) in ask/tell batches, CMA-ES from the ``cmaes`` package (``--method cmaes``) or uniform
random sampling of the search box (``--method random``, the baseline). Episodes of one batch run
in ``--workers`` processes. (``--ray`` is not offered: use ``--workers``.)

- An *invalid* episode (the traffic caused a collision, left the road or entered a blocked area,
  :mod:`agents.validity`) and a *faulted* one (the controller under test faulted) is never a
  counterexample: it is recorded as such and told to the optimiser with the penalty
  :data:`PENALTY`, which steers the search away from it.
- A *counterexample* is a valid episode in which a selected rule chart is violated or the role
  under test caused an event (collision, off the road, in a blocked area).
- Counterexamples are clustered (single linkage, :func:`cluster`): two are one when they fail the
  same way (the charts they violate and their failed nodes, and the literal closest to breaking)
  and a chain of counterexamples links them in steps of at most ``--cluster-radius`` (max norm,
  in units of the searched ranges). Each cluster gets its trace CSV, the
  explanation and a ``tscbench run ... --at ...`` command that replays it bit for bit.

Outputs in ``--out`` (each written atomically): ``falsify.json`` (every evaluation), the
clusters under ``counterexamples/cx-NNN/`` (``trace.csv``, ``explanation.json``, ``replay.txt``,
``plot.png``), ``falsify.html`` (progress, a robustness map, the counterexamples). Exit status:
1 a counterexample was found, 0 none within the budget, 3 the controller faulted (in any
evaluation), 5 no evaluation was valid, 2 usage errors, 4 internal errors.
"""

from __future__ import annotations

import json
import math
import os
import shlex
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tsc_core.exitstatus import EXIT_FAULT, EXIT_INVALID, EXIT_OK, EXIT_USAGE, EXIT_VIOLATED

__all__ = ["PENALTY", "FalsifyConfig", "FalsifyError", "add_falsify_arguments", "cmd_falsify", "run_falsify"]

PENALTY = 1e6
"""The objective told to the optimiser for an invalid or faulted evaluation (above every valid one)."""
METHODS = ("cmaes", "random")
OBJECTIVES = ("atoms", "robustness")
SCHEMA = "tscbench-falsify/1"


class FalsifyError(ValueError):
    """A usage or input error (exit status 2)."""


@dataclass(frozen=True)
class Dim:
    """One searched parameter: ``lo + (hi - lo) * u`` for ``u`` in [0, 1], or a choice's values."""

    name: str
    unit: str
    lo: float
    hi: float
    values: tuple = ()

    def value(self, u: float) -> float:
        u = min(max(float(u), 0.0), 1.0)
        if self.values:
            return self.values[min(int(u * len(self.values)), len(self.values) - 1)]
        return float(self.lo + (self.hi - self.lo) * u)

    def unit_of(self, x: float) -> float:
        if self.values:
            return (self.values.index(x) + 0.5) / len(self.values)
        return 0.5 if self.hi == self.lo else (float(x) - self.lo) / (self.hi - self.lo)


@dataclass(frozen=True)
class FalsifyConfig:
    scenario: str
    controller: str
    budget: int
    method: str = "cmaes"
    objective: str = "atoms"
    charts: tuple[str, ...] = ()
    fix: Mapping[str, float] = field(default_factory=dict)
    ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    seed: int = 0
    workers: int = 1
    role: str | None = None
    agents: str | None = None
    params: Mapping[str, Any] = field(default_factory=dict)
    step_timeout: float = 1.0
    popsize: int | None = None
    sigma0: float = 0.3
    cluster_radius: float = 0.2
    stop_at_first: bool = False


# ---------------------------------------------------------------------------------------------
# Arguments


def add_falsify_arguments(p) -> None:
    p.add_argument("scenario", help="scenario id, e.g. zipper_v0")
    p.add_argument("--controller", required=True, metavar="SPEC",
                   help="who drives the role under test (the specs of tscbench run) (required)")
    p.add_argument("--budget", type=int, required=True, metavar="N", help="number of episodes to evaluate (required)")
    p.add_argument("--method", choices=METHODS, default="cmaes",
                   help="cmaes: CMA-ES (the cmaes package) in ask/tell batches; random: uniform samples of the search box")
    p.add_argument("--objective", choices=OBJECTIVES, default="atoms",
                   help="atoms: min of the normalised per-atom robustness (sees near misses, docs/falsify.md);"
                        " robustness: the charts' robustness alone")
    p.add_argument("--chart", action="append", default=[], metavar="RULE",
                   help="rule chart to falsify (repeatable) (default: the scenario's rule charts)")
    p.add_argument("--fix", action="append", default=[], metavar="NAME=V",
                   help="fix a parameter of the space (repeatable, or NAME=V,NAME=V); episode_time and other Params"
                        " fields are scenario parameters (default: none)")
    p.add_argument("--range", action="append", default=[], metavar="NAME=LO:HI",
                   help="search NAME uniformly over [LO, HI] instead of its declared range (repeatable; opens a"
                        " fixed parameter such as a.v0 too) (default: none)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="scenario parameter (repeatable), as in tscbench run (default: none)")
    p.add_argument("--seed", type=int, default=0, help="seed of the optimiser and of every episode")
    p.add_argument("--workers", type=int, default=1, help="evaluate each batch in N processes")
    p.add_argument("--role", help="role under test (default: the scenario's role_under_test)")
    p.add_argument("--agents", help="the traffic, as in tscbench run: a checkpoint folder or 'builtin' (default: the shipped agents)")
    p.add_argument("--step-timeout", type=float, default=1.0, help="how long an exec: controller may take per step [s]")
    p.add_argument("--popsize", type=int, help="batch size (default: CMA-ES's 4 + 3 ln(dimensions))")
    p.add_argument("--sigma0", type=float, default=0.3, help="CMA-ES initial step size, in units of the searched ranges")
    p.add_argument("--cluster-radius", type=float, default=0.2,
                   help="counterexamples that fail the same way and are linked by steps of at most this max-norm distance"
                        " (units of the searched ranges) are one")
    p.add_argument("--stop-at-first", action="store_true", help="stop after the batch that found the first counterexample")
    p.add_argument("--out", default="tscbench-falsify", help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar: only the result lines")


def _pairs(items: Sequence[str], what: str, ranges: bool = False) -> dict:
    out: dict = {}
    for item in items:
        for part in str(item).split(","):
            part = part.strip()
            if not part:
                continue
            name, sep, val = part.partition("=")
            name = name.strip()
            if not sep or not name:
                raise FalsifyError(f"{what}: {part!r} is not NAME={'LO:HI' if ranges else 'V'}")
            try:
                if ranges:
                    lo, sep2, hi = val.partition(":")
                    if not sep2:
                        raise ValueError
                    v = (float(lo), float(hi))
                    if not all(math.isfinite(x) for x in v) or v[0] > v[1]:
                        raise FalsifyError(f"{what}: {name} = {val.strip()}: need finite LO <= HI")
                else:
                    v = float(val)
                    if not math.isfinite(v):
                        raise ValueError
            except ValueError:
                raise FalsifyError(f"{what}: {name} = {val.strip()!r} is not {'LO:HI' if ranges else 'a finite number'}") from None
            if name in out:
                raise FalsifyError(f"{what}: {name} given twice")
            out[name] = v
    return out


def cmd_falsify(args) -> int:
    from .bench import BenchError
    from .sweep import SweepError, parse_params

    try:
        fixed, swept = parse_params(args.param)
        if swept:
            raise FalsifyError("--param: one value per parameter (falsify searches; sweeps are tscbench run's)")
        cfg = FalsifyConfig(
            scenario=args.scenario, controller=args.controller, budget=args.budget, method=args.method,
            objective=args.objective, charts=tuple(args.chart), fix=_pairs(args.fix, "--fix"),
            ranges=_pairs(args.range, "--range", ranges=True), seed=args.seed, workers=args.workers,
            role=args.role, agents=args.agents, params=fixed, step_timeout=args.step_timeout, popsize=args.popsize,
            sigma0=args.sigma0, cluster_radius=args.cluster_radius, stop_at_first=args.stop_at_first,
        )
        status, _ = run_falsify(cfg, args.out, quiet=args.quiet)
        return status
    except (FalsifyError, BenchError, SweepError) as exc:
        print(f"tscbench falsify: {exc}", file=sys.stderr)
        return EXIT_USAGE


# ---------------------------------------------------------------------------------------------
# Setting up: the search box, the bench configuration


def search_setup(cfg: FalsifyConfig) -> tuple[Any, Any, list[Dim], dict, dict, tuple[str, ...]]:
    """``(scenario, space, dims, fixed point values, scenario params, charts)``, checked."""
    from scenarios.space import SpaceError, space_of

    from .bench import BenchConfig, BenchError, check_controller_spec, scenario_params, scenario_role

    if not isinstance(cfg.budget, int) or cfg.budget < 1 or cfg.budget > 10**6:
        raise FalsifyError(f"--budget {cfg.budget}: need 1 to 10^6 episodes")
    if cfg.method not in METHODS:
        raise FalsifyError(f"--method {cfg.method!r}: expected one of {', '.join(METHODS)}")
    if cfg.objective not in OBJECTIVES:
        raise FalsifyError(f"--objective {cfg.objective!r}: expected one of {', '.join(OBJECTIVES)}")
    if cfg.workers < 1:
        raise FalsifyError(f"--workers {cfg.workers}: need at least 1")
    if cfg.seed < 0:
        raise FalsifyError(f"--seed {cfg.seed}: need an integer >= 0")
    if cfg.popsize is not None and cfg.popsize < 2:
        raise FalsifyError(f"--popsize {cfg.popsize}: need at least 2")
    if not (cfg.sigma0 > 0 and math.isfinite(cfg.sigma0)):
        raise FalsifyError(f"--sigma0 {cfg.sigma0}: need a positive number")
    if not (cfg.cluster_radius >= 0 and math.isfinite(cfg.cluster_radius)):
        raise FalsifyError(f"--cluster-radius {cfg.cluster_radius}: need a number >= 0")
    bcfg = BenchConfig(scenario=cfg.scenario, controller=cfg.controller, role=cfg.role, episodes=1, seed=cfg.seed,
                       params=dict(cfg.params), agents=cfg.agents, step_timeout=cfg.step_timeout)
    sc, _ = scenario_role(bcfg)
    check_controller_spec(cfg.controller)
    params = dict(cfg.params)
    prm = scenario_params(bcfg, sc)
    space = space_of(sc, prm)
    try:
        fix = space.check_values(cfg.fix, "--fix")
    except SpaceError as exc:
        raise FalsifyError(str(exc)) from None
    for k, v in list(fix.items()):
        if space[k].kind == "param":
            if k in params and params[k] != v:
                raise FalsifyError(f"--fix {k}={v!r} disagrees with --param {k}={params[k]!r}")
            params[k] = v
            del fix[k]
    if any(space[k].kind == "param" for k in cfg.fix):
        prm = scenario_params(BenchConfig(**{**bcfg.__dict__, "params": params}), sc)
        space = space_of(sc, prm)
    dims = []
    for k in cfg.ranges:
        try:
            p = space[k]
        except SpaceError as exc:
            raise FalsifyError(str(exc).replace("has no", "--range: has no")) from None
        if p.kind not in ("spawn", "behaviour"):
            raise FalsifyError(f"--range {k}: a {p.kind} parameter cannot be searched"
                               + (" (set it with --fix or --param)" if p.kind == "param" else ""))
        if k in fix:
            raise FalsifyError(f"--range {k}: also given with --fix")
        if p.dist == "choice":
            raise FalsifyError(f"--range {k}: a choice parameter ({p.describe()}); fix it with --fix or leave it")
    for p in space.params:
        if p.kind not in ("spawn", "behaviour") or p.name in fix:
            continue
        if p.name in cfg.ranges:
            lo, hi = cfg.ranges[p.name]
            dims.append(Dim(p.name, p.unit, lo, hi))
        elif p.varies:
            if p.dist == "choice":
                dims.append(Dim(p.name, p.unit, p.low, p.hi, tuple(v for v, q in zip(p.values, p.probs) if q > 0)))
            else:
                dims.append(Dim(p.name, p.unit, p.low, p.hi))
    if not dims:
        raise FalsifyError("nothing to search: every parameter is fixed (see tscbench params "
                           f"{cfg.scenario}; open one with --range)")
    charts = tuple(cfg.charts) or tuple(sc.rule_charts)
    unknown = [c for c in charts if c not in sc.rule_charts]
    if unknown:
        raise FalsifyError(f"--chart {unknown[0]}: not a rule chart of {cfg.scenario} (rule charts: {', '.join(sc.rule_charts)})")
    try:
        BenchConfig(**{**bcfg.__dict__, "params": params})
    except BenchError as exc:
        raise FalsifyError(str(exc)) from None
    return sc, space, dims, fix, params, charts


# ---------------------------------------------------------------------------------------------
# One evaluation (in this process or a worker)


_RUNNER = None


def _init_worker(bcfg) -> None:
    import atexit
    import signal

    from .bench import EpisodeRunner

    global _RUNNER
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _RUNNER = EpisodeRunner(bcfg)
    atexit.register(_RUNNER.close)


def evaluate(runner, at: Mapping[str, Any], charts: Sequence[str], keep_record: bool = True) -> dict:
    """One episode at ``at``: outcome, verdicts, robustness, per-atom robustness (the selected
    charts'), wall time, and the record when it is a counterexample."""
    from .falsify_objective import atom_robustness

    t0 = time.perf_counter()
    rec = runner.run(0, at=at)
    cache = runner._rec.atom_cache()
    atoms = {c: atom_robustness(runner.core.compiled[c], cache) for c in charts}
    violated = [c for c in charts if rec.charts[c].verdict == "violated"]
    valid = not rec.faults and not rec.invalid
    cx = valid and (bool(violated) or bool(rec.event_violations))
    failed = {c: (rec.explanations.get(c) or {}) for c in violated}
    out = {
        "point": dict(rec.point or {}),
        "outcome": "faulted" if rec.faults else ("invalid" if rec.invalid else ("counterexample" if cx else "compliant")),
        "valid": valid,
        "counterexample": cx,
        "verdicts": {c: rec.charts[c].verdict for c in charts},
        "robustness": {c: float(rec.charts[c].robustness) for c in charts},
        "atoms": atoms,
        "violated": violated,
        "signature": sorted([f"{c}:{','.join(nd.get('node', '') for nd in failed[c].get('nodes', []))}" for c in violated]
                            + [f"event:{e.get('kind')}" for e in rec.event_violations]),
        "invalid_reasons": [dict(r) for r in rec.invalid_reasons],
        "event_violations": [dict(r) for r in rec.event_violations],
        "faults": [dict(f) for f in rec.faults],
        "terminated_reason": rec.terminated_reason,
        "wall_s": time.perf_counter() - t0,
    }
    if cx and keep_record:
        out["record"] = rec
    return out


def _eval_in_worker(at: Mapping[str, Any], charts: Sequence[str]) -> dict:
    return evaluate(_RUNNER, at, charts)


class Evaluator:
    """Evaluates batches of points, in this process or in ``workers`` processes."""

    def __init__(self, bcfg, charts: Sequence[str], workers: int) -> None:
        from .bench import EpisodeRunner

        self.charts = tuple(charts)
        self.pool = None
        self.runner = EpisodeRunner(bcfg)  # also validates the configuration here, where errors reach the user
        if workers > 1:
            import concurrent.futures as cf
            import multiprocessing as mp

            self.runner.close()
            self.runner = None
            self.pool = cf.ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_init_worker,
                                               initargs=(bcfg,))

    def __call__(self, points: Sequence[Mapping[str, Any]]) -> list[dict]:
        if self.pool is None:
            return [evaluate(self.runner, p, self.charts) for p in points]
        futures = [self.pool.submit(_eval_in_worker, p, self.charts) for p in points]
        return [f.result() for f in futures]

    def close(self) -> None:
        if self.runner is not None:
            self.runner.close()
        if self.pool is not None:
            from .bench import _stop_pool

            _stop_pool(self.pool)


# ---------------------------------------------------------------------------------------------
# The search


class Search:
    """Ask/tell over the unit cube of the searched dimensions."""

    def __init__(self, method: str, d: int, seed: int, popsize: int | None, sigma0: float) -> None:
        self.method = method
        if method == "cmaes":
            from cmaes import CMA

            self.opt = CMA(mean=np.full(d, 0.5), sigma=sigma0, bounds=np.array([[0.0, 1.0]] * d), seed=seed,
                           population_size=popsize)
            self.popsize = self.opt.population_size
        else:
            self.rng = np.random.default_rng(seed)
            self.popsize = popsize or 4 + int(3 * math.log(d))
        self.d = d

    def ask(self) -> list[np.ndarray]:
        if self.method == "cmaes":
            return [self.opt.ask() for _ in range(self.popsize)]
        return [self.rng.random(self.d) for _ in range(self.popsize)]

    def tell(self, xs: Sequence[np.ndarray], values: Sequence[float]) -> None:
        if self.method == "cmaes" and len(xs) == self.popsize:
            self.opt.tell(list(zip(xs, values)))


def run_falsify(cfg: FalsifyConfig, out: str | os.PathLike, quiet: bool = False) -> tuple[int, dict]:
    """Run the search, write the outputs, print the result; returns (exit status, falsify.json's document)."""
    from .bench import BenchConfig
    from .falsify_objective import objective_value, scales_from, terms_of
    from .preflight import PreflightError, prepare_out_dir

    sc, space, dims, fix, params, charts = search_setup(cfg)
    try:
        out = prepare_out_dir(out)
    except PreflightError as exc:
        raise FalsifyError(str(exc)) from None
    bcfg = BenchConfig(scenario=cfg.scenario, controller=cfg.controller, role=cfg.role, episodes=1, seed=cfg.seed,
                       params=params, agents=cfg.agents, step_timeout=cfg.step_timeout)
    search = Search(cfg.method, len(dims), cfg.seed, cfg.popsize, cfg.sigma0)
    evals: list[dict] = []
    scales: dict[str, float] | None = None
    bar = _bar(cfg.budget, f"falsify {cfg.scenario} {cfg.method}", quiet)
    t0 = time.perf_counter()
    evaluator = Evaluator(bcfg, charts, cfg.workers)
    first_cx = None
    try:
        while len(evals) < cfg.budget:
            xs = search.ask()[: cfg.budget - len(evals)]
            points = [{**fix, **{d.name: d.value(u) for d, u in zip(dims, x)}} for x in xs]
            results = evaluator(points)
            for x, r in zip(xs, results):
                r["index"] = len(evals)
                r["unit"] = [float(u) for u in x]
                r["terms"] = terms_of(r, charts, cfg.objective)
                evals.append(r)
            if scales is None:  # frozen over the initial design (the first batch)
                scales = scales_from([r["terms"] for r in evals if r["valid"]])
            values = []
            for r in evals[-len(results):]:
                if r["valid"]:
                    j, which = objective_value(r["terms"], scales, cfg.objective)
                    if r["counterexample"] and j >= 0:  # an event the role under test caused, the charts kept
                        j, which = -1e-9, "event:" + ",".join(e.get("kind", "") for e in r["event_violations"])
                    r["objective"], r["objective_term"] = j, which
                    values.append(j)
                else:
                    r["objective"], r["objective_term"] = None, None
                    values.append(PENALTY)
                if r["counterexample"] and first_cx is None:
                    first_cx = r["index"]
            search.tell(xs, values)
            best = min((r["objective"] for r in evals if r["objective"] is not None), default=None)
            bar.update(len(results))
            bar.set_postfix_str(f"best J={best:.4g}" if best is not None else "best J=-")
            if cfg.stop_at_first and first_cx is not None:
                break
    except BaseException:  # Ctrl-C, SIGTERM: keep the finished batches (falsify.json "partial": true)
        bar.close()
        evaluator.close()
        done = [r for r in evals if "objective" in r]
        if done:
            with _suppress_os():
                clusters = cluster(done, dims, cfg.cluster_radius)
                doc = _document(cfg, sc, space, dims, fix, params, charts, done, clusters, scales or {},
                                time.perf_counter() - t0, first_cx)
                doc["popsize"], doc["partial"] = search.popsize, True
                write_outputs(out, cfg, doc, done, clusters, dims)
        raise
    bar.close()
    evaluator.close()
    wall = time.perf_counter() - t0
    clusters = cluster(evals, dims, cfg.cluster_radius)
    doc = _document(cfg, sc, space, dims, fix, params, charts, evals, clusters, scales or {}, wall, first_cx)
    doc["popsize"], doc["partial"] = search.popsize, False
    try:
        write_outputs(out, cfg, doc, evals, clusters, dims)
    except OSError as exc:
        raise FalsifyError(f"cannot write the outputs in {out}: {exc.strerror or exc}") from None
    _print_result(doc, out)
    n_valid = sum(r["valid"] for r in evals)
    status = EXIT_OK
    if clusters:
        status = EXIT_VIOLATED
    elif n_valid == 0:
        status = EXIT_INVALID
    if any(r["faults"] for r in evals):
        status = EXIT_FAULT
    doc["exit_status"] = status
    return status, doc


def _suppress_os():
    import contextlib

    return contextlib.suppress(OSError, ValueError, KeyError)


def cluster(evals: Sequence[dict], dims: Sequence[Dim], radius: float) -> list[dict]:
    """Counterexamples grouped by single linkage: two are in one cluster when they fail the same
    way (same signature: the violated charts' failed nodes, the events; and the same objective
    term, the literal closest to breaking) and a chain of counterexamples joins them with steps of
    at most ``radius`` (max norm, unit coordinates of the searched ranges). Each cluster is
    represented by its lowest objective; best cluster first."""
    cxs = sorted((r for r in evals if r["counterexample"]), key=lambda r: (r["objective"], r["index"]))
    parent = list(range(len(cxs)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    units = [np.array(r["unit"]) for r in cxs]
    for i in range(len(cxs)):
        for j in range(i):
            same = (cxs[i]["signature"] == cxs[j]["signature"]
                    and cxs[i].get("objective_term") == cxs[j].get("objective_term"))
            if same and float(np.max(np.abs(units[i] - units[j]))) <= radius + 1e-12:
                a, b = root(i), root(j)
                parent[max(a, b)] = min(a, b)
    groups: dict[int, list[int]] = {}
    for i in range(len(cxs)):
        groups.setdefault(root(i), []).append(i)
    out = []
    for k, (first, members) in enumerate(sorted(groups.items())):
        r = cxs[first]  # the lowest objective (cxs is sorted)
        out.append({"id": f"cx-{k:03d}", "signature": r["signature"], "best": r["index"],
                    "members": sorted(cxs[i]["index"] for i in members)})
    return out


def replay_command(cfg: FalsifyConfig, params: Mapping[str, Any], point: Mapping[str, Any]) -> str:
    from scenarios.space import format_point

    parts = ["tscbench", "run", cfg.scenario, "--controller", cfg.controller, "--episodes", "1", "--seed", str(cfg.seed)]
    if cfg.role:
        parts += ["--role", cfg.role]
    if cfg.agents:
        parts += ["--agents", cfg.agents]
    if cfg.step_timeout != 1.0:
        parts += ["--step-timeout", repr(float(cfg.step_timeout))]
    for k, v in params.items():
        if k != "episode_time":
            parts += ["--param", f"{k}={v!r}" if isinstance(v, float) else f"{k}={v}"]
    parts += ["--at", format_point(point)]
    return " ".join(shlex.quote(p) for p in parts)


def _influence(evals: Sequence[dict], dims: Sequence[Dim]) -> list[float]:
    """|Spearman rank correlation| of each searched coordinate with the objective (valid evaluations)."""
    rows = [r for r in evals if r["objective"] is not None and np.isfinite(r["objective"])]
    if len(rows) < 3:
        return [0.0] * len(dims)
    J = np.array([r["objective"] for r in rows])
    U = np.array([r["unit"] for r in rows])

    def ranks(a):
        return np.argsort(np.argsort(a, kind="stable"), kind="stable").astype(float)

    rj = ranks(J)
    out = []
    for k in range(len(dims)):
        ru = ranks(U[:, k])
        if np.std(ru) == 0 or np.std(rj) == 0:
            out.append(0.0)
        else:
            out.append(float(abs(np.corrcoef(ru, rj)[0, 1])))
    return out


def _document(cfg, sc, space, dims, fix, params, charts, evals, clusters, scales, wall, first_cx) -> dict:
    from .falsify_objective import SCALE_FLOOR

    valid = [r for r in evals if r["objective"] is not None]
    best = min(valid, key=lambda r: (r["objective"], r["index"])) if valid else None
    best_rob = {c: min((r["robustness"][c] for r in valid), default=None) for c in charts}
    influence = _influence(evals, dims)
    doc = {
        "schema": SCHEMA,
        "scenario": cfg.scenario,
        "controller": cfg.controller,
        "role": cfg.role or sc.role_under_test,
        "agents": cfg.agents or "default (shipped checkpoints, else scripted drivers)",
        "method": cfg.method,
        "optimiser": ("cmaes " + _cmaes_version()) if cfg.method == "cmaes" else "uniform random (numpy default_rng)",
        "seed": cfg.seed,
        "budget": cfg.budget,
        "charts": list(charts),
        "params": dict(params),
        "fixed": dict(fix),
        "search": [{"name": d.name, "unit": d.unit, "low": d.lo, "high": d.hi, **({"values": list(d.values)} if d.values else {}),
                    "influence": round(i, 4)} for d, i in zip(dims, influence)],
        "objective": {
            "kind": cfg.objective,
            "definition": ("J = min over terms t of rho_t / s_t; terms: each selected chart's robustness and the per-atom "
                           "robustness of every literal of its consequence nodes; s_t = max(std_t, "
                           f"{SCALE_FLOOR:g} * (|median_t| + 1)) over the first batch (valid evaluations), then frozen"
                           if cfg.objective == "atoms" else
                           "J = min over the selected charts of their robustness (unscaled: metres, m/s or s)"),
            "scales": dict(sorted(scales.items())) if cfg.objective == "atoms" else {},
            "penalty_invalid": PENALTY,
        },
        "popsize": None,  # set by run_falsify
        "cluster_radius": cfg.cluster_radius,
        "evaluations": len(evals),
        "valid": len(valid),
        "invalid": sum(r["outcome"] == "invalid" for r in evals),
        "faulted": sum(r["outcome"] == "faulted" for r in evals),
        "counterexample_evaluations": sum(r["counterexample"] for r in evals),
        "first_counterexample": first_cx,
        "best": None if best is None else {"index": best["index"], "objective": best["objective"],
                                           "term": best["objective_term"], "point": best["point"]},
        "best_robustness": best_rob,
        "clusters": [],
        "run": {"wall_s": round(wall, 3), "workers": cfg.workers,
                "episodes_per_minute": round(60.0 * len(evals) / wall, 2) if wall > 0 else None},
        "evaluations_list": [],
    }
    for c in clusters:
        r = evals[c["best"]]
        doc["clusters"].append({
            "id": c["id"], "size": len(c["members"]), "best": c["best"], "members": c["members"],
            "signature": c["signature"], "objective": r["objective"], "robustness": r["robustness"],
            "point": r["point"], "replay": replay_command(cfg, params, r["point"]),
            "trace": f"counterexamples/{c['id']}/trace.csv",
            "explanation": {ch: _summary(r, ch) for ch in r["violated"]},
            "event_violations": r["event_violations"],
        })
    for r in evals:
        doc["evaluations_list"].append({
            "index": r["index"], "point": r["point"], "unit": r["unit"], "outcome": r["outcome"],
            "objective": r["objective"], "objective_term": r["objective_term"], "verdicts": r["verdicts"],
            "robustness": r["robustness"], "atoms": r["atoms"], "invalid_reasons": r["invalid_reasons"],
            "event_violations": r["event_violations"], "faults": r["faults"], "wall_s": round(r["wall_s"], 4),
        })
    return doc


def _summary(r: Mapping, chart: str) -> str:
    rec = r.get("record")
    ex = rec.explanations.get(chart) if rec is not None else None
    return (ex or {}).get("summary", "")


def _cmaes_version() -> str:
    try:
        import cmaes

        return str(cmaes.__version__)
    except Exception:  # noqa: BLE001
        return "?"


# ---------------------------------------------------------------------------------------------
# Outputs


def _json_safe(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else ("inf" if obj > 0 else "-inf" if obj < 0 else "nan")
    if isinstance(obj, Mapping):
        return {str(k): _json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_safe(v) for v in obj]
    if isinstance(obj, (np.floating,)):
        return _json_safe(float(obj))
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_outputs(out: Path, cfg: FalsifyConfig, doc: dict, evals: Sequence[dict], clusters: Sequence[dict],
                  dims: Sequence[Dim]) -> None:
    from tsc_core.atomic import atomic_path, atomic_write
    from tsc_core.trace import write_csv

    for c, entry in zip(clusters, doc["clusters"]):
        r = evals[c["best"]]
        rec = r["record"]
        folder = out / "counterexamples" / c["id"]
        folder.mkdir(parents=True, exist_ok=True)
        n = len(rec.t)
        signals = {f"{e}.{a}": np.broadcast_to(np.asarray(v, dtype=float), (n,))
                   for e, attrs in rec.states.items() for a, v in attrs.items()}
        with atomic_path(folder / "trace.csv") as tmp:
            write_csv(tmp, rec.t, signals)
        atomic_write(folder / "explanation.json",
                     (json.dumps(_json_safe({ch: rec.explanations.get(ch) for ch in rec.explanations}), indent=1) + "\n").encode())
        atomic_write(folder / "replay.txt", (entry["replay"] + "\n").encode())
        try:
            _plot_cx(folder / "plot.png", rec, entry)
            entry["plot"] = f"counterexamples/{c['id']}/plot.png"
        except ImportError:
            pass
    atomic_write(out / "falsify.json", (json.dumps(_json_safe(doc), indent=1, allow_nan=False) + "\n").encode())
    try:
        _write_html(out, doc, dims)
    except ImportError:
        pass


def _savefig(fig, path: Path) -> None:
    from tsc_core.atomic import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)


def _plot_cx(path: Path, rec, entry: Mapping) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 2.6))
    for name, spec in rec.regions.items():
        if isinstance(spec, Mapping) and all(k in spec for k in ("x_min", "x_max", "y_min", "y_max")):
            ax.add_patch(plt.Rectangle((spec["x_min"], spec["y_min"]), spec["x_max"] - spec["x_min"],
                                       spec["y_max"] - spec["y_min"], color="#f4a261", alpha=0.5))
            ax.text(spec["x_min"], spec["y_max"], name, fontsize=7, va="bottom")
    for ent, st in rec.states.items():
        ax.plot(st["x"], st["y"], lw=1.5 if ent == rec.role_under_test else 0.8, label=ent)
    ax.axhline(0.0, color="grey", lw=0.5, ls="--")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_ylim(-4.5, 4.5)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"{entry['id']}: {'; '.join(entry['signature'])}", fontsize=8)
    fig.tight_layout()
    _savefig(fig, path)
    plt.close(fig)


def _write_html(out: Path, doc: dict, dims: Sequence[Dim]) -> None:
    import html

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tsc_core.atomic import atomic_write

    ev = doc["evaluations_list"]
    idx = [e["index"] for e in ev if e["objective"] is not None]
    J = [e["objective"] for e in ev if e["objective"] is not None]
    fig, ax = plt.subplots(figsize=(6, 3))
    if J:
        ax.plot(idx, J, ".", color="#999999", ms=3, label="evaluation")
        ax.plot(idx, np.minimum.accumulate(J), color="#d62828", label="best so far")
        ax.axhline(0.0, color="black", lw=0.6)
        ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xlabel("evaluation")
    ax.set_ylabel("objective J")
    if J:
        ax.legend(fontsize=7)
    fig.tight_layout()
    _savefig(fig, out / "progress.png")
    plt.close(fig)
    order = sorted(range(len(dims)), key=lambda k: -doc["search"][k]["influence"])[:2]
    has_map = len(order) == 2
    if has_map:
        a, b = order
        pts = [e for e in ev if e["objective"] is not None]
        fig, ax = plt.subplots(figsize=(5, 4))
        if pts:
            xa = [e["point"].get(dims[a].name, np.nan) for e in pts]
            xb = [e["point"].get(dims[b].name, np.nan) for e in pts]
            sc_ = ax.scatter(xa, xb, c=[max(min(e["objective"], 50.0), -5.0) for e in pts], cmap="viridis", s=12)
            fig.colorbar(sc_, ax=ax, label="objective J (clipped to [-5, 50])")
        bad = [e for e in ev if e["outcome"] in ("invalid", "faulted")]
        if bad:
            ax.scatter([e["point"].get(dims[a].name) for e in bad], [e["point"].get(dims[b].name) for e in bad],
                       marker="x", color="grey", s=14, label="invalid / faulted")
        cx = [e for e in ev if e["outcome"] == "counterexample"]
        if cx:
            ax.scatter([e["point"].get(dims[a].name) for e in cx], [e["point"].get(dims[b].name) for e in cx],
                       marker="*", color="#d62828", s=40, label="counterexample")
        ax.set_xlabel(f"{dims[a].name} [{dims[a].unit}]")
        ax.set_ylabel(f"{dims[b].name} [{dims[b].unit}]")
        if bad or cx:
            ax.legend(fontsize=7)
        fig.tight_layout()
        _savefig(fig, out / "map.png")
        plt.close(fig)
    esc = html.escape
    best = doc["best"]
    rows = "".join(
        f"<tr><td>{esc(c['id'])}</td><td>{c['size']}</td><td>{esc('; '.join(c['signature']))}</td>"
        f"<td>{c['objective']:.4g}</td><td><code>{esc(c['replay'])}</code></td></tr>" for c in doc["clusters"])
    plots = "".join(f"<h3>{esc(c['id'])}</h3><p>{esc(' '.join(c['explanation'].values()))}</p>"
                    + (f"<img src='{esc(c['plot'])}'>" if c.get("plot") else "") for c in doc["clusters"])
    scales = "".join(f"<tr><td>{esc(k)}</td><td>{v:.4g}</td></tr>" for k, v in doc["objective"]["scales"].items())
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>falsify {esc(doc['scenario'])}</title>
<style>body{{font-family:sans-serif;max-width:1000px;margin:1em auto}}td,th{{border:1px solid #ccc;padding:2px 6px;font-size:13px}}
table{{border-collapse:collapse}}code{{font-size:11px}}</style></head><body>
<h1>tscbench falsify: {esc(doc['scenario'])}</h1>
<p>controller <code>{esc(doc['controller'])}</code>, role {esc(str(doc['role']))}, charts {esc(', '.join(doc['charts']))};
method {esc(doc['method'])} ({esc(doc['optimiser'])}), seed {doc['seed']}, budget {doc['budget']}.</p>
<p><b>{len(doc['clusters'])} distinct counterexample(s)</b> from {doc['counterexample_evaluations']} violating evaluations;
{doc['evaluations']} evaluations ({doc['valid']} valid, {doc['invalid']} invalid, {doc['faulted']} faulted);
first counterexample at evaluation {doc['first_counterexample']}; best objective
{'-' if best is None else f"{best['objective']:.4g} ({esc(str(best['term']))})"}.</p>
<h2>Progress</h2><img src="progress.png">
<h2>Robustness map</h2>{'<img src="map.png"><p>the two searched parameters whose rank correlation with J is largest</p>' if has_map else '<p>(one searched parameter)</p>'}
<h2>Counterexamples</h2><table><tr><th>id</th><th>found</th><th>how it fails</th><th>J</th><th>replay</th></tr>{rows}</table>
{plots}
<h2>Objective</h2><p>{esc(doc['objective']['definition'])}</p><table><tr><th>term</th><th>scale</th></tr>{scales}</table>
</body></html>
"""
    atomic_write(out / "falsify.html", page.encode())


def _print_result(doc: dict, out: Path) -> None:
    best = doc["best"]
    rob = ", ".join(f"{c} {v:.4g}" for c, v in doc["best_robustness"].items() if v is not None)
    if doc["clusters"]:
        print(f"falsify: {len(doc['clusters'])} distinct counterexample(s) ({doc['counterexample_evaluations']} violating"
              f" evaluations of {doc['evaluations']}; first at evaluation {doc['first_counterexample']})")
        for c in doc["clusters"][:10]:
            print(f"  {c['id']} (found {c['size']}x): {'; '.join(c['signature'])}")
            for s in c["explanation"].values():
                if s:
                    print(f"    {s}")
            print(f"    replay: {c['replay']}")
    else:
        print(f"falsify: no counterexample in {doc['evaluations']} evaluations ({doc['valid']} valid, {doc['invalid']} invalid,"
              f" {doc['faulted']} faulted); best objective "
              + ("-" if best is None else f"{best['objective']:.4g} ({best['term']})") + f"; best robustness {rob or '-'}")
    print(f"output: {out / 'falsify.json'} and {out / 'falsify.html'}")


class _NoBar:
    def update(self, n: int = 1) -> None: ...
    def set_postfix_str(self, s: str) -> None: ...
    def close(self) -> None: ...


def _bar(total: int, desc: str, quiet: bool):
    if quiet:
        return _NoBar()
    try:
        from tqdm import tqdm
    except ImportError:
        return _NoBar()
    return tqdm(total=total, desc=desc[:50], unit="episode", dynamic_ncols=True)
