"""MonitorBank: one exact online monitor per chart, stepped together for a batch of worlds.

Owns the batched online monitoring of several compiled charts over ``B`` worlds: charts with a
full transition table share one flat table (one gather per sample for all charts); charts too
large for a table are stepped on their lazy automaton (``CompiledChart.lazy_table``). Status,
holds and can_hold per (world, chart), the sample at which a chart became violated for good, and
an info table for one-gather info dicts. Equivalent to one :class:`tsc_core.semantics.monitor.OnlineMonitor`
per chart (tested).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .compiled import CompiledChart
from .monitor import OnlineMonitor, Status
from .tabulate import Tabulated

__all__ = ["MonitorBank"]


class MonitorBank:
    """One exact online monitor per chart, stepped together (one table lookup per sample).

    Equivalent to one :class:`tsc_core.semantics.monitor.OnlineMonitor` per chart (same DFA states, same
    Status codes; :meth:`monitor` returns one with the current state of a chart). ``state`` is
    ``(B, C)`` int32 (DFA state of chart ``c`` in world ``b``), ``first_violation`` ``(B, C)`` the
    sample index at which the chart became violated for good (-1: not yet), ``samples`` ``(B,)``.
    """

    def __init__(self, charts: Sequence[CompiledChart], batch_size: int,
                 tabulated: Mapping[int, Tabulated] | None = None) -> None:
        self.charts = tuple(charts)
        self.batch_size = batch_size
        tabulated = dict(tabulated or {})
        # charts too large for a full table are stepped on their lazy automaton (a one-state dummy
        # region in the flat table keeps the fast path branch-free); their info lives after the
        # tables. A chart with a tabulation (tsc_core.semantics.tabulate) is stepped on it like a table chart,
        # its states in the lazy numbering; its -1 cells are derived on the lazy automaton when met.
        self._lazy = [c for c, ch in enumerate(charts) if not ch.uses_table and c not in tabulated]
        self._tabulated = {c: t for c, t in tabulated.items() if not charts[c].uses_table}
        rows = []  # per chart: (table, status, holds, can_hold) or None
        for c, ch in enumerate(charts):
            if ch.uses_table:
                rows.append((ch.dfa.table, ch.status, ch.holds, ch.can_hold))
            elif c in self._tabulated:
                t = self._tabulated[c]
                rows.append((t.table, t.status, t.holds, t.can_hold))
            else:
                rows.append(None)
        sizes = [1 if r is None else r[0].shape[0] for r in rows]
        self._off = np.cumsum([0] + sizes[:-1]).astype(np.int64)
        width = max([1] + [r[0].shape[1] for r in rows if r is not None])
        table = np.zeros((sum(sizes) or 1, width), dtype=np.int32)
        for r, o in zip(rows, self._off):
            if r is not None:
                table[o : o + r[0].shape[0], : r[0].shape[1]] = r[0]
        self._tab = table
        self._holes = bool(self._tabulated)  # cells of -1 may be met
        self._n_tab = {c: t.n_states for c, t in self._tabulated.items()}

        def arr(k: int, dummy) -> list:
            return [np.array([dummy]) if r is None else np.asarray(r[k]) for r in rows]

        self._status = np.concatenate(arr(1, Status.PENDING) or [np.zeros(1)]).astype(np.int64)
        self._holds = np.concatenate(arr(2, False) or [np.zeros(1, bool)]).astype(bool)
        self._can_hold = np.concatenate(arr(3, True) or [np.zeros(1, bool)]).astype(bool)
        self._width = width
        self._flat_tab = table.ravel()
        self._violated = self._status == Status.VIOLATED
        self._violated_list = self._violated.tolist()
        self._charts_idx = list(range(len(charts)))
        self._off_list = self._off.tolist()
        # (global state, 3): status, holds, can_hold as ints (one gather for an info dict)
        self._info = np.stack([self._status, self._holds, self._can_hold], axis=1).astype(np.int64)
        self._info_lazy: tuple = ()
        self.state = np.zeros((batch_size, len(charts)), dtype=np.int32)
        self.first_violation = np.full((batch_size, len(charts)), -1, dtype=np.int64)
        self.samples = np.zeros(batch_size, dtype=np.int64)

    def reset(self, mask: np.ndarray | None = None) -> None:
        sel = slice(None) if mask is None else mask
        self.state[sel] = 0
        self.first_violation[sel] = -1
        self.samples[sel] = 0

    def step(self, letters: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Advance every chart of every world (or of the worlds in ``mask``) by one sample."""
        if self.batch_size == 1 and mask is None and not self._lazy:
            return self._step_one(letters)
        if self._lazy:
            return self._step_lazy(letters, mask)
        g = self.state + self._off
        g *= self._width
        g += letters
        nxt = self._flat_tab[g]
        if self._holes and (nxt < 0).any() and not self._fill(nxt, letters, mask):
            return self._step_lazy(letters, mask)
        if mask is None:
            self.state[...] = nxt
        else:
            self.state[mask] = nxt[mask]
        np.add(self.state, self._off, out=g)
        self._count_sample(self._violated[g], mask)

    def _step_one(self, letters: np.ndarray) -> None:
        """:meth:`step` of a single world with table charts only, on Python ints (same result)."""
        item, w, off = self._flat_tab.item, self._width, self._off_list
        nxt = [item((s + o) * w + lt) for s, o, lt in zip(self.state.tolist()[0], off, letters.tolist()[0])]
        if self._holes and min(nxt) < 0:
            arr = np.array([nxt], dtype=np.int32)
            if not self._fill(arr, letters, None):
                return self._step_lazy(letters, None)
            nxt = arr[0].tolist()
        self.state[0] = nxt
        violated = self._violated_list
        self.advance_one(None, [c for c, s, o in zip(self._charts_idx, nxt, off) if violated[s + o]])

    def violated_one(self) -> tuple[int, ...]:
        """The charts of world 0 whose current state is violated for good (table and tabulated
        charts; for :meth:`advance_one`)."""
        violated = self._violated_list
        return tuple(c for c, s, o in zip(self._charts_idx, self.state.tolist()[0], self._off_list) if violated[s + o])

    def advance_one(self, row: np.ndarray | None, violated: Sequence[int]) -> None:
        """:meth:`step` of a single world (no chart on its lazy automaton) to a successor that is
        already known: ``row`` the ``(1, C)`` states an earlier :meth:`step` from the current states
        with the same letters reached (None: the states stay), ``violated`` :meth:`violated_one`
        of those states. The same state, first violations and sample count as that :meth:`step`
        (the transition is a function of the states and the letters)."""
        if row is not None:
            self.state[...] = row
        samples = self.samples
        sample = samples.item(0)
        if violated:
            fv = self.first_violation
            for c in violated:
                if fv.item(0, c) < 0:
                    fv[0, c] = sample
        samples[0] = sample + 1

    def _fill(self, nxt: np.ndarray, letters: np.ndarray, mask: np.ndarray | None) -> bool:
        """Derive the -1 cells of ``nxt`` (tabulated charts) on the lazy automaton, in place, and
        write them into the table; False (and the charts concerned switched to lazy stepping) if
        one leads to a state beyond the table."""
        bad = nxt < 0
        if mask is not None:
            bad &= mask[:, None]
            nxt[~mask[:, None] & (nxt < 0)] = 0  # worlds that do not step: any valid row
        ok = True
        for b, c in zip(*np.nonzero(bad)):
            if c in self._lazy:
                continue
            s, a = int(self.state[b, c]), int(letters[b, c])
            n = self.charts[c].auto.step(s, a)
            nxt[b, c] = n
            if n < self._n_tab[c]:
                self._tab[self._off[c] + s, a] = n
            elif c not in self._lazy:
                self._lazy = sorted(self._lazy + [c])
                self._info_lazy = ()
                ok = False
        return ok

    def _step_lazy(self, letters: np.ndarray, mask: np.ndarray | None) -> None:
        """:meth:`step` with some charts on their lazy automaton (vectorised lookup of seen cells)."""
        lz = self._lazy
        g = self.state + self._off
        g *= self._width
        g += letters
        g[:, lz] = self._off[lz] * self._width  # the lazy charts' dummy rows
        nxt = self._flat_tab[g]
        if self._holes and (nxt < 0).any() and not self._fill(nxt, letters, mask):
            return self._step_lazy(letters, mask)
        for c in lz:
            nxt[:, c] = self.charts[c].lazy_table.step(self.state[:, c], letters[:, c])
        if mask is None:
            self.state[...] = nxt
        else:
            self.state[mask] = nxt[mask]
        self._count_sample(self.status == Status.VIOLATED, mask)

    def _count_sample(self, newly: np.ndarray, mask: np.ndarray | None) -> None:
        """After a step: the first violation of each (world, chart) violated now, one more sample.

        ``newly`` (B, C) bool, violated after this sample; consumed (modified in place).
        """
        newly &= self.first_violation < 0
        if mask is not None:
            newly &= mask[:, None]
        if newly.any():
            self.first_violation[newly] = np.broadcast_to(self.samples[:, None], newly.shape)[newly]
        if mask is None:
            self.samples += 1
        else:
            self.samples[mask] += 1

    def _lazy_info(self) -> tuple[np.ndarray, np.ndarray]:
        """Info rows of the lazy charts' states seen so far, after the tables, and their offsets."""
        sizes = tuple(self.charts[c].auto.n_states for c in self._lazy)
        if not self._info_lazy or self._info_lazy[0] != sizes:
            rows, offs, at = [self._info], [], len(self._info)
            for c, n in zip(self._lazy, sizes):
                ch, states = self.charts[c], np.arange(n)
                rows.append(np.stack([ch.status_of(states), ch.holds_of(states), ch.can_hold_of(states)], axis=1))
                offs.append(at)
                at += n
            self._info_lazy = (sizes, np.concatenate(rows).astype(np.int64), np.array(offs, dtype=np.int64))
        return self._info_lazy[1], self._info_lazy[2]

    @property
    def info_table(self) -> np.ndarray:
        """``(global state, 3)``: status, holds, can_hold as ints (index with :meth:`global_states`)."""
        return self._lazy_info()[0] if self._lazy else self._info

    def global_states(self) -> np.ndarray:
        """``(B, C)`` index of each chart's current state in :attr:`info_table`."""
        g = self.state + self._off
        if self._lazy:
            g[:, self._lazy] = self.state[:, self._lazy] + self._lazy_info()[1]
        return g

    def _column(self, k: int) -> np.ndarray:
        """Column k (status, holds, can_hold) per world and chart, table charts and lazy ones."""
        g = self.state + self._off
        g[:, self._lazy] = self._off[self._lazy]  # their dummy rows; overwritten below
        out = (self._status, self._holds, self._can_hold)[k][g]
        for c in self._lazy:
            ch = self.charts[c]
            out[:, c] = (ch.status_of, ch.holds_of, ch.can_hold_of)[k](self.state[:, c])
        return out

    @property
    def status(self) -> np.ndarray:
        """``(B, C)`` Status codes."""
        return self._column(0) if self._lazy else self._status[self.state + self._off]

    @property
    def holds(self) -> np.ndarray:
        return self._column(1) if self._lazy else self._holds[self.state + self._off]

    @property
    def can_hold(self) -> np.ndarray:
        return self._column(2) if self._lazy else self._can_hold[self.state + self._off]

    def monitor(self, c: int) -> OnlineMonitor:
        """A standalone OnlineMonitor for chart ``c`` holding the current state (a copy)."""
        m = OnlineMonitor(self.charts[c], self.batch_size)
        m.state[...] = self.state[:, c]
        m.samples[...] = self.samples
        m.first_violation[...] = self.first_violation[:, c]
        return m
