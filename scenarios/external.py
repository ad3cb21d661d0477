"""External controllers: a program (``exec:COMMAND``) or a Python object as one vehicle.

The bench talks to an external controller through one small interface, the same for both
kinds::

    ctrl.start(hello)               # once: spawn / handshake
    ctrl.reset({"episode": k, "seed": s})
    a = ctrl.act(observation, {"episode": k, "t": t, "state": {...}})   # every step
    ctrl.end(k, verdicts)
    ctrl.close()                    # once; never raises

:class:`ExecController` runs any program speaking protocol version :data:`PROTOCOL_VERSION`
(``docs/protocol.md``: one JSON object per line each way on stdin/stdout).
:class:`PythonController` wraps an in-process object or callable; :func:`load_python_spec`
loads one from ``path/to/file.py:NAME`` or ``package.module:NAME``;
:func:`controller_from_spec` turns an ``exec:`` / ``python:`` spec into a controller.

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

Faults
------
Each misbehaviour is a :class:`Fault` ``(t, kind, message)``; ``kind`` is one of
:data:`FAULT_KINDS`:

==================  =====================================================================
``malformed``       a line that is not JSON, not an object, too long, an ``action`` that is
                    not a list of numbers, or an unsolicited line on stdout
``missing_action``  an answer without ``action`` (or ``"action": null``)
``non_finite``      an action component that is NaN, +-inf or ``null``
``wrong_length``    an action with the wrong number of components
``timeout``         no answer within the step timeout (or stdin not writable within it)
``crash``           the process exited with a non-zero status or a signal (the message has
                    the exit status and the last lines of its stderr)
``early_exit``      the process exited with status 0 (or closed stdout) before ``close``
``start_failed``    the command cannot be run, or no ``ready`` within the hello timeout
``exception``       an in-process Python controller raised (any ``BaseException``, e.g.
                    ``SystemExit`` or ``GeneratorExit``; ``KeyboardInterrupt`` is the user's)
==================  =====================================================================

At the first fault of an episode the controller is marked :attr:`faulted`, the process is
killed, and from then on until the next :meth:`reset` :meth:`act` returns the **fallback
action** without consulting the controller: full brake and zero steering, i.e.
``action_low[0]`` for the acceleration and every other component 0 clipped into its bounds
(:func:`fallback_action`). The runner may also end the episode at the first fault: it reads
:attr:`faulted`. At the next :meth:`reset` a faulted or dead controller is restarted (kill,
spawn, hello, ready), so one bad episode does not spoil the run. A fault found outside an
episode (a failed :meth:`start`, or the program exiting between episodes) is recorded in the
next episode, which is then faulted from its start.

Out-of-bounds actions are **clipped** into ``[action_low, action_high]`` and counted (not a
fault): :attr:`clipped_steps` per episode, the first few in :attr:`clip_events`.

Encoding: messages are compact, deterministic JSON (:func:`encode_message`): no spaces,
keys in the order the bench builds them, floats as Python ``repr`` (shortest round-trip),
numpy values as plain numbers; a non-finite number (NaN, +-inf) in an observation or state
is sent as ``null``, since JSON has no such values.

This module needs only numpy and the standard library (no torch).
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.util
import json
import math
import os
import selectors
import shlex
import signal
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .process import kill_group

__all__ = [
    "FAULT_KINDS",
    "PROTOCOL_VERSION",
    "ControllerSpecError",
    "ExecController",
    "Fault",
    "PythonController",
    "controller_from_spec",
    "encode_message",
    "fallback_action",
    "load_python_spec",
    "make_hello",
]

PROTOCOL_VERSION: int = 1
"""Version of the ``exec:`` line protocol (``docs/protocol.md``)."""

FAULT_KINDS: tuple[str, ...] = (
    "malformed",
    "missing_action",
    "non_finite",
    "wrong_length",
    "timeout",
    "crash",
    "early_exit",
    "start_failed",
    "exception",
)

STDERR_TAIL_BYTES = 8192
"""How much of a child's stderr is kept (the most recent bytes)."""
MAX_CLIP_EVENTS = 20
"""How many clipped actions are kept per episode in ``clip_events`` (all are counted)."""
CLOSE_GRACE_S = 1.0
"""How long :meth:`ExecController.close` waits for the program to exit after ``close`` [s]."""
EXIT_POLL_S = 0.05
"""While waiting for an answer, how often the bench checks whether the program has exited [s]
(a program can exit while a grandchild still holds its stdout open, so no end of file comes)."""


