"""``tscbench falsify``: search a scenario's declared parameter space for the situations where the
controller under test breaks its rule (docs/falsify.md).

    tscbench falsify zipper_v1 --controller "exec:python examples/zipper_b_controller.py" --budget 200

Every evaluation is one bench episode (:class:`bench.run.EpisodeRunner`, the same code as
``tscbench run``) at a point of the space (:mod:`scenarios.space`): the searched parameters come
from the optimiser, ``--fix`` ones are fixed, the rest are the space's constants. The optimiser
minimises the objective of :mod:`bench.falsify.objective` (normalised per-atom robustness by
default) in ask/tell batches, CMA-ES from the ``cmaes`` package (``--method cmaes``) or uniform
random sampling of the search box (``--method random``, the baseline). Episodes of one batch run
in ``--workers`` processes, or on Ray actors with ``--ray [ADDRESS]`` (:mod:`bench.falsify.ray_eval`),
with the same results as one process.

- An *invalid* episode (the traffic caused a collision, left the road or entered a blocked area,
  :mod:`bench.validity`) and a *faulted* one (the controller under test faulted) is never a
  counterexample: it is recorded as such and told to the optimiser with the penalty
  :data:`PENALTY`, which steers the search away from it.
- A *counterexample* is a valid episode in which a selected rule chart is violated or the role
  under test caused an event (collision, off the road, in a blocked area).
- Counterexamples are clustered (:func:`bench.falsify.outputs.cluster`): by failure mode first
  (the failed nodes and atoms of each violated chart, the events and who caused them), then within
  a mode by single linkage: two are linked unless a valid evaluation that does not fail this way
  lies between them (in the ball on the two as a diameter), or when they are within
  ``--cluster-radius`` (max norm, units of the searched ranges). Each cluster gets its trace CSV,
  the explanation and a ``tscbench run ... --at ...`` command that replays it bit for bit.
- ``--range`` also opens a Params field (``episode_time``, the zipper's ``works_x``): each
  evaluation then gets a runner for its values (:class:`bench.falsify.evaluator.Runners`).

Outputs in ``--out`` (each written atomically): ``falsify.json`` (every evaluation), the
clusters under ``counterexamples/cx-NNN/`` (``trace.csv``, ``explanation.json``, ``replay.txt``,
``plot.png``), ``falsify.html`` (progress, a robustness map, the counterexamples). Exit status:
1 a counterexample was found, 0 none within the budget, 3 the controller faulted (in any
evaluation), 5 no evaluation was valid, 2 usage errors, 4 internal errors.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench.falsify import adversary
from bench.falsify.evaluator import Evaluator
from bench.falsify.objective import PENALTY  # the objective told the optimiser for an invalid or faulted evaluation
from bench.falsify.outputs import build_document, cluster, print_result, write_outputs
from tsc_core.io.exitstatus import EXIT_FAULT, EXIT_INVALID, EXIT_OK, EXIT_USAGE, EXIT_VIOLATED

__all__ = ["PENALTY", "FalsifyConfig", "FalsifyError", "add_falsify_arguments", "cmd_falsify", "run_falsify", "write_journal"]

METHODS = ("cmaes", "random", "adversarial")  # adversarial: random points, adversarial --agents (bench.falsify.adversary)
SEARCHED = ("spawn", "behaviour", "param")  # the kinds of parameter a search can vary ("param": with --range)
OBJECTIVES = ("atoms", "robustness")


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
    kind: str = "spawn"  #: "param": a Params field (episode_time, works_x), one runner per value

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
    lockstep: int = 1  # --lockstep K: a batch's points K at a time in one batched core (bench.lockstep)
    ray: str | None = None  # --ray: None no Ray, "" a local instance, else an address (bench.falsify.ray_eval)


# ---------------------------------------------------------------------------------------------
# Arguments


def add_falsify_arguments(p) -> None:
    p.add_argument("scenario", help="scenario id, e.g. zipper_v1")
    p.add_argument("--controller", required=True, metavar="SPEC",
                   help="who drives the role under test (the specs of tscbench run) (required)")
    p.add_argument("--budget", type=int, required=True, metavar="N", help="number of episodes to evaluate (required)")
    p.add_argument("--method", choices=METHODS, default="cmaes",
                   help="cmaes: CMA-ES (the cmaes package), ask/tell; random: uniform samples; adversarial: random vs --agents")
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
                        " fixed parameter such as a.v0, or a Params field such as episode_time or works_x:"
                        " then each evaluation restarts the runner) (default: none)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="scenario parameter (repeatable), as in tscbench run (default: none)")
    p.add_argument("--seed", type=int, default=0, help="seed of the optimiser and of every episode")
    p.add_argument("--workers", type=int, default=1, help="evaluate each batch in N processes")
    p.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help="evaluate each batch on Ray actors (a local instance when no address is given; HOST:PORT,"
                        " ray://HOST:PORT or auto for a running cluster); not with --workers or --lockstep (default: no Ray)")
    from bench.run_cli import add_lockstep_argument

    add_lockstep_argument(p)
    p.add_argument("--role", help="role under test (default: the scenario's role_under_test)")
    p.add_argument("--agents", help="the traffic, as in tscbench run: a checkpoint folder or 'builtin' (default: the shipped agents)")
    p.add_argument("--step-timeout", type=float, default=1.0, help="how long an exec: controller may take per step [s]")
    p.add_argument("--popsize", type=int, help="batch size (default: CMA-ES's 4 + 3 ln(dimensions))")
    p.add_argument("--sigma0", type=float, default=0.3, help="CMA-ES initial step size, in units of the searched ranges")
    p.add_argument("--cluster-radius", type=float, default=0.2,
                   help="counterexamples of one failure mode are one cluster when no compliant evaluation lies between"
                        " them, or when they are at most this max-norm distance apart (units of the searched ranges)")
    p.add_argument("--stop-at-first", action="store_true", help="stop after the batch that found the first counterexample")
    p.add_argument("--out", default="tscbench-falsify", help="output folder")
    p.add_argument("--quiet", action="store_true", help="no progress bar: only the result lines")


def _pairs(items: Sequence[str], what: str, ranges: bool = False) -> dict:
    """``NAME=V`` (or, with ``ranges``, ``NAME=LO:HI``) items: :func:`scenarios.space.parse_point`."""
    from scenarios.space import SpaceError, parse_point

    try:
        return parse_point(items, what, ranges=ranges)
    except SpaceError as exc:
        raise FalsifyError(str(exc)) from None


def cmd_falsify(args) -> int:
    from agents.argcheck import ArgError
    from agents.run_options import ParamError, parse_params
    from bench.config import BenchError
    from bench.falsify.ray_eval import RayAddressError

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
            lockstep=getattr(args, "lockstep", 1), ray=getattr(args, "ray", None),
        )
        status, _ = run_falsify(cfg, args.out, quiet=args.quiet)
        return status
    except (FalsifyError, BenchError, ParamError, ArgError, RayAddressError) as exc:
        print(f"tscbench falsify: {exc}", file=sys.stderr)
        return EXIT_USAGE


# ---------------------------------------------------------------------------------------------
# Setting up: the arguments, the search box, the bench configuration

MAX_BUDGET = 10**6
"""The most evaluations (episodes) one ``falsify`` call may ask for."""
MAX_POPSIZE = 10_000
"""The largest ``--popsize``: a batch's points are asked for at once."""
MAX_SIGMA0 = 10.0
"""The largest ``--sigma0`` (units of the searched ranges, which span 1): larger steps only overflow CMA-ES."""


