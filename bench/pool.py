"""Many bench episodes at once: a pool of spawned worker processes, or Ray tasks.

:func:`bench.run.run_episodes` decides where episodes run and hands them here with the runner
class (:class:`bench.run.EpisodeRunner`, passed in, so this module imports nothing from the
bench) and the cell's run plan (:class:`bench.plan.RunPlan`, resolved and checked once in the
main process, pickled to the workers). Each worker builds one runner from it at start and runs
episodes by number; the caller's ``finished`` gets every record as it arrives. Ctrl-C belongs to the main process: it stops the
workers with SIGTERM, which kills a worker's controller process group (:func:`stop_pool`).
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable
from typing import Any

__all__ = ["run_pool", "run_ray", "stop_pool"]

_WORKER: Any = None  #: the worker process's runner (one per process)


def _init_worker(factory: Callable[[Any], Any], cfg: Any) -> None:
    import atexit
    import signal

    global _WORKER
    # the main process owns Ctrl-C; it stops a worker with SIGTERM, which kills its controller's group
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_terminated)
    _WORKER = factory(cfg)
    atexit.register(_close_worker)


def _worker_terminated(signum: int, frame: Any) -> None:
    kill = getattr(getattr(_WORKER, "controller", None), "kill_group_now", None)
    if kill is not None:
        kill()
    os._exit(128 + signum)


def _suppress_os():
    return contextlib.suppress(OSError, ValueError, AttributeError)


def stop_pool(pool: Any) -> None:
    """Cancel what has not started and stop the workers now (SIGTERM, then SIGKILL)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with _suppress_os():
            p.terminate()
    deadline = time.monotonic() + 3.0
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
        if p.is_alive():
            with _suppress_os():
                p.kill()
            p.join(1.0)


def _run_in_worker(k: int):
    assert _WORKER is not None
    return _WORKER.run(k)


def _close_worker() -> None:
    if _WORKER is not None:
        _WORKER.close()


def run_pool(factory: Callable[[Any], Any], cfg: Any, ks: list[int], finished: Callable[[Any], None],
             workers: int) -> None:
    """Episodes ``ks`` in ``workers`` spawned processes, each with one ``factory(cfg)`` runner (``cfg``: the plan)."""
    import concurrent.futures as cf
    import multiprocessing as mp

    pool = cf.ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_init_worker,
                                  initargs=(factory, cfg))
    try:
        futures = [pool.submit(_run_in_worker, k) for k in ks]
        for fut in cf.as_completed(futures):
            finished(fut.result())
    except BaseException:  # Ctrl-C, SIGTERM, a failed write: do not wait for the queued episodes
        stop_pool(pool)
        raise
    pool.shutdown()


def _ray_chunk(factory: Callable[[Any], Any], cfg: Any, ks: list[int]):
    runner = factory(cfg)
    try:
        return [runner.run(k) for k in ks]
    finally:
        runner.close()


def run_ray(factory: Callable[[Any], Any], cfg: Any, ks: list[int], finished: Callable[[Any], None],
            address: str) -> None:
    """Episodes ``ks`` as Ray tasks of a few episodes each (``address`` "" starts a local Ray).
    Raises ModuleNotFoundError when Ray is not installed, bench.falsify.ray_eval.RayAddressError when
    Ray cannot start or connect there."""
    import ray

    started = not ray.is_initialized()
    if started:
        try:
            ray.init(address=address or None, include_dashboard=False, log_to_driver=False)
        except (ConnectionError, ValueError, RuntimeError, TimeoutError) as exc:  # e.g. auto with no cluster
            from bench.falsify.ray_eval import RayAddressError

            raise RayAddressError(f"--ray {address!r}: cannot connect to a Ray cluster there: {exc}") from None
    try:
        remote = ray.remote(_ray_chunk)
        size = max(1, len(ks) // (4 * max(1, int(ray.available_resources().get("CPU", 1)))))
        chunks = [ks[i : i + size] for i in range(0, len(ks), size)]
        pending = {remote.remote(factory, cfg, c): c for c in chunks}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                for rec in ray.get(ref):
                    finished(rec)
                pending.pop(ref)
    finally:
        if started:
            ray.shutdown()
