"""``tscbench run`` and ``tscbench demo``: their arguments and what they do with them.

Thin: parse the arguments into a :class:`bench.config.BenchConfig`, check parameter sweeps
before the first episode, call :func:`bench.run.run_bench`, and turn a
:class:`bench.config.BenchError` into one line on stderr and exit status 2.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from bench.config import BenchConfig, BenchError, other_drivers, scenario_role
from bench.run import run_bench
from tsc_core.exitstatus import EXIT_USAGE


def add_run_arguments(p) -> None:
    from agents.shield import add_shield_arguments

    p.add_argument("scenario", help="scenario id, e.g. zipper_v0")
    p.add_argument("--controller", required=True, metavar="SPEC",
                   help="who drives the role under test: exec:COMMAND | file.py:NAME | package.module:NAME | builtin:NAME or NAME"
                        " | checkpoint:PATH, see docs/exit-status.md (required)")
    p.add_argument("--role", help="role under test, any case (default: the scenario's role_under_test, e.g. b for zipper_v0, ego for overtaking_v0)")
    p.add_argument("--episodes", type=int, default=10, help="number of seeded episodes")
    p.add_argument("--seed", type=int, default=0, help="seed of episode 0; episode k uses seed + k")
    p.add_argument("--out", default="tscbench-report", help="report folder")
    p.add_argument("--agents", help="checkpoint folder for the other roles (<role>/policy.pt), or 'builtin' for their scripted compliant drivers (default: agents/checkpoints/<scenario>, the shipped agents)")
    add_shield_arguments(p)
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="scenario parameter (repeatable); NAME=V1,V2,... or NAME=LO:HI:STEP sweeps it:"
                        " the cartesian product of the swept values runs as cells, each with --episodes episodes")
    p.add_argument("--at", action="append", default=[], metavar="NAME=V,NAME=V",
                   help="values of the scenario's declared parameter space (tscbench params SCENARIO) that every episode"
                        " uses instead of the drawn ones (repeatable; the rest still come from the seed; episode_time"
                        " is a --param); report.json's episodes[i].point, given in full, replays an episode bit for bit")
    p.add_argument("--traces", action="store_true",
                   help="also write each episode's full-rate trace as OUT/traces/episode-NNN.csv (tscbench check reads it)")
    p.add_argument("--step-timeout", type=float, default=1.0, help="how long an exec: controller may take to answer each step [s]")
    p.add_argument("--workers", type=int, default=1, help="run episodes in N processes")
    add_lockstep_argument(p)
    p.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                   help="run episodes as Ray tasks (a local instance when no address is given) (default: no Ray)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or table: only the result line and the report path")
    add_plots_argument(p)
    add_reward_argument(p)


def add_lockstep_argument(p) -> None:
    """``--lockstep K`` of run (:mod:`bench.lockstep`; its default is measured, docs/results.md)."""
    from bench.lockstep import DEFAULT_LOCKSTEP

    p.add_argument("--lockstep", type=int, default=DEFAULT_LOCKSTEP, metavar="K",
                   help="run K episodes at once in one batched core, each with its own controller instance (exec: programs"
                        " are sent their steps together); the same report.json as one at a time, for controllers that"
                        f" answer each episode from its own messages; with --workers 1 (default: {DEFAULT_LOCKSTEP})")


PLOTS = ("failing", "all", "none")  # bench.report.page.PLOTS (not imported here: the parser stays light)


def add_plots_argument(p) -> None:
    """``--plots`` of run and demo: which episodes of report.html get the matplotlib plots."""
    p.add_argument("--plots", choices=PLOTS, default=PLOTS[0],
                   help="which detailed episodes of report.html get the trajectory, signal and timeline plots:"
                        " failing (those that do not comply: violated, invalid or faulted), all, or none"
                        " (default: failing; a compliant episode then costs no drawing)")


def add_reward_argument(p) -> None:
    """``--reward-spec`` of run, demo and stress: the reward whose per-term returns the report gives."""
    from agents.reward_option import REWARD_SPEC_HELP

    p.add_argument("--reward-spec", metavar="SPEC",
                   help="the reward spec whose returns per term the report gives for every role (nothing else"
                        " changes: it judges nothing): " + REWARD_SPEC_HELP.replace("%", "%%")
                        + " (default: each role's checkpoint's spec, from its meta.json, and the scenario's default"
                          " terms for scripted, builtin and exec roles; report.json's meta.reward_spec says which)")


def _parse_params(items: Sequence[str]) -> tuple[dict, dict]:
    from agents.run_options import ParamError, parse_params

    try:
        return parse_params(items)
    except ParamError as exc:
        raise BenchError(str(exc)) from None


def cmd_run(args) -> int:
    import sys

    try:
        fixed, swept = _parse_params(args.param)
        at = at_values(args.scenario, fixed, getattr(args, "at", []))
        for k, v in at.pop("params").items():
            if k in fixed and fixed[k] != v:
                raise BenchError(f"--at {k}={v!r} disagrees with --param {k}={fixed[k]!r}")
            if k in swept:
                raise BenchError(f"--at {k} is swept by --param")
            fixed[k] = v
        cfg = BenchConfig(
            scenario=args.scenario, controller=args.controller, role=args.role, episodes=args.episodes,
            seed=args.seed, params=fixed, agents=args.agents, shield=args.shield, step_timeout=args.step_timeout,
            workers=args.workers, ray=args.ray, reward_spec=args.reward_spec, at=at["point"],
            lockstep=getattr(args, "lockstep", 1),
        )
        _check_ray(args.ray)
        # every cell's parameters are checked once, before the first episode (bench.plan.plan_run)
        status, _ = run_bench(cfg, args.out, quiet=args.quiet, traces=args.traces, sweep=swept, plots=args.plots)
        return status
    except BenchError as exc:
        print(f"tscbench run: {exc}", file=sys.stderr)
        return EXIT_USAGE


def _check_ray(address: str | None) -> None:
    """``--ray``: Ray installed and a cluster at ADDRESS, in seconds (Ray itself retries a dead
    address for minutes): bench.falsify.ray_eval.check_address, exit 2 before any work."""
    from bench.falsify.ray_eval import RayAddressError, check_ray_option

    try:
        check_ray_option(address)
    except RayAddressError as exc:
        raise BenchError(str(exc)) from None


def at_values(scenario: str, params: dict, items: Sequence[str]) -> dict:
    """``--at`` checked against the scenario's declared space: ``{"params": {...}, "point": {...}}``
    (``episode_time`` and other Params fields go to ``params``)."""
    if not items:
        return {"params": {}, "point": {}}
    import scenarios
    from scenarios.space import SpaceError, parse_point, space_of, split_values

    try:
        sc = scenarios.get(scenario)
    except KeyError as exc:
        raise BenchError(str(exc.args[0])) from None
    try:
        values = parse_point(items)
        try:
            prm = sc.params_cls.from_kwargs(**{k: v for k, v in params.items()})
        except (scenarios.ParamsError, TypeError):
            prm = sc.params_cls()  # the --param error is reported where it always was
        pp, point = split_values(space_of(sc, prm), values)
    except SpaceError as exc:
        raise BenchError(str(exc)) from None
    return {"params": pp, "point": point}


def cmd_demo(args) -> int:
    """The README's main job: the zipper bench on the shipped agents with the bundled example."""
    import shlex
    import sys

    example = Path(__file__).resolve().parents[1] / "examples" / "zipper_b_controller.py"
    if not example.exists():
        print(f"tscbench demo: the bundled example {example} is missing", file=sys.stderr)
        return EXIT_USAGE
    cfg = BenchConfig(
        scenario="zipper_v0",
        controller=f"exec:{shlex.quote(sys.executable)} {shlex.quote(str(example))}",
        episodes=args.episodes,
        seed=args.seed,
        workers=args.workers,
        reward_spec=args.reward_spec,
    )
    try:
        sc, role = scenario_role(cfg)
        _, described = other_drivers(cfg, sc, role)
        others = ", ".join(f"{r} by {d}" for r, d in described.items())
        print(f"tscbench demo: zipper_v0, vehicle {role} driven by {example.name} through exec:, {others};"
              f" {cfg.episodes} episodes")
        status, _ = run_bench(cfg, args.out, plots=args.plots)
    except BenchError as exc:
        print(f"tscbench demo: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return status


def add_demo_arguments(p) -> None:
    p.add_argument("--episodes", type=int, default=20, help="number of seeded episodes")
    p.add_argument("--seed", type=int, default=0, help="seed of episode 0; episode k uses seed + k")
    p.add_argument("--out", default="tscbench-report", help="report folder")
    p.add_argument("--workers", type=int, default=1, help="run episodes in N processes")
    add_plots_argument(p)
    add_reward_argument(p)