@dataclass(frozen=True)
class Fault:
    """One controller fault: simulation time ``t`` [s], ``kind`` (:data:`FAULT_KINDS`), ``message``."""

    t: float
    kind: str
    message: str

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault kind {self.kind!r}; expected one of {FAULT_KINDS}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class ControllerSpecError(ValueError):
    """A controller spec (``exec:...``, ``python:...``, ``file.py:NAME``) cannot be used."""


# ----------------------------------------------------------------------------- encoding


def _jsonable(obj: Any) -> Any:
    """Plain JSON values: numpy -> Python, non-finite floats -> None, tuples -> lists."""
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, np.integer)) and not isinstance(obj, np.bool_):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if hasattr(obj, "item") and callable(obj.item):  # other numpy scalars
        return _jsonable(obj.item())
    return str(obj)


def encode_message(msg: Mapping[str, Any]) -> bytes:
    """One protocol line: compact JSON (no spaces, keys in insertion order) and ``\\n``.

    numpy arrays and scalars become plain numbers and lists; NaN and +-inf become ``null``
    (JSON has no non-finite numbers); any other unknown object becomes its ``str``. The
    result depends only on the values, so the same message always gives the same bytes.
    """
    text = json.dumps(_jsonable(msg), separators=(",", ":"), ensure_ascii=True, allow_nan=False)
    return text.encode("ascii") + b"\n"


def make_hello(
    *,
    scenario: str,
    role: str,
    dt: float,
    observation_names: Sequence[str],
    action_low: Sequence[float],
    action_high: Sequence[float],
    regions: Mapping[str, Any],
    **extra: Any,
) -> dict[str, Any]:
    """The ``hello`` message (the runner may add fields; controllers ignore unknown ones)."""
    low = [float(v) for v in action_low]
    high = [float(v) for v in action_high]
    if len(low) != len(high) or not low:
        raise ValueError("action_low and action_high must be nonempty and of equal length")
    if any(lo > hi for lo, hi in zip(low, high)):
        raise ValueError(f"action_low {low} exceeds action_high {high}")
    return {
        "type": "hello",
        "protocol": PROTOCOL_VERSION,
        "scenario": scenario,
        "role": role,
        "dt": float(dt),
        "observation_names": list(observation_names),
        "action_low": low,
        "action_high": high,
        "regions": dict(regions),
        **extra,
    }


def fallback_action(low: Sequence[float], high: Sequence[float]) -> np.ndarray:
    """Safe action used after a fault: full brake (``low[0]``), 0 for the rest, within bounds."""
    lo = np.asarray(low, dtype=np.float64)
    hi = np.asarray(high, dtype=np.float64)
    a = np.clip(np.zeros_like(lo), lo, hi)
    if a.size:
        a[0] = lo[0]
    return a


# ----------------------------------------------------------------------------- common part


