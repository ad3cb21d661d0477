"""``tscbench falsify --ray [ADDRESS]``: each ask/tell batch evaluated by Ray actors.

:mod:`bench.pool` runs ``tscbench run``'s episodes as Ray tasks that each build a runner for a
chunk of episodes; a falsify search instead asks for many small batches, one after the other, so
here each Ray worker is an *actor* that builds its :class:`bench.falsify.search.Runners` once (the
controller under test started once, as in a ``--workers`` process) and evaluates points until the
search ends. A batch's points go to the actors as they become free; the results come back in the
batch's order, so the search, the journal and ``falsify.json`` are those of ``--workers 1`` (each
evaluation is episode 0 of its own point, whichever process runs it).

``ADDRESS``: nothing (``--ray`` alone) starts a local Ray instance for the run and stops it at the
end; ``auto`` or ``local`` are Ray's own words; ``HOST:PORT`` or ``ray://HOST:PORT`` connect to a
running cluster, whose workers must import the same tscbench and reach the controller's files.
:func:`check_address` refuses a malformed address, one where nothing answers, or one where a server
that is not Ray (no gRPC) listens, in seconds and before any work (exit status 2; ``tscbench run
--ray`` uses it too). The Ray code stays in this module: nothing imports Ray unless ``--ray`` is given.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from agents.ray_address import CONNECT_TIMEOUT_S, RayAddressError, check_address, check_ray_option  # noqa: F401  (the bench's callers name them here)

__all__ = ["RayAddressError", "RayEvaluator", "check_address", "check_ray_option"]

CLOSE_TIMEOUT_S = 10.0
"""How long the actors get to stop their controllers at the end before they are killed."""


class _Worker:
    """One Ray actor: the runners of the bench configuration, kept across batches."""

    def __init__(self, factory: Any, bcfg: Any, param_names: Sequence[str]) -> None:
        self.runners = factory(bcfg, param_names)  # bench.falsify.search.Runners (passed in: no import circle)

    def evaluate(self, point: Mapping[str, Any], charts: Sequence[str]) -> dict:
        return self.runners.evaluate(point, charts)

    def close(self) -> None:
        self.runners.close()


class RayEvaluator:
    """Evaluates batches of points on Ray actors, each holding one ``factory(bcfg, param_names)``
    (:class:`bench.falsify.search.Runners`), at most one per CPU of the cluster and no more
    than a batch needs; ``address`` as for ``--ray`` (raises RayAddressError when Ray cannot be
    reached there or is not installed)."""

    def __init__(self, factory: Any, bcfg: Any, charts: Sequence[str], address: str, param_names: Sequence[str] = ()) -> None:
        try:
            import ray
        except ModuleNotFoundError as exc:
            if exc.name != "ray":
                raise
            raise RayAddressError("--ray needs Ray: pip install 'tscbench[ray]'") from None
        self.ray, self.factory, self.bcfg = ray, factory, bcfg
        self.charts, self.names = tuple(charts), tuple(param_names)
        self.started = not ray.is_initialized()
        if self.started:
            try:
                ray.init(address=address or None, include_dashboard=False, log_to_driver=False)
            except (ConnectionError, ValueError, RuntimeError, TimeoutError) as exc:
                raise RayAddressError(f"--ray {address!r}: cannot connect to a Ray cluster there: {exc}") from None
        self.cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.actors: list[Any] = []

    def _grow(self, n: int) -> None:
        remote = self.ray.remote(num_cpus=1)(_Worker)
        while len(self.actors) < min(n, self.cpus):
            self.actors.append(remote.remote(self.factory, self.bcfg, self.names))

    def __call__(self, points: Sequence[Mapping[str, Any]]) -> list[dict]:
        ray = self.ray
        self._grow(len(points))
        results: list[dict | None] = [None] * len(points)
        todo = list(range(len(points)))[::-1]
        running: dict[Any, tuple[int, Any]] = {}  # ref -> (point index, actor)
        free = list(self.actors)
        while todo or running:
            while todo and free:
                i, actor = todo.pop(), free.pop()
                running[actor.evaluate.remote(points[i], self.charts)] = (i, actor)
            ready, _ = ray.wait(list(running), num_returns=1)
            for ref in ready:
                i, actor = running.pop(ref)
                results[i] = ray.get(ref)
                free.append(actor)
        return results  # type: ignore[return-value]

    def close(self) -> None:
        ray = self.ray
        if self.actors:
            try:  # let each actor stop its controller (an exec: program's process group) first
                ray.get([a.close.remote() for a in self.actors], timeout=CLOSE_TIMEOUT_S)
            except Exception:  # noqa: BLE001 - a dead or stuck actor is killed below
                pass
            for a in self.actors:
                try:
                    ray.kill(a)
                except Exception:  # noqa: BLE001
                    pass
            self.actors = []
        if self.started:
            self.started = False
            ray.shutdown()