def check_falsify_arguments(cfg: FalsifyConfig) -> None:
    """``tscbench falsify``'s numbers, each named by its option (:mod:`agents.argcheck`: the
    limits of ``tscbench run`` where they mean the same; ArgError is a usage error, exit 2)."""
    from agents.argcheck import check_int, check_number, check_seed
    from bench.preflight import MAX_STEP_TIMEOUT_S

    check_int("--budget", cfg.budget, 1, MAX_BUDGET, " (episodes)")
    if cfg.method not in METHODS:
        raise FalsifyError(f"--method {cfg.method!r}: expected one of {', '.join(METHODS)}")
    adversary.check(cfg, FalsifyError)
    if cfg.objective not in OBJECTIVES:
        raise FalsifyError(f"--objective {cfg.objective!r}: expected one of {', '.join(OBJECTIVES)}")
    check_int("--workers", cfg.workers, 1, 1024)
    from bench.preflight import check_lockstep

    check_lockstep(cfg.lockstep)
    if cfg.ray is not None and cfg.workers > 1:
        raise FalsifyError(f"--ray with --workers {cfg.workers}: Ray places the evaluations on the cluster's CPUs; give one")
    if cfg.lockstep > 1 and (cfg.ray is not None or cfg.workers > 1):
        raise FalsifyError(f"--lockstep {cfg.lockstep} with {'--ray' if cfg.ray is not None else f'--workers {cfg.workers}'}:"
                           " lockstep batches a batch's points in one process (--workers 1, no --ray)")
    check_seed("--seed", cfg.seed)
    if cfg.popsize is not None:  # CMA-ES's weights divide by zero below 4 (one parent)
        low = 4 if cfg.method == "cmaes" else 2
        check_int("--popsize", cfg.popsize, low, MAX_POPSIZE, " (CMA-ES needs 4)" if low == 4 else "")
    check_number("--sigma0", cfg.sigma0, 0.0, MAX_SIGMA0, lo_open=True, why=" (units of the searched ranges)")
    check_number("--cluster-radius", cfg.cluster_radius, 0.0, why=" (units of the searched ranges)")
    check_number("--step-timeout", cfg.step_timeout, 0.0, MAX_STEP_TIMEOUT_S, lo_open=True, why=" (seconds)")


