"""``--ray ADDRESS`` of ``tscbench run`` and ``tscbench falsify`` (issues 22, 25): an address where no
Ray cluster answers is refused in seconds with exit status 2, naming the option and the address.

Ray's own ``ray.init`` retried ``run --ray 127.0.0.1:1`` for over 120 s and then ended as an
internal error. :func:`agents.ray_address.check_address` probes the port first: it must accept
a connection and answer the HTTP/2 preface with a SETTINGS frame, as a Ray head's GCS (a gRPC
server) does. The servers here are small sockets in this process: no Ray is started.
"""

from __future__ import annotations

import socket
import threading
import time

import pytest

import agents.ray_address as ray_eval  # check_address lives in agents (training must not import the bench)
from tscbench.cli import main

RUN = ["run", "zipper_v1", "--controller", "builtin:compliant", "--agents", "builtin", "--episodes", "1", "--quiet"]
FALSIFY = ["falsify", "zipper_v1", "--controller", "builtin:compliant", "--agents", "builtin", "--budget", "2",
           "--popsize", "2", "--method", "random", "--quiet"]


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Server:
    """A listener on 127.0.0.1 whose connections get ``reply`` after the first bytes (None: silence;
    b"": the connection is closed)."""

    def __init__(self, reply: bytes | None) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.reply, self.conns = reply, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self) -> None:
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(conn)
            if self.reply is not None:
                try:
                    conn.recv(64)
                    conn.sendall(self.reply)
                    if not self.reply:
                        conn.close()
                except OSError:
                    pass

    def close(self) -> None:
        self.sock.close()
        for c in self.conns:
            c.close()


@pytest.fixture
def server(request):
    s = _Server(request.param)
    yield s
    s.close()


@pytest.fixture(autouse=True)
def short_timeout(monkeypatch):
    monkeypatch.setattr(ray_eval, "CONNECT_TIMEOUT_S", 0.5)


SETTINGS = bytes([0, 0, 0, 4, 0, 0, 0, 0, 0])  # an empty HTTP/2 SETTINGS frame, as a gRPC server sends first


@pytest.mark.parametrize("server", [SETTINGS, SETTINGS + bytes([0, 0, 0, 4, 1, 0, 0, 0, 0])], indirect=True)
def test_a_grpc_server_passes_the_probe(server):
    ray_eval.check_address(f"127.0.0.1:{server.port}")
    ray_eval.check_address(f"ray://127.0.0.1:{server.port}")


@pytest.mark.parametrize("server, words", [
    (None, "is not a Ray cluster (no HTTP/2 (gRPC) answer within 0.5 s)"),
    (b"HTTP/1.1 400 Bad Request\r\n\r\n", "are not an HTTP/2 SETTINGS frame"),
    (b"", "closed the connection without an HTTP/2 (gRPC) answer"),
], indirect=["server"])
def test_a_server_that_is_not_ray_is_refused_in_seconds(server, words):
    t0 = time.monotonic()
    with pytest.raises(ray_eval.RayAddressError) as err:
        ray_eval.check_address(f"127.0.0.1:{server.port}")
    assert time.monotonic() - t0 < 30  # a bound on the probe (2 x 0.5 s here), not a timing claim
    assert str(err.value).startswith(f"--ray '127.0.0.1:{server.port}': the server at 127.0.0.1:{server.port}")
    assert words in str(err.value), err.value


@pytest.mark.parametrize("command", [RUN, FALSIFY], ids=["run", "falsify"])
def test_run_and_falsify_refuse_a_dead_address_with_exit_2(tmp_path, capsys, command):
    port = _closed_port()
    out = tmp_path / "o"
    assert main([*command, "--out", str(out), "--ray", f"127.0.0.1:{port}"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"tscbench {command[0]}: --ray '127.0.0.1:{port}': no Ray cluster answers at 127.0.0.1:{port}")
    assert not out.exists()


@pytest.mark.parametrize("server", [None], indirect=True)
@pytest.mark.parametrize("command", [RUN, FALSIFY], ids=["run", "falsify"])
def test_run_and_falsify_refuse_a_silent_port_with_exit_2(tmp_path, capsys, server, command):
    out = tmp_path / "o"
    assert main([*command, "--out", str(out), "--ray", f"127.0.0.1:{server.port}"]) == 2
    err = capsys.readouterr().err
    assert f"--ray '127.0.0.1:{server.port}': the server at 127.0.0.1:{server.port} is not a Ray cluster" in err, err
    assert not out.exists()


@pytest.mark.parametrize("command", [RUN, FALSIFY], ids=["run", "falsify"])
def test_run_and_falsify_without_ray_installed_say_so(tmp_path, capsys, monkeypatch, command):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    assert main([*command, "--out", str(tmp_path / "o"), "--ray"]) == 2
    assert "--ray needs Ray: pip install 'tscbench[ray]'" in capsys.readouterr().err


def test_run_refuses_a_malformed_address(tmp_path, capsys):
    assert main([*RUN, "--out", str(tmp_path / "o"), "--ray", "nonsense"]) == 2
    assert "--ray 'nonsense': expected HOST:PORT, ray://HOST:PORT, auto, local" in capsys.readouterr().err


TRAIN = ["train", "overtaking_v0", "--steps", "640", "--num-envs", "2"]


@pytest.mark.parametrize("server", [None], indirect=True)
def test_train_refuses_a_dead_or_silent_address_with_exit_2_before_any_work(tmp_path, capsys, server):
    """Stop 32: ``train --ray ADDRESS`` went to ray.init, which retries a dead address for minutes."""
    for address, words in ((f"127.0.0.1:{_closed_port()}", "no Ray cluster answers at 127.0.0.1:"),
                           (f"127.0.0.1:{server.port}", "is not a Ray cluster (no HTTP/2 (gRPC) answer"),
                           ("nonsense", "expected HOST:PORT, ray://HOST:PORT, auto, local")):
        out = tmp_path / "t"
        assert main([*TRAIN, "--out", str(out), "--ray", address]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"tscbench train: --ray {address!r}: "), err
        assert words in err, err
        assert not out.exists()
