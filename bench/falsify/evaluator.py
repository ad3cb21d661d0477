"""The evaluations of a falsify search (:mod:`bench.falsify.search`): one bench episode per point.

:class:`Runners` holds the :class:`bench.run.EpisodeRunner` of a bench configuration for a point's
Params values (``--range`` on a Params field rebuilds it when they change); :func:`evaluate` runs one
episode at a point and :func:`outcome` turns its record into the result the search reads (the
outcome, verdicts, robustness, per-atom robustness, failure mode, and the record of a counterexample).
:class:`Evaluator` evaluates a batch of points in this process (in lock step when ``--lockstep``
asks, :mod:`bench.lockstep`), in ``--workers`` spawned processes (one :class:`Runners` each) or on Ray
actors (:mod:`bench.falsify.ray_eval`); every way gives the same results in the same order.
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
    rebuilt (its controller restarted) when a point asks for other params."""

    def __init__(self, bcfg, param_names: Sequence[str]) -> None:
        self.bcfg, self.names = bcfg, frozenset(param_names)
        self.key: tuple | None = None
        self.runner = None
        self.get({})  # validates the configuration here, where errors reach the user

    def split(self, point: Mapping[str, Any]) -> tuple[dict, dict]:
        return ({k: v for k, v in point.items() if k in self.names},
                {k: v for k, v in point.items() if k not in self.names})

    def get(self, pp: Mapping[str, Any]):
        from bench.config import BenchConfig
        from bench.run import EpisodeRunner

        key = tuple(sorted(pp.items()))
        if self.runner is None or key != self.key:
            self.close()
            cfg = self.bcfg if not pp else BenchConfig(**{**self.bcfg.__dict__, "params": {**self.bcfg.params, **pp}})
            self.runner, self.key = EpisodeRunner(cfg), key
        return self.runner

    def evaluate(self, point: Mapping[str, Any], charts: Sequence[str]) -> dict:
        pp, at = self.split(point)
        return evaluate(self.get(pp), at, charts)

    def close(self) -> None:
        if self.runner is not None:
            self.runner.close()
            self.runner = None
        held = getattr(self, "lockstep", None)  # bench.lockstep.evaluate_lockstep's runner
        if held is not None:
            self.lockstep = None
            held[1].close()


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
                 ray: str | None = None) -> None:
        self.charts = tuple(charts)
        self.pool = None
        self.runners: Runners | None = Runners(bcfg, param_names)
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
        if self.pool is None and self.runners.bcfg.lockstep > 1 and len(points) > 1:
            from bench.config import make_controller
            from bench.lockstep import evaluate_lockstep
            from bench.run import EpisodeRunner

            return evaluate_lockstep(self.runners, points, self.charts, outcome, EpisodeRunner, make_controller)
        if self.pool is None:
            return [self.runners.evaluate(p, self.charts) for p in points]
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
