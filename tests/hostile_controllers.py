"""Hostile controllers for tests/test_hostile_*.py: each misbehaves in one way.

As a program (``exec:python tests/hostile_controllers.py MODE PIDFILE``) it speaks the protocol
and misbehaves according to MODE; every process it starts (itself included) appends its pid to
PIDFILE, so a test can check that none outlives the run. Standard library only.

Modes:
  grandchild_close0   starts a sleeping grandchild in its group; exits 0 at close
  crash_holding       starts a grandchild that holds stdout/stdin open, then exits 1 at step 3
  setsid_escapee      starts a grandchild that calls setsid() (leaves the group), behaves well
  slow                answers each step after 0.2 s (for signal tests: a run that takes a while)
  ignore_term         ignores SIGTERM and closes nothing: only a SIGKILL of the group ends it
  fork_bomb_lite      starts 5 grandchildren in its group, then stops answering (a timeout)
  stop_self           sends itself SIGSTOP at step 2 (a timeout; a stopped group is still killed)
  exit0_child_holds   at step 2 starts a grandchild holding the pipes and exits 0 (early_exit)

In-process controllers (``tests/hostile_controllers.py:NAME``) are the classes below.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time


def _note(pidfile: str, pid: int) -> None:
    with open(pidfile, "a") as fh:
        fh.write(f"{pid}\n")


def _sleeper(pidfile: str, *, hold_pipes: bool = False, setsid: bool = False) -> None:
    code = (
        "import os, sys, time\n"
        + ("os.setsid()\n" if setsid else "")
        + f"open({pidfile!r}, 'a').write(str(os.getpid()) + '\\n')\n"
        + "time.sleep(300)\n"
    )
    io = None if hold_pipes else subprocess.DEVNULL
    subprocess.Popen([sys.executable, "-c", code], stdin=io, stdout=io, stderr=io)


def _count(pidfile: str) -> int:
    try:
        return len(open(pidfile).read().split())
    except OSError:
        return 0


def _wait_for_pids(pidfile: str, n: int) -> None:
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        try:
            if len(open(pidfile).read().split()) >= n:
                return
        except OSError:
            pass
        time.sleep(0.01)


def program(mode: str, pidfile: str) -> int:
    _note(pidfile, os.getpid())
    if mode == "ignore_term":
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    steps = 0
    for line in sys.stdin:
        msg = json.loads(line)
        kind = msg.get("type")
        if kind == "hello":
            if mode == "grandchild_close0":
                _sleeper(pidfile)
                _wait_for_pids(pidfile, 2)
            elif mode == "setsid_escapee":
                _sleeper(pidfile, setsid=True)
                _wait_for_pids(pidfile, 2)
            elif mode == "fork_bomb_lite":
                for _ in range(5):
                    _sleeper(pidfile)
                _wait_for_pids(pidfile, 6)
            print(json.dumps({"type": "ready"}), flush=True)
        elif kind == "step":
            steps += 1
            if mode == "crash_holding" and steps == 1:
                _sleeper(pidfile, hold_pipes=True)
                _wait_for_pids(pidfile, 2)
            if mode == "crash_holding" and steps == 3:
                os._exit(1)
            if mode == "fork_bomb_lite" and steps == 2:
                time.sleep(300)
            if mode == "stop_self" and steps == 2:
                os.kill(os.getpid(), signal.SIGSTOP)
            if mode == "exit0_child_holds" and steps == 2:
                # wait for this grandchild's own pid: in a later episode the file already holds the
                # earlier controllers' and grandchildren's, and under load the bench's kill came
                # before the grandchild wrote its pid (the test then counted one pid short)
                before = _count(pidfile)
                _sleeper(pidfile, hold_pipes=True)
                _wait_for_pids(pidfile, before + 1)
                os._exit(0)
            if mode == "slow":
                time.sleep(0.2)
            print(json.dumps({"action": [0.0, 0.0]}), flush=True)
        elif kind == "close":
            if mode == "ignore_term":
                time.sleep(300)
            return 0
    return 0


# ----------------------------------------------------------------------------- in-process


class ExitInAct:
    """sys.exit(0) in act at the 4th step of episode 0 (the run must go on)."""

    def __init__(self) -> None:
        self.n = 0

    def reset(self, info):
        self.n = 0

    def act(self, observation, info):
        self.n += 1
        if info["episode"] == 0 and self.n == 4:
            sys.exit(0)
        return [0.0, 0.0]


class GeneratorExitInReset:
    def reset(self, info):
        raise GeneratorExit("reset refuses")

    def act(self, observation, info):
        return [0.0, 0.0]


class SystemExitInInit:
    def __init__(self) -> None:
        raise SystemExit(7)

    def act(self, observation, info):
        return [0.0, 0.0]


class BaseExceptionInEnd:
    """Raises a bare BaseException subclass in end() and close(): recorded / swallowed, not fatal."""

    class Weird(BaseException):
        pass

    def act(self, observation, info):
        return [0.0, 0.0]

    def end(self, episode, verdicts):
        raise self.Weird("end")

    def close(self):
        raise self.Weird("close")


class _Poisoned(list):
    def __iter__(self):
        raise SystemExit("iterating my action")


def returns_poisoned_list(observation, info):
    return _Poisoned([0.0, 0.0])


def returns_garbage(observation, info):
    return {"action": "fast"}


def returns_huge_int(observation, info):
    return [10**400, 0]


if __name__ == "__main__":
    raise SystemExit(program(sys.argv[1], sys.argv[2]))
