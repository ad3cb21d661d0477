"""Line I/O with deadlines on a child program's pipes (:class:`scenarios.exec_controller.ExecController`'s).

The protocol and the faults are the controller's; this module owns the bytes:

- :class:`PipeLines`: writes a line to the child's stdin and reads one from its stdout, each
  before a deadline, never blocking past it, never keeping a line longer than
  ``max_line_bytes``, and noticing the child's exit while a grandchild still holds the pipes
  (polled every :data:`EXIT_POLL_S`). It raises :class:`Gone` (the child closed the pipe or
  exited), :class:`Late` (the deadline passed) or :class:`TooLong` (a line over the limit).
- :class:`StderrTail`: drains the child's stderr in a daemon thread, keeping the last
  :data:`STDERR_TAIL_BYTES` bytes for fault messages.

Standard library only.
"""

from __future__ import annotations

import contextlib
import os
import selectors
import threading
import time
from typing import Any

__all__ = ["EXIT_POLL_S", "STDERR_TAIL_BYTES", "Gone", "Late", "PipeLines", "StderrTail", "TooLong"]

STDERR_TAIL_BYTES = 8192
"""How much of a child's stderr is kept (the most recent bytes)."""
EXIT_POLL_S = 0.05
"""While waiting for an answer, how often the bench checks whether the program has exited [s]
(a program can exit while a grandchild still holds its stdout open, so no end of file comes)."""


