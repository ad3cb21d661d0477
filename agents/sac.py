"""Soft Actor-Critic with TorchRL, one learner per trained role.

Reads top to bottom: config, networks, one learner (loss, optimizers, target update), the loop
(collect with ``torchrl.collectors.Collector`` from a batched native env, extend a replay buffer
on ``LazyTensorStorage``, update, evaluate with the monitor every ``eval_every`` steps, log).

Keys: each trained role ``r`` has its own ``(r, "observation")``, ``(r, "action")`` and
``(r, "reward")`` in the env's tensordicts; ``done``/``terminated`` are shared. Several roles
train at once, each with its own SAC learner sampling the same replay buffer.

Sizing for a 2-core CPU (a 256x2 SAC update at batch 256 runs ~60/s here): the defaults use
two 128-unit layers, batch 256, 16 parallel envs, action repeat 5 (the paper's reward period),
and one update per 4 collected decisions, so 200,000 simulation steps cost 10,000 updates.
"""

from __future__ import annotations

import copy
import csv
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict, is_tensor_collection
from tensordict.nn import NormalParamExtractor, TensorDictModule, TensorDictSequential
from torch import nn
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler
from torchrl.envs import EnvBase
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import SACLoss, SoftUpdate, ValueEstimators

from tsc_core.io.strictjson import dumps_strict

from . import collectors, train_state
from .sac_update import PlainSACUpdate, tanh_normal_log_prob

#: how :meth:`Learner.update` computes SAC's losses: ``plain`` (:mod:`agents.sac_update`, the default) or
#: ``torchrl`` (TorchRL's ``SACLoss``, what trained the checkpoints shipped before it): the same numbers
#: to float rounding from the same batch and generator state (``tests/test_sac_update.py``)
UPDATE_LOOPS = ("plain", "torchrl")
KEEP_METRICS = ("success_rate", "final_success_rate", "traffic_score", "last")  #: what SACConfig.keep_best_by may name


@dataclass(frozen=True)
class SACConfig:
    """Training configuration. Step counts are sim steps of ``dt`` (the paper's unit); a decision is one
    policy action, held for ``action_repeat`` sim steps. ``tscbench train`` has the same defaults."""

    total_steps: int = 200_000  #: simulation steps over all parallel envs [steps of dt]
    num_envs: int = 16  #: parallel worlds in the batched env
    decisions_per_batch: int = 16  #: collector frames per env per collection
    hidden: tuple[int, ...] = (128, 128)  #: MLP widths of actor and critics
    batch_size: int = 256  #: replay samples per update
    updates_per_batch: int = 64  #: gradient updates after each collection (UTD 0.25)
    buffer_size: int = 200_000  #: replay capacity [decisions]
    init_random_steps: int = 10_000  #: uniform-random actions first [simulation steps]
    lr: float = 3e-4
    gamma: float = 0.99  #: discount per decision (action repeat of 5 => 0.1 s); tscbench train --gamma, the shipped agents
    tau: float = 0.005  #: soft target update rate
    alpha_init: float = 0.2
    alpha_min: float | None = None  #: entropy floor: the learned entropy coefficient never falls below it (None: no floor)
    bc_steps: int = 0  #: first simulation steps: the actor learns by behaviour cloning of the stored actions
    bc_weight: float = 0.0  #: afterwards: weight of the cloning term in the actor loss (guided or relabelled transitions)
    actor_lr: float | None = None  #: actor learning rate once the cloning phase is over (None: ``lr``)
    update_loop: str = "plain"  #: plain: the update written out in torch (agents.sac_update); torchrl: TorchRL's SACLoss (the shipped checkpoints' runs)
    #: the validation metric the kept policy maximises: ``success_rate``, ``final_success_rate`` (by final
    #: verdicts), ``traffic_score`` (``tscbench train --keep traffic``), or ``last`` (the final policy)
    keep_best_by: str = "success_rate"
    eval_every: int = 20_000  #: evaluate every this many simulation steps
    eval_episodes: int = 50  #: deterministic evaluation episodes on held-out seeds
    seed: int = 0

    def __post_init__(self) -> None:
        for name in ("total_steps", "num_envs", "decisions_per_batch", "batch_size", "buffer_size", "eval_episodes"):
            if getattr(self, name) <= 0:
                raise ValueError(f"SACConfig.{name} must be positive")
        if not 0 < self.gamma < 1 or not 0 < self.tau <= 1:
            raise ValueError("SACConfig: gamma must be in (0, 1) and tau in (0, 1]")
        if self.keep_best_by not in KEEP_METRICS:
            raise ValueError(f"SACConfig.keep_best_by must be one of {', '.join(KEEP_METRICS)}, got {self.keep_best_by!r}")
        if self.update_loop not in UPDATE_LOOPS:
            raise ValueError(f"SACConfig.update_loop must be one of {', '.join(UPDATE_LOOPS)}, got {self.update_loop!r}")
        if self.alpha_min is not None and not 0 < self.alpha_min <= self.alpha_init:
            raise ValueError(f"SACConfig.alpha_min must be in (0, alpha_init = {self.alpha_init}], got {self.alpha_min}")


