"""``exec:COMMAND``: a controller program run as a child process, spoken to over pipes.

:class:`ExecController` runs any program speaking protocol version
:data:`~scenarios.protocol.PROTOCOL_VERSION` (:mod:`scenarios.protocol`, ``docs/protocol.md``) and
records its misbehaviour as faults (:mod:`scenarios.faults`).

Safe by default
---------------
The controller under test is untrusted. The bench never uses a shell, never blocks longer
than a timeout (hello: ``hello_timeout``, default 10 s; each step: ``step_timeout``,
default 1 s), never reads a line longer than ``max_line_bytes`` (default 64 KiB), drains the
child's stderr continuously into a bounded buffer (last 8 KiB, quoted in fault messages),
and kills the child's whole process group (:mod:`scenarios.process`) when it misbehaves, at every
restart and at :meth:`ExecController.close`, whether or not the program itself is still alive:
a grandchild left holding the pipes is killed with it, and the program's exit is noticed even
while such a grandchild keeps the pipes open (a non-zero exit is then a ``crash``).

The bytes on the pipes (deadlines, the line limit, the stderr tail) are :mod:`scenarios.pipe_io`'s;
this module speaks the protocol over them and records the faults. Standard library and numpy
only (no torch).
"""

from __future__ import annotations

import contextlib
import json
import os
import selectors
import shlex
import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .controllers import ControllerSpecError
from .faults import FaultRecorder, _short
from .pipe_io import Gone, Late, PipeLines, StderrTail, TooLong
from .process import kill_group
from .protocol import PROTOCOL_VERSION, encode_message, encode_plain

__all__ = ["CLOSE_GRACE_S", "ExecController"]

CLOSE_GRACE_S = 1.0
"""How long :meth:`ExecController.close` waits for the program to exit after ``close`` [s]."""


