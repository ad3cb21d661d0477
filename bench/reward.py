"""The bench's reward: which reward spec a run pays every role, and what each episode earned per term.

The bench does not train, but it reports what every role earned under a reward spec, term by
term, from the scenario core's named reward terms (:mod:`scenarios.reward_terms`: the values the
PettingZoo env puts into ``infos[agent]["tsc"]["reward/<term>"]`` and the TorchRL env trains on).

- :func:`resolve_reward`: ``--reward-spec SPEC`` as given (checked against the scenario, errors
  name the option and the place in the text), or by default each role's own: a role driven by a
  checkpoint (the traffic of ``--agents``, or a ``checkpoint:`` controller under test) gets the
  chart terms its ``meta.json`` says it was trained on, resolved as explicit terms (so the
  checkpoint's ``reward_mode`` and ``delta`` apply to it alone); every other role (scripted,
  ``builtin:``, ``exec:``, ...) gets the scenario's default terms. :class:`BenchReward` says which
  for every role (``report.json``'s ``meta.reward_spec``). :func:`reward_of` is the same rule
  for a caller that knows which checkpoint drives which role (``tscbench eval``).
- :class:`EpisodeReturns`: the sum over an episode's decisions of every role's reward and of
  each of its terms (``episodes[i].returns``). The terms are summed one by one in float64, in
  step order, so the same seed gives the same bits; a role's terms sum to its return up to
  rounding (each step's reward is its terms added left to right).

Safety terms and the payment period (``reward_period``, ``collision_penalty`` ...) are the run's
scenario parameters (``--param``), not the checkpoint's: the bench pays what its episodes were.
No torch.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["BenchReward", "EpisodeReturns", "checkpoint_folder", "resolve_reward", "reward_of"]

DEFAULT = "scenario default"


@dataclass(frozen=True)
class BenchReward:
    """The run's reward spec and, per role, where its chart terms come from."""

    spec: Any  # scenarios.reward_spec.RewardSpec
    sources: dict[str, str] = field(default_factory=dict)
    given: str | None = None  # the --reward-spec text, None when not given

    def as_meta(self, core: Any) -> dict:
        """``meta.reward_spec`` of ``report.json``: the spec's text, the option as given, and per
        role its source and its term names (in the order of ``episodes[i].returns[role].terms``)."""
        return {
            "text": self.spec.to_text(),
            "given": self.given,
            "roles": {r: {"source": self.sources.get(r, DEFAULT), "terms": list(core.term_names(r))} for r in core.roles},
        }


def checkpoint_folder(spec: Any) -> Path | None:
    """The checkpoint folder of a ``checkpoint:PATH`` controller or driver spec (its text or its
    :class:`~scenarios.controller_spec.ControllerSpec`): PATH or, for ``.../policy.pt``, its
    folder; None for any other form or a text that does not parse."""
    from scenarios.controller_spec import ControllerSpec, ControllerSpecError, parse_spec

    if not isinstance(spec, ControllerSpec):
        try:
            spec = parse_spec(spec)
        except ControllerSpecError:
            return None
    if spec.form != "checkpoint":
        return None
    path = Path(spec.body)
    return path.parent if path.name == "policy.pt" else path


def _checkpoint_of(cfg: Any, sc: Any, role: str, r: str) -> Path | None:
    """The checkpoint folder that drives role ``r`` in this run, if one does."""
    from bench.config import agents_dir

    if r == role:
        return checkpoint_folder(cfg.controller)
    base = agents_dir(cfg)
    if base is not None and (base / r / "policy.pt").exists():
        return base / r
    return None


def checkpoint_terms(sc: Any, role: str, folder: Path, probes: dict | None = None) -> tuple:
    """The chart terms ``role`` was trained on, as recorded in ``folder/meta.json`` (its reward
    spec under its training ``reward_mode``), as explicit :class:`~scenarios.reward_spec.ChartTerm` s.
    ``probes``: reward mode -> the scenario's params in that mode, shared by the calls of one
    resolution (the terms are resolved as a core under the checkpoint's spec pays them, without
    building one: :func:`scenarios.reward_resolve.resolve_chart_terms`)."""
    import scenarios
    from agents.controller_specs import checkpoint_mismatch
    from agents.policy import CheckpointError, read_meta
    from bench.config import BenchError
    from scenarios.reward_resolve import resolve_chart_terms
    from scenarios.reward_spec import RewardSpec, RewardSpecError

    where = f"{folder}/meta.json"
    probes = {} if probes is None else probes
    try:
        meta = read_meta(folder)
        wrong = checkpoint_mismatch(meta, sc.id, role)  # before its reward, which names that scenario's charts
        if wrong:
            raise BenchError(f"{folder}: {wrong}")
        config = meta.config or {}
        spec = RewardSpec.from_checkpoint_config(config, where)
        mode = (config.get("scenario_params") or {}).get("reward_mode", "paper")
        if mode not in probes:
            probes[mode] = sc.params_cls.from_kwargs(reward_mode=mode)
        return resolve_chart_terms(sc, probes[mode], spec)[role]  # what a core paid under ``spec`` computes
    except (CheckpointError, RewardSpecError, scenarios.ParamsError, TypeError) as exc:
        raise BenchError(f"{where}: the reward it was trained on cannot be read: {exc}") from None


