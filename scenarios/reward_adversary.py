"""The ``:adversary`` pay mode of a reward spec: traffic paid for bringing another role near a rule's
violation (issue 22 item 4; numpy only).

A term ``a=zipper_rule*K:adversary`` pays the traffic role ``a`` for lowering the *target role's*
robustness on ``zipper_rule``; the target is the scenario's ``role_under_test`` (``b`` in the
zipper). Only the literals that name the target are counted, so that the payment never rewards
the paying role for spoiling its own part of the rule (``not overlaps(a, works)`` is a's; the
bench's validity rules would call such an episode invalid anyway).

The literals. Each node that enters the chart's robustness with sign +1 (a consequence node,
:func:`tsc_core.syntax.charts.node_polarities`) is split into literals through ``and`` (and
``or`` under a ``not``); ``not`` flips a literal's sign; a literal counts when the target is
the only entity it reads (``not overlaps(b, works)``, ``right_lane.y_min < b.y``). A literal that
also reads another car (``b.x < a.x - 5``) is left out: the paying role could lower it by its own
position (a falling back beside b), i.e. be paid for breaking the rule itself; b's own literals
move only by what b does, which the traffic can provoke but not do. A node is

- an *invariant* when no sequence encloses it below the consequence (``NW`` of the zipper rule:
  no car overlaps the works, at every sample), and
- a *final* node when it is the last part of a sequence (``Q`` in ``seq(true, Q)``: the queue must
  hold on a final segment, i.e. by the end of a finite trace);

other nodes (the inner parts of a sequence) are not counted.

The per-sample value of a literal is its signed margin ``s * m`` clipped to ``[-C, C]`` and
divided by ``C`` (``C = ADVERSARY_CLIP`` = 10 m; a nan margin counts as ``C``): unitless, in
``[-1, 1]``, with the sign of the literal's truth. The term's *level* at sample ``t`` is::

    level_t = min( min over s <= t of the invariant literals' values at s,
                   the final literals' values at t )

(the running minimum for the invariants, the current value for the final demands: a clipped,
normalised stand-in for the robustness of the target's literals at the chart's earliest switching
point). It is paid as ``K * (level_{t-1} - level_t)`` every step (the level is kept per world from
its reset on), so that an episode's payments sum to ``K * (level_0 - level_T)``: the adversary
earns by how far it brought the target towards breaking the rule, and pays back a final demand
it let recover. The paying role's own terms (its safe-distance costs, the collision / offroad /
blocked-area penalties) are separate terms of the same spec and stay as they are.
"""

from __future__ import annotations

import math

import numpy as np

from tsc_core.evaluation.explain import format_atom_text
from tsc_core.syntax.charts import Concurrent, Node, Not, PremiseConsequence, Seq, children, node_polarities
from tsc_core.syntax.view_syntax import Compare, Geo, literals
from tsc_core.syntax.views import attr_refs

from .reward_spec import RewardSpecError

__all__ = ["ADVERSARY_CLIP", "AdversaryPlan", "adversary_plan"]

ADVERSARY_CLIP = 10.0  #: C [m]: a literal's margin is clipped to [-C, C] and divided by C


def atom_entities(atom) -> frozenset:
    """The entities an atom reads (``overlaps(b, works)``: {b}; ``b.x < a.x - 5``: {a, b})."""
    out: set = set()
    if isinstance(atom, Geo):
        out.add(atom.entity)
        if not atom.target_is_region:
            out.add(atom.target)
    elif isinstance(atom, Compare):
        out.update(a.owner for side in (atom.left, atom.right) for a in attr_refs(side) if not a.is_region)
    return frozenset(out)


