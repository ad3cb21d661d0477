"""Where training's transitions come from: this process, several worker processes, or Ray.

``tscbench train`` collects in its own process by default: one ``torchrl.collectors.Collector``
over one batched :class:`agents.torchrl_env.CoreEnv` of ``--num-envs`` worlds (what
:func:`agents.sac.train` always did; the default is unchanged, bit for bit).

``--collector-workers N`` (N > 1) splits the worlds over N worker processes, each with its own
``CoreEnv`` of ``num_envs / N`` worlds, driven by TorchRL's ``MultiSyncCollector``. It is
synchronous: every worker collects its share of a batch, the main process waits for all of them,
stacks them (``[N, worlds / N, decisions]``) and updates, and no worker steps while the networks
change (the workers get the new actor weights before each batch). Each worker's environment is seeded
in turn by ``collector.set_seed(seed)`` and its torch and numpy generators by the seed it gets, so
the same seed gives the same run, bit for bit, for a given N (not the same as another N: the
worlds' seeds differ).

``--ray [ADDRESS]`` runs the collectors as Ray actors through TorchRL's own
``torchrl.collectors.distributed.RayCollector`` (synchronous, the weights sent before each batch):
``--ray`` alone starts a local Ray instance, ``--ray ADDRESS`` joins a cluster (``ray start
--head`` on one machine, ``ray start --address ...`` on the others, then the address here, e.g.
``auto`` on a cluster node or ``ray://HEAD:10001``). ``--collector-workers N`` sets the number of
remote collectors (default 1). Every remote process builds its own environment from the same
options, so the scenario code must be importable there (same checkout and virtualenv). A remote
actor's exploration noise comes from its own torch generator, seeded when it builds its
environment (:class:`WorkerEnv`); the order in which Ray schedules actors does not enter the data.

Not with ``--resume``: a run's saved state replays its actions through one in-process collector
(:mod:`agents.train_state`), so runs with workers or Ray save no state and refuse ``--resume``.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

MAX_COLLECTOR_WORKERS = 256


@dataclass(frozen=True)
class CollectorPlan:
    """How :func:`agents.sac.train` collects: ``workers`` processes (1: this one), or Ray at ``ray``
    (``"local"``: a local instance; ``None``: no Ray)."""

    workers: int = 1
    ray: str | None = None

    @property
    def in_process(self) -> bool:
        return self.workers == 1 and self.ray is None


class CoreEnvFactory:
    """``make_env(num_envs, seed)`` for ``CoreEnv``: a picklable callable (worker processes are spawned,
    so the environment's options travel to them by pickling)."""

    def __init__(self, scenario_id: str, roles: Sequence[str], **kwargs: Any) -> None:
        self.scenario_id, self.roles, self.kwargs = scenario_id, tuple(roles), dict(kwargs)

    def __call__(self, num_envs: int, seed: int):
        from .torchrl_env import CoreEnv

        return CoreEnv(self.scenario_id, num_envs, self.roles, seed=seed, **self.kwargs)


class WorkerEnv:
    """The zero-argument environment maker of one worker (what TorchRL's collectors call in the
    worker process): ``make_env(num_envs, seed)``; ``seed_torch`` also seeds that process's torch and
    numpy generators (the Ray actors, which TorchRL does not seed)."""

    def __init__(self, make_env: Callable[[int, int], Any], num_envs: int, seed: int, seed_torch: bool = False) -> None:
        self.make_env, self.num_envs, self.seed, self.seed_torch = make_env, num_envs, seed, seed_torch

    def __call__(self):
        import numpy as np
        import torch

        torch.set_num_threads(1)
        if self.seed_torch:
            torch.manual_seed(self.seed)
            np.random.seed(self.seed)
        return self.make_env(self.num_envs, self.seed)


def build(env: Any, make_env: Callable[[int, int], Any], policy: Any, cfg: Any, frames_per_batch: int,
          total_frames: int, init_random_frames: int, plan: CollectorPlan | None = None) -> Any:
    """The collector of :func:`agents.sac.train`, seeded with ``cfg.seed``: over ``env`` in this
    process (the default), or over ``plan.workers`` worker environments (``env`` then gave only the
    specs and is closed)."""
    from torchrl.collectors import Collector

    plan = plan or CollectorPlan()
    if plan.in_process:
        collector = Collector(
            env,
            policy,
            frames_per_batch=frames_per_batch,
            total_frames=total_frames,
            init_random_frames=init_random_frames,
            auto_register_policy_transforms=False,
        )
        collector.set_seed(cfg.seed)
        return collector
    n = plan.workers
    if cfg.num_envs % n:
        raise ValueError(f"--num-envs {cfg.num_envs} is not a multiple of --collector-workers {n}")
    env.close()
    per = cfg.num_envs // n
    makers = [WorkerEnv(make_env, per, cfg.seed + 1000 * k, seed_torch=plan.ray is not None) for k in range(n)]
    if plan.ray is None:
        from torchrl.collectors import MultiSyncCollector

        collector = MultiSyncCollector(
            makers,
            policy,
            frames_per_batch=frames_per_batch,
            total_frames=total_frames,
            init_random_frames=init_random_frames,
            update_at_each_batch=True,
            num_threads=1,
            cat_results="stack",
            auto_register_policy_transforms=False,
        )
        collector.set_seed(cfg.seed)
        return collector
    from torchrl.collectors.distributed import RayCollector

    address = None if plan.ray == "local" else plan.ray
    if address is None:  # Ray's default worker niceness (15) starves the local actors on a busy machine
        os.environ.setdefault("RAY_worker_niceness", "0")
    collector = RayCollector(
        makers,
        policy,
        frames_per_batch=frames_per_batch,
        total_frames=total_frames,
        init_random_frames=init_random_frames,
        num_collectors=n,
        sync=True,
        update_after_each_batch=True,
        ray_init_config={"address": address, "include_dashboard": False, "log_to_driver": False},
        remote_configs={"num_cpus": 1, "memory": 2 * 1024**3},
        collector_kwargs={"auto_register_policy_transforms": False},
    )
    collector.update_policy_weights_(policy)
    return collector


# -- tscbench train's options ----------------------------------------------------------------------


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--collector-workers", type=int, default=None, metavar="N",
                   help="collect in N worker processes (TorchRL MultiSyncCollector), each with --num-envs / N"
                        " worlds; with --ray, the number of Ray collectors; same seed, same result for a given N;"
                        " not with --resume (default: one collector in this process)")
    p.add_argument("--ray", nargs="?", const="local", default=None, metavar="ADDRESS",
                   help="collect on Ray (TorchRL RayCollector): --ray alone starts a local Ray instance, --ray ADDRESS"
                        " joins a running cluster (e.g. auto, or ray://HEAD:10001); needs the ray extra; not with"
                        " --resume (default: no Ray)")


