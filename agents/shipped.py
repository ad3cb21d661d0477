"""Shipped checkpoints: where they are and how their figures are re-measured.

``agents/checkpoints/<scenario>/<role>/`` holds ``policy.pt`` and ``meta.json``. Roles trained
together (``config.trained_roles``) are evaluated together, each partner from its sibling folder;
the other roles use the drivers of the final evaluation (``config.eval_drivers``, else
``config.drivers``). ``smoke_check`` runs the first ``episodes`` held-out test seeds and returns
the success rate (the charts of ``config.success_charts``, else the scenario's rule charts), which
the metadata stores and ``tests/test_checkpoints.py`` re-measures. A checkpoint whose metadata
declares a shield (``config.deployment.shield``, :mod:`agents.shield`) is evaluated with it, as the
bench deploys it.
"""

from __future__ import annotations

from pathlib import Path

CHECKPOINTS = Path(__file__).resolve().parent / "checkpoints"


def shipped() -> list[Path]:
    """Every shipped checkpoint folder."""
    return sorted(p.parent for p in CHECKPOINTS.glob("*/*/policy.pt"))


def smoke_check(folder: str | Path, episodes: int = 10) -> dict:
    import scenarios
    from scenarios.lateral import LANE_OFFSET, ROAD_POSITION

    from .evaluate import TEST_SEED, evaluate, success_charts
    from .policy import NumpyPolicy, read_meta
    from .policy_drivers import PolicyDriver
    from .run_options import parse_driver
    from .shield import deploy, shield_of

    folder = Path(folder)
    meta = read_meta(folder)
    cfg = meta.config
    roles = cfg.get("trained_roles") or [meta.role]
    loaded = {r: NumpyPolicy.load(folder.parent / r) for r in roles}
    specs = {**cfg.get("drivers", {}), **cfg.get("eval_drivers", {})}
    drivers = {r: parse_driver(meta.scenario, r, s) for r, s in specs.items() if r not in roles}
    if any(shield_of(p.meta) for p in loaded.values()):  # deployed with a shield: driven as in the bench
        drivers.update({r: deploy(PolicyDriver(p, str(folder.parent / r)), p.meta) for r, p in loaded.items()})
        policies = {}
    else:
        policies = {r: p.act for r, p in loaded.items()}
    sc = scenarios.get(meta.scenario)
    lane = [r for r in policies if loaded[r].meta.action_map == LANE_OFFSET]  # evaluate steers them
    road = [r for r in policies if loaded[r].meta.action_map == ROAD_POSITION]
    res = evaluate(meta.scenario, policies, drivers, cfg.get("scenario_params", {}), episodes, seed=TEST_SEED,
                   lane_offset=lane, road_position=road)
    charts = success_charts(sc, cfg.get("success_charts") or ())
    return {"episodes": episodes, "seed": TEST_SEED, "success_rate": float(res.success(charts).mean()),
            "collision_rate": float(res.collision.mean())}
