"""The reward engine of the scenario core: every role's named reward terms, computed from the sample.

:class:`RewardTerms` is built once per core from its :class:`~scenarios.reward_spec.RewardSpec`
and owns the terms' layout (one row per (role, term), role-major: the role's chart terms in spec
order, then the safety terms ``collision``, ``offroad`` [, ``blocked_area``]) and their values.
After every sample the core calls :meth:`RewardTerms.compute`, which reads only what the core
already computed (the monitors' DFA states, the letters, the atoms' values and margins) and
returns the ``(n_terms, B)`` term values and the ``(roles, B)`` rewards, each role's the sum of
its terms left to right.

A chart term's *level* is, for a :class:`~scenarios.reward_spec.ChartTerm`:

- ``paper``: Eq. 3 of the current letter (:func:`scenarios.bundle.paper_table`; a one-view chart:
  1 while its view holds, else -1); ``cost``: the same clipped to at most 0 (a one-view chart: 0
  while its view holds, else -1);
- otherwise the monitor's progress (``tsc_core.evaluation.rewards.progress_table``; -1 once violated for
  good), plus the robustness bonus ``tsc_core.evaluation.rewards.progress_reward(..., shaping, scale)`` with
  the views' margins combined from the atoms' (:func:`tsc_core.evaluation.recorded.view_columns`), plus the
  hold bonus ``hold * tanh(rho / hold_scale)`` (rho: the margin of the latest node, in sequence
  order, whose view holds now; only while the chart can still hold), and ``violated`` in place of
  the level once the chart is violated for good.

It is paid as ``weight * level`` on every ``reward_period``-th step (0 on the others) or, with
``delta``, as ``weight * (discount * level - level at the previous sample)`` on every step
(``discount`` 1 unless ``:delta^G``) (the level is
kept per world from its reset on). Plain terms (no bonus, no delta, the default violated value)
are one table lookup per step, grouped per (chart, kind) as before the spec existed. numpy only.

Single world: :meth:`RewardTerms.compute_one` is :meth:`RewardTerms.compute` of world 0 of a
``B = 1`` core on Python floats (the same operations in the same order), returning lists. The
general terms' levels there come from :meth:`RewardTerms._levels_one`: the views' values and
margins combined from the atoms' on floats (:mod:`scenarios.reward_one`: flat trees, each view
evaluated only where a term reads it; ``np.minimum`` / ``np.maximum`` semantics kept: the first nan
wins, the second operand on ties), ``progress_reward`` and the hold bonus on floats (``np.tanh`` on
the float); ``tests/test_single_world.py`` and
``tests/test_reward_levels_one.py`` compare both paths bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from tsc_core.evaluation.recorded import view_columns
from tsc_core.evaluation.rewards import ProgressTable, RewardError, paper_stage_values, progress_reward, progress_table

from .bundle import paper_table
from .reward_adversary import adversary_plan
from .reward_one import LazyViews, as_int_list, as_list, float_getter, int_getter, view_tree
from .reward_resolve import resolve_chart_terms
from .reward_spec import ChartTerm, RewardSpec, RewardSpecError

__all__ = ["RewardTerms"]


@dataclass(frozen=True, eq=False)
class _Term:
    """A chart term as computed: its spec, row, chart column and tables."""

    term: ChartTerm
    row: int
    column: int
    compiled: Any
    table: Any  # paper: (letters,) float table; else a ProgressTable
    hold_bits: tuple[int, ...]
    atoms: tuple  # the chart's atoms (their columns in the core's margins), for bonuses
    cols: np.ndarray
    plan: Any = None  # ``:adversary``: its scenarios.reward_adversary.AdversaryPlan


def _paper_tab(compiled, where: str = "") -> np.ndarray:
    if len(compiled.views) == 1:  # one view (Eq. 3 needs two nodes): 1 while it holds, else -1
        return np.array([-1.0, 1.0])
    try:
        return np.asarray(paper_table(compiled), dtype=np.float64)
    except RewardError as exc:
        raise RewardSpecError(f"{where}{exc}") from None


class RewardTerms:
    """Named reward terms of every role of a :class:`~scenarios.base.ScenarioCore` (see module doc)."""

    def __init__(self, core: Any, spec: RewardSpec | str | None = None) -> None:
        self.spec = spec = RewardSpec.parse(spec)
        sc, p, b = core.scenario, core.params, core._bundle
        self.roles = core.roles
        self.chart_terms: dict[str, tuple[ChartTerm, ...]] = resolve_chart_terms(sc, p, spec, b)
        self.safety = [("collision", p.collision_penalty), ("offroad", p.offroad_penalty)]
        if sc.blocked_regions:
            self.safety.append(("blocked_area", p.blocked_penalty))
        # layout: one row per (role, term), role-major; names unique per role (chart, chart#2, ...)
        layout, segments, saf_rows, saf_src, saf_pen = {}, [], [], [], []
        plain: dict[tuple[int, bool], list[int]] = {}
        self._general: list[_Term] = []
        self._weighted: list[tuple[int, float]] = []  # plain terms with a weight != 1: (row, weight)
        lt = b.letters
        row = 0
        for r in self.roles:
            names, start, seen = [], row, {}
            for t in self.chart_terms[r]:
                seen[t.chart] = seen.get(t.chart, 0) + 1
                names.append((t.chart if seen[t.chart] == 1 else f"{t.chart}#{seen[t.chart]}", row))
                c = core.chart_index[t.chart]
                comp = core.compiled[t.chart]
                if t.plain:
                    if t.paper and (c, True) not in plain:
                        _paper_tab(comp, f"chart reward {t.to_text()!r} of {r}: ")  # Eq. 3 applies to the chart
                    plain.setdefault((c, t.paper), []).append(row)
                    if t.weight != 1.0:
                        self._weighted.append((row, t.weight))
                elif t.adversary:
                    plan = adversary_plan(comp, _target(sc, r, t), lt.atom_index, f"chart reward {t.to_text()!r} of {r}")
                    self._general.append(_Term(t, row, c, comp, None, (), (), plan.inv_cols, plan))
                else:
                    if t.eq3:
                        table = _paper_tab(comp, f"chart reward {t.to_text()!r} of {r}: ")
                        if t.cost:
                            table = np.minimum(table, 0.0)
                    else:
                        table = b.progress[c] if b.progress[c] is not None else progress_table(comp)
                    bits: tuple[int, ...] = ()
                    if t.hold:
                        try:
                            bits = tuple(int(x) for x in paper_stage_values(comp)[0])
                        except RewardError as exc:
                            raise RewardSpecError(f"chart reward {t.to_text()!r} of {r}: the hold bonus (~) needs"
                                                  f" a sequence of nodes: {exc}") from None
                    atoms = tuple(dict.fromkeys(a for v in comp.views for a in v.atoms))
                    cols = np.array([lt.atom_index[a] for a in atoms], dtype=np.intp)
                    self._general.append(_Term(t, row, c, comp, table, bits, atoms, cols))
                row += 1
            for s_i, (name, penalty) in enumerate(self.safety):
                saf_rows.append(row)
                saf_src.append((s_i, core.role_index[r]))
                saf_pen.append(-penalty)
                names.append((name, row))
                row += 1
            layout[r] = names
            segments.append(list(range(start, row)))
        self.n_terms = row
        self.layout: dict[str, list[tuple[str, int]]] = layout
        self.role_rows = segments
        self._plain = []
        for (c, is_paper), rows in plain.items():
            if is_paper:
                tab = _paper_tab(b.compiled[c], f"chart reward {b.names[c]}:paper: ")
            else:  # a chart without a full table: per-state values on demand (indexable like an array)
                tab = b.progress[c].value if b.progress[c] is not None else progress_table(b.compiled[c]).value
            self._plain.append((c, is_paper, tab, rows))
        self._saf_rows = np.array(saf_rows, dtype=np.intp)
        self._saf_s = np.array([a for a, _ in saf_src], dtype=np.intp)
        self._saf_i = np.array([i for _, i in saf_src], dtype=np.intp)
        self._saf_pen = np.array(saf_pen, dtype=np.float64)[:, None]
        self._delta = [g for g in self._general if g.term.delta]
        self._level = np.zeros((len(self._general), core.batch_size))  # the latest sample's level per term
        # ``:adversary`` terms: the invariant literals' running minimum per world (scenarios.reward_adversary)
        self._adv_run = np.full_like(self._level, np.inf)
        self._adv_next = self._adv_run.copy()
        # the single-world path: float tables as lists, safety terms as (row, flag, vehicle, -penalty)
        self._plain_one = [(c, is_paper, as_list(tab), rows) for c, is_paper, tab, rows in self._plain]
        self._saf_one = [(row, int(s_), int(i), float(pen))
                         for row, s_, i, pen in zip(saf_rows, self._saf_s, self._saf_i, self._saf_pen[:, 0].tolist())]
        self._period = int(p.reward_period)
        self._init_one()

    def term_names(self, role: str) -> tuple[str, ...]:
        return tuple(n for n, _ in self.layout[role])

    # -- levels -----------------------------------------------------------------------------------

    def _levels(self, core: Any) -> np.ndarray:
        """``(n_general, B)`` the level of every general term at the current sample."""
        out = np.empty((len(self._general), core.batch_size))
        state, letters = core.monitors.state, core.letters
        views: dict[int, tuple[list, list]] = {}  # chart column -> view values and margins, once per sample
        for k, g in enumerate(self._general):
            t = g.term
            if t.eq3:
                out[k] = g.table[letters[:, g.column]]
                continue
            if t.adversary:  # the invariants' running minimum (committed by compute / reset), the final value now
                inv, fin = g.plan.sample(core.margins)
                self._adv_next[k] = run = np.minimum(self._adv_run[k], inv)
                out[k] = np.minimum(run, fin)
                continue
            st = state[:, g.column]
            table: ProgressTable = g.table
            value = np.asarray(table.value[st], dtype=np.float64)
            level = value
            if t.shaping or t.hold:
                if g.column not in views:
                    vals, mars = core.atom_values, core.margins
                    cache = {a: (vals[:, j], mars[:, j]) for a, j in zip(g.atoms, g.cols)}
                    views[g.column] = view_columns(g.compiled, cache)
                vv, vm = views[g.column]
                if t.shaping:
                    level = progress_reward(g.compiled, table, st, vm, t.shaping, t.scale)
                if t.hold:  # how robustly the latest node whose view holds now holds
                    rho = np.full(level.shape, np.nan)
                    for bit in g.hold_bits:
                        rho = np.where(vv[bit], vm[bit], rho)
                    ok = (value >= 0) & np.isfinite(rho)
                    level = level + np.where(ok, t.hold * np.tanh(np.nan_to_num(rho) / t.hold_scale), 0.0)
            if t.accept:  # the monitor accepts now (progress 1: no letter left to need)
                level = level + np.where(value >= 1.0, t.accept, 0.0)
            if t.violated != -1.0:
                level = np.where(value < 0, t.violated, level)
            out[k] = level
        return out

    def _init_one(self) -> None:
        """The general terms' plans for :meth:`_levels_one`: per term (kind, its tables as bound
        getters (:func:`scenarios.reward_one.float_getter`), the views as flat trees over positions
        in the atoms read per sample (:func:`scenarios.reward_one.view_tree`), the hold bits last first)."""
        cols: dict[int, int] = {}  # atom column -> position in the per-sample lists
        views: dict[int, int] = {}  # chart column -> position in the per-sample view list
        self._view_trees: list[tuple] = []
        plans = []
        for g in self._general:
            t = g.term
            if t.eq3:
                plans.append((0, float_getter(as_list(g.table)), g.column, None, None, t, -1, ()))
                continue
            if t.adversary:
                plans.append((2, None, g.column, None, None, t, -1, g.plan))
                continue
            table: ProgressTable = g.table
            v = -1
            if t.shaping or t.hold:
                if g.column not in views:
                    for j in g.cols.tolist():
                        cols.setdefault(j, len(cols))
                    pos = {a: cols[j] for a, j in zip(g.atoms, g.cols.tolist())}
                    views[g.column] = len(self._view_trees)
                    self._view_trees.append(tuple(view_tree(vw.expr, pos) for vw in g.compiled.views))
                v = views[g.column]
            needed = int_getter(as_int_list(table.needed)) if t.shaping else None
            plans.append((1, float_getter(as_list(table.value)), g.column, needed, float(table.stage), t, v,
                          g.hold_bits[::-1]))
        self._plans_one = plans
        self._one_cols = np.array(list(cols), dtype=np.intp)

    def _levels_one(self, core: Any, state: list | None = None, letters: list | None = None) -> list[float]:
        """:meth:`_levels` of world 0 of a ``B = 1`` core as a list of floats (same operations in
        the same order; each view evaluated only where a term reads it, once per sample).
        ``state`` / ``letters``: the monitors' states and the letters of world 0 as lists, where the
        caller has them."""
        if state is None:
            state, letters = core.monitors.state[0].tolist(), core.letters[0].tolist()
        lazy = None
        if len(self._one_cols):
            vals = core.atom_values[0].take(self._one_cols).tolist()
            mars = core.margins[0].take(self._one_cols).tolist()
            lazy = [LazyViews(trees, vals, mars) for trees in self._view_trees]
        out = []
        row = None
        for k, (kind, at, column, needed, stage, t, v, hold_rev) in enumerate(self._plans_one):
            if kind == 0:
                out.append(at(letters[column]))
                continue
            if kind == 2:  # :adversary (hold_rev: its plan); np.minimum on floats (no nan here)
                row = core.margins[0].tolist() if row is None else row
                inv, fin = hold_rev.sample_one(row)
                run = float(self._adv_run[k, 0])
                run = inv if inv < run else run
                self._adv_next[k, 0] = run
                out.append(fin if fin < run else run)
                continue
            st = state[column]
            value = at(st)
            level = value
            if v >= 0:
                views = lazy[v]
                if t.shaping:  # tsc_core.evaluation.rewards.progress_reward on floats
                    need = needed(st)
                    rho = math.inf
                    j, n_views = 0, len(views.trees)
                    while need and j < n_views:  # the needed views in order (np.minimum(rho, m) of their margins)
                        if need & 1:
                            m = views.get(j)[1]
                            rho = rho if (rho < m or rho != rho) else m
                        need >>= 1
                        j += 1
                    bonus = float(np.tanh(rho / t.scale)) if math.isfinite(rho) else 0.0
                    level = value + t.shaping * stage * bonus if value >= 0 else value
                if t.hold:  # the margin of the latest node (in sequence order) whose view holds
                    rho = math.nan
                    for bit in hold_rev:
                        b, m = views.get(bit)
                        if b:
                            rho = m
                            break
                    ok = value >= 0 and math.isfinite(rho)
                    level = level + (t.hold * float(np.tanh(rho / t.hold_scale)) if ok else 0.0)
            if t.accept:
                level = level + (t.accept if value >= 1.0 else 0.0)
            if t.violated != -1.0 and value < 0:
                level = float(t.violated)
            out.append(level)
        return out

    def reset(self, core: Any, mask: np.ndarray | None) -> None:
        """After a reset sample: the delta terms' levels of the reset worlds start from it."""
        if not self._general:
            return
        m = None if mask is None else np.asarray(mask, dtype=bool)[None, :]
        self._adv_run = np.where(True if m is None else m, np.inf, self._adv_run)
        level = self._levels(core)
        if m is None:
            self._level = level
            self._adv_run = self._adv_next.copy()
        else:
            self._level = np.where(m, level, self._level)
            self._adv_run = np.where(m, self._adv_next, self._adv_run)

    def compute(self, core: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(term values (n_terms, B), rewards (roles, B))`` of the sample just taken after a step."""
        B = core.batch_size
        paid = core.steps % core.params.reward_period == 0
        T = np.empty((self.n_terms, B))
        state, letters = core.monitors.state, core.letters
        for c, is_paper, tab, rows in self._plain:
            v = tab[(letters if is_paper else state)[:, c]]
            for row in rows:
                np.multiply(v, paid, out=T[row])
        for row, w in self._weighted:
            T[row] = w * T[row]
        if self._general:
            before, level = self._level, self._levels(core)
            for k, g in enumerate(self._general):
                w = g.term.weight
                if g.term.adversary:
                    T[g.row] = w * (before[k] - level[k])
                else:
                    T[g.row] = w * (g.term.discount * level[k] - before[k]) if g.term.delta else w * (level[k] * paid)
            self._level = level
            self._adv_run = self._adv_next.copy()
        if len(self._saf_rows):
            T[self._saf_rows] = core.flags[self._saf_s, :, self._saf_i] * self._saf_pen
        R = np.empty((len(self.roles), B))
        for k, rows in enumerate(self.role_rows):
            np.add(T[rows[0]], 0.0, out=R[k])  # 0.0 + first term, then left to right
            for row in rows[1:]:
                np.add(R[k], T[row], out=R[k])
        return T, R

    def compute_one(self, core: Any, flags: list) -> tuple[list[float], list[float]]:
        """:meth:`compute` of world 0 of a ``B = 1`` core as lists (term values, rewards per role).

        ``flags``: ``core.flags[:, 0].tolist()`` (per flag, per vehicle). Same floating-point
        operations in the same order as :meth:`compute`: a table value times the paid flag (1.0
        or 0.0, as numpy casts the bool), the weight times that, a flag (1.0 or 0.0) times the
        negated penalty, and each role's sum ``0.0 + first + second + ...``.
        """
        steps = core.steps.item()
        pay = 1.0 if steps % self._period == 0 else 0.0
        T = [0.0] * self.n_terms
        state, letters = core.monitors.state[0].tolist(), core.letters[0].tolist()
        for c, is_paper, tab, rows in self._plain_one:
            k = (letters if is_paper else state)[c]
            v = tab[k] if type(tab) is list else float(tab[np.array([k])][0])
            v = v * pay
            for row in rows:
                T[row] = v
        for row, w in self._weighted:
            T[row] = w * T[row]
        if self._general:  # the bonuses' levels on floats
            before, level = self._level[:, 0].tolist(), self._levels_one(core, state, letters)
            for k, g in enumerate(self._general):
                w = g.term.weight
                if g.term.adversary:
                    T[g.row] = w * (before[k] - level[k])
                else:
                    T[g.row] = w * (g.term.discount * level[k] - before[k]) if g.term.delta else w * (level[k] * pay)
            self._level = np.array(level)[:, None]
            self._adv_run = self._adv_next.copy()
        for row, s_, i, pen in self._saf_one:
            T[row] = (1.0 if flags[s_][i] else 0.0) * pen
        R = []
        for rows in self.role_rows:
            r = T[rows[0]] + 0.0
            for row in rows[1:]:
                r = r + T[row]
            R.append(r)
        return T, R


def _target(sc: Any, role: str, t: ChartTerm) -> str:
    """The role an ``:adversary`` term of ``role`` works against: the scenario's role under test."""
    rut = getattr(sc, "role_under_test", None)
    if rut is None or rut == role:
        raise RewardSpecError(f"chart reward {t.to_text()!r} of {role}: the adversary pay mode works against the role"
                              f" under test of {sc.id} ({rut}), which must be another role")
    return rut
