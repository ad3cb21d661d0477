"""A ``--ray ADDRESS`` checked in seconds, before any work (``train``, ``run``, ``falsify``).

Ray's own ``ray.init`` retries an address where nothing answers, or where a server that is not Ray
listens, for minutes; :func:`check_address` answers in seconds (a usage error, exit status 2). It
lives here, beside the training's collectors, so that training does not import the bench (the bench
may use agents' shared option checks: ``bench.falsify.ray_eval`` and ``bench.pool`` call it).
"""

from __future__ import annotations

import socket

__all__ = ["CONNECT_TIMEOUT_S", "RayAddressError", "check_address", "check_ray_option"]

CONNECT_TIMEOUT_S = 5.0
"""How long :func:`check_address` waits for the cluster's port to accept, and then to answer."""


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
