"""Bench episodes in lockstep: ``K`` episodes of one configuration at a time, interleaved.

``tscbench run --lockstep K`` (:func:`run_lockstep`): ``K`` episode runners
(:class:`bench.run.EpisodeRunner`, each with its own single-world scenario core and its own
controller instance: for ``exec:`` its own program) run one episode each. They take turns: a
runner steps its episode until it has written its program's ``step`` message
(:meth:`bench.run.EpisodeRunner.episode` yields there), then the next runner goes on, and when
its turn comes again it reads the answer its program had all that time to compute. So the
programs think while the bench steps the other episodes (on another core) and the bench rarely
waits for an answer; an in-process controller never yields, so its episodes run one after the
other as with ``K = 1``. A runner whose episode ends (time limit, an event, a fault) takes the
next episode of the queue.

Bit for bit. Every record is the one :meth:`bench.run.EpisodeRunner.run` gives for the same
episode (report.json is the same apart from times; ``tests/test_lockstep.py``): each episode runs
on its own single-world core with the same code as a sequential run; the runners share nothing
that changes during an episode (each has its own copy of the traffic's drivers).

(Before stop 32 the K episodes ran in one batched core, ``ScenarioCore(batch_size=K)``. That is
bit for bit too, but at K = 8 its numpy step cost more than eight single-world steps on Python
floats, so it never paid: docs/results.md, "Bench speed (issue 24), stop 32". :func:`stacked_act`
is the row-exact batched forward pass it used.)

What a controller must do for that: answer each episode from that episode's messages only (the
protocol's ``reset`` starts afresh). A controller that carries state from one episode into the
next sees a different sequence of episodes per instance here than the one instance of a
sequential run does.

Used by :func:`bench.run.run_episodes` when ``BenchConfig.lockstep > 1`` and the episodes run
in this process (``--workers 1``, no Ray): ``tscbench run``, the cells of a sweep (cell by cell),
and ``tscbench falsify --lockstep K`` (:func:`evaluate_lockstep`: a batch's points that share
their Params values).
"""

from __future__ import annotations

import copy
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import replace
from typing import Any

import numpy as np

__all__ = ["DEFAULT_LOCKSTEP", "LockstepRunner", "StackedPolicyDriver", "evaluate_lockstep", "run_lockstep", "stacked_act"]

DEFAULT_LOCKSTEP = 1
"""``--lockstep``'s default (chosen by measurement: ``scripts/bench_bench.py``, docs/results.md)."""


def stacked_act(policy: Any, obs: np.ndarray) -> np.ndarray:
    """:meth:`agents.policy.NumpyPolicy.act` of ``(K, n_obs)`` observations, each row bit for bit
    the ``(1, n_obs)`` result: the layers multiply ``(K, 1, d)`` stacks (one single-row product per
    row inside numpy's matmul loop) instead of one ``(K, d)`` matrix."""
    from agents.policy import ZERO_CENTRED, to_vehicle_action

    h = (np.asarray(obs, dtype=np.float64) * policy.inv_scale)[:, None, :]
    last = len(policy.layers) - 1
    for i, (w, b) in enumerate(policy.layers):
        h = np.matmul(h, w)
        np.add(h, b, out=h)
        if i < last:
            np.maximum(h, 0.0, out=h)
    loc = h[:, 0, : len(policy.low)]
    if policy.meta.action_map in ZERO_CENTRED:
        return to_vehicle_action(np.tanh(loc), policy.low, policy.high)
    return policy.low + (np.tanh(loc) + 1.0) * 0.5 * (policy.high - policy.low)


