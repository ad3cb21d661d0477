"""Deterministic evaluation of policies on held-out seeds, judged by the monitors.

``evaluate`` runs ``episodes`` worlds of a scenario at once on the batched core, with trained
roles driven by deterministic policies and the other roles by drivers, until every world has
ended once (termination or the 40 s truncation). Per world it records, at the world's end:

- ``completed[chart]``: a basic chart held on ``[0, t]`` at some sample ``t`` (the maneuver was
  completed within the horizon); for a premise-consequence chart: its final verdict is
  ``satisfied`` (non-vacuously);
- ``final[chart]``: the verdict of the whole trace (``satisfied`` / ``violated`` / ``vacuous``);
  ``success_rate`` counts the worlds that completed every success chart with no event,
  ``final_success_rate`` those whose success charts are all ``satisfied`` on the whole trace (what
  the bench judges; a chart completed and broken afterwards counts only in the first);
- collision, off-road, blocked-area flags, end time;
- with ``phantom_roles``: per world the number of phantom stops of those roles (the bench's rule,
  :func:`scenarios.safety.phantom_stops`: below 1 m/s for 2 s or more while the way is free), on
  the trace sampled once per decision, as the charts are;
- ``paper_max``: the largest Eq. 3 value seen (for a chart that is a sequence of nodes) — the
  paper's memoryless reward pays 1 whenever the last node's view holds, so ``paper_max == 1``
  with ``completed == False`` counts traces the paper's reward pays for but the monitor rejects;
- the returns: the sums over the world's decisions, up to and including the one that ended it,
  of every role's reward and of each of its named reward terms, read from the core's term
  values (``term_values``, the rows training and the bench read) under ``reward`` (a
  :class:`~scenarios.reward_spec.RewardSpec` or its text; default: the scenario's terms). Summed
  one decision at a time in float64, so the same seed gives the same bits
  (:meth:`EvalResult.episode_returns`). The reward judges nothing: the trajectories, and so
  every other number, do not depend on it.

Seeds: training worlds use small seeds; evaluations during training (and the choice of the best
policy) use ``EVAL_SEED + k``; the final, reported evaluation uses ``TEST_SEED + k``, never seen
before.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import scenarios
from scenarios.lateral import LANE_OFFSET, ROAD_POSITION, action_centres, steer_offsets
from tsc_core.evaluation.rewards import RewardError, paper_reward, paper_stage_values
from tsc_core.semantics.compiled import unpack_letters
from tsc_core.semantics.monitor import Status

EVAL_SEED = 1_000_000  #: validation seeds (evaluations during training, model selection)
TRAFFIC_SEED = 1_500_000  #: validation seeds of ``tscbench train --keep traffic`` (against the training drivers)
PROBE_SEED = 1_600_000  #: the seed of ``--keep traffic+probe``'s probe worlds (``Scenario.keep_probe``)
TEST_SEED = 2_000_000  #: held-out test seeds (the final evaluation and the reported numbers)


def success_charts(scenario: type, extra: Sequence[str] = ()) -> tuple[str, ...]:
    """The charts a success must complete: the scenario's rule charts, then ``extra`` (no repeats)."""
    rules = tuple(scenario.rule_charts)
    return rules + tuple(dict.fromkeys(c for c in extra if c not in rules))