def node_kinds(chart) -> dict[str, str]:
    """Node name -> ``"invariant"`` or ``"final"`` (module docstring); other nodes are left out."""
    out: dict[str, str] = {}

    def walk(c, in_seq: bool, last: bool) -> None:
        if isinstance(c, Node):
            if not in_seq:
                out.setdefault(c.name, "invariant")
            elif last:
                out.setdefault(c.name, "final")
        elif isinstance(c, PremiseConsequence):
            walk(c.consequence, False, False)
        elif isinstance(c, Seq):
            for k, p in enumerate(c.parts):
                walk(p, True, last or not in_seq if k == len(c.parts) - 1 else False)
        elif isinstance(c, (Concurrent, Not)):
            for p in children(c):
                walk(p, in_seq, last)
        else:
            for p in children(c):
                walk(p, in_seq, False)

    walk(chart, False, False)
    return out


class AdversaryPlan:
    """The counted literals of one ``:adversary`` term: atom columns and signs, split into the
    invariant and the final ones."""

    def __init__(self, inv_cols, inv_signs, fin_cols, fin_signs, labels) -> None:
        self.inv_cols = np.asarray(inv_cols, dtype=np.intp)
        self.inv_signs = np.asarray(inv_signs, dtype=np.float64)
        self.fin_cols = np.asarray(fin_cols, dtype=np.intp)
        self.fin_signs = np.asarray(fin_signs, dtype=np.float64)
        self.labels = tuple(labels)
        self._one = (self.inv_cols.tolist(), self.inv_signs.tolist(), self.fin_cols.tolist(), self.fin_signs.tolist())

    @staticmethod
    def _values(margins: np.ndarray, cols: np.ndarray, signs: np.ndarray) -> np.ndarray:
        x = np.nan_to_num(margins[:, cols] * signs, nan=ADVERSARY_CLIP)
        return np.clip(x, -ADVERSARY_CLIP, ADVERSARY_CLIP) / ADVERSARY_CLIP

    def sample(self, margins: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(invariant value, final value)`` per world of the current sample (``+1`` when none)."""
        B = margins.shape[0]
        inv = self._values(margins, self.inv_cols, self.inv_signs).min(axis=1) if len(self.inv_cols) else np.ones(B)
        fin = self._values(margins, self.fin_cols, self.fin_signs).min(axis=1) if len(self.fin_cols) else np.ones(B)
        return inv, fin

    def sample_one(self, margins_row: list) -> tuple[float, float]:
        """:meth:`sample` of one world on floats (the same operations: multiply, nan to C, clip, divide, min)."""
        out = []
        for cols, signs in ((self._one[0], self._one[1]), (self._one[2], self._one[3])):
            best = 1.0 if not cols else math.inf
            for j, s in zip(cols, signs):
                v = margins_row[j] * s
                v = ADVERSARY_CLIP if v != v else v
                v = min(max(v, -ADVERSARY_CLIP), ADVERSARY_CLIP) / ADVERSARY_CLIP
                best = v if v < best else best
            out.append(best)
        return out[0], out[1]


def adversary_plan(compiled, target: str, atom_index, where: str) -> AdversaryPlan:
    """The plan of an ``:adversary`` term on ``compiled`` against role ``target`` (a
    :class:`RewardSpecError` naming ``where`` when no literal of a consequence node names it)."""
    pols = node_polarities(compiled.chart)
    kinds = node_kinds(compiled.chart)
    cols: dict[str, tuple[list, list]] = {"invariant": ([], []), "final": ([], [])}
    labels = []
    for j, name in enumerate(compiled.node_names):
        if pols.get(name) != {1} or name not in kinds:
            continue
        lits = literals(compiled.views[j].expr, 1)
        if lits is None:
            continue
        for atom, sign in lits:
            if atom_entities(atom) == {target}:
                c, s = cols[kinds[name]]
                if (atom_index[atom], float(sign)) not in zip(c, s):
                    c.append(atom_index[atom])
                    s.append(float(sign))
                    labels.append(f"{kinds[name]} {name}: {'not ' if sign < 0 else ''}{format_atom_text(atom)}")
    if not labels:
        raise RewardSpecError(f"{where}: the adversary pay mode needs a literal of a consequence node that names the"
                              f" role under test {target!r} alone; chart {compiled.name!r} has none")
    return AdversaryPlan(*cols["invariant"], *cols["final"], labels)
