"""Compiled scenario bundles: a scenario's charts compiled once per process and sample period.

Owns the per-(scenario class, sample period) cache :func:`bundle` (keyed by the class, not its
id, so a class registered with ``replace=True`` compiles its own charts): the chart files, their compiled
charts, the fast letters (:class:`tsc_core.evaluation.letters.Letters`), which charts are sequences of nodes
(Eq. 3 of the seed paper applies), their progress tables, the regions of their boards, the
tables of the charts without a full table over the letters the state can produce
(:mod:`tsc_core.semantics.tabulate`), and :func:`paper_table` (Eq. 3 per letter).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tsc_core import ChartFile, CompiledChart
from tsc_core.evaluation.letters import Letters
from tsc_core.evaluation.rewards import paper_stage_values, progress_table
from tsc_core.semantics.tabulate import Tabulated, feasible_letters, tabulate

from .declaration import Scenario

__all__ = ["Bundle", "bundle", "paper_table"]


@dataclass(eq=False)
class Bundle:
    """Everything compiled for one scenario and sample period (immutable after construction)."""

    names: tuple[str, ...]
    files: dict[str, ChartFile]
    compiled: tuple[CompiledChart, ...]
    letters: Letters
    paper_ok: tuple[bool, ...]
    progress: tuple[Any, ...]
    regions: dict[str, Any]
    tabulated: dict[int, Tabulated]  # chart index -> its table over the feasible letters (no full table)


_BUNDLES: dict[tuple, Bundle] = {}
_MOVED_KEPT = 4  # bundles of moved regions kept (each its own compiled charts)


def bundle(scenario: type[Scenario], sample_dt: float, params: Any = None) -> Bundle:
    """The compiled bundle of ``scenario`` at sample period ``sample_dt`` [s] (cached per process);
    ``params``: the scenario's params where they move a chart region (``Scenario.charts_key``, for
    example the zipper's ``works_x``)."""
    ck = scenario.charts_key(params) if params is not None else ()
    key = (scenario, round(sample_dt, 12), *ck)  # the class, not its id: a replaced class has its own charts
    hit = _BUNDLES.get(key)
    if hit is None:
        files = scenario.chart_files_for(params) if ck else scenario.chart_files()
        names = tuple(files)
        compiled = tuple(files[n].compile(sample_dt) for n in names)
        paper_ok = []
        for c in compiled:
            try:
                paper_stage_values(c)
                paper_ok.append(True)
            except ValueError:
                paper_ok.append(False)
        regions: dict[str, Any] = {}
        for f in files.values():
            regions.update(f.board.regions)
        letters = Letters(scenario.roles, compiled)
        tabulated = {}
        for c, ch in enumerate(compiled):
            if not ch.uses_table:
                feasible = feasible_letters(letters, c)
                tab = None if feasible is None else tabulate(ch, feasible)
                if tab is not None:
                    tabulated[c] = tab
        hit = Bundle(
            names,
            files,
            compiled,
            letters,
            tuple(paper_ok),
            tuple(progress_table(c) if c.uses_table else None for c in compiled),  # None: built when asked
            regions,
            tabulated,
        )
        moved = [k for k in _BUNDLES if len(k) > 2]
        if ck and len(moved) >= _MOVED_KEPT:  # a search over a region's place: keep only the last few
            del _BUNDLES[moved[0]]
        _BUNDLES[key] = hit
    return hit


def paper_table(compiled: CompiledChart) -> np.ndarray:
    """Eq. 3 per letter of a sequence-of-nodes chart: ``tab[letter] == paper_reward(views of letter)``."""
    bits, stage = paper_stage_values(compiled)
    letters = np.arange(1 << len(compiled.views), dtype=np.int64)
    out = np.full(len(letters), -1.0)
    for b, value in zip(bits, stage):  # later nodes overwrite earlier ones, as paper_reward
        out = np.where(letters >> b & 1, value, out)
    return out