@dataclass
class EvalResult:
    episodes: int
    completed: dict[str, np.ndarray]
    final: dict[str, np.ndarray]
    collision: np.ndarray
    offroad: np.ndarray
    blocked: np.ndarray
    end_time: np.ndarray
    paper_max: dict[str, np.ndarray] = field(default_factory=dict)
    term_names: dict[str, tuple[str, ...]] = field(default_factory=dict)  #: role -> its term names
    term_sums: dict[str, np.ndarray] = field(default_factory=dict)  #: role -> (n_terms, B) per-world sums
    return_sums: dict[str, np.ndarray] = field(default_factory=dict)  #: role -> (B,) per-world returns
    discounted_term_sums: dict[str, np.ndarray] = field(default_factory=dict)  #: as term_sums, discounted (``discount``)
    discounted_return_sums: dict[str, np.ndarray] = field(default_factory=dict)  #: as return_sums, discounted
    phantom_stops: np.ndarray | None = None  #: (B,) phantom stops of ``phantom_roles`` per world (None: not counted)
    caused: np.ndarray | None = None  #: (B,) with ``phantom_roles``: the world ended in an event one of them caused

    def success(self, charts: tuple[str, ...], final: bool = False) -> np.ndarray:
        """Completed every chart in ``charts`` with no collision, off-road or blocked-area event;
        ``final``: every chart's verdict on the whole trace is ``satisfied`` instead (a basic chart
        completed once and broken afterwards does not count)."""
        ok = ~(self.collision | self.offroad | self.blocked)
        for c in charts:
            ok &= (self.final[c] == "satisfied") if final else self.completed[c]
        return ok

    def summary(self, charts: tuple[str, ...]) -> dict[str, Any]:
        n = self.episodes
        out: dict[str, Any] = {
            "episodes": n,
            "success_rate": float(self.success(charts).mean()),
            "final_success_rate": float(self.success(charts, final=True).mean()),
            "collision_rate": float(self.collision.mean()),
            "offroad_rate": float(self.offroad.mean()),
            "blocked_rate": float(self.blocked.mean()),
            "mean_end_time_s": float(self.end_time.mean()),
        }
        for c in self.completed:
            out[f"{c}/completed_rate"] = float(self.completed[c].mean())
            for v in ("satisfied", "violated", "vacuous"):
                out[f"{c}/final_{v}"] = int(np.count_nonzero(self.final[c] == v))
        for c, pm in self.paper_max.items():
            out[f"{c}/paper_pays_rejected"] = int(np.count_nonzero((pm >= 1.0) & ~self.completed[c]))
        if self.phantom_stops is not None:
            out["phantom_stops"] = int(self.phantom_stops.sum())
            out["phantom_stop_worlds"] = int(np.count_nonzero(self.phantom_stops))
        return out

    def episode_returns(self) -> list[dict[str, dict]]:
        """Per world (in seed order): role -> ``{"return", "terms": {name: value}}`` (the shape of
        ``report.json``'s ``episodes[i].returns``, unrounded)."""
        return [{r: {"return": float(self.return_sums[r][b]),
                     "terms": {n: float(v) for n, v in zip(names, self.term_sums[r][:, b])}}
                 for r, names in self.term_names.items()} for b in range(self.episodes)]


