"""Bench episodes in lockstep: ``K`` episodes of one configuration in one batched core.

``tscbench run --lockstep K`` (:func:`run_lockstep`): the scenario core runs ``K`` worlds
(:class:`scenarios.base.ScenarioCore` with ``batch_size = K``), one episode in each, and every
decision is one core step for all of them. Each world has its own controller instance (for
``exec:`` its own program), and a step first writes every program's ``step`` message and then
reads every answer (:meth:`scenarios.exec_controller.ExecController.send_step` / ``read_step``),
so the programs think at the same time; in-process controllers are called in between. A world
whose episode ends (time limit, an event, a controller fault) is respawned with the next episode
of the queue by a masked reset, so episodes of different lengths keep the batch full.

Bit for bit. Every record equals the one :meth:`bench.run.EpisodeRunner.run` gives for the
same episode (report.json is the same apart from times; ``tests/test_lockstep.py``):

- the core's batched step computes each world with the same operations as the single-world step
  (elementwise numpy; ``tests/test_single_world.py`` pins the two paths together);
- a matrix product is not row-independent in BLAS (a ``(K, d) @ (d, h)`` product can differ in
  the last bit from ``K`` products ``(1, d) @ (d, h)``), so the checkpoint traffic's forward pass
  here multiplies the stacked ``(K, 1, d)`` rows (:class:`StackedPolicyDriver`): numpy runs the
  single-row kernel once per row, in one call, the same numbers as :meth:`agents.policy.NumpyPolicy.act_one`;
- a ``builtin:`` controller under test is its driver's ``act_batch`` on the core (all worlds in one
  call, :class:`_BatchedRows`), still behind its :class:`~scenarios.python_controller.PythonController`
  (clipping, faults).

What a controller must do for that: answer each episode from that episode's messages only (the
protocol's ``reset`` starts afresh). A controller that carries state from one episode into the
next sees a different sequence of episodes per instance here than the one instance of a
sequential run does.

Used by :func:`bench.run.run_episodes` when ``BenchConfig.lockstep > 1`` and the episodes run
in this process (``--workers 1``, no Ray): ``tscbench run``, the cells of a sweep (each cell on its
own core: Params are one per core, so cells that differ in a Params value cannot share one), and
``tscbench falsify --lockstep K`` (:meth:`bench.falsify.evaluator.Runners.evaluate_batch`: a batch's
points that share their Params values; a searched Params field such as ``works_x`` makes most points a
group of one). The core is the one the configuration's plan built ``K`` wide (:func:`bench.plan.plan_run`'s
``width``); this module builds none. A batch of fewer than ``K`` episodes (a falsify group of one, the
last batch of a run) runs on the same core: the surplus worlds idle (reset with the batch, stepped with
zero actions, never read), so one core serves batches of every size.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np

__all__ = ["DEFAULT_LOCKSTEP", "LockstepRunner", "StackedPolicyDriver", "run_lockstep", "stacked_act"]

DEFAULT_LOCKSTEP = 1
"""``--lockstep``'s default (chosen by measurement: ``scripts/bench_bench.py``, docs/results.md)."""


def stacked_act(policy: Any, obs: np.ndarray) -> np.ndarray:
    """:meth:`agents.policy.NumpyPolicy.act` of ``(K, n_obs)`` observations, each row bit for bit
    the ``(1, n_obs)`` result: the layers multiply ``(K, 1, d)`` stacks (one single-row product per
    row inside numpy's matmul loop) instead of one ``(K, d)`` matrix."""
    from agents.policy import ZERO_CENTRED, to_vehicle_action

    h = (np.asarray(obs, dtype=np.float64) * policy.inv_scale)[:, None, :]
    if policy.obs_clip is not None:
        np.clip(h, -policy.obs_clip, policy.obs_clip, out=h)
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


def row_exact(driver: Any) -> Any:
    """``driver`` for a batched core whose worlds equal single-world runs bit for bit: a policy's
    forward pass stacked per row (also inside a shield); scripted drivers as they are."""
    import copy

    from agents.policy_drivers import PolicyDriver
    from agents.shield import ShieldedDriver

    if isinstance(driver, PolicyDriver):
        return StackedPolicyDriver(driver)
    if isinstance(driver, ShieldedDriver):
        out = copy.copy(driver)
        out.driver = row_exact(driver.driver)
        return out
    return driver


class _BatchedRows:
    """A ``builtin:`` controller's driver on every world of the core at once, computed once per step."""

    def __init__(self, driver: Any, core: Any, role: str) -> None:
        self.driver, self.core, self.role = driver, core, role
        self.rows: np.ndarray | None = None

    def row(self, b: int) -> np.ndarray:
        if self.rows is None:
            self.rows = np.asarray(self.driver.act_batch(self.core, self.role), dtype=np.float64)
        return self.rows[b].copy()


