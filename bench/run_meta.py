"""report.json's ``meta`` of a bench run and the run's progress bar (split from :mod:`bench.run`).

:func:`reward_meta` gives ``meta.reward_spec`` of a configuration that is not run as one
(``tscbench stress``); :func:`report_meta` the whole ``meta`` block of a run's report.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from bench.config import BenchConfig, BenchError, scenario_params

__all__ = ["episode_bar", "report_meta", "reward_meta"]


def reward_meta(cfg: BenchConfig, sc: Any, role: str) -> dict:
    """``meta.reward_spec`` of a configuration that is not run as one (``tscbench stress``: a suite of
    controllers; a run's own is its plan's, :attr:`bench.plan.RunPlan.reward_meta`)."""
    import scenarios
    from bench.reward import resolve_reward

    params = scenario_params(cfg, sc)
    reward = resolve_reward(cfg, sc, role, scenarios.ScenarioCore(sc, 1, params))
    try:
        core = scenarios.ScenarioCore(sc, 1, params, reward=reward.spec)
    except ValueError as exc:  # a checkpoint's terms this scenario version cannot compute
        raise BenchError(f"reward spec {reward.spec.to_text()!r}: {exc}") from None
    return reward.as_meta(core)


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