class _DirectWrite:
    """``TensorDictModule._write_to_tensordict`` without ``TensorDict.from_any`` on plain tensors: from_any
    returns a tensor unchanged, but only after ``importlib.util.find_spec("pandas")`` (a search of
    ``sys.path``) on every write, 7 writes per SAC update. The same values in the same keys: the
    update's numbers are unchanged, bit for bit (``scripts/bench_sac_update.py --check``)."""

    def _write_to_tensordict(self, tensordict, tensors, tensordict_out=None, out_keys=None):
        if out_keys is None:
            out_keys = self.out_keys_source
        if (tensordict_out is not None or self.inplace is not True or len(tensors) != len(out_keys)
                or not all(isinstance(t, torch.Tensor) and not is_tensor_collection(t) for t in tensors)):
            return super()._write_to_tensordict(tensordict, tensors, tensordict_out, out_keys)
        for key, t in zip(out_keys, tensors):
            if key != "_":
                tensordict.set(key, t)
        return tensordict


class _Module(_DirectWrite, TensorDictModule):
    pass


class _ValueOperator(_DirectWrite, ValueOperator):
    pass


def make_actor(role: str, n_obs: int, low: torch.Tensor, high: torch.Tensor, hidden: tuple[int, ...],
               direct_write: bool = True):
    """Actor MLP ``obs -> (loc, scale)`` under a TanhNormal scaled to the action bounds (``direct_write``:
    :class:`_DirectWrite`'s module, the same numbers; False: TorchRL's own, for the benchmark)."""
    net = MLP(in_features=n_obs, out_features=2 * len(low), num_cells=list(hidden), activation_class=nn.ReLU)
    module = (_Module if direct_write else TensorDictModule)(
        nn.Sequential(net, NormalParamExtractor()), in_keys=[(role, "observation")], out_keys=[(role, "loc"), (role, "scale")]
    )
    actor = ProbabilisticActor(
        module,
        in_keys=[(role, "loc"), (role, "scale")],
        out_keys=[(role, "action")],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": low, "high": high},
        return_log_prob=False,
    )
    return actor, net


def make_qvalue(role: str, n_obs: int, n_act: int, hidden: tuple[int, ...], direct_write: bool = True) -> ValueOperator:
    net = MLP(in_features=n_obs + n_act, out_features=1, num_cells=list(hidden), activation_class=nn.ReLU)
    return (_ValueOperator if direct_write else ValueOperator)(net, in_keys=[(role, "observation"), (role, "action")], out_keys=[(role, "state_action_value")])