class _Recorder:
    """Fault and clip bookkeeping and action validation shared by both controller kinds."""

    def __init__(self) -> None:
        self.faults: list[Fault] = []
        """Faults of the current episode (cleared at :meth:`reset`)."""
        self.faulted: bool = False
        """True once the current episode has a fault; :meth:`act` then returns the fallback."""
        self.clipped_steps: int = 0
        """Steps of the current episode whose action was clipped into the bounds."""
        self.clip_events: list[dict[str, Any]] = []
        """The first :data:`MAX_CLIP_EVENTS` clipped actions: ``{"t", "action", "clipped"}``."""
        self.episode: int | None = None
        self._pending: list[Fault] = []  # faults found outside an episode, go to the next one
        self._in_episode = False
        self._low: np.ndarray | None = None
        self._high: np.ndarray | None = None
        self._fallback = np.zeros(0)

    # -- bounds -----------------------------------------------------------------------
    def _set_bounds(self, hello: Mapping[str, Any]) -> None:
        low, high = hello.get("action_low"), hello.get("action_high")
        if low is None or high is None:
            self._low = self._high = None
            self._fallback = np.array([0.0, 0.0])
            return
        self._low = np.asarray(low, dtype=np.float64)
        self._high = np.asarray(high, dtype=np.float64)
        self._fallback = fallback_action(self._low, self._high)

    @property
    def fallback(self) -> np.ndarray:
        """The fallback action (a copy): full brake, zero steering."""
        return self._fallback.copy()

    def episode_faults(self) -> list[Fault]:
        """The current (or just ended) episode's faults, in the order they happened."""
        return list(self.faults)

    def episode_report(self) -> dict[str, Any]:
        """What the compliance report needs about the controller for the current episode."""
        return {
            "faulted": self.faulted,
            "faults": [f.to_dict() for f in self.faults],
            "clipped_steps": self.clipped_steps,
            "clip_events": [dict(e) for e in self.clip_events],
        }

    # -- recording ----------------------------------------------------------------------
    def _record(self, t: float, kind: str, message: str) -> None:
        fault = Fault(float(t), kind, message)
        if self._in_episode:
            self.faults.append(fault)
            self.faulted = True
        else:
            self._pending.append(fault)

    def _begin_episode(self, info: Mapping[str, Any]) -> None:
        ep = info.get("episode")
        self.episode = None if ep is None else int(ep)
        self.faults = self._pending
        self._pending = []
        self.faulted = bool(self.faults)
        self.clipped_steps = 0
        self.clip_events = []
        self._in_episode = True

    def _check_action(self, raw: Any, t: float) -> np.ndarray | None:
        """Validate and clip a controller's action; record a fault and return None if bad."""
        if raw is None:
            self._record(t, "missing_action", "no action")
            return None
        if isinstance(raw, np.ndarray):
            raw = raw.tolist()
        if isinstance(raw, (str, bytes, Mapping)) or not isinstance(raw, (list, tuple)):
            self._record(t, "malformed", f"action is not a list of numbers: {_short(raw)}")
            return None
        values: list[float] = []
        for v in raw:
            if v is None:
                values.append(math.nan)
            elif isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
                self._record(t, "malformed", f"action is not a list of numbers: {_short(raw)}")
                return None
            else:
                try:
                    values.append(float(v))
                except OverflowError:  # an integer too large for a float
                    values.append(math.inf)
        a = np.asarray(values, dtype=np.float64)
        n = None if self._low is None else self._low.size
        if n is not None and a.size != n:
            self._record(t, "wrong_length", f"action has {a.size} components, expected {n}: {_short(raw)}")
            return None
        if not np.all(np.isfinite(a)):
            self._record(t, "non_finite", f"action has non-finite components: {_short(raw)}")
            return None
        if self._low is not None and self._high is not None:
            c = np.clip(a, self._low, self._high)
            if not np.array_equal(c, a):
                self.clipped_steps += 1
                if len(self.clip_events) < MAX_CLIP_EVENTS:
                    self.clip_events.append({"t": float(t), "action": a.tolist(), "clipped": c.tolist()})
                a = c
        return a


def _short(obj: Any, limit: int = 200) -> str:
    text = repr(obj)
    return text if len(text) <= limit else text[:limit] + "..."


# ----------------------------------------------------------------------------- exec:


class _StderrTail:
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


class _Gone(Exception):
    """The child closed stdout / stdin (exited, or is exiting)."""


class _Late(Exception):
    """The deadline passed."""


class _TooLong(Exception):
    """A line longer than the limit."""


