"""Keeping a run's finished episodes on disk as they finish, at a constant cost per episode.

The bench used to rewrite ``report.json`` in full after every episode: the n-th episode cost
O(n), a 1,000-cell sweep slowed down as it went. :class:`EpisodeJournal` instead

- appends each finished episode as one line of strict JSON to ``report.episodes.jsonl`` (flushed
  and fsync'ed: O(1) per episode, and a run killed even with SIGKILL keeps every finished episode
  there), and
- rewrites the partial ``report.json`` (``run.partial: true``, the episodes finished so far) only
  when the time since its last rewrite is at least :data:`REWRITE_FACTOR` times what that rewrite
  cost, so that the rewrites take at most about 1 / (1 + REWRITE_FACTOR) of the run's time
  whatever its length (amortised O(1) per episode); the first episode's is always written, and
  :meth:`flush` writes it at once (the bench calls it when a run stops early: a signal, an
  error).

The final ``report.json`` replaces the partial one; the journal is then removed (it holds
nothing the report does not). Its format is in ``docs/report-schema.md``.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from tsc_core.io.strictjson import dumps_strict

JOURNAL = "report.episodes.jsonl"
REWRITE_FACTOR = 9.0


class EpisodeJournal:
    """The episodes of one run as they finish (see the module docstring)."""

    def __init__(self, out: str | os.PathLike[str], write_partial: Callable[[list, Mapping], Any],
                 meta: Callable[[], Mapping]) -> None:
        self.path = Path(out) / JOURNAL
        self._fh = open(self.path, "w", encoding="utf-8")  # a new run starts a new journal
        self._write_partial, self._meta = write_partial, meta
        self.episodes: dict[int, dict] = {}
        self._dirty = False
        self._last_end = 0.0
        self._last_cost = 0.0

    def add(self, ep: dict, rewrite: bool = True) -> None:
        """One finished episode (an ``episode_to_json`` dict); ``rewrite=False``: journal it only
        (the last episode, which the final report.json has)."""
        self.episodes[int(ep["episode"])] = ep
        self._fh.write(dumps_strict(ep) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._dirty = rewrite
        if not rewrite:
            return
        now = time.perf_counter()
        if self._last_end == 0.0 or now - self._last_end >= REWRITE_FACTOR * self._last_cost:
            self.flush()

    def flush(self) -> None:
        """Rewrite the partial report.json now (if an episode finished since the last rewrite)."""
        if not self._dirty:
            return
        t0 = time.perf_counter()
        self._write_partial([self.episodes[k] for k in sorted(self.episodes)], self._meta())
        self._dirty = False
        self._last_end = time.perf_counter()
        self._last_cost = self._last_end - t0

    def close(self, remove: bool = False) -> None:
        try:
            self._fh.close()
        finally:
            if remove:
                try:
                    self.path.unlink()
                except OSError:
                    pass
