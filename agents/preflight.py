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

import math
import os
import tempfile
from pathlib import Path
from typing import Any

MAX_EPISODE_STEPS = 200_000
"""The most decisions (samples of the trace) one episode may have (100 times the zipper's 2000)."""
MAX_STEP_TIMEOUT_S = 3600.0
"""The longest accepted ``--step-timeout`` [s]."""
MAX_EPISODES = 10_000_000
MAX_SEED = 2**63 - 1
REPORT_FILES = ("report.json", "report.html")


class PreflightError(ValueError):
    """A run argument or output place that cannot work (a usage error, exit status 2)."""


def check_run_arguments(*, episodes: int, seed: int, step_timeout: float, workers: int) -> None:
    if not 1 <= episodes <= MAX_EPISODES:
        raise PreflightError(f"--episodes must be between 1 and {MAX_EPISODES}, got {episodes}")
    if not 0 <= seed <= MAX_SEED - episodes:
        raise PreflightError(f"--seed must be an integer >= 0 (episode k uses seed + k), got {seed}")
    if not (isinstance(step_timeout, (int, float)) and math.isfinite(step_timeout)
            and 0 < step_timeout <= MAX_STEP_TIMEOUT_S):
        raise PreflightError(
            f"--step-timeout must be a number of seconds > 0 and <= {MAX_STEP_TIMEOUT_S:g}, got {step_timeout!r}"
        )
    if workers < 1:
        raise PreflightError(f"--workers must be at least 1, got {workers}")


def check_episode_size(params: Any) -> None:
    """Refuse an episode longer than :data:`MAX_EPISODE_STEPS` decisions (before any allocation)."""
    steps = int(params.max_steps)
    if steps > MAX_EPISODE_STEPS:
        raise PreflightError(
            f"an episode of episode_time {params.episode_time:g} s at dt {params.dt:g} s x action_repeat "
            f"{params.action_repeat} has {steps:,} decisions; at most {MAX_EPISODE_STEPS:,} are allowed "
            "(raise dt or lower episode_time)"
        )


def prepare_out_dir(out: str | os.PathLike[str]) -> Path:
    """The report folder ``out``, created if needed and checked writable; raises PreflightError."""
    text = os.fspath(out)
    if not text.strip():
        raise PreflightError("--out is empty: name a report folder (e.g. --out tscbench-report)")
    path = Path(text)
    try:
        path.resolve(strict=False)
    except (OSError, RuntimeError) as exc:  # a symlink loop: RuntimeError before 3.13, OSError after
        raise PreflightError(f"--out {text}: cannot resolve the path: {_why(exc)}") from None
    if path.exists() and not path.is_dir():
        raise PreflightError(f"--out {text}: exists and is not a folder")
    if path.is_symlink() and not path.exists():
        raise PreflightError(f"--out {text}: a dangling symbolic link")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise PreflightError(f"--out {text}: a part of the path exists and is not a folder") from None
    except OSError as exc:
        raise PreflightError(f"--out {text}: cannot create the folder: {_why(exc)}") from None
    for name in REPORT_FILES:
        f = path / name
        if (f.exists() or f.is_symlink()) and not f.is_file():
            raise PreflightError(f"--out {text}: {f} exists and is not a regular file")
    try:
        fd, probe = tempfile.mkstemp(prefix=".tscbench-probe-", dir=path)
        try:
            os.write(fd, b"probe\n")
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as exc:
        raise PreflightError(f"--out {text}: cannot write in the folder: {_why(exc)}") from None
    return path


def _why(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc)