@dataclass
class Learner:
    """SAC for one role: loss, optimizers, soft target updates."""

    role: str
    actor: ProbabilisticActor
    actor_net: nn.Module
    loss: SACLoss
    optim: torch.optim.Optimizer
    target: SoftUpdate
    plain: PlainSACUpdate | None = None  #: the update in plain torch on the loss's tensors (None: TorchRL's SACLoss)

    _pairs: tuple[list[torch.Tensor], list[torch.Tensor]] | None = None

    def soft_update(self) -> None:
        """``self.target.step()`` (TorchRL's SoftUpdate: ``target.lerp_(source, 1 - eps)`` per tensor) as one
        multi-tensor lerp over the same tensors: the same numbers, without the per-tensor Python loop."""
        if self._pairs is None:
            sources, targets = [], []
            for key, src in self.target._sources.items():
                tgt = self.target._targets.get(f"target_{key}")
                for k, v in src.items(True, True):
                    sources.append(v.data)
                    targets.append(tgt.get(k).data)
            self._pairs = (targets, sources)
        with torch.no_grad():
            torch._foreach_lerp_(self._pairs[0], self._pairs[1], 1 - self.target.eps)

    @staticmethod
    def build(role: str, n_obs: int, low: np.ndarray, high: np.ndarray, cfg: SACConfig, action_spec,
              direct_write: bool = True) -> Learner:
        lo, hi = torch.as_tensor(low, dtype=torch.float32), torch.as_tensor(high, dtype=torch.float32)
        actor, net = make_actor(role, n_obs, lo, hi, cfg.hidden, direct_write)
        qvalue = make_qvalue(role, n_obs, len(low), cfg.hidden, direct_write)
        # initialise lazy shapes with one forward pass
        td = TensorDict({(role, "observation"): torch.zeros(1, n_obs)}, batch_size=[1])
        actor(td)
        qvalue(td)
        loss = SACLoss(actor, qvalue, num_qvalue_nets=2, action_spec=action_spec, alpha_init=cfg.alpha_init,
                       min_alpha=cfg.alpha_min)
        loss.set_keys(
            action=(role, "action"),
            state_action_value=(role, "state_action_value"),
            reward=(role, "reward"),
            done="done",
            terminated="terminated",
        )
        loss.make_value_estimator(ValueEstimators.TD0, gamma=cfg.gamma)
        actor_ids = {id(p) for p in net.parameters()}  # the loss shares the actor's parameter tensors
        params = list(loss.parameters())
        # foreach: one multi-tensor step instead of a Python loop over the tensors (the same numbers
        # bit for bit on CPU, scripts/bench_sac_update.py checks it; fused=True would change them)
        optim = torch.optim.Adam(
            [{"params": [p for p in params if id(p) in actor_ids], "lr": cfg.lr},
             {"params": [p for p in params if id(p) not in actor_ids], "lr": cfg.lr}], foreach=True
        )
        learner = Learner(role, actor, net, loss, optim, SoftUpdate(loss, tau=cfg.tau))
        if cfg.update_loop == "plain":
            learner.plain = PlainSACUpdate(learner)
        return learner

    def update(self, batch: TensorDict, clone: bool = False, bc_weight: float = 0.0) -> dict[str, float]:
        """One SAC update. ``clone``: the actor instead maximises the likelihood of the stored actions
        (behaviour cloning of the guide that produced them) while the critics learn as usual;
        ``bc_weight > 0``: the SAC actor loss plus that weight times the cloning loss on the transitions
        a guide chose (``(role, "guided")``), which keeps the actor near the guide where the critics
        have seen little else. With ``(role, "expert")`` in the batch (DAgger relabelling: the guide's
        action in every stored state, the agent's own included) both clone that label on every
        transition instead."""
        out = self.loss(batch) if self.plain is None else self.plain.losses(batch)
        relabelled = (clone or bc_weight > 0) and (self.role, "expert") in batch.keys(include_nested=True)
        if clone or bc_weight > 0:
            target = batch[self.role, "expert" if relabelled else "action"].clamp(-0.999, 0.999)
            if self.plain is None:
                nll = -self.actor.get_dist(batch.select(*self.actor.in_keys).clone()).log_prob(target)
            else:  # the same Gaussian, from the actor's pass of the SAC loss
                nll = -tanh_normal_log_prob(out["loc"], out["scale"], target, self.plain.bounds)
        if clone:
            bc = nll.mean()
            total = bc + out["loss_qvalue"]
            out["loss_actor"] = bc.detach()
        else:
            total = out["loss_actor"] + out["loss_qvalue"] + out["loss_alpha"]
            if bc_weight > 0 and relabelled:
                total = total + bc_weight * nll.mean()
            elif bc_weight > 0 and (self.role, "guided") in batch.keys(include_nested=True):
                mask = batch[self.role, "guided"].reshape(nll.shape).float()
                total = total + bc_weight * (nll * mask).sum() / mask.sum().clamp(min=1.0)
        self.optim.zero_grad(set_to_none=True)
        total.backward()
        self.optim.step()
        self.soft_update()
        return {k: float(out[k].detach()) for k in ("loss_actor", "loss_qvalue", "loss_alpha", "alpha")}