def optimiser_seed(seed: int) -> int:
    """The CMA-ES seed of ``--seed``: itself below 2**32 (numpy's legacy generator takes no
    more), else 32 bits derived from it by numpy's SeedSequence (any seed up to 2**63 - 1 works)."""
    if seed < 2**32:
        return seed
    return int(np.random.SeedSequence(seed).generate_state(1, np.uint32)[0])


def search_setup(cfg: FalsifyConfig) -> tuple[Any, Any, list[Dim], dict, dict, tuple[str, ...]]:
    """``(scenario, space, dims, fixed point values, scenario params, charts)``, checked."""
    from bench.config import BenchConfig, BenchError, check_controller_spec, scenario_params, scenario_role
    from scenarios.space import SpaceError, space_of

    check_falsify_arguments(cfg)
    if cfg.ray is not None:  # no Ray, a malformed address, or no Ray cluster there: exit 2 before any work
        from bench.falsify.ray_eval import check_ray_option

        check_ray_option(cfg.ray)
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
        if p.kind not in SEARCHED or (p.kind == "param" and not isinstance(p.value, (int, float))):
            raise FalsifyError(f"--range {k}: a {p.kind} parameter cannot be searched")
        if k in fix:
            raise FalsifyError(f"--range {k}: also given with --fix")
        if p.kind == "param" and k in params:
            raise FalsifyError(f"--range {k}: also given with --param")
        if p.dist == "choice":
            raise FalsifyError(f"--range {k}: a choice parameter ({p.describe()}); fix it with --fix or leave it")
        if p.kind == "param":  # a Params field: both ends must be valid params (checked before any episode)
            for end in cfg.ranges[k]:
                try:
                    scenario_params(BenchConfig(**{**bcfg.__dict__, "params": {**params, k: end}}), sc)
                except BenchError as exc:
                    raise FalsifyError(f"--range {k}={end:g}: {exc}") from None
    for p in space.params:
        if p.kind not in SEARCHED or p.name in fix or (p.kind == "param" and p.name not in cfg.ranges):
            continue
        if p.name in cfg.ranges:
            lo, hi = cfg.ranges[p.name]
            dims.append(Dim(p.name, p.unit, lo, hi, kind=p.kind))
        elif p.varies:
            if p.dist == "choice":
                dims.append(Dim(p.name, p.unit, p.low, p.hi, tuple(v for v, q in zip(p.values, p.probs) if q > 0), kind=p.kind))
            else:
                dims.append(Dim(p.name, p.unit, p.low, p.hi, kind=p.kind))
    _check_behaviour(bcfg, sc, dims, fix)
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


def _check_behaviour(bcfg, sc, dims: Sequence[Dim], fix: Mapping[str, Any]) -> None:
    """A behaviour parameter (``ROLE.v0``, ``ROLE.T``) reaches only a scripted driver: searching or
    fixing one of a role that a checkpoint drives would change nothing, so it is refused."""
    from bench.config import other_drivers, scenario_params, scenario_role
    from scenarios.space import space_of

    space = space_of(sc, scenario_params(bcfg, sc))
    names = [d.name for d in dims if d.kind == "behaviour"] + [k for k in fix if space[k].kind == "behaviour"]
    if not names:
        return
    _, described = other_drivers(bcfg, sc, scenario_role(bcfg)[1])
    for k in names:
        who = described.get(k.split(".")[0], "")
        if not who.startswith("builtin:"):
            raise FalsifyError(f"{'--range' if k not in fix else '--fix'} {k}: {k.split('.')[0]} is driven by {who or 'the controller under test'},"
                               " which has no such setting (behaviour parameters reach the scripted drivers: --agents builtin)")


# ---------------------------------------------------------------------------------------------
# The search


