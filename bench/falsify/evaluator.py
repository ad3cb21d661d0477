"""The evaluations of a falsify search (:mod:`bench.falsify.search`): one bench episode per point.

:class:`Runners` holds the :class:`bench.run.EpisodeRunner` of a bench configuration for a point's
Params values (``--range`` on a Params field rebuilds it when they change); :func:`evaluate` runs one
episode at a point and :func:`outcome` turns its record into the result the search reads (the
outcome, verdicts, robustness, per-atom robustness, failure mode, and the record of a counterexample).
:class:`Evaluator` evaluates a batch of points in this process (in lock step when ``--lockstep``
asks, :mod:`bench.lockstep`), in ``--workers`` spawned processes (one :class:`Runners` each) or on Ray
actors (:mod:`bench.falsify.ray_eval`); every way gives the same results in the same order.

One core per process (issue 23): with ``--lockstep K`` the :class:`Runners` holds one
:class:`bench.lockstep.LockstepRunner` on the one core its plan builds ``min(K, batch)`` worlds wide;
every batch runs on it, a single point or a group smaller than the core included (the surplus
worlds idle). A searched Params field needs a core per value (Params are one per core), as it needs
a runner per value one at a time; such a group's core is only as wide as the group.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

from bench.falsify.outputs import failure_mode

__all__ = ["Evaluator", "Runners", "evaluate", "outcome"]


class Runners:
    """The episode runner of a bench configuration for a point's ``param`` values (Params fields
    such as ``episode_time`` or the zipper's ``works_x``): one :class:`bench.run.EpisodeRunner`,
    rebuilt (its controller restarted) when a point asks for other params. ``width`` > 1
    (``--lockstep``): one :class:`bench.lockstep.LockstepRunner` instead, its core that many worlds
    wide, which runs every batch (:meth:`evaluate_batch`)."""

    def __init__(self, bcfg, param_names: Sequence[str], width: int = 1) -> None:
        self.bcfg, self.names = bcfg, frozenset(param_names)
        self.width = max(1, int(width))
        self.key: tuple | None = None
        self.runner = None
        # validates the configuration here, where errors reach the user (with a searched Params field
        # on a one-world core: every point then asks for a core of its own values)
        self.get({}, 1 if self.names else None)

    def split(self, point: Mapping[str, Any]) -> tuple[dict, dict]:
        return ({k: v for k, v in point.items() if k in self.names},
                {k: v for k, v in point.items() if k not in self.names})

    def get(self, pp: Mapping[str, Any], n: int | None = None):
        """The runner of Params values ``pp``: built when they differ from the held one's (or, in
        lock step, when the held core is narrower than ``min(width, n)``, the worlds ``n`` points need)."""
        from bench.config import BenchConfig
        from bench.run import EpisodeRunner

        key = tuple(sorted(pp.items()))
        width = self.width if n is None else max(1, min(self.width, int(n)))
        if self.runner is None or key != self.key or (self.width > 1 and self.runner.K < width):
            self.close()
            cfg = self.bcfg if not pp else BenchConfig(**{**self.bcfg.__dict__, "params": {**self.bcfg.params, **pp}})
            if self.width > 1:
                from bench.config import make_controller
                from bench.lockstep import LockstepRunner

                self.runner = LockstepRunner(cfg, width, lambda c: EpisodeRunner(c, width=width), make_controller)
            else:
                self.runner = EpisodeRunner(cfg)
            self.key = key
        return self.runner

    def evaluate(self, point: Mapping[str, Any], charts: Sequence[str]) -> dict:
        if self.width > 1:
            return self.evaluate_batch([point], charts)[0]
        pp, at = self.split(point)
        return evaluate(self.get(pp), at, charts)

    def evaluate_batch(self, points: Sequence[Mapping[str, Any]], charts: Sequence[str]) -> list[dict]:
        """The results of ``points``, in their order: one at a time, or in lock step (``width`` > 1)
        the points that share their Params values together on the held core (:mod:`bench.lockstep`;
        each result the same as :func:`evaluate` gives)."""
        if self.width == 1:
            return [self.evaluate(p, charts) for p in points]
        groups: dict[tuple, list] = {}
        for i, p in enumerate(points):
            pp, at = self.split(p)
            groups.setdefault(tuple(sorted(pp.items())), []).append((i, pp, at))
        out: list[dict | None] = [None] * len(points)
        for items in groups.values():
            lr = self.get(items[0][1], len(items))

            def done(rec: Any, tag: int, atom_rec: Any, lr: Any = lr) -> None:
                out[tag] = outcome(rec, atom_rec.atom_cache(), lr.core.compiled, charts, time.perf_counter() - rec.wall_s)

            lr.run_many([(0, at, i) for i, _, at in items], done, tagged=True)
        return out  # type: ignore[return-value]

    def close(self) -> None:
        if self.runner is not None:
            self.runner.close()
            self.runner = None


_RUNNERS: Runners | None = None


def _init_worker(bcfg, param_names) -> None:
    import atexit
    import signal

    global _RUNNERS
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _RUNNERS = Runners(bcfg, param_names)
    atexit.register(_RUNNERS.close)


def evaluate(runner, at: Mapping[str, Any], charts: Sequence[str], keep_record: bool = True) -> dict:
    """One episode at ``at``: outcome, verdicts, robustness, per-atom robustness (the selected
    charts'), wall time, and the record when it is a counterexample."""
    t0 = time.perf_counter()
    rec = runner.run(0, at=at)
    return outcome(rec, runner._rec.atom_cache(), runner.core.compiled, charts, t0, keep_record)


def outcome(rec, cache: Mapping, compiled: Mapping, charts: Sequence[str], t0: float, keep_record: bool = True) -> dict:
    """:func:`evaluate`'s result from the episode's record and atom cache (``t0``: when it started)."""
    from bench.falsify.objective import atom_robustness

    atoms = {c: atom_robustness(compiled[c], cache) for c in charts}
    violated = [c for c in charts if rec.charts[c].verdict == "violated"]
    valid = not rec.faults and not rec.invalid
    cx = valid and (bool(violated) or bool(rec.event_violations))
    failed = {c: (rec.explanations.get(c) or {}) for c in violated}
    out = {
        "point": dict(rec.point or {}),
        "outcome": "faulted" if rec.faults else ("invalid" if rec.invalid else ("counterexample" if cx else "compliant")),
        "valid": valid,
        "counterexample": cx,
        "verdicts": {c: rec.charts[c].verdict for c in charts},
        "robustness": {c: float(rec.charts[c].robustness) for c in charts},
        "atoms": atoms,
        "violated": violated,
        "signature": sorted([f"{c}:{','.join(nd.get('node', '') for nd in failed[c].get('nodes', []))}" for c in violated]
                            + [f"event:{e.get('kind')}" for e in rec.event_violations]),
        "mode": failure_mode(failed, rec.event_violations),
        "invalid_reasons": [dict(r) for r in rec.invalid_reasons],
        "event_violations": [dict(r) for r in rec.event_violations],
        "faults": [dict(f) for f in rec.faults],
        "terminated_reason": rec.terminated_reason,
        "wall_s": time.perf_counter() - t0,
    }
    if cx and keep_record:
        out["record"] = rec
    return out


def _eval_in_worker(at: Mapping[str, Any], charts: Sequence[str]) -> dict:
    return _RUNNERS.evaluate(at, charts)


class Evaluator:
    """Evaluates batches of points, in this process, in ``workers`` processes or on Ray (``ray``: an
    address as for ``--ray``, :mod:`bench.falsify.ray_eval`); ``param_names``: the searched Params
    fields (each point's values of them pick the runner, :class:`Runners`)."""

    def __init__(self, bcfg, charts: Sequence[str], workers: int, param_names: Sequence[str] = (),
                 ray: str | None = None, batch: int | None = None) -> None:
        self.charts = tuple(charts)
        self.pool = None
        # --lockstep K (one process): one core min(K, batch) worlds wide (batch: the largest batch asked)
        width = min(int(bcfg.lockstep), int(batch or bcfg.lockstep)) if ray is None and workers <= 1 else 1
        self.runners: Runners | None = Runners(bcfg, param_names, width)
        if ray is not None:
            self.runners.close()
            self.runners = None
            from bench.falsify.ray_eval import RayEvaluator

            self.pool = RayEvaluator(Runners, bcfg, charts, ray, param_names)  # RayAddressError: exit 2
        elif workers > 1:
            import concurrent.futures as cf
            import multiprocessing as mp

            self.runners.close()
            self.runners = None
            self.pool = cf.ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_init_worker,
                                               initargs=(bcfg, tuple(param_names)))

    def __call__(self, points: Sequence[Mapping[str, Any]]) -> list[dict]:
        if self.pool is None:
            return self.runners.evaluate_batch(points, self.charts)
        if not hasattr(self.pool, "submit"):  # bench.falsify.ray_eval.RayEvaluator
            return self.pool(points)
        futures = [self.pool.submit(_eval_in_worker, p, self.charts) for p in points]
        return [f.result() for f in futures]

    def close(self) -> None:
        if self.runners is not None:
            self.runners.close()
        if self.pool is not None:
            from bench.pool import stop_pool

            self.pool.close() if not hasattr(self.pool, "submit") else stop_pool(self.pool)