class _RowController:
    """The object a ``builtin:`` slot's PythonController calls: world ``b``'s row."""

    def __init__(self, rows: _BatchedRows, b: int) -> None:
        self.rows, self.b = rows, b

    def act(self, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        return self.rows.row(self.b)


class _Slot:
    """One world of the batch and the episode running in it."""

    def __init__(self, b: int, controller: Any, rec: Any, returns: Any, cap: int, N: int) -> None:
        self.b, self.controller, self.rec, self.returns = b, controller, rec, returns
        self.hist = np.zeros((cap, 4, N))
        self.times = np.zeros(cap)
        self.started = False
        self.k: int | None = None  # the episode's index in the queue (None: idle)

    def begin(self, k: int, seed: int, number: int, point: dict, info_base: dict, wall0: float) -> None:
        self.k, self.seed, self.number, self.point, self.info_base, self.wall0 = k, seed, number, point, info_base, wall0
        self.events: list[dict] = []
        self.n = 1
        self.reason = "time_limit"


class LockstepRunner:
    """Runs episodes of one bench configuration ``K`` at a time in one batched core (``K``
    controller instances); :meth:`run_many` gives each record as it finishes, of any number of
    episodes (fewer than ``K``: the other worlds idle). ``factory``: :class:`bench.run.EpisodeRunner`
    of a plan ``K`` worlds wide (its core is the one stepped here), ``make``: :func:`bench.config.make_controller`
    (passed in, as to :mod:`bench.pool`: this module imports nothing from the bench)."""

    def __init__(self, cfg: Any, K: int, factory: Callable[[Any], Any], make: Callable[..., Any]) -> None:
        from tsc_core.evaluation.recorded import AtomRecord

        if int(K) < 1:
            raise ValueError(f"lockstep K must be >= 1, got {K!r}")
        self.K = K = int(K)
        base = self.base = factory(cfg)  # an EpisodeRunner: the configuration's tables; its controller is slot 0's
        EpisodeReturns = type(base.returns)  # (passed in, like the runner: this module imports nothing of the bench)
        self.cfg, self.role, self.params = cfg, base.role, base.params
        # the runner's core, planned K wide (bench.plan.plan_run's width): the one core of this configuration
        core = self.core = base.core
        if core.batch_size != K:
            base.close()
            raise ValueError(f"a lockstep runner of {K} worlds needs a core planned {K} wide, got {core.batch_size}"
                             " (bench.plan.plan_run(cfg, width=K))")
        N, cap = len(core.roles), core.max_steps + 1
        controllers = [base.controller] + [make(cfg.controller, cfg.scenario, base.role, cfg.step_timeout)
                                           for _ in range(K - 1)]
        self.rows = self._bind_rows(controllers)
        self.slots = [_Slot(b, c, AtomRecord(core.atoms, len(core.chart_names), cap), _WorldReturns(EpisodeReturns(core)),
                            cap, N) for b, c in enumerate(controllers)]
        self._actions = np.zeros((K, 1, 2))

    def _bind_rows(self, controllers: list) -> _BatchedRows | None:
        from scenarios.drivers import DriverController

        target = getattr(controllers[0], "target", None)
        if not isinstance(target, DriverController):
            return None
        rows = _BatchedRows(target.driver, self.core, self.role)
        for b, c in enumerate(controllers):
            c.target = _RowController(rows, b)
        return rows

    def close(self) -> None:
        for s in self.slots:
            s.controller.close()

    def kill_group_now(self) -> None:
        for s in self.slots:
            kill = getattr(s.controller, "kill_group_now", None)
            if kill is not None:
                kill()

    # -- episodes -------------------------------------------------------------------------------

    def _begin(self, slot: _Slot, k: int, at: Mapping[str, Any] | None, reset: bool) -> None:
        cfg, core, b = self.cfg, self.core, slot.b
        wall0 = time.perf_counter()
        if not slot.started:
            slot.controller.start(self.base.hello)
            slot.started = True
        seed = cfg.seed + k
        if reset:
            mask = np.zeros(self.K, dtype=bool)
            mask[b] = True
            core.reset(seed=[seed], mask=mask, at=dict(cfg.at if at is None else at) or None)
        number = cfg.episode_offset + k
        point = {**core.points[b], "episode_time": float(self.params.episode_time), **self.base.param_point}
        info_base = {"episode": number, "seed": seed, "role": self.role, "dt": core.dt, "roles": core.roles,
                     "regions": core.regions, "params": self.params}
        slot.begin(k, seed, number, point, info_base, wall0)
        slot.controller.reset({**info_base, "t": 0.0, "state": core.world_state(b)})
        slot.hist[0] = core._buf[b, :4]
        slot.rec.clear()
        slot.rec.add(core.atom_values[b], core.margins[b], core.letters[b])
        slot.returns.reset()
        slot.ob = core.observation(self.role, b)

    def _finish(self, slot: _Slot) -> Any:
        rec = self.base.finish(slot.number, slot.seed, slot.point, slot.hist, slot.times, slot.n, slot.rec, slot.returns,
                               slot.events, slot.reason, slot.wall0, controller=slot.controller, b=slot.b)
        slot.k = None
        return rec

    def run_many(self, items: Iterable[tuple], finished: Callable[..., None], tagged: bool = False) -> None:
        """Episodes ``(k, at)`` (episode ``k``: seed ``cfg.seed + k``; ``at`` as in
        :meth:`bench.run.EpisodeRunner.run`, None: ``cfg.at``); ``finished(record)`` for each,
        in the order they end. ``tagged``: items ``(k, at, tag)``, and ``finished(record, tag,
        atom_record)`` (the episode's :class:`tsc_core.evaluation.recorded.AtomRecord`, valid during the call)."""
        queue = deque(tuple(it) + (None,) * (3 - len(it)) for it in items)
        core, role = self.core, self.role
        first = [queue.popleft() for _ in range(min(self.K, len(queue)))]
        if not first:
            return
        cfg = self.cfg
        seeds = [cfg.seed + k for k, _, _ in first] + [cfg.seed] * (self.K - len(first))  # idle worlds: any valid spawn
        at0 = first[0][1]
        core.reset(seed=seeds, at=dict(cfg.at if at0 is None else at0) or None)
        for slot, (k, at, tag) in zip(self.slots, first):
            slot.tag = tag
            self._begin(slot, k, at, reset=at != at0)

        def done(s: _Slot) -> None:
            rec = self._finish(s)
            if tagged:
                finished(rec, s.tag, s.rec)
            else:
                finished(rec)

        actions = self._actions
        while True:
            active = [s for s in self.slots if s.k is not None]
            if not active:
                return
            if self.rows is not None:
                self.rows.rows = None
            asked = []
            for s in active:  # every program's step first ...
                c = s.controller
                info = {**s.info_base, "t": float(core.t[s.b]), "state": core.world_state(s.b)}
                send = getattr(c, "send_step", None)
                if send is None:
                    s.action = c.act(s.ob, info)
                elif send(s.ob, info):
                    asked.append(s)
                else:
                    s.action = c.fallback
            for s in asked:  # ... then every answer
                s.action = s.controller.read_step()
            ended = []  # respawned after the step (which also steps their worlds: results unread)
            for s in active:
                if getattr(s.controller, "faulted", False):
                    s.reason = "fault"
                    done(s)
                    ended.append(s)
                else:
                    actions[s.b] = np.asarray(s.action, dtype=np.float64).reshape(1, 2)
            res = core.step(actions)
            for s in active:
                if s.k is None:
                    continue
                b = s.b
                s.returns.add_world(core, b)
                s.ob = core.observation(role, b)
                s.hist[s.n] = core._buf[b, :4]
                s.rec.add(core.atom_values[b], core.margins[b], core.letters[b])
                s.times[s.n] = core.t[b]
                s.n += 1
                s.events.extend(self.base._events(core, b))
                if res.terminated[b]:
                    now = round(float(core.t[b]), 6)
                    s.reason = next((e["kind"] for e in s.events if e["t"] == now), "terminated")
                    if core.out_of_bounds[b] and s.reason == "terminated":
                        s.reason = "out_of_bounds"
                elif not res.truncated[b]:
                    continue
                done(s)
                ended.append(s)
            for s in ended:
                if queue:
                    k, at, s.tag = queue.popleft()
                    self._begin(s, k, at, reset=True)
                else:
                    actions[s.b] = 0.0  # an idle world keeps stepping (its results are not read)


class _WorldReturns:
    """:class:`bench.reward.EpisodeReturns` of world ``b`` of a batched core."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def reset(self) -> None:
        self.inner.reset()

    def add_world(self, core: Any, b: int) -> None:
        r = self.inner
        r.terms += core.term_values[:, b]
        r.returns += core.reward_values[r.index, b]

    def as_dict(self) -> dict[str, dict]:
        return self.inner.as_dict()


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