def resolve_reward(cfg: Any, sc: Any, role: str, core: Any | None = None) -> BenchReward:
    """The reward spec of a bench run (see the module docstring); ``core``: a core of the
    scenario to check a given spec on (made when None). A bad spec is a BenchError."""
    folders = {}
    if cfg.reward_spec is None:
        for r in sc.roles:
            folder = _checkpoint_of(cfg, sc, role, r)
            if folder is not None:
                folders[r] = folder
    return reward_of(sc, cfg.reward_spec, folders, core)


def reward_of(sc: Any, given: str | None, folders: Mapping[str, Path], core: Any | None = None) -> BenchReward:
    """The reward spec of a run of scenario ``sc``: ``given`` (the ``--reward-spec`` text, checked
    on ``core``, made when None), or when None: each role in ``folders`` (role -> the checkpoint
    folder that drives it) its checkpoint's terms, every other role the scenario's defaults.
    A bad spec or checkpoint record is a BenchError (a ValueError)."""
    import scenarios
    from agents.reward_option import RewardOptionError, check_reward_spec, parse_reward_option
    from bench.config import BenchError, rel_path
    from scenarios.reward_spec import RewardSpec

    if given is not None:
        try:
            spec = parse_reward_option(given)
            check_reward_spec(spec, core if core is not None else scenarios.ScenarioCore(sc, 1))
        except RewardOptionError as exc:
            raise BenchError(str(exc)) from None
        sources = {r: "--reward-spec" if spec.role_terms(r) is not None else f"--reward-spec ({DEFAULT} terms)"
                   for r in sc.roles}
        return BenchReward(spec, sources, given)
    terms, sources, probes = [], {}, {}
    for r in sc.roles:
        folder = folders.get(r)
        if folder is None:
            sources[r] = DEFAULT
            continue
        ts = checkpoint_terms(sc, r, folder, probes)
        sources[r] = f"checkpoint:{rel_path(folder)}"
        if ts:  # a role with no chart terms at all keeps the (equally empty) defaults
            terms.append((r, tuple(ts)))
    return BenchReward(RewardSpec(tuple(terms)), sources, None)


class EpisodeReturns:
    """Sums a single-world core's reward terms over an episode (``reset`` at its start, ``add``
    after every step); :meth:`as_dict` gives role -> ``{"return", "terms": {name: value}}``."""

    def __init__(self, core: Any) -> None:
        self.roles = tuple(core.roles)
        self.names = {r: core.term_names(r) for r in self.roles}
        self.rows = {r: core.term_rows(r) for r in self.roles}
        self.index = np.array([core.role_index[r] for r in self.roles], dtype=np.intp)
        self._index = self.index.tolist()
        self.terms = np.zeros(max((s.stop for s in self.rows.values()), default=0))
        self.returns = np.zeros(len(self.roles))

    def reset(self) -> None:
        self.terms[:] = 0.0
        self.returns[:] = 0.0

    def add(self, core: Any) -> None:
        """The step just taken (world 0): every term and every role's reward."""
        if core.batch_size == 1:  # the single-world step's floats (the same values as the arrays)
            T, R = core.world_values(copy=False)
            self.terms += T
            self.returns += [R[i] for i in self._index]
            return
        self.terms += core.term_values[:, 0]
        self.returns += core.reward_values[self.index, 0]

    def as_dict(self) -> dict[str, dict]:
        out = {}
        for k, r in enumerate(self.roles):
            vals = self.terms[self.rows[r]]
            out[r] = {"return": float(self.returns[k]), "terms": {n: float(v) for n, v in zip(self.names[r], vals)}}
        return out
