"""The plan of ``tscbench reward-check`` (:mod:`bench.reward_check`): every check of its input, nothing rolled out.

:func:`prepare` reads the command's options into a :class:`Plan`: the checked roles grouped by
their scenario parameters and reward spec (:class:`Group`, each with a probe core), and per role
(:class:`RoleCheck`) its behaviours (the scenario's scripted drivers, the ``--candidate`` specs and
the degenerate drivers of :mod:`scenarios.degenerate`) and its partner mixes (every other role on
its ``compliant`` driver, and on each training mix it declares). A bad input is a ValueError that
names the option. :func:`training_gamma` is the discount it weighs decisions by by default.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["DEFAULT_EPISODES", "Behaviour", "Group", "Plan", "RoleCheck", "checkpoint_gamma", "default_roles", "prepare",
           "training_gamma"]

DEFAULT_EPISODES = 8  #: per behaviour and partner mix (cheap: one batch of a few hundred worlds)


def training_gamma() -> float:
    """The discount per decision ``tscbench train`` uses by default (its ``--gamma``,
    :data:`agents.run_options.TRAIN_GAMMA`; the same as :class:`agents.sac.SACConfig`'s, which the
    tests hold it to)."""
    from agents.run_options import TRAIN_GAMMA

    return float(TRAIN_GAMMA)


def checkpoint_gamma(folder: Any, roles: Sequence[str], read_meta: Any) -> float | None:
    """The discount the checked roles' shipped checkpoints were trained at (``config.sac.gamma``), or
    None where no role has one or they differ (then the training default applies)."""
    seen = set()
    for r in roles:
        if (folder / r / "meta.json").exists():
            try:
                g = ((read_meta(folder / r).config or {}).get("sac") or {}).get("gamma")
            except Exception:  # a bad meta file is reported by the check proper, naming it
                return None
            if isinstance(g, (int, float)) and not isinstance(g, bool):
                seen.add(float(g))
    return seen.pop() if len(seen) == 1 else None


@dataclass
class Behaviour:
    name: str
    kind: str  # "scripted" | "candidate" | "degenerate"
    driver: Any


@dataclass
class RoleCheck:
    """One checked role: its behaviours and partner mixes (label -> role -> driver)."""

    role: str
    behaviours: list[Behaviour]
    mixes: dict[str, dict[str, Any]]
    mix_specs: dict[str, dict[str, str]]
    params_source: str = "training setup"  #: where its scenario parameters come from


@dataclass
class Group:
    """Roles checked in one batch: the same scenario parameters and reward spec."""

    params: dict
    reward: Any  # bench.reward.BenchReward
    success: tuple[str, ...]
    roles: list[RoleCheck] = field(default_factory=list)
    folders: dict[str, Path] = field(default_factory=dict)  #: role -> the checkpoint whose spec it is paid
    probe: Any = None  #: a core of the scenario under ``params``


@dataclass
class Plan:
    scenario: str
    groups: list[Group]
    episodes: int
    seed: int
    gamma: float
    first_seed: int


def default_roles(sc: type) -> tuple[str, ...]:
    """The traffic roles: the agent roles but the role under test, or the agent roles if none remain."""
    roles = tuple(r for r in sc.agent_roles if r != sc.role_under_test)
    return roles or tuple(sc.agent_roles)


def _partner_mixes(sid: str, sc: type, role: str) -> tuple[dict, dict]:
    from agents.run_options import parse_driver

    others = [r for r in sc.roles if r != role]
    specs = {"compliant": {r: "compliant" for r in others}}
    for r in others:
        for name in getattr(sc, "training_mixes", {}).get(r, ()):  # the role's declared training distributions
            specs[f"{r}={name}"] = {**specs["compliant"], r: name}
    for r in others:
        if "compliant" not in sc.drivers.get(r, {}):
            raise ValueError(f"{sid} role {r!r} declares no 'compliant' driver to partner the checked role {role!r}"
                             f" (its drivers: {', '.join(sc.drivers.get(r, {})) or 'none'})")
    return {m: {r: parse_driver(sid, r, s) for r, s in d.items()} for m, d in specs.items()}, specs


def _candidates(items: Sequence[str], sc: type, roles: Sequence[str]) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {r: [] for r in roles}
    for item in items:
        r, sep, spec = item.partition("=")
        if sep and r in sc.roles:
            if r not in roles:
                raise ValueError(f"--candidate {item!r}: role {r!r} is not checked here (checked: {', '.join(roles)})")
            if not spec:
                raise ValueError(f"--candidate {item!r}: expected [ROLE=]SPEC, e.g. checkpoint:DIR")
            out[r].append(spec)
        elif len(roles) == 1:
            out[roles[0]].append(item)
        else:
            raise ValueError(f"--candidate {item!r}: say which role it drives (ROLE=SPEC; checked roles: {', '.join(roles)})")
    return out


def prepare(scenario: str, roles: Sequence[str] | None = None, reward_spec: Any = None, candidates: Sequence[str] = (),
            episodes: int = DEFAULT_EPISODES, seed: int = 0, params: Mapping[str, Any] | None = None,
            success_chart: Sequence[str] = (), gamma: float | None = None, base_params: Mapping[str, Any] | None = None,
            source: str | None = None) -> Plan:
    """Every check of the input (a ValueError names the bad one), nothing rolled out.

    ``reward_spec``: the ``--reward-spec`` text, or a :class:`~scenarios.reward_spec.RewardSpec`
    (``tscbench train``'s, then ``base_params`` are the training parameters and ``source`` says
    where the spec comes from), or None (the shipped checkpoints' specs)."""
    import scenarios
    from agents import controller_specs  # noqa: F401 - registers checkpoint: and mix:
    from agents.argcheck import MAX_EVAL_EPISODES, MAX_SEED, ArgError, check_episode_size, check_int
    from agents.evaluate import TEST_SEED, success_charts
    from agents.policy import CheckpointError, read_meta
    from agents.run_options import TRAIN_PARAMS, parse_driver
    from agents.shipped import CHECKPOINTS
    from bench.reward import BenchReward, reward_of
    from scenarios.reward_spec import RewardSpec

    sc = scenarios.get(scenario)
    check_int("--episodes", episodes, 1, MAX_EVAL_EPISODES)
    check_int("--seed", seed, 0, MAX_SEED - TEST_SEED - episodes + 1,
              f" (episode k runs on the test seed {TEST_SEED:,} + SEED + k, at most 2**63 - 1)")
    roles = list(dict.fromkeys(roles or default_roles(sc)))
    for r in roles:
        if r not in sc.roles:
            raise ValueError(f"--role {r}: {scenario} has no role {r!r} (roles: {', '.join(sc.roles)})")
    if gamma is None and reward_spec is None:  # the shipped checkpoints' own training discount, where they agree
        gamma = checkpoint_gamma(CHECKPOINTS / scenario, roles, read_meta)
    gamma = training_gamma() if gamma is None else float(gamma)
    if not 0 < gamma <= 1:
        raise ValueError(f"--gamma {gamma}: expected a discount in (0, 1]")
    cands = _candidates(candidates, sc, roles)
    groups: dict[str, Group] = {}
    for r in roles:
        folder = CHECKPOINTS / scenario / r
        use_ckpt = reward_spec is None and (folder / "meta.json").exists()
        p = dict(TRAIN_PARAMS) if base_params is None else dict(base_params)
        charts = tuple(success_chart)
        p_source = "training setup" if base_params is None else (source or "given")
        if use_ckpt:
            try:
                cfg = read_meta(folder).config or {}
            except CheckpointError as exc:
                raise ValueError(f"{folder}: {exc}") from None
            p.update(cfg.get("scenario_params") or {})
            charts = charts or tuple(cfg.get("success_charts") or ())
            p_source = f"checkpoint:{_rel(folder)}"
        p.update(params or {})
        try:
            prm = sc.params_cls.from_kwargs(**p)
            check_episode_size(prm)  # before the probe allocates an episode's buffers
            probe = scenarios.ScenarioCore(sc, 1, prm, external=sc.roles)
        except TypeError as exc:
            raise ValueError(f"--param: {exc}") from None
        for c in charts:
            if c not in probe.compiled:
                raise ValueError(f"--success-chart {c}: {scenario} has no chart {c!r} (charts: {', '.join(probe.compiled)})")
        key = json.dumps([p, sorted(charts), use_ckpt], sort_keys=True, default=str)
        g = groups.get(key)
        if g is None:
            g = groups[key] = Group(p, None, success_charts(sc, charts), probe=probe)
        if use_ckpt:
            g.folders[r] = folder
        mixes, mix_specs = _partner_mixes(scenario, sc, r)
        beh = [Behaviour(n, "scripted", d) for n, d in sc.drivers.get(r, {}).items()]
        for spec in cands[r]:
            beh.append(Behaviour(spec, "candidate", parse_driver(scenario, r, spec)))
        from scenarios.degenerate import generic

        beh += [Behaviour(n, "degenerate", d) for n, d in generic(seed).items()]
        g.roles.append(RoleCheck(r, beh, mixes, mix_specs, p_source))
        worlds = episodes * sum(len(rc.mixes) * len(rc.behaviours) for rc in g.roles)
        if worlds > MAX_EVAL_EPISODES:  # one batch of worlds in memory, as tscbench eval
            raise ArgError(f"--episodes {episodes}: {worlds:,} worlds in one batch (episodes x behaviours x partner"
                           f" mixes); at most {MAX_EVAL_EPISODES:,} (lower --episodes or check fewer roles)")
    for g in groups.values():
        probe = g.probe
        if isinstance(reward_spec, RewardSpec):
            g.reward = BenchReward(reward_spec, {r: source or "given" for r in sc.roles}, None)
        else:
            g.reward = reward_of(sc, reward_spec, g.folders, probe)
        try:
            scenarios.ScenarioCore(sc, 1, probe.params, reward=g.reward.spec)
        except ValueError as exc:
            raise ValueError(f"reward spec {g.reward.spec.to_text()!r}: {exc}") from None
    return Plan(scenario, list(groups.values()), episodes, seed, gamma, TEST_SEED + seed)


def _rel(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)