class ExecController(_Recorder):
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
        self._stderr: _StderrTail | None = None
        self._outbuf = bytearray()
        self._t = 0.0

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
        t = float(info.get("t", self._t))
        self._t = t
        if self.faulted or not self._in_episode or self._proc is None:
            return self.fallback
        deadline = time.monotonic() + self.step_timeout
        try:
            self._fill(0.0)  # anything already waiting on stdout was not asked for
        except (_Gone, _Late, _TooLong):
            pass
        if b"\n" in self._outbuf:
            line = bytes(self._outbuf.split(b"\n", 1)[0])
            self._fault(t, "malformed", f"unsolicited line on stdout: {_short(line)}")
            return self.fallback
        msg = {
            "type": "step",
            "episode": info.get("episode", self.episode),
            "t": t,
            "observation": observation,
            "state": info.get("state", {}),
        }
        if not self._send(msg, deadline):
            return self.fallback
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
        self._stderr = _StderrTail(self._proc.stderr)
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
        except _Late:
            problem = f"no ready within the hello timeout ({self.hello_timeout:g} s)"
        except _TooLong:
            problem = f"answer to hello longer than {self.max_line_bytes} bytes"
        except _Gone:
            problem = self._exit_fault("during hello")[1]
        if problem is None:
            return True
        self._kill()
        self._record(t, "start_failed", f"{self.argv!r}: {problem}")
        return False

    def _kill(self) -> None:
        proc, self._proc = self._proc, None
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
    def _send(self, msg: Mapping[str, Any], deadline: float, quiet: bool = False) -> bool:
        """Write one message; on failure record a fault (unless ``quiet``) and return False."""
        if self._proc is None:
            return False
        try:
            self._write(encode_message(msg), deadline)
            return True
        except _Gone:
            if not quiet:
                kind, message = self._exit_fault(f"at t={self._t:g} s")
                self._fault(self._t, kind, message)
        except _Late:
            if not quiet:
                self._fault(self._t, "timeout", f"stdin not writable within {self.step_timeout:g} s")
        return False

    def _write(self, data: bytes, deadline: float) -> None:
        assert self._proc is not None and self._proc.stdin is not None
        fd = self._proc.stdin.fileno()
        view = memoryview(data)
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
                    raise _Gone from exc
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise _Late
                if not sel.select(min(remaining, EXIT_POLL_S)) and self._proc.poll() is not None:
                    raise _Gone  # exited; a grandchild holds stdin open and does not read

    def _fill(self, timeout: float) -> None:
        """Read what is available on stdout into the buffer, waiting at most ``timeout``."""
        assert self._proc is not None and self._proc.stdout is not None
        proc = self._proc
        fd = proc.stdout.fileno()
        end = time.monotonic() + max(timeout, 0.0)
        with selectors.DefaultSelector() as sel:
            sel.register(fd, selectors.EVENT_READ)
            while True:
                remaining = end - time.monotonic()
                if sel.select(min(max(remaining, 0.0), EXIT_POLL_S)):
                    break
                if proc.poll() is not None:  # exited, while a grandchild may hold stdout open
                    raise _Gone
                if remaining <= 0:
                    raise _Late
            while True:
                try:
                    chunk = os.read(fd, 65536)
                except BlockingIOError:
                    return
                except OSError as exc:
                    raise _Gone from exc
                if not chunk:
                    raise _Gone
                self._outbuf += chunk
                if b"\n" in chunk:  # a line is complete: stop (a flooding child cannot keep us here)
                    return
                if len(self._outbuf) > self.max_line_bytes:
                    raise _TooLong

    def _readline_raw(self, deadline: float) -> bytes:
        """One line from stdout (without the newline) before ``deadline``; raises on failure."""
        while True:
            i = self._outbuf.find(b"\n")
            if i >= 0:
                if i > self.max_line_bytes:
                    raise _TooLong
                line = bytes(self._outbuf[:i])
                del self._outbuf[: i + 1]
                return line.rstrip(b"\r")
            if len(self._outbuf) > self.max_line_bytes:
                raise _TooLong
            try:
                self._fill(deadline - time.monotonic())
            except _Gone:
                if b"\n" in self._outbuf:
                    continue
                raise

    def _read_line(self, deadline: float, t: float, what: str) -> bytes | None:
        """:meth:`_readline_raw` with faults recorded; None after a fault."""
        try:
            return self._readline_raw(deadline)
        except _Late:
            self._fault(t, "timeout", f"no answer to {what} within {self.step_timeout:g} s")
        except _TooLong:
            self._fault(t, "malformed", f"answer line longer than {self.max_line_bytes} bytes")
        except _Gone:
            kind, message = self._exit_fault(f"at t={t:g} s")
            self._fault(t, kind, message)
        return None


# ----------------------------------------------------------------------------- in-process


