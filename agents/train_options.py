"""``tscbench train``'s command line: its options, their checks, and the reward spec they give.

:func:`add_arguments` declares the options (the command itself is :mod:`agents.train`, whose module
doc says what they do together); :func:`train_dests` lists them, which is what a saved run records of
its command and what ``--resume`` compares. :func:`check_train_arguments` and :func:`check_train_params`
refuse bad numbers and scenario parameters before any work, each naming its option (a ValueError,
exit status 2). :func:`reward_spec_from_args` turns ``--reward-spec`` or the older reward options
into one :class:`scenarios.reward_spec.RewardSpec`; :func:`legacy_reward_config` writes the
checkpoint entries older readers take the reward from; :func:`taught_by` says what taught a checkpoint
(design.md sec. 8), from its recorded config. Nothing here imports torch.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from .run_options import TRAIN_GAMMA

__all__ = ["MAX_NUM_ENVS", "MAX_TRAIN_STEPS", "OLD_REWARD_OPTIONS", "add_arguments", "check_train_arguments",
           "check_train_params", "legacy_reward_config", "reward_spec_from_args", "taught_by", "train_dests"]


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


def taught_by(config: dict) -> dict:
    """What taught a checkpoint (design.md sec. 8), from the ``config`` the trainer records: the
    ``training`` entries ``teacher`` and ``taught_by`` (in words) of its ``meta.json``.

    ``teacher`` is ``"charts"`` only when no scripted guide, demonstration, cloning term, relabelling
    or training shield was used: the reward (``config["reward"]``, chart terms plus the generic
    penalties) was the only teacher. Otherwise it names what else taught it, ``"charts+demonstrations"``,
    ``"charts+training_shield"`` or both. A shield at deployment is a separate matter: the meta's
    ``config.deployment`` declares it and every report records it (``meta.shield``)."""
    guide = config.get("guide")
    shield = config.get("training_shield")
    extra = (["demonstrations"] if guide else []) + (["training_shield"] if shield is not None else [])
    reward = config.get("reward") or {}
    drivers = config.get("drivers") or {}
    roles = config.get("trained_roles") or []
    text = reward.get("text")
    if text is None:  # a config from before the reward record: the spec its legacy fields map to
        from scenarios.reward_spec import RewardSpec

        try:
            text = RewardSpec.from_checkpoint_config(config).to_text() or None
        except (ValueError, TypeError, KeyError):
            text = None
    mode = (config.get("scenario_params") or {}).get("reward_mode")
    default = "the scenario default" + (f", reward_mode {mode}" if mode else "")
    parts = [f"chart rewards ({text or default}) and the generic collision, off-road and"
             " blocked-area penalties"]
    if guide:
        how = [f"scripted {', '.join(f'{r}={d}' for r, d in sorted((guide.get('drivers') or {}).items()))}"]
        if guide.get("clone_only"):
            how.append("cloned only (no SAC loss)")
        elif guide.get("behaviour_cloning"):
            how.append(f"behaviour cloning, weight {guide.get('bc_weight')}")
        if guide.get("relabel"):
            how.append("relabelled states")
        parts.append(f"demonstrations: {'; '.join(how)} over {guide.get('steps')} sim steps")
    else:
        parts.append(f"no scripted driver acting for {'/'.join(roles) or 'the trained roles'}, no demonstration,"
                     " cloning or relabelling")
    parts.append(f"training shield, penalty {shield}" if shield is not None else "no training shield")
    if drivers:
        parts.append("other roles driven by " + ", ".join(f"{r}={d}" for r, d in sorted(drivers.items())))
    for st in config.get("curriculum") or []:  # --curriculum: the environment moved, not a teacher
        parts.append(f"a curriculum over the training worlds' spawn: {st['name']} from {st['start']:g} to"
                     f" {st['target']:g} over sim steps {st['begin']}-{st['end']}")
    return {"teacher": "+".join(["charts", *extra]), "taught_by": "; ".join(parts)}


def train_dests() -> list[str]:
    """The ``dest`` of every ``tscbench train`` option (what a saved run records of its command)."""
    p = argparse.ArgumentParser(add_help=False)
    add_arguments(p)
    return [a.dest for a in p._actions]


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
    if getattr(args, "obs_clip", None) is not None:
        check_number("--obs-clip", args.obs_clip, 0.0, MAX_NUMBER, lo_open=True, why=" (scaled units)")
    if args.alpha_min is not None:
        check_number("--alpha-min", args.alpha_min, 0.0, 0.2, lo_open=True, why=" (the initial entropy coefficient is 0.2)")
    if getattr(args, "train_shield", None) is not None:
        check_number("--train-shield", args.train_shield, 0.0, 1000.0)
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


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenario", help="scenario id, e.g. overtaking_v0 or zipper_v1")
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
    p.add_argument("--keep", choices=("success", "traffic", "traffic+probe", "last"), default="success",
                   help="which evaluated policy the run keeps (the latest of tied ones): the best validation success"
                        " (success, by --success-by); the fewest phantom stops of the trained roles plus worlds ended in a"
                        " collision, off the road or in a blocked area that one of them caused, against the training"
                        " drivers (--driver) on validation seeds, plus validation worlds without a success (traffic:"
                        " does not saturate where some training worlds cannot complete the script); the same plus the"
                        " phantom stops and caused worlds in the scenario's probe worlds (traffic+probe: zipper_v1's B"
                        " standing for good in C's lane, --probe-episodes of them); or the last one (default: success)")
    p.add_argument("--probe-episodes", type=int, default=100, metavar="N",
                   help="probe worlds per evaluation with --keep traffic+probe (default: 100)")
    p.add_argument("--heading-scale", type=float, default=0.05, metavar="RAD",
                   help="observation scale of headings [rad]; the SAC-alone overtaking rows of docs/results.md used 1")
    p.add_argument("--obs-scale", choices=("names", "reset"), default="reset",
                   help="observation scales: those of the feature names (20 m, 2 m, 10 m/s ...) raised by powers of two"
                        " where 256 reset worlds exceed 16 scaled units (reset, the default since stop 34;"
                        " agents.torchrl_env.reset_observation_scales), or the names' alone (names: the runs before)")
    p.add_argument("--curriculum", action="append", metavar="NAME=START@FROM-TO",
                   help="a curriculum over a scenario parameter of the training worlds' spawn (repeatable, one per"
                        " name): worlds spawn with NAME = START until FROM sim steps, then with a value moved linearly"
                        " to the run's own (--param or the default) at TO, e.g. no_oncoming=1@0-150000 (FROM omitted: 0);"
                        " evaluations, the reward check and meta.json's scenario_params use the run's values; recorded"
                        " in meta.json config.curriculum (agents.curriculum) (default: none)")
    p.add_argument("--obs-clip", type=float, default=None, metavar="C",
                   help="clip every scaled observation to [-C, C] in training and wherever the checkpoint drives"
                        " (meta.json obs_clip): margins far beyond what decides an action (a car 500 m behind) look"
                        " like ones just beyond it, instead of inputs the network never learned (default: no clip)")
    p.add_argument("--actor-lr", type=float, default=None,
                   help="actor learning rate after the cloning phase (--bc) or from the start (default: the critic's, 3e-4)")
    p.add_argument("--alpha-min", type=float, default=None, metavar="A",
                   help="entropy floor: SAC's learned entropy coefficient never falls below A (at most the initial 0.2);"
                        " the chart-taught zipper rows of docs/results.md use it (default: no floor)")
    p.add_argument("--train-shield", type=float, default=None, metavar="PENALTY",
                   help="the RSS shield in the training loop: the followers' braking where the policy broke the safe"
                        " distance, -PENALTY per intervention, the policy's own action kept in the buffer"
                        " (agents.training_shield) (default: off)")
    p.add_argument("--update-loop", choices=("plain", "torchrl"), default="plain",
                   help="how the SAC update computes its losses: written out in torch on the same networks (plain,"
                        " agents.sac_update), or TorchRL's SACLoss (torchrl: what trained the runs and checkpoints from"
                        " before this option; the same numbers to float rounding, about 1.6x slower on CPU)"
                        " (default: plain)")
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
