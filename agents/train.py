"""``tscbench train``: SAC per role on a scenario, evaluated by the monitors, saved as checkpoints.

    tscbench train overtaking_v0 --role ego --steps 200000 --seed 0 --reward paper --out runs/ot-paper

writes to ``--out``: ``log.csv`` (one row per collection: ``env_steps`` = sim steps so far, wall
time, mean reward, losses, and evaluation columns ``eval/...`` every ``--eval-every`` sim steps),
``curve.png`` (success rate and reward against sim steps), ``eval.json`` (the final evaluation on ``--final-episodes``
held-out seeds) and one checkpoint folder per trained role (``<role>/policy.pt`` + ``meta.json``).

The reward: ``--reward-spec SPEC`` (:mod:`agents.reward_option`, the text form of
:class:`scenarios.reward_spec.RewardSpec`, e.g. ``'delta@0.5,30'`` or
``'a=zipper_a@2,300~0.5,1!0; a=zipper_script!0'``) is the one way to choose it; the older
options ``--shaping``, ``--robustness-shaping``, ``--shaping-scale``, ``--chart-reward
ROLE=CHART[...]`` and ``--violated-reward`` still work and map to the same spec
(:func:`reward_spec_from_args`), but not together with it. ``--reward`` is the scenario's
``reward_mode`` (what the default chart terms pay). Every checkpoint's ``meta.json`` records the
spec (``config.reward``, read back by ``RewardSpec.from_checkpoint_config``).

Exploration options for multi-role scenarios (the zipper rows of ``docs/results.md``):
``--success-chart`` adds charts to what counts as a success (evaluations, model selection),
``--max-steer`` bounds the policies' steering, ``--heading-scale`` sets the headings' observation
scale, ``--guide ROLE=DRIVER`` lets a scripted driver act for a trained role in a decaying share of
the worlds (off-policy data for the replay buffer), cloned with ``--bc`` / ``--bc-weight``,
``--relabel`` has the guide label every stored state with its own action (DAgger-style: the cloning
term then also covers the states the learned policy drives into), ``--clone-only`` (ablation)
keeps the actor on the cloning loss for the whole run, and ``--actor-lr`` sets the actor's
learning rate after cloning.

Resuming: every run saves its state into ``OUT/state/state.pt`` (:mod:`agents.train_state`)
after the first collection at or past every ``--state-every`` sim steps (default: ``--eval-every``)
and at the end. ``tscbench train ... --resume OUT`` with the same options continues from the last
save: networks, optimisers, entropy coefficients, target networks, generators, counters, log and
keep-best record are loaded; the worlds and the replay buffer are rebuilt by replaying the saved
actions in a fresh, identically seeded environment. The resumed run ends with the same networks,
log and evaluations as a run never stopped (``tests/test_train_resume.py``). Other options, or a
folder without a saved state, exit 2 naming the option and the file.

Words: a *decision* is one policy action, held for ``action_repeat`` *sim steps* of ``dt`` =
0.02 s each. Training setup (documented in ``docs/results.md``): action repeat 5 (one decision per
0.1 s, the paper's reward period), the chart reward paid every decision, the discount ``--gamma``
per decision, 40 s episodes; every step count (``--steps``, ``--guide-steps``, ``--eval-every``, the
``env_steps`` column and the checkpoints' ``env_steps``) counts sim steps, as in the paper (500,000
there).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .run_options import TRAIN_GAMMA, TRAIN_PARAMS, parse_driver
from .run_options import progress as _progress

__all__ = ["TRAIN_PARAMS", "add_arguments", "main", "parse_driver", "run"]


def role_drivers(scenario_id: str, items: list[str] | None, option: str, roles: tuple[str, ...]) -> dict[str, Any]:
    """``ROLE=SPEC`` items of ``option`` -> role -> batched driver, ROLE one of ``roles``."""
    from scenarios.controller_spec import parse_role_spec

    out = {}
    for item in items or []:
        if not roles:  # every role is trained: "no role 'b' here (roles: )" said nothing
            raise ValueError(f"{option} {item!r}: every role of {scenario_id} is trained in this run, so no role"
                             f" takes a {option}; name the roles to train with --role")
        r, spec = parse_role_spec(item, option, roles)
        out[r] = parse_driver(scenario_id, r, spec)
    return out


#: The older reward options, which --reward-spec replaces (their defaults, when --reward-spec is not given).
OLD_REWARD_OPTIONS = {"shaping": "delta", "robustness_shaping": 0.5, "shaping_scale": 30.0, "chart_reward": None,
                      "violated_reward": -1.0}


def reward_spec_from_args(args: argparse.Namespace, roles: tuple[str, ...], probe: Any) -> Any:
    """The :class:`~scenarios.reward_spec.RewardSpec` of ``tscbench train``'s options, checked on
    ``probe`` (a core of the scenario): ``--reward-spec`` as given, or the older options
    (``--shaping``, ``--robustness-shaping``, ``--shaping-scale``, ``--chart-reward``,
    ``--violated-reward``, with ``--reward``) mapped by :meth:`RewardSpec.from_options`. Both
    together are a usage error naming the options (ValueError)."""
    from scenarios.reward_spec import ChartTerm, RewardSpec, RewardSpecError

    from .reward_option import check_reward_spec, parse_reward_option

    given = [f"--{k.replace('_', '-')}" for k in OLD_REWARD_OPTIONS if getattr(args, k, None) is not None]
    text = getattr(args, "reward_spec", None)
    if text is not None:
        if given:
            raise ValueError(f"--reward-spec replaces {', '.join(given)}: give the reward as one spec"
                             f" (e.g. --reward-spec 'delta@0.5,30; ROLE=CHART!0'), not both")
        spec = parse_reward_option(text)
        check_reward_spec(spec, probe)
        for r, _ in spec.terms:
            if r not in roles:  # its terms would pay a role nobody learns from
                at = spec.position(r)
                what = f"role {r!r} is not trained here (trained roles: {', '.join(roles)})"
                raise ValueError(RewardSpecError.at(text, at[0], r, what).for_option("--reward-spec") if at
                                 else f"--reward-spec {text!r}: {what}")
        return spec
    opt = {k: getattr(args, k, None) for k in OLD_REWARD_OPTIONS}
    opt = {k: v if v is not None else OLD_REWARD_OPTIONS[k] for k, v in opt.items()}
    chart_rewards: dict[str, list] = {}
    for item in opt["chart_reward"] or []:
        r, sep, text = item.partition("=")
        if not sep or r not in roles:
            raise ValueError(f"--chart-reward {item!r}: expected ROLE=CHART[...] with ROLE one of the trained roles ({', '.join(roles)})")
        try:
            chart_rewards.setdefault(r, []).append(ChartTerm.parse(text))
        except RewardSpecError as exc:
            if exc.position is None:
                raise ValueError(f"--chart-reward {item!r}: {exc}") from None
            err = RewardSpecError.at(item, exc.position + len(r) + 1, exc.fragment or "", exc.what or str(exc))
            raise ValueError(err.for_option("--chart-reward")) from None
    for r, terms in chart_rewards.items():
        for t in terms:
            if t.chart not in probe.chart_names:
                raise ValueError(f"--chart-reward {r}={t.chart}: {args.scenario} has no chart {t.chart!r}"
                                 f" (charts: {', '.join(probe.chart_names)})")
    spec = RewardSpec.from_options(args.reward, opt["shaping"], opt["robustness_shaping"], opt["shaping_scale"],
                                   chart_rewards, violated=opt["violated_reward"])
    check_reward_spec(spec, probe, "the reward options")
    return spec


def legacy_reward_config(spec: Any, reward_mode: str) -> dict:
    """The checkpoint config entries older readers take the reward from (``progress_shaping``,
    ``robustness_shaping``, ``shaping_scale``, ``chart_rewards``), derived from the spec."""
    progress = reward_mode == "progress"
    return {
        "progress_shaping": "delta" if spec.delta else ("level" if progress else None),
        "robustness_shaping": spec.shaping if spec.delta else None,
        "shaping_scale": spec.scale if spec.delta else None,
        "chart_rewards": {r: [t.record() for t in ts] for r, ts in spec.terms} or None,
    }


def torch_policy(net, low: np.ndarray, high: np.ndarray, scale: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """Deterministic vehicle action of an actor MLP (the TanhNormal's mode), as a numpy function."""
    import torch

    from .policy import to_vehicle_action

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            out = net(torch.as_tensor(obs / scale, dtype=torch.float32)).numpy().astype(np.float64)
        return to_vehicle_action(np.tanh(out[..., : len(low)]), low, high)

    return act


def run(args: argparse.Namespace) -> int:
    import torch

    import scenarios
    from scenarios.lateral import LATERAL_MAPS, offset_bound

    from .collectors import CoreEnvFactory, plan_from_args
    from .evaluate import EVAL_SEED, TEST_SEED, evaluate, success_charts
    from .policy import CheckpointMeta, save_checkpoint
    from .sac import SACConfig, steps_to_reach, to_config_dict, train
    from .torchrl_env import observation_scale

    sc = scenarios.get(args.scenario)
    check_train_arguments(args)  # agents.argcheck: every number named by its option, before any work
    collection = plan_from_args(args)  # --collector-workers, --ray (agents.collectors)
    resume = resume_state(args)  # --resume DIR: the saved state, its options checked against these
    roles = tuple(args.role or sc.agent_roles)
    params = dict(TRAIN_PARAMS)
    params["reward_mode"] = args.reward
    from .run_options import param_values  # the one --param parser (a ParamError is a ValueError)

    params.update(param_values(args.param or []))
    check_train_params(sc, params, args.transfer)
    others = tuple(r for r in sc.roles if r not in roles)
    drivers = role_drivers(args.scenario, args.driver, "--driver", others)
    eval_drivers = {**drivers, **role_drivers(args.scenario, args.eval_driver, "--eval-driver", others)}
    cfg = SACConfig(
        total_steps=args.steps,
        seed=args.seed,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
        gamma=args.gamma,
        updates_per_batch=args.updates_per_batch,
        bc_steps=(args.steps if args.clone_only else args.guide_steps) if (args.bc and args.guide) else 0,
        bc_weight=args.bc_weight if args.guide else 0.0,
        actor_lr=args.actor_lr,
        alpha_min=args.alpha_min,
        keep_best_by="final_success_rate" if args.success_by == "final" else "success_rate",
        num_envs=args.num_envs,
    )
    if not str(args.out).strip():  # Path("") is ".": training would write into the working folder
        raise ValueError("--out is empty: name a folder")
    out = Path(args.out)
    probe = scenarios.ScenarioCore(sc, 1, sc.params_cls.from_kwargs(**params), drivers=drivers, external=roles)
    lim = probe.limits
    steer = lim.delta_max if args.max_steer is None else args.max_steer
    if not 0 < steer <= lim.delta_max:
        raise ValueError(f"--max-steer must be in (0, {lim.delta_max}] rad, got {args.max_steer}")
    brake = -lim.a_min if args.max_brake is None else args.max_brake
    if not 0 < brake <= -lim.a_min:
        raise ValueError(f"--max-brake must be in (0, {-lim.a_min}] m/s^2, got {args.max_brake}")
    lane = args.lateral in LATERAL_MAPS  # [accel, offset]: the lane-offset / road-position action (scenarios.lateral)
    if lane:
        if guide_given := (args.guide or []):
            raise ValueError(f"--lateral {args.lateral} cannot be combined with --guide ({guide_given[0]}): a guide's actions are steering")
        steer = offset_bound(sc, LATERAL_MAPS[args.lateral], args.max_offset, "--max-offset", args.scenario)
    elif args.max_offset is not None:
        raise ValueError("--max-offset needs --lateral lane or --lateral road")
    low, high = np.array([-brake, -steer]), np.array([lim.a_max, steer])
    lane_roles = roles if lane else ()
    lateral_roles = {"lane_offset" if args.lateral == "lane" else "road_position": lane_roles}
    obs_names = {r: list(probe.observation_names(r)) for r in roles}
    if not args.heading_scale > 0:
        raise ValueError(f"--heading-scale must be > 0, got {args.heading_scale}")
    scales = {r: observation_scale(obs_names[r], args.heading_scale) for r in roles}
    success = success_charts(sc, args.success_chart or [])
    for c in success:
        if c not in probe.compiled:
            raise ValueError(f"--success-chart {c}: {args.scenario} has no chart {c!r} (charts: {', '.join(probe.compiled)})")

    # the one reward spec of the env, the evaluations and the checkpoints (scenarios.reward_spec)
    reward = reward_spec_from_args(args, roles, probe)
    # a term the core cannot compute (a hold bonus on a chart that is no sequence ...) fails here, before training
    scenarios.ScenarioCore(sc, 1, sc.params_cls.from_kwargs(**params), drivers=drivers, external=roles, reward=reward)

    guide = role_drivers(args.scenario, args.guide, "--guide", roles)
    if args.clone_only and not (args.bc and guide):
        raise ValueError("--clone-only needs --guide ROLE=DRIVER and --bc (it extends the cloning phase to the whole run)")
    if args.relabel and not guide:
        raise ValueError("--relabel needs --guide ROLE=DRIVER (the driver whose actions label the states)")
    if args.relabel and not (args.bc or args.bc_weight > 0):
        raise ValueError("--relabel needs --bc or --bc-weight W > 0 (the labels only feed the cloning terms)")
    guide_noise = tuple(float(x) for x in args.guide_noise.split(","))
    if len(guide_noise) != 2:
        raise ValueError(f"--guide-noise {args.guide_noise!r}: expected two numbers SA,SS")
    # every option is checked: a bad one leaves no folder behind; then --out (and the folders in it)
    from .argcheck import OutLock, check_out_dir

    made = [p for p in (*(out / f for f in (*roles, "snapshots")), out) if not p.exists()]  # subfolders first
    check_out_dir(out, "--out", files=("log.csv", "eval.json", "curve.png"), folders=(*roles, "snapshots"))
    args._out_lock = OutLock(out, "train").acquire()  # released by main()
    # the reward check (bench.reward_check): its table first; --reward-check strict refuses a flagged spec
    from bench.reward_check import train_hook

    try:
        if resume is None:  # a resumed run had its check when it started
            train_hook(getattr(args, "reward_check", "off"), args.scenario, roles, params, reward, args.gamma, success)
    except BaseException:  # refused (or stopped) before training: leave no folder this run made
        args._out_lock.release()
        for p in made:
            with contextlib.suppress(OSError):
                p.rmdir()  # only while empty
        raise

    make_env = CoreEnvFactory(  # make_env(n, seed) -> CoreEnv; picklable for --collector-workers / --ray
        args.scenario, roles, drivers=drivers, params=params, reward=reward, guide=guide,
        guide_decisions=args.guide_steps // params["action_repeat"], guide_noise=guide_noise,
        max_steer=None if lane else steer, max_brake=brake, guide_phase=args.bc, heading_scale=args.heading_scale,
        guide_floor=args.guide_floor, relabel=args.relabel, lateral=args.lateral, max_offset=steer if lane else None)

    def do_eval(nets: dict, steps: int, episodes: int | None = None, seed: int = EVAL_SEED) -> dict:
        pols = {r: torch_policy(nets[r], low, high, scales[r]) for r in roles}
        res = evaluate(args.scenario, pols, eval_drivers, params, episodes or cfg.eval_episodes, seed=seed,
                       **lateral_roles)
        return res.summary(success)

    def save_role(folder: Path, r: str, net, evaluation: dict, training: dict) -> None:
        meta = CheckpointMeta(
            scenario=args.scenario,
            role=r,
            observation_names=obs_names[r],
            action_low=low.tolist(),
            action_high=high.tolist(),
            hidden=list(cfg.hidden),
            obs_scale=scales[r].tolist(),
            action_map=LATERAL_MAPS[args.lateral] if lane else "zero_centred",
            config={
                "sac": to_config_dict(cfg),
                **legacy_reward_config(reward, params["reward_mode"]),  # what older readers look for
                "reward": reward.to_dict(),  # scenarios.reward_spec.RewardSpec: what the checkpoint was trained on
                "guide": ({"drivers": dict(_driver_specs(args.guide)), "steps": args.guide_steps,
                           "noise": list(guide_noise), "behaviour_cloning": bool(args.bc),
                           "bc_weight": args.bc_weight, "floor": args.guide_floor,
                           "relabel": bool(args.relabel), "clone_only": bool(args.clone_only)} if guide else None),
                "scenario_params": params,
                "drivers": dict(_driver_specs(args.driver)),
                "eval_drivers": dict(_driver_specs(args.eval_driver)),
                "trained_roles": list(roles),
                "success_charts": list(success),
                "command": args.command_line,
            },
            evaluation=evaluation,
            training={**training, "torch": torch.__version__},
        )
        save_checkpoint(folder, {k: v.detach().cpu() for k, v in net.state_dict().items()}, meta)

    t_start = time.perf_counter()

    def snapshot(nets: dict, steps: int, metrics: dict) -> dict:
        """Keep every evaluated policy under snapshots/<sim steps>/<role> (inspect or roll out any of them)."""
        for r, net in nets.items():
            save_role(out / "snapshots" / str(steps) / r, r, net, {"validation": metrics, "at_step": steps},
                      {"env_steps": steps, "wall_s": round(time.perf_counter() - t_start, 1)})
        return metrics

    bar = _progress(cfg.total_steps, f"train {args.scenario} {'+'.join(roles)}")
    from .train_state import run_options, save_state

    options = run_options(args, train_dests())

    def save(state: dict) -> None:  # DIR/state/state.pt (agents.train_state), what --resume DIR continues from
        save_state(out, {**state, "options": options})

    if resume is not None:
        done = resume["result"]
        print(f"resuming {out}: {done['env_steps']} sim steps and {done['updates']} updates done; replaying"
              f" {resume['counters']['collections']} collections to rebuild the worlds and the replay buffer")
        bar.update(done["env_steps"])

    def progress(n: int, row: dict) -> None:
        bar.update(n)
        if "eval/success_rate" in row:
            bar.set_postfix(success=f"{row['eval/success_rate']:.2f}", refresh=False)

    t0 = time.perf_counter()
    learners, result = train(
        make_env,
        {r: (len(obs_names[r]), -np.ones(2), np.ones(2)) for r in roles},
        params["action_repeat"],
        cfg,
        evaluate=lambda nets, steps: snapshot(nets, steps, do_eval(nets, steps)),
        progress=progress,
        log_path=out / "log.csv",
        save=save,
        save_every=args.eval_every if getattr(args, "state_every", None) is None else args.state_every,
        resume=resume,
        collection=collection,
    )
    bar.close()
    train_wall = time.perf_counter() - t0 if resume is None else result.wall_s  # a resumed run: summed over its processes
    final = do_eval({r: lr.actor_net for r, lr in learners.items()}, result.env_steps, args.final_episodes, TEST_SEED)
    transfer = {}
    for item in args.transfer or []:
        tp = {**params, **param_values([item], "--transfer")}
        pols = {r: torch_policy(learners[r].actor_net, low, high, scales[r]) for r in roles}
        transfer[item] = evaluate(args.scenario, pols, eval_drivers, tp, args.final_episodes, seed=TEST_SEED,
                                  **lateral_roles).summary(success)
    reach90 = steps_to_reach(result.evaluations, "success_rate", 0.9)
    evaluation = {
        "final": final,
        "final_episodes": args.final_episodes,
        "steps_to_90": reach90,
        "selected_at_step": result.best_step,
        "selected_validation_success": result.best_score,
        "transfer": transfer,
        "during_training": result.evaluations,
    }
    for r, lr in learners.items():
        save_role(out / r, r, lr.actor_net, evaluation,
                  {"env_steps": result.env_steps, "updates": result.updates, "wall_s": round(train_wall, 1)})
    from tsc_core.atomic import atomic_write
    from tsc_core.strictjson import dumps_strict

    atomic_write(out / "eval.json", (dumps_strict(evaluation, indent=2) + "\n").encode("utf-8"))
    _plot_curve(out / "curve.png", result.log, f"{args.scenario} {'+'.join(roles)} ({args.reward})")
    print(
        f"done in {train_wall:.0f} s: {result.env_steps} sim steps, {result.updates} updates;"
        f" final success {final['success_rate']:.3f} (by final verdicts {final['final_success_rate']:.3f})"
        f" over {args.final_episodes} held-out episodes,"
        f" collisions {final['collision_rate']:.3f}; 90% reached at {reach90} steps"
    )
    for k, v in transfer.items():
        print(f"transfer {k}: success {v['success_rate']:.3f}, collisions {v['collision_rate']:.3f}")
    print(f"wrote {out}/ (log.csv, curve.png, eval.json, {', '.join(roles)}/)")
    return 0


def train_dests() -> list[str]:
    """The ``dest`` of every ``tscbench train`` option (what a saved run records of its command)."""
    p = argparse.ArgumentParser(add_help=False)
    add_arguments(p)
    return [a.dest for a in p._actions]


def resume_state(args: argparse.Namespace) -> dict | None:
    """``--resume DIR``: the saved state of the run in DIR (:mod:`agents.train_state`), refused (ValueError,
    naming the option and the file) when DIR has none or when this command's options differ from the
    saved run's; ``--out`` becomes DIR. Without ``--resume``: None, and ``--out`` defaults to runs/latest."""
    if getattr(args, "resume", None) is None:
        if args.out is None:
            args.out = "runs/latest"
        return None
    from .train_state import check_options, load_state, run_options, state_path

    if args.out is not None and Path(args.out).resolve() != Path(args.resume).resolve():
        raise ValueError(f"--out {args.out} with --resume {args.resume}: a resumed run writes into the folder of"
                         f" the run it continues (leave --out out, or give the same folder)")
    args.out = args.resume
    state = load_state(args.resume)
    check_options(state.get("options") or {}, run_options(args, train_dests()), state_path(args.resume))
    return state


MAX_TRAIN_STEPS = 10**10
"""The longest accepted ``--steps`` / ``--guide-steps`` / ``--eval-every`` [sim steps]."""
MAX_NUM_ENVS = 10_000


def check_train_arguments(args: argparse.Namespace) -> None:
    """``tscbench train``'s numbers, each named by its option (:mod:`agents.argcheck`; ArgError is a ValueError)."""
    from scenarios.reward_spec import MAX_NUMBER

    from .argcheck import MAX_EVAL_EPISODES, check_int, check_number, check_seed

    check_int("--steps", args.steps, 1, MAX_TRAIN_STEPS, " (sim steps)")
    check_seed("--seed", args.seed)
    check_int("--num-envs", args.num_envs, 1, MAX_NUM_ENVS)
    check_int("--eval-every", args.eval_every, 1, MAX_TRAIN_STEPS, " (sim steps)")
    check_int("--eval-episodes", args.eval_episodes, 1, MAX_EVAL_EPISODES)
    if getattr(args, "state_every", None) is not None:
        check_int("--state-every", args.state_every, 0, MAX_TRAIN_STEPS, " (sim steps)")
    check_int("--final-episodes", args.final_episodes, 1, MAX_EVAL_EPISODES)
    check_int("--updates-per-batch", args.updates_per_batch, 1, 100_000)
    check_int("--guide-steps", args.guide_steps, 0, MAX_TRAIN_STEPS, " (sim steps)")
    check_number("--gamma", args.gamma, 0.0, 1.0, lo_open=True, hi_open=True)
    check_number("--guide-floor", args.guide_floor, 0.0, 1.0)
    check_number("--bc-weight", args.bc_weight, 0.0, MAX_NUMBER)
    check_number("--heading-scale", args.heading_scale, 0.0, None, lo_open=True, why=" (rad)")
    if args.max_steer is not None:
        check_number("--max-steer", args.max_steer, 0.0, None, lo_open=True, why=" (rad)")
    if args.actor_lr is not None:
        check_number("--actor-lr", args.actor_lr, 0.0, 1.0, lo_open=True)
    if args.alpha_min is not None:
        check_number("--alpha-min", args.alpha_min, 0.0, 0.2, lo_open=True, why=" (the initial entropy coefficient is 0.2)")
    parts = str(args.guide_noise).split(",")
    try:
        noise = [float(x) for x in parts]
    except ValueError:
        noise = []
    if len(noise) != 2 or not all(math.isfinite(x) and 0 <= x <= 10 for x in noise):
        raise ValueError(f"--guide-noise must be two finite numbers SA,SS from 0 to 10, got {args.guide_noise!r}")
    if getattr(args, "robustness_shaping", None) is not None:
        check_number("--robustness-shaping", args.robustness_shaping, -MAX_NUMBER, MAX_NUMBER)
    if getattr(args, "shaping_scale", None) is not None:
        check_number("--shaping-scale", args.shaping_scale, 0.0, MAX_NUMBER, lo_open=True, why=" (m)")
    if getattr(args, "violated_reward", None) is not None:
        check_number("--violated-reward", args.violated_reward, -MAX_NUMBER, MAX_NUMBER)


def check_train_params(sc: Any, params: dict, transfer: list[str] | None) -> None:
    """The scenario parameters of training and of every ``--transfer`` evaluation, before training."""
    import scenarios

    from .argcheck import check_episode_size
    from .run_options import param_values

    try:
        check_episode_size(sc.params_cls.from_kwargs(**params))
    except (scenarios.ParamsError, TypeError) as exc:
        raise ValueError(f"--param: {exc}") from None
    for item in transfer or []:
        changed = param_values([item], "--transfer")  # "--transfer 'ITEM': expected NAME=VALUE"
        try:
            check_episode_size(sc.params_cls.from_kwargs(**{**params, **changed}), "--transfer")
        except (scenarios.ParamsError, TypeError) as exc:
            raise ValueError(f"--transfer {item}: {exc}") from None


def _driver_specs(items: list[str] | None):
    for item in items or []:
        r, _, spec = item.partition("=")
        yield r, spec


def _plot_curve(path: Path, log: list[dict], title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [r["env_steps"] for r in log]
    fig, ax = plt.subplots(figsize=(7, 3.5), dpi=100)
    reward_keys = [k for k in log[-1] if k.endswith("/reward") and not k.startswith("eval/")]
    for k in reward_keys:
        ax.plot(steps, [r.get(k, math.nan) for r in log], lw=0.8, alpha=0.6, label=f"mean reward ({k.split('/')[0]})")
    ax.set_xlabel("sim steps (dt = 0.02 s)")
    ax.set_ylabel("reward per decision")
    ev = [r for r in log if "eval/success_rate" in r]
    ax2 = ax.twinx()
    ax2.plot([r["env_steps"] for r in ev], [r["eval/success_rate"] for r in ev], "o-", color="C3", label="success (monitor)")
    ax2.set_ylim(-0.02, 1.02)
    ax2.set_ylabel("success rate (validation seeds)")
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], loc="lower right", fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario id, e.g. overtaking_v0 or zipper_v0")
    p.add_argument("--role", action="append", help="role to train (repeat to train several at once) (default: the scenario's agent roles)")
    p.add_argument("--steps", type=int, default=200_000, help="training length in sim steps (dt = 0.02 s each), summed over the parallel worlds")
    p.add_argument("--seed", type=int, default=0, help="seed of the training worlds, the networks and the exploration")
    from .reward_option import REWARD_SPEC_HELP

    p.add_argument("--reward", choices=("paper", "progress"), default="paper",
                   help="the scenario's reward_mode: its default chart terms pay Eq. 3 of the seed paper (paper) or the"
                        " monitor's progress (progress)")
    p.add_argument("--reward-spec", metavar="SPEC",
                   help="the reward, as one spec (the way to choose it; it lands in each checkpoint's meta.json): "
                        + REWARD_SPEC_HELP.replace("%", "%%")
                        + " (default: not given: the older options below map to a spec; with their defaults that is"
                          " '' for --reward paper and 'delta@0.5,30' for --reward progress)")
    old = " (older form of --reward-spec, which cannot be combined with it)"
    p.add_argument("--shaping", choices=("delta", "level"),
                   help="--reward progress: the default terms paid as their change per decision (delta) or as their level"
                        + old + " (default: delta)")
    p.add_argument("--robustness-shaping", type=float,
                   help="weight of the robustness term in the progress potential (delta shaping only)" + old
                        + " (default: 0.5)")
    p.add_argument("--shaping-scale", type=float, help="margin scale of the robustness term [m]" + old + " (default: 30)")
    p.add_argument("--chart-reward", action="append", metavar="ROLE=CHART[*K][@W[,SCALE]][~H[,HSCALE]][:level|delta|paper]",
                   help="replace ROLE's chart reward terms by the monitor's progress on CHART (repeatable: terms add),"
                        " times K, with a robustness bonus of weight W at margin scale SCALE [m] and a hold bonus H at"
                        " scale HSCALE [m], paid as its level (the default), its change or Eq. 3; the safety terms stay"
                        + old + " (default: none)")
    p.add_argument("--violated-reward", type=float,
                   help="value of a --chart-reward term once its chart is violated for good; with a value"
                        " below the safety penalties' per-step equivalent, ending the episode (off the road)"
                        " can pay more than driving on, so 0 is the safe choice for long episodes" + old
                        + " (default: -1)")
    p.add_argument("--guide", action="append", metavar="ROLE=DRIVER",
                   help="guided exploration: in a share of the worlds, falling linearly from 1 to 0 over --guide-steps,"
                        " this driver (any spec of --driver) acts for the trained ROLE; the replay buffer stores its"
                        " actions (SAC is off-policy), evaluations always run the learned policy (default: none)")
    p.add_argument("--bc", action="store_true",
                   help="with --guide: the guides drive every world for the first --guide-steps and the actors learn"
                        " them by behaviour cloning (critics learn as usual); then SAC, with the guided share falling"
                        " to 0 over twice as many steps")
    p.add_argument("--bc-weight", type=float, default=0.0,
                   help="with --guide: weight of the cloning loss on guided transitions added to the SAC actor loss")
    p.add_argument("--relabel", action="store_true",
                   help="with --guide: the guide labels every stored state with its own action (DAgger), and the"
                        " cloning terms (--bc, --bc-weight) use that label on every transition, the agent's own"
                        " included, so they also cover the states the learned policy drifts into")
    p.add_argument("--clone-only", action="store_true",
                   help="with --bc: the actors learn by cloning for the whole run, never by the SAC actor loss, while"
                        " the guided share still falls as with --bc (an ablation: with --relabel this is DAgger)")
    p.add_argument("--guide-steps", type=int, default=200_000, help="sim steps over which the guided share falls to 0")
    p.add_argument("--guide-floor", type=float, default=0.0,
                   help="the guided share never falls below this (keeps guided data and the cloning term coming)")
    p.add_argument("--guide-noise", default="0.1,0.1", metavar="SA,SS",
                   help="Gaussian noise on the guide's normalised actions (accel, steer)")
    p.add_argument("--max-steer", type=float, default=None, metavar="RAD",
                   help="steering bound of the trained policies [rad] (default: the vehicle's, 0.5); a smaller bound"
                        " gives finer lane keeping for the same exploration noise; stored in the checkpoint")
    p.add_argument("--max-brake", type=float, default=None, metavar="M",
                   help="braking bound of the trained policies [m/s^2] (default: the vehicle's, 6); the normalised"
                        " action maps [-1, 0] to [-M, 0] and [0, 1] to [0, a_max], so M = a_max (3) makes uniform"
                        " exploration keep speed on average instead of braking; stored in the checkpoint")
    p.add_argument("--lateral", choices=("steer", "lane", "road"), default="steer",
                   help="the trained policies' lateral action: the steering angle (steer), or a target offset from"
                        " the own lane's centre (lane: [accel, offset], a fixed tracking law steers; an action space"
                        " for roles that keep their lane), or from the road's middle (road: for roles that change lanes;"
                        " scenarios.lateral); stored in the checkpoint")
    p.add_argument("--max-offset", type=float, default=None, metavar="M",
                   help="--lateral lane/road: the offset's bound [m] (default: lane 0.8, a 1.8 m car inside a 4 m lane with"
                        " 0.3 m to spare; road: the road's half width less 1.2 m)")
    p.add_argument("--success-chart", action="append", metavar="CHART",
                   help="a chart that must also be completed for an episode to count as a success (repeatable;"
                        " the scenario's rule charts always count), e.g. zipper_script: everybody past the works (default: none)")
    p.add_argument("--success-by", choices=("completed", "final"), default="completed",
                   help="what counts as a success for the kept (best) policy: every success chart completed at some"
                        " time (completed), or satisfied on the whole trace, as the bench judges (final; a chart"
                        " completed and broken afterwards fails); both rates are logged (default: completed)")
    p.add_argument("--heading-scale", type=float, default=0.05, metavar="RAD",
                   help="observation scale of headings [rad]; the SAC-alone overtaking rows of docs/results.md used 1")
    p.add_argument("--actor-lr", type=float, default=None,
                   help="actor learning rate after the cloning phase (--bc) or from the start (default: the critic's, 3e-4)")
    p.add_argument("--alpha-min", type=float, default=None, metavar="A",
                   help="entropy floor: SAC's learned entropy coefficient never falls below A (at most the initial 0.2);"
                        " the chart-taught zipper rows of docs/results.md use it (default: no floor)")
    p.add_argument("--gamma", type=float, default=TRAIN_GAMMA, help="discount per decision (one decision = action_repeat 5 sim steps = 0.1 s)")
    p.add_argument("--updates-per-batch", type=int, default=64, help="SAC updates per 256 collected decisions")
    p.add_argument("--out", default=None, help="output folder (default: runs/latest; with --resume: DIR)")
    p.add_argument("--resume", metavar="DIR",
                   help="continue the run whose --out folder is DIR from its last saved state (DIR/state/state.pt):"
                        " give the same options as that run (else exit 2, naming the option); the networks,"
                        " optimisers, entropy coefficients, generators, counters, log and keep-best record are"
                        " loaded, the worlds and the replay buffer rebuilt by replaying the saved actions, and the"
                        " run ends as if it had never stopped (docs/results.md) (default: a new run)")
    p.add_argument("--state-every", type=int, default=None, metavar="N",
                   help="save the run's state into OUT/state/ (what --resume continues from) after the first"
                        " collection at or past every N sim steps and at the end; 0: never (default: --eval-every)")
    p.add_argument("--reward-check", choices=("off", "warn", "strict"), default="warn",
                   help="before training, print tscbench reward-check's table for the trained roles under this reward"
                        " spec and these parameters (warn), also refuse to train (exit 2) when it flags the spec"
                        " (strict), or skip it (off)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="scenario parameter on top of the training setup (action_repeat=5, reward_period=1) (repeatable) (default: none)")
    p.add_argument("--driver", action="append", metavar="ROLE=SPEC", help="driver of a role not trained: NAME or builtin:NAME (scripted), checkpoint:PATH, mix:S1+S2[@SA,SS] or file.py:NAME with act_batch (repeatable) (default: the scenario's default drivers)")
    p.add_argument("--eval-driver", action="append", metavar="ROLE=SPEC",
                   help="driver of a role not trained during evaluations, any spec of --driver (repeatable) (default: as in training)")
    p.add_argument("--transfer", action="append", metavar="NAME=VALUE", help="also evaluate with this scenario parameter changed (repeatable) (default: none)")
    p.add_argument("--num-envs", type=int, default=16, help="parallel worlds of the batched env")
    p.add_argument("--eval-every", type=int, default=20_000, help="evaluate every N sim steps")
    p.add_argument("--eval-episodes", type=int, default=50, help="episodes per evaluation during training")
    p.add_argument("--final-episodes", type=int, default=200, help="held-out episodes of the final evaluation")
    from .collectors import add_arguments as add_collector_arguments

    add_collector_arguments(p)  # --collector-workers, --ray


def main(args: argparse.Namespace) -> int:
    import sys

    from tsc_core.exitstatus import EXIT_USAGE

    from .policy import CheckpointError

    args.command_line = "tscbench train " + " ".join(sys.argv[2:]) if len(sys.argv) > 1 else ""
    try:
        return run(args)
    except (ValueError, KeyError, CheckpointError) as exc:
        print(f"tscbench train: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # writing --out failed mid-run (a full disk, a folder removed)
        print(f"tscbench train: cannot write in --out {args.out}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    finally:
        lock = getattr(args, "_out_lock", None)
        if lock is not None:
            lock.release()