class StderrTail:
    """Drains a pipe in a daemon thread, keeping only the last ``limit`` bytes.

    The thread owns the stream and closes it at end of file (when every process holding the
    pipe's write end has exited): nobody else closes it, so its descriptor number cannot be
    reused under a blocked read.
    """

    def __init__(self, stream: Any, limit: int = STDERR_TAIL_BYTES) -> None:
        self._buf = bytearray()
        self._limit = limit
        self._lock = threading.Lock()
        self._stream = stream
        self._thread = threading.Thread(target=self._run, name="controller-stderr", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        fd = self._stream.fileno()
        try:
            while True:
                chunk = os.read(fd, 4096)
                if not chunk:
                    return
                with self._lock:
                    self._buf += chunk
                    if len(self._buf) > self._limit:
                        del self._buf[: len(self._buf) - self._limit]
        except OSError:
            return
        finally:
            with contextlib.suppress(Exception):
                self._stream.close()

    def join(self, timeout: float) -> None:
        self._thread.join(timeout)

    def text(self) -> str:
        with self._lock:
            return self._buf.decode("utf-8", "replace")

    def last_lines(self, n: int = 10) -> str:
        lines = self.text().rstrip("\n").splitlines()
        return "\n".join(lines[-n:])


class Gone(Exception):
    """The child closed stdout / stdin (exited, or is exiting)."""


class Late(Exception):
    """The deadline passed."""


class TooLong(Exception):
    """A line longer than the limit."""


class PipeLines:
    """The line I/O of a controller of a child process (a mixin: the class sets ``_proc``, the
    :class:`subprocess.Popen` with non-blocking stdin and stdout, ``_outbuf``, a ``bytearray`` of
    stdout read but not yet taken, ``_rsel``, None or the ``(stdout fd, read selector)`` it keeps
    and closes, and ``max_line_bytes``)."""

    _proc: Any
    _outbuf: bytearray
    _rsel: tuple[int, selectors.BaseSelector] | None
    max_line_bytes: int

    def _write(self, data: bytes, deadline: float) -> None:
        assert self._proc is not None and self._proc.stdin is not None
        fd = self._proc.stdin.fileno()
        try:  # mostly the pipe has room for the whole line: no selector needed
            n = os.write(fd, data)
        except BlockingIOError:
            n = 0
        except (OSError, ValueError) as exc:  # BrokenPipeError: the program is gone
            raise Gone from exc
        if n == len(data):
            return
        view = memoryview(data)[n:]
        with selectors.DefaultSelector() as sel:
            sel.register(fd, selectors.EVENT_WRITE)
            while view:
                try:
                    n = os.write(fd, view)
                    view = view[n:]
                    continue
                except BlockingIOError:
                    pass
                except (OSError, ValueError) as exc:  # BrokenPipeError: the program is gone
                    raise Gone from exc
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise Late
                if not sel.select(min(remaining, EXIT_POLL_S)) and self._proc.poll() is not None:
                    raise Gone  # exited; a grandchild holds stdin open and does not read

    def _fill(self, timeout: float) -> None:
        """Read what is available on stdout into the buffer, waiting at most ``timeout``."""
        assert self._proc is not None and self._proc.stdout is not None
        proc = self._proc
        fd = proc.stdout.fileno()
        if timeout <= 0.0:  # a look only: read what is there without a selector
            try:
                chunk = os.read(fd, 65536)
            except BlockingIOError:
                if proc.poll() is not None:  # exited, while a grandchild may hold stdout open
                    raise Gone from None
                raise Late from None
            except OSError as exc:
                raise Gone from exc
            self._take(chunk, fd)
            return
        try:  # the answer is often there already (lockstep, the traffic asked ahead): no selector needed
            chunk = os.read(fd, 65536)
        except BlockingIOError:
            pass
        except OSError as exc:
            raise Gone from exc
        else:
            self._take(chunk, fd)
            return
        end = time.monotonic() + timeout
        rsel = self._rsel
        if rsel is None or rsel[0] != fd:  # one read selector per program (closed by _kill)
            if rsel is not None:
                rsel[1].close()
            sel = selectors.DefaultSelector()
            sel.register(fd, selectors.EVENT_READ)
            rsel = self._rsel = (fd, sel)
        sel = rsel[1]
        while True:
            remaining = end - time.monotonic()
            if sel.select(min(max(remaining, 0.0), EXIT_POLL_S)):
                break
            if proc.poll() is not None:  # exited, while a grandchild may hold stdout open
                raise Gone
            if remaining <= 0:
                raise Late
        try:
            chunk = os.read(fd, 65536)
        except BlockingIOError:
            return
        except OSError as exc:
            raise Gone from exc
        self._take(chunk, fd)

    def _peek(self) -> None:
        """Take what is already waiting on stdout, if anything: :meth:`_fill` with no wait, quietly
        (nothing there, a closed pipe or an overlong line raise nothing here; the next read meets
        them), and without its exit check, so a look costs one ``read``."""
        assert self._proc is not None and self._proc.stdout is not None
        fd = self._proc.stdout.fileno()
        try:
            chunk = os.read(fd, 65536)
        except OSError:  # BlockingIOError: nothing there
            return
        try:
            self._take(chunk, fd)
        except (Gone, TooLong):
            pass

    def _take(self, chunk: bytes, fd: int) -> None:
        """Keep ``chunk`` (read from ``fd``: end of file when empty) and what else is there, up to a
        complete line (a flooding child cannot keep us here)."""
        while True:
            if not chunk:
                raise Gone
            self._outbuf += chunk
            if b"\n" in chunk:
                return
            if len(self._outbuf) > self.max_line_bytes:
                raise TooLong
            try:
                chunk = os.read(fd, 65536)
            except BlockingIOError:
                return
            except OSError as exc:
                raise Gone from exc

    def _readline_raw(self, deadline: float) -> bytes:
        """One line from stdout (without the newline) before ``deadline``; raises on failure."""
        while True:
            i = self._outbuf.find(b"\n")
            if i >= 0:
                if i > self.max_line_bytes:
                    raise TooLong
                line = bytes(self._outbuf[:i])
                del self._outbuf[: i + 1]
                return line.rstrip(b"\r")
            if len(self._outbuf) > self.max_line_bytes:
                raise TooLong
            try:
                self._fill(deadline - time.monotonic())
            except Gone:
                if b"\n" in self._outbuf:
                    continue
                raise