class ExecController(FaultRecorder, PipeLines):
    """A program speaking the ``exec:`` protocol on stdin/stdout (``docs/protocol.md``).

    Args:
        command: the program and its arguments, a string split with :func:`shlex.split`
            (never given to a shell) or a list.
        step_timeout: how long the bench waits for each step's answer [s].
        hello_timeout: how long the bench waits for ``ready`` after ``hello`` [s].
        max_line_bytes: the longest accepted answer line, newline excluded [bytes].
        cwd: working directory of the program (default: the bench's).
        env: environment of the program (default: the bench's, plus ``PYTHONUNBUFFERED=1``).

    See the module docstring for the fault semantics and the fallback action.
    """

    def __init__(
        self,
        command: str | Sequence[str],
        *,
        step_timeout: float = 1.0,
        hello_timeout: float = 10.0,
        max_line_bytes: int = 65536,
        cwd: str | os.PathLike[str] | None = None,
        env: Mapping[str, str] | None = None,
    ) -> None:
        super().__init__()
        if isinstance(command, str):
            try:
                argv = shlex.split(command)
            except ValueError as exc:
                raise ControllerSpecError(f"cannot split command {command!r}: {exc}") from None
        else:
            argv = [str(a) for a in command]
        if not argv:
            raise ControllerSpecError("empty controller command")
        if not (step_timeout > 0 and hello_timeout > 0 and max_line_bytes > 0):
            raise ValueError("step_timeout, hello_timeout and max_line_bytes must be positive")
        self.argv: list[str] = argv
        self.step_timeout = float(step_timeout)
        self.hello_timeout = float(hello_timeout)
        self.max_line_bytes = int(max_line_bytes)
        self.cwd = cwd
        if env is None:
            env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.env = dict(env)
        self.restarts: int = 0
        """How many times the program was started after the first start."""
        self._hello: dict[str, Any] | None = None
        self._proc: subprocess.Popen[bytes] | None = None
        self._stderr: StderrTail | None = None
        self._outbuf = bytearray()
        self._t = 0.0
        self._rsel: tuple[int, selectors.BaseSelector] | None = None  # (stdout fd, its read selector)
        self._asked = (0.0, 0.0)  # the deadline and time of the step send_step wrote

    # -- public -------------------------------------------------------------------------
    @property
    def alive(self) -> bool:
        """Is the program running?"""
        return self._proc is not None and self._proc.poll() is None

    def stderr_tail(self) -> str:
        """The last (at most 8 KiB of) stderr of the current or last program."""
        return "" if self._stderr is None else self._stderr.text()

    def start(self, hello: Mapping[str, Any]) -> bool:
        """Spawn the program, send ``hello`` and wait for ``ready``; True when it is ready.

        ``hello`` is the message of :func:`make_hello` (``type`` and ``protocol`` are filled
        in when missing). A failure is a ``start_failed`` fault of the next episode.
        """
        msg = {"type": "hello", "protocol": PROTOCOL_VERSION, **hello}
        self._hello = msg
        self._set_bounds(msg)
        return self._spawn(t=0.0)

    def reset(self, info: Mapping[str, Any]) -> None:
        """Begin an episode (``info``: ``episode``, ``seed``): restart if needed, send ``reset``."""
        if self._hello is None:
            raise RuntimeError("ExecController.reset() before start()")
        was_faulted = self.faulted  # the previous episode's
        if self._proc is not None and not was_faulted and self._proc.poll() is not None:
            # the program exited between episodes: say so in the new episode
            self._in_episode = False
            self._record(0.0, *self._exit_fault("between episodes"))
        self._begin_episode(info)
        self._t = 0.0
        if self.faulted:  # a failed start or an exit between episodes: fallback for this episode
            self._kill()
            return
        if was_faulted or not self.alive:
            self.restarts += 1
            if not self._spawn(t=0.0):
                return
        msg = {"type": "reset", "episode": info.get("episode"), "seed": info.get("seed")}
        self._send(msg, time.monotonic() + self.step_timeout)

    def act(self, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        """Send ``step`` and return the program's action (clipped), or the fallback after a fault."""
        return self.read_step() if self.send_step(observation, info) else self.fallback

    def send_step(self, observation: Any, info: Mapping[str, Any]) -> bool:
        """The first half of :meth:`act`: write the ``step`` message; True when an answer is to be
        read (:meth:`read_step`), False when the fallback action applies (a fault, now or before).
        :mod:`bench.lockstep` writes every program's step before it reads any answer."""
        t = float(info.get("t", self._t))
        self._t = t
        if self.faulted or not self._in_episode or self._proc is None:
            return False
        deadline = time.monotonic() + self.step_timeout
        self._peek()  # anything already waiting on stdout was not asked for
        if b"\n" in self._outbuf:
            line = bytes(self._outbuf.split(b"\n", 1)[0])
            self._fault(t, "malformed", f"unsolicited line on stdout: {_short(line)}")
            return False
        msg = {
            "type": "step",
            "episode": info.get("episode", self.episode),
            "t": t,
            "observation": observation.tolist() if isinstance(observation, np.ndarray) else observation,
            "state": info.get("state", {}),
        }
        if not self._send(encode_plain(msg), deadline):  # (the bench's keys are str: encode_message's bytes)
            return False
        self._asked = (deadline, t)
        return True

    def read_step(self) -> np.ndarray:
        """The second half of :meth:`act`: the answer to the step :meth:`send_step` wrote (before its
        deadline), clipped, or the fallback after a fault."""
        deadline, t = self._asked
        line = self._read_line(deadline, t, "step")
        if line is None:
            return self.fallback
        try:
            answer = json.loads(line)
        except (ValueError, RecursionError) as exc:  # UnicodeDecodeError is a ValueError
            self._fault(t, "malformed", f"not JSON ({exc}): {_short(line)}")
            return self.fallback
        if not isinstance(answer, dict):
            self._fault(t, "malformed", f"not a JSON object: {_short(line)}")
            return self.fallback
        action = self._check_action(answer.get("action"), t)
        if action is None:
            self._kill()
            return self.fallback
        return action

    def end(self, episode: int, verdicts: Mapping[str, Any]) -> None:
        """Send ``end`` (best effort; a program that died is noticed at the next reset)."""
        if self._in_episode and not self.faulted and self.alive:
            self._send({"type": "end", "episode": episode, "verdicts": verdicts},
                       time.monotonic() + self.step_timeout, quiet=True)
        self._in_episode = False

    def close(self) -> None:
        """Send ``close``, wait up to 1 s for the program to exit, then kill it; never raises."""
        try:
            self._in_episode = False
            proc = self._proc
            if proc is None:
                return
            if proc.poll() is None:
                self._send({"type": "close"}, time.monotonic() + CLOSE_GRACE_S, quiet=True)
                with contextlib.suppress(OSError):
                    proc.stdin.close()  # type: ignore[union-attr]
                try:
                    proc.wait(CLOSE_GRACE_S)
                except subprocess.TimeoutExpired:
                    pass
            self._kill()
        except Exception:  # noqa: BLE001 - close must never raise
            with contextlib.suppress(Exception):
                self._kill()

    def kill_group_now(self) -> None:
        """SIGKILL the program's process group, nothing else (safe in a signal handler)."""
        proc = self._proc
        if proc is not None:
            kill_group(proc.pid)

    def __enter__(self) -> ExecController:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self._kill()

    # -- process --------------------------------------------------------------------------
    def _spawn(self, t: float) -> bool:
        self._kill()
        self._outbuf = bytearray()
        try:
            self._proc = subprocess.Popen(
                self.argv,
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                bufsize=0,
                cwd=self.cwd,
                env=self.env,
                start_new_session=(os.name == "posix"),  # its own process group, killed as one
            )
        except (OSError, ValueError) as exc:
            self._proc = None
            self._record(t, "start_failed", f"cannot run {self.argv!r}: {exc}")
            return False
        self._stderr = StderrTail(self._proc.stderr)
        os.set_blocking(self._proc.stdout.fileno(), False)  # type: ignore[union-attr]
        os.set_blocking(self._proc.stdin.fileno(), False)  # type: ignore[union-attr]
        deadline = time.monotonic() + self.hello_timeout
        assert self._hello is not None
        problem = None
        try:
            self._write(encode_message(self._hello), deadline)
            line = self._readline_raw(deadline)
            try:
                answer = json.loads(line)
            except (ValueError, RecursionError):
                answer = None
            if not (isinstance(answer, dict) and answer.get("type") == "ready"):
                problem = f"expected {{\"type\": \"ready\"}} after hello, got {_short(line)}"
        except Late:
            problem = f"no ready within the hello timeout ({self.hello_timeout:g} s)"
        except TooLong:
            problem = f"answer to hello longer than {self.max_line_bytes} bytes"
        except Gone:
            problem = self._exit_fault("during hello")[1]
        if problem is None:
            return True
        self._kill()
        self._record(t, "start_failed", f"{self.argv!r}: {problem}")
        return False

    def _kill(self) -> None:
        proc, self._proc = self._proc, None
        rsel, self._rsel = self._rsel, None
        if rsel is not None:
            with contextlib.suppress(Exception):
                rsel[1].close()
        if proc is None:
            return
        # the whole group (own session: pgid == pid), also when the leader already exited and only
        # grandchildren are left in it
        if os.name == "posix":
            kill_group(proc.pid)
        if proc.poll() is None:
            with contextlib.suppress(OSError):
                proc.kill()
        with contextlib.suppress(Exception):
            proc.wait(1.0)
        for stream in (proc.stdin, proc.stdout):
            with contextlib.suppress(Exception):
                stream.close()  # type: ignore[union-attr]
        if self._stderr is not None:
            self._stderr.join(0.2)  # stderr is closed by its reader thread at end of file

    def _fault(self, t: float, kind: str, message: str) -> None:
        self._record(t, kind, message)
        self._kill()

    def _exit_fault(self, when: str) -> tuple[str, str]:
        """(kind, message) for a program that closed its pipes or exited ``when``."""
        proc = self._proc
        code = None
        if proc is not None:
            try:
                code = proc.wait(0.5)
            except subprocess.TimeoutExpired:
                code = None
        if self._stderr is not None:
            self._stderr.join(0.2)
        tail = "" if self._stderr is None else self._stderr.last_lines()
        tail_msg = f"; stderr:\n{tail}" if tail else ""
        if code is None:
            return "early_exit", f"closed its pipes {when} (still running){tail_msg}"
        if code == 0:
            return "early_exit", f"exited with status 0 {when}, before close{tail_msg}"
        if code < 0:
            try:
                name = signal.Signals(-code).name
            except ValueError:
                name = str(-code)
            return "crash", f"killed by signal {name} ({code}) {when}{tail_msg}"
        return "crash", f"exited with status {code} {when}{tail_msg}"

    # -- I/O ---------------------------------------------------------------------------------
    def _send(self, msg: Mapping[str, Any] | bytes, deadline: float, quiet: bool = False) -> bool:
        """Write one message (or its encoded line); on failure record a fault (unless ``quiet``) and
        return False."""
        if self._proc is None:
            return False
        try:
            self._write(msg if isinstance(msg, bytes) else encode_message(msg), deadline)
            return True
        except Gone:
            if not quiet:
                kind, message = self._exit_fault(f"at t={self._t:g} s")
                self._fault(self._t, kind, message)
        except Late:
            if not quiet:
                self._fault(self._t, "timeout", f"stdin not writable within {self.step_timeout:g} s")
        return False

    def _read_line(self, deadline: float, t: float, what: str) -> bytes | None:
        """:meth:`_readline_raw` with faults recorded; None after a fault."""
        try:
            return self._readline_raw(deadline)
        except Late:
            self._fault(t, "timeout", f"no answer to {what} within {self.step_timeout:g} s")
        except TooLong:
            self._fault(t, "malformed", f"answer line longer than {self.max_line_bytes} bytes")
        except Gone:
            kind, message = self._exit_fault(f"at t={t:g} s")
            self._fault(t, kind, message)
        return None