def evaluate(
    scenario_id: str,
    policies: Mapping[str, Callable[[np.ndarray], np.ndarray]],
    drivers: Mapping[str, Any] | None = None,
    params: Mapping[str, Any] | None = None,
    episodes: int = 200,
    seed: int | Sequence[int] = EVAL_SEED,
    reward: Any = None,
    discount: float | None = None,
    progress: Callable[[int], None] | None = None,
    lane_offset: Sequence[str] = (),
    road_position: Sequence[str] = (),
    phantom_roles: Sequence[str] = (),
    at: Sequence[Mapping[str, float]] | None = None,
) -> EvalResult:
    """Roll out ``episodes`` seeded worlds; ``policies`` map role -> (obs (B, d) -> actions (B, 2));
    ``reward``: the reward spec whose returns are summed (default: the scenario's terms);
    ``seed``: world ``b`` gets ``seed + b``, or a sequence gives one seed per world;
    ``discount``: also sum the discounted returns, decision ``k`` (from 0) weighed by
    ``discount ** k`` (:attr:`EvalResult.discounted_term_sums` and ``discounted_return_sums``);
    ``progress``: called with 1 after every decision of the batch; ``lane_offset``: the roles whose
    policies output ``[accel, offset]`` (the lane-offset action, :mod:`scenarios.lateral`), steered
    here by its tracking law; ``road_position``: the same for the road-position action;
    ``phantom_roles``: count these roles' phantom stops per world (:attr:`EvalResult.phantom_stops`);
    ``at``: one point of the declared parameter space per world, replacing its drawn values (as
    ``tscbench run --at``; the world's draws still happen)."""
    cls = scenarios.get(scenario_id)
    roles = tuple(policies)
    core = scenarios.ScenarioCore(
        cls, episodes, cls.params_cls.from_kwargs(**dict(params or {})), drivers=drivers, external=roles,
        reward=reward,
    )
    core.reset(seed=seed)
    if at is not None:
        if len(at) != episodes:
            raise ValueError(f"evaluate: {len(at)} points for {episodes} worlds")
        seeds = [int(seed) + w for w in range(episodes)] if isinstance(seed, (int, np.integer)) else list(seed)
        for w, point in enumerate(at):
            core.reset(seed=[seeds[w]], mask=np.arange(episodes) == w, at=point)
    lateral = [(rows, action_centres(cls, amap, scenario_id)) for amap, rows in
               ((LANE_OFFSET, [roles.index(r) for r in lane_offset]), (ROAD_POSITION, [roles.index(r) for r in road_position]))
               if rows]
    B = episodes
    names = core.chart_names
    ever = {c: np.zeros(B, dtype=bool) for c in names}
    final = {c: np.full(B, "", dtype=object) for c in names}
    paper: dict[str, np.ndarray] = {}
    paper_charts = {}
    for c in names:
        try:
            paper_stage_values(core.compiled[c])
            paper_charts[c] = core.compiled[c]
            paper[c] = np.full(B, -np.inf)
        except RewardError:
            pass
    alive = np.ones(B, dtype=bool)
    collision = np.zeros(B, dtype=bool)
    offroad = np.zeros(B, dtype=bool)
    blocked = np.zeros(B, dtype=bool)
    end_time = np.zeros(B)
    term_sums = np.zeros_like(core.term_values)
    return_sums = np.zeros_like(core.reward_values)
    disc_terms = np.zeros_like(term_sums)
    disc_returns = np.zeros_like(return_sums)
    weight = 1.0  # discount ** decisions so far

    column = {c: k for k, c in enumerate(names)}

    def observe() -> None:
        status = core.monitors.status
        for k, c in enumerate(names):
            ever[c] |= alive & ((status[:, k] == Status.HOLDS) | (status[:, k] == Status.SATISFIED))
        for c, comp in paper_charts.items():
            # the views' values are the bits of the letter the core's monitors step on (bit i = the
            # chart's view i; tests/test_scenarios.py checks them against the chart's own evaluation)
            r = paper_reward(comp, unpack_letters(core.letters[:, column[c]], len(comp.views)))
            paper[c] = np.where(alive, np.maximum(paper[c], r), paper[c])

    trace = _Trace(core) if phantom_roles else None
    observe()
    while alive.any():
        acts = np.stack([np.asarray(policies[r](core.obs[r]), dtype=np.float64) for r in roles], axis=1) if roles else None
        for rows, centres in lateral:
            steer_offsets(core, acts, roles, rows, centres)
        res = core.step(acts)
        np.add(term_sums, core.term_values, out=term_sums, where=alive)  # worlds that ended stay as they were
        np.add(return_sums, core.reward_values, out=return_sums, where=alive)
        if discount is not None:
            np.add(disc_terms, weight * core.term_values, out=disc_terms, where=alive)
            np.add(disc_returns, weight * core.reward_values, out=disc_returns, where=alive)
            weight *= discount
        if progress is not None:
            progress(1)
        if trace is not None:
            trace.record(core, alive)
        observe()
        ended = alive & (res.terminated | res.truncated)
        if ended.any():
            verdicts = core.verdicts()
            for c in names:
                final[c][ended] = verdicts[c][ended]
            collision[ended] = core.collision.any(axis=1)[ended]
            offroad[ended] = core.offroad.any(axis=1)[ended]
            blocked[ended] = core.blocked.any(axis=1)[ended]
            end_time[ended] = core.t[ended]
            if trace is not None:
                trace.end(core, ended)
            alive &= ~ended
    completed = {}
    for c in names:
        comp = core.compiled[c]
        completed[c] = (final[c] == "satisfied") if comp.is_pc else ever[c]
    term_names = {r: core.term_names(r) for r in core.roles}
    disc = {} if discount is None else {
        "discounted_term_sums": {r: disc_terms[core.term_rows(r)] for r in core.roles},
        "discounted_return_sums": {r: disc_returns[core.role_index[r]] for r in core.roles}}
    return EvalResult(B, completed, {c: final[c].astype(str) for c in names}, collision, offroad, blocked, end_time, paper,
                      term_names, {r: term_sums[core.term_rows(r)] for r in core.roles},
                      {r: return_sums[core.role_index[r]] for r in core.roles}, **disc,
                      **({} if trace is None else trace.judge(cls, core, phantom_roles)))


def traffic_metrics(res: EvalResult, validation: Mapping[str, Any]) -> dict[str, float]:
    """``tscbench train --keep traffic``'s figures: ``res`` rolled out against the training drivers
    (counted with ``phantom_roles``), ``validation`` the summary of the same policies against the
    evaluation drivers (``episodes``, ``success_rate``). Counted are the phantom stops of the trained
    roles, the worlds that ended in a collision, off the road or in a blocked area that one of them
    caused (``caused_worlds``; ``failed_worlds`` counts every such end), and the validation worlds
    without a success; ``traffic_score`` is minus their sum: every stop, caused end and missed
    success weighs the same, so neither a policy that idles safely nor one that completes the script
    by driving through the traffic scores well."""
    if res.phantom_stops is None or res.caused is None:
        raise ValueError("traffic_metrics: the evaluation did not count phantom stops (phantom_roles)")
    stops, caused = int(res.phantom_stops.sum()), int(res.caused.sum())
    missed = int(round((1.0 - float(validation["success_rate"])) * int(validation["episodes"])))
    return {"traffic/phantom_stops": stops, "traffic/caused_worlds": caused,
            "traffic/failed_worlds": int(np.count_nonzero(res.collision | res.offroad | res.blocked)),
            "traffic/missed_successes": missed, "traffic_score": -float(stops + caused + missed)}


