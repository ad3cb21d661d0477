"""Process hygiene for controller programs: process groups, a child subreaper, orphan sweeps.

Every ``exec:`` controller runs in its own session (``start_new_session``), so its pid is also
its process group id; :func:`kill_group` kills the whole group, whether or not the leader is
still alive (a grandchild left holding the pipes after the controller exited is killed too).

A grandchild that calls ``setsid()`` itself leaves that group. :func:`become_subreaper` makes
the calling process (the ``tscbench run`` command) a child subreaper on Linux
(``prctl(PR_SET_CHILD_SUBREAPER)``): such escapees are then re-parented to it rather than to
init when their parent exits, and :func:`kill_orphans` kills and reaps them at the end of the
run. Limits: without Linux (or when ``prctl`` fails) escapees that called ``setsid`` and whose
parent exited cannot be found; a process that double-forks *and* is re-parented to a subreaper
above us (a container's init) is out of reach; the library alone (without the command) does
not become a subreaper, since that changes the whole process (a test runner, a notebook).

Standard library only.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import sys
from collections.abc import Iterable

__all__ = ["become_subreaper", "children_of", "group_members", "kill_group", "kill_orphans"]

_PR_SET_CHILD_SUBREAPER = 36
_subreaper = False


def kill_group(pgid: int | None, sig: int = signal.SIGKILL) -> bool:
    """Send ``sig`` to process group ``pgid``; False when there is no such group (or no POSIX)."""
    if pgid is None or pgid <= 1 or os.name != "posix":
        return False
    try:
        os.killpg(pgid, sig)
        return True
    except (ProcessLookupError, PermissionError, OSError):
        return False


def become_subreaper() -> bool:
    """Make this process a child subreaper (Linux); True on success. Idempotent."""
    global _subreaper
    if _subreaper:
        return True
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0) != 0:
            return False
    except (OSError, AttributeError):
        return False
    _subreaper = True
    return True


def _stat_fields(pid: int) -> tuple[int, int] | None:
    """(ppid, pgid) of the live (not zombie) process ``pid`` from /proc, or None."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            data = fh.read()
    except OSError:
        return None
    rest = data[data.rfind(b")") + 2 :].split()
    try:
        if rest[0] == b"Z":
            return None
        return int(rest[1]), int(rest[2])
    except (IndexError, ValueError):
        return None


def _pids() -> list[int]:
    try:
        return [int(n) for n in os.listdir("/proc") if n.isdigit()]
    except OSError:
        return []


def children_of(pid: int | None = None) -> list[int]:
    """Live children of ``pid`` (default: this process), from /proc (Linux; else [])."""
    pid = os.getpid() if pid is None else pid
    out = []
    for p in _pids():
        f = _stat_fields(p)
        if f is not None and f[0] == pid:
            out.append(p)
    return out


def group_members(pgid: int) -> list[int]:
    """Live (not zombie) processes whose process group is ``pgid`` (Linux; else [])."""
    out = []
    for p in _pids():
        f = _stat_fields(p)
        if f is not None and f[1] == pgid:
            out.append(p)
    return out


def kill_orphans(keep: Iterable[int] = ()) -> list[int]:
    """Kill (SIGKILL, with their process groups) and reap this process's children not in ``keep``.

    Meant for the end of a run of a subreaper: what is left among its children then is either
    a finished process to reap or a controller's escapee. Returns the pids killed.
    """
    keep = set(keep)
    killed = []
    for pid in children_of():
        if pid in keep:
            continue
        f = _stat_fields(pid)
        if f is not None and f[1] == pid:  # a group leader (an escapee that called setsid): its group too
            kill_group(pid)
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)
    for pid in killed:
        with contextlib.suppress(ChildProcessError, OSError):
            os.waitpid(pid, 0)
    return killed