@dataclass
class TrainResult:
    log: list[dict] = field(default_factory=list)
    evaluations: list[dict] = field(default_factory=list)
    wall_s: float = 0.0
    env_steps: int = 0
    updates: int = 0
    best_score: float | None = None  #: the kept evaluation's score (None: no evaluation yet)
    best_step: int | None = None
    best_state: dict | None = None


def train(
    make_env: Callable[[int, int], EnvBase],
    roles: dict[str, tuple[int, np.ndarray, np.ndarray]],
    steps_per_decision: int,
    cfg: SACConfig,
    evaluate: Callable[[dict[str, nn.Module], int], dict] | None = None,
    progress: Callable[[int, dict], None] | None = None,
    log_path: Path | None = None,
    keep_best: bool = True,
    save: Callable[[dict], None] | None = None,
    save_every: int = 0,
    resume: dict | None = None,
    collection: collectors.CollectorPlan | None = None,
) -> tuple[dict[str, Learner], TrainResult]:
    """Train one SAC learner per role on ``make_env(num_envs, seed)``.

    With ``keep_best`` the returned actors are those of the evaluation with the highest
    ``cfg.keep_best_by`` (``success_rate`` by default; validation seeds; the final evaluation uses
    other, held-out seeds).

    ``roles``: role -> (number of observations, action low, action high). ``evaluate`` gets the
    actor MLPs and the step count and returns metrics (monitor verdict rates).

    ``save``: called with the run's state (:mod:`agents.train_state`) after the first collection at
    or past every ``save_every`` sim steps and after the last one; ``resume``: such a state, from
    which the run continues (the environment and the replay buffer rebuilt by replaying the saved
    actions), giving the same networks and log as the run that was never stopped.

    ``collection``: where the transitions come from (:mod:`agents.collectors`; default: one
    collector in this process; with worker processes or Ray nothing is saved).
    """

    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed)
    torch.set_num_threads(1)
    env = make_env(cfg.num_envs, cfg.seed)
    learners = {
        r: Learner.build(r, n_obs, lo, hi, cfg, env.full_action_spec_unbatched[r, "action"])
        for r, (n_obs, lo, hi) in roles.items()
    }
    # the actors, or the saved run's actions while a resumed run replays them
    policy = train_state.ReplayPolicy(TensorDictSequential(*[lr.actor for lr in learners.values()]))
    frames_per_batch = cfg.num_envs * cfg.decisions_per_batch
    total_frames = max(frames_per_batch, cfg.total_steps // steps_per_decision)
    total_frames -= total_frames % frames_per_batch
    # this process's Collector over env (the default), or worker processes / Ray (agents.collectors)
    collector = collectors.build(env, make_env, policy, cfg, frames_per_batch, total_frames,
                                 cfg.init_random_steps // steps_per_decision, collection)
    if collection is not None and not collection.in_process:
        save = None  # a saved state is resumed by replaying through one in-process collector
    buffer = ReplayBuffer(
        storage=LazyTensorStorage(cfg.buffer_size), sampler=RandomSampler(), batch_size=cfg.batch_size
    )
    result = TrainResult()
    next_eval = cfg.eval_every
    actor_lr_set = False  # the actor's learning rate switches to cfg.actor_lr once, after cloning
    collections, next_save, wall0 = 0, save_every, 0.0
    batches = iter(collector)
    t_resume = time.perf_counter()
    if resume is not None:
        train_state.check_config(resume["config"], to_config_dict(cfg))
        train_state.restore_learners(learners, resume)
        train_state.replay(collector, batches, policy, buffer, resume)
        train_state.restore_result(result, resume)
        c = resume["counters"]
        collections, next_eval, next_save, actor_lr_set, wall0 = (
            c["collections"], c["next_eval"], c["next_save"], c["actor_lr_set"], c["wall_s"])
        train_state.set_rng_state(resume["rng"])
    t0 = t_resume - wall0  # a resumed run's clock goes on from the saved run's (its replay included)
    stream = open(log_path.with_suffix(".jsonl"), "w") if log_path is not None else None
    if stream is not None:
        for row in result.log:  # a resumed run's rows so far
            stream.write(dumps_strict(row) + "\n")
        stream.flush()
    try:
        for batch in batches:
            collections += 1
            if save is not None:
                policy.record(batch)
            flat = batch.reshape(-1)
            buffer.extend(flat)
            frames = flat.numel()
            result.env_steps += frames * steps_per_decision
            row: dict = {"env_steps": result.env_steps, "wall_s": round(time.perf_counter() - t0, 3)}
            for r in learners:
                row[f"{r}/reward"] = float(flat["next", r, "reward"].mean())
            if result.env_steps >= cfg.init_random_steps and len(buffer) >= cfg.batch_size:
                stats: dict[str, list[float]] = {}
                clone = result.env_steps <= cfg.bc_steps
                if not clone and cfg.actor_lr is not None and not actor_lr_set:
                    for lr in learners.values():
                        lr.optim.param_groups[0]["lr"] = cfg.actor_lr
                    actor_lr_set = True
                for _ in range(cfg.updates_per_batch):
                    sample = buffer.sample()
                    for r, lr in learners.items():
                        for k, v in lr.update(sample, clone=clone, bc_weight=cfg.bc_weight).items():
                            stats.setdefault(f"{r}/{k}", []).append(v)
                    result.updates += 1
                row.update({k: float(np.mean(v)) for k, v in stats.items()})
            row["updates"] = result.updates
            last = result.env_steps >= total_frames * steps_per_decision
            if evaluate is not None and (result.env_steps >= next_eval or last):
                next_eval += cfg.eval_every
                metrics = evaluate({r: lr.actor_net for r, lr in learners.items()}, result.env_steps)
                metrics = {"env_steps": result.env_steps, "wall_s": row["wall_s"], **metrics}
                result.evaluations.append(metrics)
                # "last": every evaluation ties, and the latest of tied ones is kept
                score = 0.0 if cfg.keep_best_by == "last" else metrics.get(cfg.keep_best_by, -1.0)
                if result.best_score is None or score >= result.best_score:  # keep the best policy on the validation seeds
                    result.best_score, result.best_step = score, result.env_steps
                    result.best_state = {r: copy.deepcopy(lr.actor_net.state_dict()) for r, lr in learners.items()}
                row.update({f"eval/{k}": v for k, v in metrics.items() if isinstance(v, (int, float))})
            result.log.append(row)
            if stream is not None:  # streamed as it happens; the CSV is written at the end
                stream.write(dumps_strict(row) + "\n")  # a diverged loss is null with the reason, not NaN
                stream.flush()
            if save is not None and save_every > 0 and (result.env_steps >= next_save or last):
                while next_save <= result.env_steps:
                    next_save += save_every
                counters = {"collections": collections, "next_eval": next_eval, "next_save": next_save,
                            "actor_lr_set": actor_lr_set, "wall_s": time.perf_counter() - t0}
                save(train_state.capture(learners, result, counters, policy, batch, to_config_dict(cfg)))
            if progress is not None:
                progress(frames * steps_per_decision, row)
    finally:
        collector.shutdown()
        if stream is not None:
            stream.close()
        if log_path is not None:
            write_log_csv(log_path, result.log)
    result.wall_s = time.perf_counter() - t0
    if keep_best and result.best_state is not None:
        for r, lr in learners.items():
            lr.actor_net.load_state_dict(result.best_state[r])
    return learners, result


def write_log_csv(path: Path, log: list[dict]) -> None:
    """One row per collection; columns are the union of all rows' keys (evaluations are sparse)."""
    keys = sorted({k for row in log for k in row}, key=_col_order)
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        for row in log:
            writer.writerow(row)


def _col_order(k: str) -> tuple:
    return (0 if k == "env_steps" else 1 if k == "wall_s" else 2 if not k.startswith("eval/") else 3, k)


def to_config_dict(cfg: SACConfig) -> dict:
    d = asdict(cfg)
    d["hidden"] = list(cfg.hidden)
    return d


def steps_to_reach(evaluations: list[dict], key: str, level: float) -> int | None:
    """The first evaluation's step count at which ``key`` reached ``level`` (None if never)."""
    for e in evaluations:
        v = e.get(key)
        if v is not None and not (isinstance(v, float) and math.isnan(v)) and v >= level:
            return int(e["env_steps"])
    return None