def probe_metrics(scenario_id: str, policies: Mapping[str, Callable[[np.ndarray], np.ndarray]],
                  params: Mapping[str, Any], episodes: int, seed: int = PROBE_SEED,
                  lateral: Mapping[str, Sequence[str]] | None = None,
                  traffic: Mapping[str, str] | None = None) -> dict[str, float]:
    """``tscbench train --keep traffic+probe``'s added figures: ``policies`` rolled out in the
    scenario's :attr:`~scenarios.declaration.Scenario.keep_probe` worlds (``episodes`` of them, drawn
    with ``seed``) at ``params`` (its spawn options off: the points place every car), counted as
    :func:`traffic_metrics` counts: the trained roles' phantom stops (``traffic/probe_stops``) and the
    worlds that one of them ended (``traffic/probe_caused``). ``traffic``: driver specs of roles
    counted the same way in place of policies (``experiments/probe_worlds.py --scripted``)."""
    cls = scenarios.get(scenario_id)
    if cls.keep_probe is None:
        raise ValueError(f"--keep traffic+probe: scenario {scenario_id} declares no keep_probe")
    specs, points = cls.keep_probe(episodes, seed)
    from scenarios.controller_spec import make_driver

    drivers = {r: make_driver(spec, scenario_id, r) for r, spec in {**specs, **dict(traffic or {})}.items()}
    setup = {k: v for k, v in params.items() if k not in ("spawn_blocking", "spawn_standing", "spawn_spread")}
    res = evaluate(scenario_id, policies, drivers, setup, episodes, seed=seed,
                   phantom_roles=(*policies, *(traffic or {})), at=points, **dict(lateral or {}))
    return {"traffic/probe_stops": int(res.phantom_stops.sum()), "traffic/probe_caused": int(res.caused.sum())}


class _Trace:
    """The vehicles' states once per decision, per world up to the decision that ended it."""

    FIELDS = ("x", "y", "heading", "v", "length", "width")

    def __init__(self, core: Any) -> None:
        self.rows = [{f: np.array(getattr(core.state, f)) for f in self.FIELDS}]
        self.t = [np.array(core.t, dtype=np.float64)]
        self.samples = np.ones(len(core.t), dtype=int)  # samples of each world so far
        self.events: dict[int, list[dict]] = {}  # world -> its ending events (the bench's event records)

    def record(self, core: Any, alive: np.ndarray) -> None:
        self.rows.append({f: np.array(getattr(core.state, f)) for f in self.FIELDS})
        self.t.append(np.array(core.t, dtype=np.float64))
        self.samples += alive  # the decision that ends a world is its last sample

    def end(self, core: Any, ended: np.ndarray) -> None:
        for b in np.flatnonzero(ended):
            evs = []
            for kind, flags in (("collision", core.collision), ("offroad", core.offroad), ("blocked_area", core.blocked)):
                ents = [r for j, r in enumerate(core.roles) if flags[b, j]]
                if ents:
                    evs.append({"t": float(core.t[b]), "kind": kind, "entities": ents})
            self.events[int(b)] = evs

    def judge(self, cls: type, core: Any, who: Sequence[str]) -> dict[str, np.ndarray]:
        """Per world the phantom stops of ``who`` and whether one of ``who`` caused an ending event,
        by the bench's rules (:func:`scenarios.blame.judge_episode`, which the bench uses too: blame by
        the RSS-style rule)."""
        from scenarios.blame import judge_episode, scenario_geometry
        from scenarios.safety import phantom_stops

        lanes, blocked = scenario_geometry(core.regions, cls.blocked_regions, cls.lanes)
        cols = {f: np.stack([r[f] for r in self.rows]) for f in self.FIELDS}  # (samples, B, vehicles)
        t = np.stack(self.t)
        stops = np.zeros(len(self.samples), dtype=int)
        caused = np.zeros(len(self.samples), dtype=bool)
        under_test = next((r for r in core.roles if r not in who), "")  # culprits other than it are "invalid"
        for b, m in enumerate(self.samples):
            states = {r: {f: cols[f][:m, b, j] for f in self.FIELDS} for j, r in enumerate(core.roles)}
            stops[b] = len(phantom_stops(states, t[:m, b], list(who), lanes, blocked))
            if self.events.get(b):
                judged = judge_episode(states, t[:m, b], self.events[b], under_test, lanes, blocked)
                caused[b] = any(e["caused_by"] in who for e in judged["invalid_reasons"] + judged["event_violations"])
        return {"phantom_stops": stops, "caused": caused}
