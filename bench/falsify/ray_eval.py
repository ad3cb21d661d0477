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

import socket
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["RayAddressError", "RayEvaluator", "check_address", "check_ray_option"]

CONNECT_TIMEOUT_S = 5.0
"""How long :func:`check_address` waits for the cluster's port to accept, and then to answer."""
CLOSE_TIMEOUT_S = 10.0
"""How long the actors get to stop their controllers at the end before they are killed."""


class RayAddressError(ValueError):
    """A ``--ray`` address that is malformed or where nothing answers, or no Ray (a usage error, exit 2)."""


def check_address(address: str) -> None:
    """Refuse a ``--ray`` address that cannot name a Ray cluster (RayAddressError naming the option,
    the address and the reason), in at most about 2 x :data:`CONNECT_TIMEOUT_S`: the port must
    accept a connection, and answer the HTTP/2 connection preface with a SETTINGS frame, as every
    gRPC server does (a Ray head's GCS and a Ray Client server are gRPC servers). Ray's own
    ``ray.init`` retries an address where nothing answers, or where a server that is not Ray
    listens, for minutes; this check answers in seconds."""
    if address in ("", "auto", "local"):
        return
    what = f"--ray {address!r}"
    hostport = address[len("ray://"):] if address.startswith("ray://") else address
    host, sep, port_text = hostport.rpartition(":")
    host = host.strip("[]")  # [::1]:6379
    if not sep or not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise RayAddressError(f"{what}: expected HOST:PORT, ray://HOST:PORT, auto, local, or no address"
                              " (a local Ray instance for this run)")
    hint = "; start one with `ray start --head`, or give --ray alone for a local instance"
    try:
        with socket.create_connection((host, int(port_text)), timeout=CONNECT_TIMEOUT_S) as conn:
            reply = _preface_reply(conn)
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        if isinstance(exc, socket.timeout):
            reason = f"no answer within {CONNECT_TIMEOUT_S:g} s"
        raise RayAddressError(f"{what}: no Ray cluster answers at {host}:{port_text} ({reason}){hint}") from None
    if reply is not None:
        raise RayAddressError(f"{what}: the server at {host}:{port_text} is not a Ray cluster ({reply}){hint}")


_H2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])  # + an empty SETTINGS frame
"""The HTTP/2 client connection preface (RFC 9113 sec. 3.4) and an empty SETTINGS frame."""


def _preface_reply(conn: socket.socket) -> str | None:
    """None when the server answers the HTTP/2 preface with a SETTINGS frame (frame type 4, stream 0)
    within :data:`CONNECT_TIMEOUT_S`, else what it did instead."""
    conn.settimeout(CONNECT_TIMEOUT_S)
    try:
        conn.sendall(_H2_PREFACE)
        head = b""
        while len(head) < 9:  # a frame header: length (3), type (1), flags (1), stream (4)
            chunk = conn.recv(9 - len(head))
            if not chunk:
                return "it closed the connection without an HTTP/2 (gRPC) answer"
            head += chunk
    except TimeoutError:
        return f"no HTTP/2 (gRPC) answer within {CONNECT_TIMEOUT_S:g} s"
    except OSError as exc:
        return f"the connection failed: {exc.strerror or type(exc).__name__}"
    if head[3] != 4 or head[5:9] != bytes(4):
        return f"its first bytes {head[:9]!r} are not an HTTP/2 SETTINGS frame"
    return None


def check_ray_option(address: str | None) -> None:
    """``--ray [ADDRESS]`` of ``run`` and ``falsify``, checked before any work: Ray installed, and
    :func:`check_address` (RayAddressError, exit status 2). None (no ``--ray``) passes."""
    if address is None:
        return
    import importlib.util

    if importlib.util.find_spec("ray") is None:
        raise RayAddressError("--ray needs Ray: pip install 'tscbench[ray]'")
    check_address(address)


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