class StackedPolicyDriver:
    """A :class:`agents.policy_drivers.PolicyDriver` whose batched forward pass is :func:`stacked_act`."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.name = inner.name

    def act_batch(self, core: Any, role: str) -> np.ndarray:
        inner = self.inner
        act = stacked_act(inner.policy, core.obs[role])
        if inner.lane_offset:
            inner.law(core).steer(core, role, act)
        return act


def own_drivers(drivers: Any) -> dict:
    """Copies of the traffic's drivers for another runner (a shield's counters, a driver's state of
    its own), sharing their numpy policies: read-only weights and scratch buffers that each call
    fills before it reads them (one copy of the weights stays in the cache for every runner)."""
    from agents.policy import NumpyPolicy

    memo: dict = {}
    seen, todo = set(), list(dict(drivers).values())
    while todo:  # the policies inside the drivers and their wrappers (a shield around a policy driver)
        obj = todo.pop()
        if id(obj) in seen or not hasattr(obj, "__dict__"):
            continue
        seen.add(id(obj))
        if isinstance(obj, NumpyPolicy):
            memo[id(obj)] = obj
            continue
        todo.extend(v for v in vars(obj).values() if hasattr(v, "__dict__") and not isinstance(v, type))
    return copy.deepcopy(dict(drivers), memo)


class LockstepRunner:
    """Runs episodes of one bench configuration ``K`` at a time, interleaved (the module docstring);
    :meth:`run_many` gives each record as it finishes. ``factory``: :class:`bench.run.EpisodeRunner`
    (or a function of the configuration giving one: the first runner, with the controller under test
    planning built), ``make``: :func:`bench.config.make_controller` (kept for the callers; the other
    runners make their controllers from the plan)."""

    def __init__(self, cfg: Any, K: int, factory: Callable[[Any], Any], make: Callable[..., Any] | None = None) -> None:
        if int(K) < 1:
            raise ValueError(f"lockstep K must be >= 1, got {K!r}")
        self.K = K = int(K)
        base = factory(cfg)  # an EpisodeRunner; the others are built from its plan
        self.cfg, self.role = cfg, base.role
        self.runners = [base]
        try:
            for _ in range(K - 1):  # own drivers: a shield's counters, a driver's state are the runner's own
                plan = replace(base.plan, drivers=own_drivers(base.plan.drivers))
                self.runners.append(type(base)(plan))
        except BaseException:
            self.close()
            raise

    @property
    def core(self) -> Any:
        """The first runner's core (its compiled charts are every runner's)."""
        return self.runners[0].core

    def close(self) -> None:
        for r in self.runners:
            r.close()

    def kill_group_now(self) -> None:
        for r in self.runners:
            kill = getattr(r.controller, "kill_group_now", None)
            if kill is not None:
                kill()

    def run_many(self, items: Iterable[tuple], finished: Callable[..., None], tagged: bool = False) -> None:
        """Episodes ``(k, at)`` (episode ``k``: seed ``cfg.seed + k``; ``at`` as in
        :meth:`bench.run.EpisodeRunner.run`, None: ``cfg.at``); ``finished(record)`` for each,
        in the order they end. ``tagged``: items ``(k, at, tag)``, and ``finished(record, tag,
        atom_record)`` (the episode's :class:`tsc_core.recorded.AtomRecord`, valid during the call)."""
        queue = deque(tuple(it) + (None,) * (3 - len(it)) for it in items)
        turns: deque = deque()  # [runner, its episode's generator, tag]
        for r in self.runners:
            if queue:
                k, at, tag = queue.popleft()
                turns.append([r, r.episode(k, at), tag])
        while turns:
            turn = turns.popleft()
            try:
                next(turn[1])  # up to its program's next step message (or the episode's end)
            except StopIteration as end:
                r = turn[0]
                if tagged:
                    finished(end.value, turn[2], r._rec)
                else:
                    finished(end.value)
                if not queue:
                    continue
                k, at, tag = queue.popleft()
                turn[1:] = [r.episode(k, at), tag]
            turns.append(turn)


def run_lockstep(cfg: Any, ks: list[int], finished: Callable[[Any], None], factory: Callable[[Any], Any],
                 make: Callable[..., Any], K: int | None = None) -> None:
    """Episodes ``ks`` of ``cfg`` in lockstep (``K``: default ``cfg.lockstep``); ``finished`` gets each
    record as it ends (not in episode order); ``factory``, ``make``: as for :class:`LockstepRunner`."""
    K = min(int(K or cfg.lockstep), len(ks)) or 1
    runner = LockstepRunner(cfg, K, factory, make)
    try:
        runner.run_many([(k, None) for k in ks], finished)
    finally:
        runner.close()


def evaluate_lockstep(runners: Any, points: list, charts: tuple, outcome: Callable[..., dict], factory: Callable[[Any], Any],
                      make: Callable[..., Any]) -> list[dict]:
    """``tscbench falsify``'s batch of ``points`` in lockstep, in the order of ``points``: the points that
    share their Params values (``runners``: :class:`bench.falsify.evaluator.Runners`) run interleaved (a runner per episode slot),
    kept between batches; ``outcome``: :func:`bench.falsify.evaluator.outcome` (each episode's result, the same
    as :func:`bench.falsify.evaluator.evaluate` gives one at a time)."""
    groups: dict[tuple, list] = {}
    for i, p in enumerate(points):
        pp, at = runners.split(p)
        groups.setdefault(tuple(sorted(pp.items())), []).append((i, pp, at))
    out: list[dict | None] = [None] * len(points)
    for key, items in groups.items():
        K = min(int(runners.bcfg.lockstep), len(items))
        held = getattr(runners, "lockstep", None)
        if held is None or held[0] != (key, K):
            if held is not None:
                runners.lockstep = None
                held[1].close()
            pp = items[0][1]
            cfg = runners.bcfg if not pp else replace(runners.bcfg, params={**runners.bcfg.params, **pp})
            held = runners.lockstep = ((key, K), LockstepRunner(cfg, K, factory, make))
        lr = held[1]

        def done(rec: Any, tag: int, atom_rec: Any, lr: LockstepRunner = lr) -> None:
            out[tag] = outcome(rec, atom_rec.atom_cache(), lr.core.compiled, charts, time.perf_counter() - rec.wall_s)

        lr.run_many([(0, at, i) for i, _, at in items], done, tagged=True)
    return out  # type: ignore[return-value]
