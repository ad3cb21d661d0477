"""``tscbench falsify --method adversarial``: the role under test against adversarial but lawful
traffic (issue 22 item 4, docs/falsify.md).

The traffic is a checkpoint folder (``--agents DIR``) whose roles were trained with a reward spec
that pays them for lowering the role under test's margins on a rule chart (the ``:adversary`` pay
mode, :mod:`scenarios.reward_adversary`) next to their own chart terms (safe distance, script,
flow, speed). The points are drawn uniformly from the declared space, as with ``--method random``:
the search lives in the traffic, which reacts within each episode, not in the optimiser. Every
other rule is falsify's: the same episodes, objective, validity (an episode the traffic spoiled is
invalid, never a counterexample), clustering and outputs. :func:`check` refuses (exit 2) a folder
with no such checkpoint, so that the method's name always means what it says.
"""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["adversary_terms", "check"]


def adversary_terms(scenario: str, agents: str | None) -> dict[str, list[str]]:
    """Role -> the ``:adversary`` terms (their text) of that role's checkpoint in ``agents``."""
    from scenarios.reward_spec import RewardSpec, RewardSpecError

    out: dict[str, list[str]] = {}
    if not agents or agents == "builtin":
        return out
    for meta in sorted(Path(agents).glob("*/meta.json")):
        try:
            d = json.loads(meta.read_text(encoding="utf-8"))
            if d.get("scenario") not in (None, scenario):
                continue
            spec = RewardSpec.from_checkpoint_config(d.get("config") or {}, str(meta))
        except (OSError, ValueError, RewardSpecError):
            continue  # bench.config reports a broken checkpoint when it loads it
        role = meta.parent.name
        terms = [t.to_text() for t in spec.role_terms(role) or () if t.adversary]
        if terms:
            out[role] = terms
    return out


def check(cfg, error: type[Exception]) -> None:
    """``--method adversarial`` needs ``--agents DIR`` with at least one adversarial checkpoint
    (raises ``error`` naming the option, a usage error); other methods pass."""
    if cfg.method != "adversarial":
        return
    if not cfg.agents or cfg.agents == "builtin":
        raise error("--method adversarial: give --agents DIR, a folder of traffic checkpoints trained with an"
                    " :adversary reward term (docs/falsify.md, 'Adversarial lawful traffic')")
    if not Path(cfg.agents).is_dir():
        raise error(f"--agents {cfg.agents}: no such folder")
    if not adversary_terms(cfg.scenario, cfg.agents):
        raise error(f"--method adversarial: --agents {cfg.agents}: no checkpoint there was trained with an :adversary"
                    " reward term (its meta.json's reward spec); use --method random with this traffic instead")