class PythonController(_Recorder):
    """An in-process controller: an object with ``act(observation, info)`` or a callable.

    Optional methods on the object: ``start(hello)``, ``reset(info)``, ``end(episode,
    verdicts)``, ``close()``. Any ``BaseException`` in any of them (``SystemExit``,
    ``GeneratorExit``, ...; ``KeyboardInterrupt`` aside, which is the user's Ctrl-C and ends the
    run) is an ``exception`` fault (``start_failed`` when creating the object); a bad
    action is recorded as for :class:`ExecController` and the fallback action is used for the
    rest of the episode. With a ``factory`` (a class loaded by :func:`load_python_spec`), a
    faulted controller is re-created at the next reset (the in-process "restart").

    In-process code is trusted: it cannot be interrupted, so there is no step timeout. Run
    untrusted code as ``exec:python file.py`` instead.
    """

    def __init__(
        self, target: Any = None, *, factory: Callable[[], Any] | None = None, name: str = "",
        broken: str | None = None,
    ) -> None:
        super().__init__()
        if target is None and factory is None and broken is None:
            raise ValueError("PythonController needs a target or a factory")
        self.broken = broken
        """Why the controller cannot be made at all (its module failed to import): every
        episode then has a ``start_failed`` fault with this message."""
        self.factory = factory
        self.name = name or repr(target if target is not None else factory)
        self.target = target
        self._hello: dict[str, Any] | None = None
        self._need_restart = False

    def _make(self, t: float) -> bool:
        if self.broken is not None:
            self._record(t, "start_failed", self.broken)
            return False
        if self.factory is None:
            return True
        try:
            self.target = self.factory()
            return True
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - anything user code raises is a fault
            self.target = None
            self._record(t, "start_failed", f"{self.name}: {_exc_text(exc)}")
            return False

    def _call(self, method: str, *args: Any, t: float = 0.0, required: bool = False) -> tuple[bool, Any]:
        fn = getattr(self.target, method, None)
        if fn is None:
            if required and callable(self.target):
                fn = self.target
            else:
                return True, None
        try:
            return True, fn(*args)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - anything user code raises is a fault
            self._record(t, "exception", f"{self.name}.{method}: {_exc_text(exc)}")
            self._need_restart = True
            return False, None

    def start(self, hello: Mapping[str, Any]) -> bool:
        msg = {"type": "hello", "protocol": PROTOCOL_VERSION, **hello}
        self._hello = msg
        self._set_bounds(msg)
        if self.target is None and not self._make(0.0):
            return False
        ok, _ = self._call("start", msg)
        return ok

    def reset(self, info: Mapping[str, Any]) -> None:
        restart = self._need_restart or self.faulted or self.target is None
        self._begin_episode(info)
        if self.target is None and not self.faulted and (self.broken is not None or self.factory is not None):
            if not self._make(0.0):  # a failed import or constructor: a fault of this episode
                return
            if self._hello is not None and not self._call("start", self._hello)[0]:
                return
            restart = False
        self._need_restart = False
        if self.faulted:
            return
        if restart and self.factory is not None:
            if not self._make(0.0):
                return
            if self._hello is not None and not self._call("start", self._hello)[0]:
                return
        self._call("reset", dict(info))

    def act(self, observation: Any, info: Mapping[str, Any]) -> np.ndarray:
        t = float(info.get("t", 0.0))
        if self.faulted or not self._in_episode or self.target is None:
            return self.fallback
        ok, raw = self._call("act", observation, info, t=t, required=True)
        if not ok:
            return self.fallback
        try:  # the returned object is user code too (a __iter__, a get() that raises ...)
            if isinstance(raw, Mapping):
                raw = raw.get("action")
            action = self._check_action(raw, t)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # noqa: BLE001 - anything user code raises is a fault
            self._record(t, "malformed", f"{self.name}.act returned an unusable action: {_exc_text(exc)}")
            action = None
        if action is None:
            self._need_restart = True
            return self.fallback
        return action

    def end(self, episode: int, verdicts: Mapping[str, Any]) -> None:
        if self._in_episode and not self.faulted:
            self._call("end", episode, verdicts)
        self._in_episode = False

    def close(self) -> None:
        """Call the object's ``close()`` if it has one; never raises."""
        self._in_episode = False
        fn = getattr(self.target, "close", None)
        if fn is not None:
            try:
                fn()
            except KeyboardInterrupt:
                raise
            except BaseException:  # noqa: BLE001, S110 - close never raises
                pass


