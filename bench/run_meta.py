"""report.json's ``meta`` of a bench run and the run's progress bar (split from :mod:`bench.run`).

:func:`report_meta` gives the whole ``meta`` block of a run's report (its ``reward_spec``: the plan's,
:attr:`bench.plan.RunPlan.reward_meta`, which ``tscbench stress`` writes too).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from bench.config import BenchConfig

__all__ = ["episode_bar", "report_meta"]


def report_meta(cfg: BenchConfig, records: list, wall: float, sweep: Mapping[str, Sequence[Any]] | None = None,
          reward: Mapping[str, Any] | None = None) -> dict:
    out = {
        "scenario": cfg.scenario,
        "params": dict(cfg.params),
        "controller": cfg.controller,
        "role": records[0].role_under_test if records else cfg.role,
        "seed": cfg.seed,
        "episodes": cfg.episodes,
        "agents": cfg.agents or "default (shipped checkpoints, else scripted drivers)",
        "shield": cfg.shield,
        "step_timeout_s": cfg.step_timeout,
        **({"reward_spec": dict(reward)} if reward is not None else {}),
        "run": {"wall_s": round(wall, 3), "workers": cfg.workers, "ray": cfg.ray},
    }
    if sweep:
        out["sweep"] = {k: list(v) for k, v in sweep.items()}
    if cfg.at:
        out["at"] = dict(cfg.at)
    return out


def episode_bar(total: int, desc: str, quiet: bool):
    from agents.run_options import progress

    return progress(total, desc[:60], unit="episode", unit_scale=False, quiet=quiet)
