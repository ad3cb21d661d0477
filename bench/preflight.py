"""What the bench checks before the first episode runs: arguments, the episode's size, ``--out``.

A run that would fail after its first episode (a report folder that cannot be written, a
parameter set whose episode does not fit in memory, a step timeout of ``nan``) fails here
instead, with a usage error (exit status 2) that names the argument and the problem, before
any controller is started.

- :func:`check_run_arguments`: ``--episodes`` >= 1, ``--seed`` >= 0, ``--step-timeout`` a finite
  number of seconds in ``(0, MAX_STEP_TIMEOUT_S]``, ``--workers`` >= 1.
- :func:`check_episode_size`: an episode has at most :data:`MAX_EPISODE_STEPS` decisions
  (``episode_time / (dt * action_repeat)``), since its trajectory is kept in memory.
- :func:`prepare_out_dir`: ``--out`` is not empty, resolves (no symlink loop), is a folder or
  can be created as one, is writable (a probe file is created and removed there), and
  ``report.json`` / ``report.html`` in it are regular files if they exist.
"""

from __future__ import annotations

import os
from pathlib import Path

from agents.argcheck import (
    MAX_EPISODES,
    ArgError,
    check_int,
    check_number,
    check_out_dir,
    check_seed,
)
from agents.argcheck import check_episode_size as _check_episode_size

__all__ = ["MAX_STEP_TIMEOUT_S", "REPORT_FILES", "PreflightError", "check_episode_size", "check_run_arguments",
           "prepare_out_dir"]

MAX_STEP_TIMEOUT_S = 3600.0
"""The longest accepted ``--step-timeout`` [s]."""
REPORT_FILES = ("report.json", "report.html", "episodes.jsonl")

PreflightError = ArgError
"""A run argument or output place that cannot work (a usage error, exit status 2): :class:`agents.argcheck.ArgError`."""


def check_run_arguments(*, episodes: int, seed: int, step_timeout: float, workers: int) -> None:
    check_int("--episodes", episodes, 1, MAX_EPISODES)
    check_seed("--seed", seed, episodes)
    check_number("--step-timeout", step_timeout, 0.0, MAX_STEP_TIMEOUT_S, lo_open=True, why=" (seconds)")
    check_int("--workers", workers, 1, 1024)


def check_lockstep(k: int) -> None:
    """``--lockstep K``: how many episodes run at once in one batched core (:mod:`bench.lockstep`)."""
    check_int("--lockstep", k, 1, MAX_LOCKSTEP)


MAX_LOCKSTEP = 256
"""The most episodes ``--lockstep`` runs at once (each has its own controller instance or program)."""


def check_episode_size(params) -> None:
    """Refuse an episode longer than :data:`MAX_EPISODE_STEPS` decisions (before any allocation)."""
    _check_episode_size(params)


def prepare_out_dir(out: str | os.PathLike[str], traces: bool = False) -> Path:
    """The report folder ``out``, created if needed and checked writable (and ``traces/`` in it,
    with ``traces``); raises PreflightError."""
    return check_out_dir(out, "--out", files=REPORT_FILES, folders=("traces",) if traces else ())