def plan_from_args(args: argparse.Namespace) -> CollectorPlan:
    """The :class:`CollectorPlan` of ``tscbench train``'s options, checked before any work (ValueError
    naming the option)."""
    from .argcheck import check_int

    workers = getattr(args, "collector_workers", None)
    ray = getattr(args, "ray", None)
    if workers is not None:
        check_int("--collector-workers", workers, 1, MAX_COLLECTOR_WORKERS)
    plan = CollectorPlan(workers or 1, None if ray is None else (str(ray).strip() or "local"))
    if plan.in_process:
        return plan
    what = f"--collector-workers {plan.workers}" if plan.ray is None else f"--ray {plan.ray}"
    if args.num_envs % plan.workers:
        raise ValueError(f"--num-envs {args.num_envs} is not a multiple of --collector-workers {plan.workers}"
                         " (each worker steps an equal share of the worlds)")
    if getattr(args, "resume", None) is not None:
        raise ValueError(f"--resume with {what}: a run is resumed by replaying its actions through one collector"
                         " in this process; resume without --collector-workers / --ray (such runs save no state)")
    if plan.ray is not None:
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ValueError("--ray needs the ray package: pip install 'tscbench[ray]'") from None
        from agents.ray_address import RayAddressError, check_address

        try:  # ray.init retries a dead address for minutes: refuse it in seconds, as run and falsify do
            check_address(plan.ray)
        except RayAddressError as exc:
            raise ValueError(str(exc)) from None
    return plan

