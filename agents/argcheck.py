"""One validation layer for the arguments of every command that runs episodes.

``tscbench run``, ``demo``, ``stress``, ``eval`` and ``train`` check their arguments here, before
any work starts, and so can any newer command (falsify, reward-check, params): the same limits,
and messages that name the option and the limit, e.g.::

    --seed must be an integer from 0 to 9223372036854775797 (episode k uses seed + k, at most 2**63 - 1), got 2**70

Every check raises :class:`ArgError` (a ``ValueError``; each command turns it into one line on
stderr and exit status 2). The limits are documented in ``docs/exit-status.md``. Standard library
only (no numpy, no torch), so that any layer above ``tsc_core`` may import it.

- :func:`check_seed`, :func:`check_int`, :func:`check_number`: one option's value;
- :func:`check_episode_size`: an episode's decisions (``episode_time / (dt * action_repeat)``);
- :func:`check_out_dir`: an output folder (``--out``) and the sub-folders and files the command
  will write there, checked writable before any work;
- :class:`OutLock`: an output folder in use by another live run is refused, naming its PID.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

__all__ = [
    "MAX_EPISODES",
    "MAX_EPISODE_STEPS",
    "MAX_EVAL_EPISODES",
    "MAX_SEED",
    "ArgError",
    "OutLock",
    "check_episode_size",
    "check_int",
    "check_number",
    "check_out_dir",
    "check_seed",
    "describe_int",
]

MAX_SEED = 2**63 - 1
"""The largest seed any episode may get (numpy and torch take 64-bit seeds)."""
MAX_EPISODES = 10_000_000
"""The most episodes one ``run`` / ``stress`` call may ask for (they run one after another)."""
MAX_EVAL_EPISODES = 100_000
"""The most episodes of one ``eval`` or of a ``train`` evaluation: they run as one batch of worlds in memory."""
MAX_EPISODE_STEPS = 200_000
"""The most decisions (samples of the trace) one episode may have (100 times the zipper's 2000)."""


class ArgError(ValueError):
    """An argument that cannot work (a usage error, exit status 2); the message names the option."""


def describe_int(v: Any) -> str:
    """``v`` for a message: a huge integer as ``2**70`` or its digit count, never 30 lines of digits."""
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) >= 10**15:
        a = abs(v)
        sign = "-" if v < 0 else ""
        if a & (a - 1) == 0:
            return f"{sign}2**{a.bit_length() - 1}"
        return f"{sign}an integer of {len(str(a))} digits"
    return repr(v)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def check_seed(option: str, seed: Any, count: int = 1) -> int:
    """``seed`` .. ``seed + count - 1`` all in [0, :data:`MAX_SEED`]."""
    top = MAX_SEED - max(0, count - 1)
    if not _is_int(seed) or not 0 <= seed <= top:
        extra = " (episode k uses seed + k, at most 2**63 - 1)" if count > 1 else " (at most 2**63 - 1)"
        raise ArgError(f"{option} must be an integer from 0 to {top}{extra}, got {describe_int(seed)}")
    return seed


def check_int(option: str, value: Any, lo: int, hi: int | None = None, why: str = "") -> int:
    """An integer in ``[lo, hi]`` (``hi`` None: no upper limit)."""
    ok = _is_int(value) and value >= lo and (hi is None or value <= hi)
    if not ok:
        span = f"at least {lo}" if hi is None else f"between {lo} and {hi:,}"
        raise ArgError(f"{option} must be an integer {span}{why}, got {describe_int(value)}")
    return value