class Search:
    """Ask/tell over the unit cube of the searched dimensions."""

    def __init__(self, method: str, d: int, seed: int, popsize: int | None, sigma0: float) -> None:
        self.method = method
        if method == "cmaes":
            from cmaes import CMA

            self.opt = CMA(mean=np.full(d, 0.5), sigma=sigma0, bounds=np.array([[0.0, 1.0]] * d), seed=optimiser_seed(seed),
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
    from agents.argcheck import ArgError, OutLock, check_out_dir

    sc, space, dims, fix, params, charts = search_setup(cfg)
    try:
        out = check_out_dir(out, "--out", files=OUT_FILES, folders=("counterexamples",))
        lock = OutLock(out, "falsify").acquire()  # another live run writing here: refused, naming its PID
    except ArgError as exc:
        raise FalsifyError(str(exc)) from None
    try:
        return _run_locked(cfg, out, quiet, sc, space, dims, fix, params, charts)
    finally:
        lock.release()


OUT_FILES = ("falsify.json", "falsify.html", "falsify.evaluations.jsonl")
"""The files ``falsify`` replaces in ``--out`` (checked to be regular files before any work)."""


def _run_locked(cfg: FalsifyConfig, out: Any, quiet: bool, sc: Any, space: Any, dims: list, fix: dict, params: dict,
                charts: tuple) -> tuple[int, dict]:
    from bench.config import BenchConfig
    from bench.falsify.objective import objective_value, scales_from, terms_of

    bcfg = BenchConfig(scenario=cfg.scenario, controller=cfg.controller, role=cfg.role, episodes=1, seed=cfg.seed,
                       params=params, agents=cfg.agents, step_timeout=cfg.step_timeout, lockstep=cfg.lockstep)
    search = Search(cfg.method, len(dims), cfg.seed, cfg.popsize, cfg.sigma0)
    evals: list[dict] = []
    scales: dict[str, float] | None = None
    # a bad --agents or controller: exit 2 before the bar
    evaluator = Evaluator(bcfg, charts, cfg.workers, [d.name for d in dims if d.kind == "param"], ray=cfg.ray,
                          batch=min(search.popsize, cfg.budget))  # (the first batch is the largest)
    bar = _bar(cfg.budget, f"falsify {cfg.scenario} {cfg.method}", quiet)
    t0 = time.perf_counter()
    journal = open(out / JOURNAL, "w", encoding="utf-8")  # each batch's evaluations as they finish (O(1) each)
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
            write_journal(journal, evals[-len(results):])
            best = min((r["objective"] for r in evals if r["objective"] is not None), default=None)
            bar.update(len(results))
            bar.set_postfix_str(f"best J={best:.4g}" if best is not None else "best J=-")
            if cfg.stop_at_first and first_cx is not None:
                break
    except BaseException:  # Ctrl-C, SIGTERM: keep the finished batches (falsify.json "partial": true)
        bar.close()
        evaluator.close()
        journal.close()
        done = [r for r in evals if "objective" in r]
        if done:
            with _suppress_os():
                clusters = cluster(done, dims, cfg.cluster_radius)
                doc = build_document(cfg, sc, space, dims, fix, params, charts, done, clusters, scales or {},
                                time.perf_counter() - t0, first_cx)
                doc["popsize"], doc["partial"] = search.popsize, True
                write_outputs(out, cfg, doc, done, clusters, dims)
        raise
    bar.close()
    evaluator.close()
    journal.close()
    wall = time.perf_counter() - t0
    clusters = cluster(evals, dims, cfg.cluster_radius)
    doc = build_document(cfg, sc, space, dims, fix, params, charts, evals, clusters, scales or {}, wall, first_cx)
    doc["popsize"], doc["partial"] = search.popsize, False
    try:
        write_outputs(out, cfg, doc, evals, clusters, dims)
    except OSError as exc:
        raise FalsifyError(f"cannot write the outputs in {out}: {exc.strerror or exc}"
                           f" ({JOURNAL} there has every finished evaluation)") from None
    with _suppress_os():
        (out / JOURNAL).unlink()  # falsify.json has all of it
    print_result(doc, out)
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


JOURNAL = "falsify.evaluations.jsonl"
"""Every finished evaluation, one strict JSON line each, appended per batch: a run killed even with
SIGKILL keeps them; removed once ``falsify.json`` is written."""


def write_journal(fh, results: Sequence[dict]) -> None:
    from bench.falsify.outputs import json_ready
    from tsc_core.io.strictjson import dumps_strict

    for r in results:
        fh.write(dumps_strict(json_ready({k: v for k, v in r.items() if k != "record"})) + "\n")
    fh.flush()
    os.fsync(fh.fileno())


def _suppress_os():
    import contextlib

    return contextlib.suppress(OSError, ValueError, KeyError)


def _bar(total: int, desc: str, quiet: bool):
    from agents.run_options import progress

    return progress(total, desc[:50], unit="episode", unit_scale=False, quiet=quiet)
