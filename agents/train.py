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
(:func:`agents.train_options.reward_spec_from_args`), but not together with it. ``--reward`` is the scenario's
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

The update: ``--update-loop plain`` (the default) computes SAC's losses written out in torch
(:mod:`agents.sac_update`) on the networks of TorchRL's ``SACLoss``; ``--update-loop torchrl`` runs
``SACLoss`` itself, as every run before the option did (``docs/training.md``).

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

from .run_options import TRAIN_PARAMS, parse_driver
from .run_options import progress as _progress
from .train_options import (
    check_train_arguments,
    check_train_params,
    legacy_reward_config,
    reward_spec_from_args,
    taught_by,
    train_dests,
)

__all__ = ["TRAIN_PARAMS", "main", "parse_driver", "run"]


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



def torch_policy(net, low: np.ndarray, high: np.ndarray, scale: np.ndarray,
                 clip: float | None = None) -> Callable[[np.ndarray], np.ndarray]:
    """Deterministic vehicle action of an actor MLP (the TanhNormal's mode), as a numpy function; the
    scaled observations clipped to [-clip, clip] where ``clip`` is given (``--obs-clip``)."""
    import torch

    from .policy import to_vehicle_action

    def act(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            o = obs / scale if clip is None else np.clip(obs / scale, -clip, clip)
            out = net(torch.as_tensor(o, dtype=torch.float32)).numpy().astype(np.float64)
        return to_vehicle_action(np.tanh(out[..., : len(low)]), low, high)

    return act


def run(args: argparse.Namespace) -> int:
    import torch

    import scenarios
    from scenarios.lateral import LATERAL_MAPS, offset_bound

    from .collectors import CoreEnvFactory, plan_from_args
    from .curriculum import parse_curriculum
    from .evaluate import EVAL_SEED, TEST_SEED, TRAFFIC_SEED, evaluate, probe_metrics, success_charts, traffic_metrics
    from .policy import CheckpointMeta, save_checkpoint
    from .sac import SACConfig, steps_to_reach, to_config_dict, train
    from .torchrl_env import observation_scale, reset_observation_scales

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
    # --curriculum: the stages, as the training env takes them and meta.json records them
    curriculum = [st.to_dict() for st in parse_curriculum(getattr(args, "curriculum", None), sc, params, args.steps)]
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
        update_loop=getattr(args, "update_loop", "plain"),
        keep_best_by={"traffic": "traffic_score", "traffic+probe": "traffic_score", "last": "last"}.get(
            args.keep, "final_success_rate" if args.success_by == "final" else "success_rate"),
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
    if getattr(args, "train_shield", None) is not None and not set(roles) & set(getattr(sc, "followers", ()) or ()):
        raise ValueError(f"--train-shield: none of the trained roles ({', '.join(roles)}) is a follower of {args.scenario}"
                         f" (followers: {', '.join(getattr(sc, 'followers', ()) or ()) or 'none'})")
    low, high = np.array([-brake, -steer]), np.array([lim.a_max, steer])
    lane_roles = roles if lane else ()
    lateral_roles = {"lane_offset" if args.lateral == "lane" else "road_position": lane_roles}
    obs_names = {r: list(probe.observation_names(r)) for r in roles}
    if args.keep == "traffic+probe" and sc.keep_probe is None:
        raise ValueError(f"--keep traffic+probe: {args.scenario} declares no probe worlds (Scenario.keep_probe); use --keep traffic")
    if getattr(args, "probe_episodes", 100) < 1:
        raise ValueError(f"--probe-episodes must be >= 1, got {args.probe_episodes}")
    if not args.heading_scale > 0:
        raise ValueError(f"--heading-scale must be > 0, got {args.heading_scale}")
    if getattr(args, "obs_scale", "reset") == "reset":  # the names' scales, raised to bound the reset observations
        wide = scenarios.ScenarioCore(sc, 256, sc.params_cls.from_kwargs(**params), external=roles,  # drivers of its own
                                      drivers=role_drivers(args.scenario, args.driver, "--driver", others))
        scales = reset_observation_scales(wide, roles, args.heading_scale)
        del wide
    else:
        scales = {r: observation_scale(obs_names[r], args.heading_scale) for r in roles}
    obs_clip = getattr(args, "obs_clip", None)  # --obs-clip C: the scaled observations clipped to [-C, C]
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
        guide_floor=args.guide_floor, relabel=args.relabel, lateral=args.lateral, max_offset=steer if lane else None,
        train_shield=getattr(args, "train_shield", None), obs_scales={r: scales[r].tolist() for r in roles},
        obs_clip=obs_clip, curriculum=curriculum)

    def do_eval(nets: dict, steps: int, episodes: int | None = None, seed: int = EVAL_SEED) -> dict:
        pols = {r: torch_policy(nets[r], low, high, scales[r], obs_clip) for r in roles}
        res = evaluate(args.scenario, pols, eval_drivers, params, episodes or cfg.eval_episodes, seed=seed,
                       **lateral_roles)
        out = res.summary(success)
        if args.keep in ("traffic", "traffic+probe") and seed == EVAL_SEED:  # validation only: the kept policy's choice
            train_drivers = role_drivers(args.scenario, args.driver, "--driver", others)  # fresh: same draws each time
            mix = evaluate(args.scenario, pols, train_drivers, params, cfg.eval_episodes, seed=TRAFFIC_SEED,
                           phantom_roles=roles, **lateral_roles)
            out.update(traffic_metrics(mix, out))
            if args.keep == "traffic+probe":  # the scenario's probe worlds (Scenario.keep_probe) count the same
                pm = probe_metrics(args.scenario, pols, params, getattr(args, "probe_episodes", 100), lateral=lateral_roles)
                out.update(pm, traffic_score=out["traffic_score"] - pm["traffic/probe_stops"] - pm["traffic/probe_caused"])
        return out

    def save_role(folder: Path, r: str, net, evaluation: dict, training: dict) -> None:
        meta = CheckpointMeta(
            scenario=args.scenario,
            role=r,
            observation_names=obs_names[r],
            action_low=low.tolist(),
            action_high=high.tolist(),
            hidden=list(cfg.hidden),
            obs_scale=scales[r].tolist(),
            obs_clip=obs_clip,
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
                # --curriculum: training worlds spawned with other values first (agents.curriculum); absent when unused
                **({"curriculum": curriculum} if curriculum else {}),
                # the RSS shield in the training loop (agents.training_shield): the penalty per intervention
                "training_shield": getattr(args, "train_shield", None),
                "drivers": dict(_driver_specs(args.driver)),
                "eval_drivers": dict(_driver_specs(args.eval_driver)),
                "trained_roles": list(roles),
                "success_charts": list(success),
                "command": args.command_line,
            },
            evaluation=evaluation,
            training={**training, "torch": torch.__version__},
        )
        meta.training.update(taught_by(meta.config))  # design.md sec. 8: teacher, taught_by, from what was recorded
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
        pols = {r: torch_policy(learners[r].actor_net, low, high, scales[r], obs_clip) for r in roles}
        transfer[item] = evaluate(args.scenario, pols, eval_drivers, tp, args.final_episodes, seed=TEST_SEED,
                                  **lateral_roles).summary(success)
    reach90 = steps_to_reach(result.evaluations, "success_rate", 0.9)
    evaluation = {
        "final": final,
        "final_episodes": args.final_episodes,
        "steps_to_90": reach90,
        "selected_at_step": result.best_step,
        "selected_by": cfg.keep_best_by,  # the validation metric the kept policy maximised (latest of ties)
        "selected_score": result.best_score,
        "selected_validation_success": next((e.get("success_rate") for e in result.evaluations
                                             if e["env_steps"] == result.best_step), None),
        "transfer": transfer,
        "during_training": result.evaluations,
    }
    for r, lr in learners.items():
        save_role(out / r, r, lr.actor_net, evaluation,
                  {"env_steps": result.env_steps, "updates": result.updates, "wall_s": round(train_wall, 1)})
    from tsc_core.io.atomic import atomic_write
    from tsc_core.io.strictjson import dumps_strict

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



def main(args: argparse.Namespace) -> int:
    import sys

    from tsc_core.io.exitstatus import EXIT_USAGE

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