def check_number(option: str, value: Any, lo: float | None = None, hi: float | None = None, *,
                 lo_open: bool = False, hi_open: bool = False, why: str = "") -> float:
    """A finite number in the interval ``lo .. hi`` (open ends as said); None bounds: unbounded."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if ok:
        v = float(value) if not _is_int(value) or abs(value) < 2**1023 else math.inf
        ok = math.isfinite(v)
        if ok and lo is not None:
            ok = v > lo if lo_open else v >= lo
        if ok and hi is not None:
            ok = v < hi if hi_open else v <= hi
    if not ok:
        parts = []
        if lo is not None:
            parts.append(f"{'>' if lo_open else '>='} {lo:g}")
        if hi is not None:
            parts.append(f"{'<' if hi_open else '<='} {hi:g}")
        span = " and ".join(parts)
        raise ArgError(f"{option} must be a finite number{' ' + span if span else ''}{why}, got {value!r}")
    return float(value)


def check_episode_size(params: Any, option: str = "--param") -> None:
    """Refuse an episode longer than :data:`MAX_EPISODE_STEPS` decisions (before any allocation)."""
    steps = int(params.max_steps)
    if steps > MAX_EPISODE_STEPS:
        raise ArgError(
            f"{option}: an episode of episode_time {params.episode_time:g} s at dt {params.dt:g} s x action_repeat "
            f"{params.action_repeat} has {steps:,} decisions; at most {MAX_EPISODE_STEPS:,} are allowed "
            "(raise dt or lower episode_time)"
        )


def _why(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc)


def check_out_dir(out: str | os.PathLike[str], option: str = "--out", files: Iterable[str] = (),
                  folders: Iterable[str] = ()) -> Path:
    """The output folder ``out``, created if needed, checked before any work; raises ArgError.

    ``out`` is not empty, resolves (no symlink loop, no dangling link), is a folder or can be
    created as one, and is writable (a probe file is created and removed there). Each of
    ``files`` (names in it the command will replace, e.g. ``report.json``) is a regular file if it
    exists; each of ``folders`` (e.g. ``traces``) is a folder or can be made one, and is writable
    (it is created when checked)."""
    text = os.fspath(out)
    if not text.strip():
        raise ArgError(f"{option} is empty: name a folder")
    path = Path(text)
    _check_folder(path, f"{option} {text}")
    for name in files:
        f = path / name
        try:
            odd = (f.exists() or f.is_symlink()) and not f.is_file()
        except OSError as exc:
            raise ArgError(f"{option} {text}: cannot look at {f}: {_why(exc)}") from None
        if odd:
            raise ArgError(f"{option} {text}: {f} exists and is not a regular file")
    for name in folders:
        _check_folder(path / name, f"{option} {text}: {name}/")
    return path


def _check_folder(path: Path, what: str) -> None:
    try:
        path.resolve(strict=False)
    except (OSError, RuntimeError) as exc:  # a symlink loop: RuntimeError before 3.13, OSError after
        raise ArgError(f"{what}: cannot resolve the path: {_why(exc)}") from None
    except ValueError as exc:  # a NUL byte in the name (possible through the Python API)
        raise ArgError(f"{what}: not a usable path: {exc}") from None
    try:
        if path.is_symlink() and not path.exists():
            raise ArgError(f"{what}: a dangling symbolic link")
        if path.exists() and not path.is_dir():
            raise ArgError(f"{what}: exists and is not a folder")
    except OSError as exc:  # a name longer than the file system allows (ENAMETOOLONG), a path it cannot look at
        raise ArgError(f"{what}: cannot use the path: {_why(exc)}") from None
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ArgError(f"{what}: a part of the path exists and is not a folder") from None
    except OSError as exc:
        raise ArgError(f"{what}: cannot create the folder: {_why(exc)}") from None
    try:
        fd, probe = tempfile.mkstemp(prefix=".tscbench-probe-", dir=path)
        try:
            os.write(fd, b"probe\n")
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as exc:
        raise ArgError(f"{what}: cannot write in the folder: {_why(exc)}") from None


LOCK_NAME = ".tscbench.lock"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    except OSError:
        return False
    return True


class OutLock:
    """``OUT/.tscbench.lock`` holding this process's PID while a command writes into ``OUT``.

    :meth:`acquire` refuses (ArgError) a folder whose lock names another live process; a lock
    whose process is gone (a run killed with SIGKILL) is taken over with a warning on stderr.
    :meth:`release` removes the lock if it is still ours. Use as a context manager."""

    def __init__(self, out: str | os.PathLike[str], command: str, option: str = "--out") -> None:
        self.path = Path(out) / LOCK_NAME
        self.command, self.option, self.out = command, option, os.fspath(out)
        self.held = False

    def _read(self) -> int | None:
        try:
            text = self.path.read_text(encoding="ascii", errors="replace").split()
            return int(text[0]) if text else None
        except (OSError, ValueError):
            return None

    def acquire(self) -> OutLock:
        me = os.getpid()
        body = f"{me}\ntscbench {self.command}\n".encode("ascii", "replace")
        for _ in range(3):
            try:
                fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                if self.path.is_symlink() or not self.path.is_file():
                    raise ArgError(f"{self.option} {self.out}: the lock {self.path} exists and is not a regular file"
                                   " (remove it if no run is writing there)") from None
                pid = self._read()
                if pid is not None and pid != me and _pid_alive(pid):
                    raise ArgError(f"{self.option} {self.out}: in use by another live run (PID {pid}, lock file"
                                   f" {self.path}); wait for it or choose another folder") from None
                if pid == me:  # this process holds it already (a command calling another): the outer one releases
                    self.held = False
                    return self
                print(f"tscbench {self.command}: warning: {self.option} {self.out}: taking over a stale lock"
                      f" ({self.path}: {'PID ' + str(pid) + ' is gone' if pid is not None else 'unreadable'})",
                      file=sys.stderr)
                try:
                    self.path.unlink()
                except FileNotFoundError:
                    pass
                except OSError as exc:
                    raise ArgError(f"{self.option} {self.out}: cannot remove the stale lock {self.path}:"
                                   f" {_why(exc)}") from None
                continue
            except OSError as exc:
                raise ArgError(f"{self.option} {self.out}: cannot create the lock file {self.path}: {_why(exc)}") from None
            try:
                os.write(fd, body)
            finally:
                os.close(fd)
            self.held = True
            return self
        raise ArgError(f"{self.option} {self.out}: cannot take the lock {self.path} (it keeps coming back)")

    def release(self) -> None:
        if self.held and self._read() == os.getpid():
            try:
                self.path.unlink()
            except OSError:
                pass
        self.held = False

    def __enter__(self) -> OutLock:
        return self.acquire()

    def __exit__(self, *exc: Any) -> None:
        self.release()