def _exc_text(exc: BaseException) -> str:
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" (at {frames[-1].filename}:{frames[-1].lineno})" if frames else ""
    return f"{type(exc).__name__}: {exc}{where}"


def load_python_spec(spec: str) -> PythonController:
    """Load ``path/to/file.py:NAME`` or ``package.module:NAME`` as a :class:`PythonController`.

    ``NAME`` may be a class (instantiated with no arguments, and re-instantiated to restart
    after a fault), an object with ``act(observation, info)``, or a plain function
    ``f(observation, info) -> action``. Raises :class:`ControllerSpecError` naming the spec
    when the file, module or attribute cannot be found (a usage error).

    Importing the module runs the controller's code, so what that raises (any ``BaseException``
    but ``KeyboardInterrupt``: ``SystemExit``, a ``SyntaxError``, ...) is the controller's fault,
    not a usage error: the controller returned is then :attr:`~PythonController.broken` and
    every episode records a ``start_failed`` fault. So is a class whose constructor raises.
    """
    source, sep, name = spec.rpartition(":")
    if not sep or not source or not name:
        raise ControllerSpecError(f"controller spec {spec!r}: expected path/to/file.py:NAME or package.module:NAME")
    if source.endswith(".py") or "/" in source or os.sep in source:
        path = Path(source)
        if not path.is_file():
            raise ControllerSpecError(f"controller spec {spec!r}: no such file {str(path)!r}")
        mod_name = f"_tscbench_controller_{abs(hash(str(path.resolve())))}"
        file_spec = importlib.util.spec_from_file_location(mod_name, path)
        if file_spec is None or file_spec.loader is None:
            raise ControllerSpecError(f"controller spec {spec!r}: cannot import {str(path)!r}")
        module = importlib.util.module_from_spec(file_spec)
        sys.modules[mod_name] = module
        try:
            file_spec.loader.exec_module(module)
        except KeyboardInterrupt:
            sys.modules.pop(mod_name, None)
            raise
        except BaseException as exc:  # noqa: BLE001 - the controller's own code failed
            sys.modules.pop(mod_name, None)
            return PythonController(name=spec, broken=f"{spec}: importing {str(path)!r} failed: {_exc_text(exc)}")
    else:
        try:
            module = importlib.import_module(source)
        except KeyboardInterrupt:
            raise
        except ImportError as exc:
            if exc.name is not None and (source == exc.name or source.startswith(exc.name + ".")):
                raise ControllerSpecError(f"controller spec {spec!r}: cannot import module {source!r}: {exc}") from exc
            return PythonController(name=spec, broken=f"{spec}: importing {source!r} failed: {_exc_text(exc)}")
        except BaseException as exc:  # noqa: BLE001 - the controller's own code failed
            return PythonController(name=spec, broken=f"{spec}: importing {source!r} failed: {_exc_text(exc)}")
    try:
        obj = getattr(module, name)
    except AttributeError:
        raise ControllerSpecError(f"controller spec {spec!r}: {source!r} has no attribute {name!r}") from None
    if isinstance(obj, type):
        try:
            instance = obj()
        except KeyboardInterrupt:
            raise
        except BaseException:  # noqa: BLE001 - recorded as start_failed when the bench starts it
            instance = None
        return PythonController(instance, factory=obj, name=spec)
    if not (callable(obj) or callable(getattr(obj, "act", None))):
        raise ControllerSpecError(f"controller spec {spec!r}: {name!r} is neither callable nor has act(observation, info)")
    return PythonController(obj, name=spec)


def controller_from_spec(spec: str, **exec_options: Any) -> ExecController | PythonController:
    """``exec:COMMAND`` -> :class:`ExecController` (``exec_options`` passed on);
    ``python:file.py:NAME`` or ``python:module:NAME`` -> :func:`load_python_spec`."""
    if spec.startswith("exec:"):
        return ExecController(spec[len("exec:"):], **exec_options)
    if spec.startswith("python:"):
        return load_python_spec(spec[len("python:"):])
    raise ControllerSpecError(f"controller spec {spec!r}: expected exec:COMMAND or python:FILE_OR_MODULE:NAME")
