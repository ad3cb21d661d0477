"""Offline checks from what an online run already computed: no view is evaluated again.

An online run (the batched scenario core with its :class:`tsc_core.evaluation.letters.Letters`) evaluates
every atom of every chart at every sample, its value and its signed margin, and packs each
chart's view values into a letter. :class:`AtomRecord` keeps those per sample of one episode;
:func:`check_recorded` and :func:`explain_recorded` then give the same
:class:`~tsc_core.semantics.monitor.CheckResult` and :class:`~tsc_core.evaluation.explain_records.Explanation` as
:func:`~tsc_core.semantics.monitor.check_trace` / :func:`~tsc_core.evaluation.explain.explain` on the recorded
signals, with the views' values and margins combined from the atoms' (``and`` = min, ``or`` =
max, ``not`` = minus, exactly as :mod:`tsc_core.syntax.views` combines them) and the letters taken from
the run. They agree wherever the run's atom values and margins equal the reference evaluator's:
exactly for the atom forms of the shipped charts (linear comparisons, geometric atoms, the
safe-distance closures), up to rounding of re-associated sums otherwise (see
:mod:`tsc_core.evaluation.letters`); the bench tests compare both paths on seeded episodes.

numpy only; the record is filled sample by sample (:meth:`AtomRecord.add`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..semantics.monitor import CheckResult, CompiledChart, check_views
from ..syntax.views import Evaluator
from .explain import explain
from .explain_records import Explanation

__all__ = ["AtomRecord", "check_recorded", "explain_recorded", "view_columns"]


class AtomRecord:
    """Atom values and margins (and letters of several charts) per sample of one recorded run.

    ``atoms``: the atoms in column order (e.g. the core's ``Letters.atoms``); ``n_charts``: the
    letter columns kept; ``capacity``: the most samples (rows are preallocated).
    """

    def __init__(self, atoms: Sequence[Any], n_charts: int, capacity: int) -> None:
        self.atoms = tuple(atoms)
        self.values = np.zeros((capacity, len(self.atoms)), dtype=bool)
        self.margins = np.zeros((capacity, len(self.atoms)))
        self.letters = np.zeros((capacity, n_charts), dtype=np.int64)
        self.n = 0

    def clear(self) -> None:
        self.n = 0

    def add(self, values: np.ndarray, margins: np.ndarray, letters: np.ndarray) -> None:
        """Append one sample: atom values (n_atoms,), margins (n_atoms,), letters (n_charts,)."""
        if self.n >= len(self.values):
            raise IndexError(f"AtomRecord holds at most {len(self.values)} samples")
        self.values[self.n] = values
        self.margins[self.n] = margins
        self.letters[self.n] = letters
        self.n += 1

    def atom_cache(self) -> dict:
        """atom -> (values (n,), margins (n,)) of the recorded samples (views of the record)."""
        n = self.n
        return {a: (self.values[:n, k], self.margins[:n, k]) for k, a in enumerate(self.atoms)}


def _check_atoms(compiled: CompiledChart, cache: Mapping) -> None:
    missing = [a for v in compiled.views for a in v.atoms if a not in cache]
    if missing:
        raise KeyError(f"chart {compiled.name!r}: the record has no column for atom {missing[0]!r}")


def view_columns(compiled: CompiledChart, cache: Mapping) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per node view (bit order): values and margins combined from the recorded atoms in ``cache``."""
    _check_atoms(compiled, cache)
    work = dict(cache)  # every atom is in it: the evaluator (no signals) is never asked
    ev = Evaluator(compiled.board, {})
    values, margins = [], []
    for v in compiled.views:
        b, m = v.evaluate({}, ev, work)
        values.append(b)
        margins.append(m)
    return values, margins


def check_recorded(
    compiled: CompiledChart,
    cache: Mapping,
    times: np.ndarray,
    dt: float | None = None,
    letters: np.ndarray | None = None,
) -> CheckResult:
    """:func:`~tsc_core.semantics.monitor.check_trace` from recorded atoms (``cache``: atom -> (values,
    margins) per sample) and, when given, the run's letters of this chart (n,)."""
    values, margins = view_columns(compiled, cache)
    return check_views(compiled, values, margins, times, dt, letters=letters)


def explain_recorded(
    compiled: CompiledChart,
    cache: Mapping,
    signals: Mapping[str, np.ndarray],
    times: np.ndarray,
    result: CheckResult,
    dt: float | None = None,
) -> Explanation:
    """:func:`~tsc_core.evaluation.explain.explain` from recorded atoms (``signals`` only give the entity
    attributes the facts quote)."""
    _check_atoms(compiled, cache)
    return explain(compiled, signals, times, result, dt, atoms=cache)
