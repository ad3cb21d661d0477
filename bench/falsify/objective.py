"""The falsification objective: per-atom robustness and its normalised scalarisation (numpy only).

A chart's robustness is one number, the smallest margin on the path that decides it; in the
zipper rule that is usually a lane margin of a or c (about 1.1 m, the distance of a car on the
right lane from the works' edge), whatever b does. A search that sees only it is blind to how
close b came to breaking the rule elsewhere. So every *literal* of every consequence node gets its
own robustness:

- a *consequence node* is a node whose margin enters the chart's robustness only with sign +1
  (premise nodes enter with -1 and are left as they are);
- a node's view is split into literals through ``and`` (and through ``or`` under a ``not``);
  ``not`` flips a literal's sign; a view that is not such a conjunction stays one literal (its
  own margin);
- the *per-atom robustness* of literal ``l`` of node ``N`` is the chart's exact robustness
  (:func:`tsc_core.semantics.monitor.robustness`) when ``N``'s margin is replaced by ``l``'s signed margin,
  every other consequence node's margin by +inf, and every premise node's margin by
  ``+-PREMISE_MARGIN`` (1e6) with its sign (the premise keeps its truth values, so the same
  switching points count; with its own margins it would cap every term at the premise's margin,
  measured here: every zipper term equal to 1.99 m, the lane margin of P at the start).

The weakened chart (a literal instead of its conjunction) holds whenever the chart holds, so each
per-atom robustness is >= 0 when the chart holds; the chart's own robustness is < 0 exactly when
it is violated.

Scalarisation (``objective = "atoms"``): the terms (the chart's robustness and each per-atom
robustness, of every selected chart) are divided by their *scale* and the objective is the
minimum::

    J = min_t  rho_t / s_t,     s_t = max(std_t, 1e-3 * (|median_t| + 1))

where ``std_t`` and ``median_t`` are taken over the first batch of the search (the initial
design) and then frozen. The terms are in metres, m/s or seconds; dividing by their spread makes
them unitless and comparable ("how many spreads from breaking"); a term that hardly varies over
the space (the lane margin of a car that always keeps its lane) gets a small scale floor and so a
large J_t, and no longer hides the terms that move. Dividing by a positive scale keeps the sign,
so J < 0 exactly when a selected chart is violated. ``objective = "robustness"`` uses the charts'
robustness alone (min over the selected charts, in their own units): the blind baseline.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from tsc_core.evaluation.explain import format_atom_text
from tsc_core.evaluation.recorded import view_columns
from tsc_core.semantics.monitor import robustness
from tsc_core.syntax.charts import node_polarities
from tsc_core.syntax.view_syntax import literals

PENALTY = 1e6  #: the objective told to the optimiser for an invalid or faulted episode (steers the search away)

__all__ = ["SCALE_FLOOR", "atom_robustness", "literals", "node_polarities", "objective_value", "scales_from"]

SCALE_FLOOR = 1e-3
PREMISE_MARGIN = 1e6
_UNITS = {"x": "m", "y": "m", "v": "m/s", "heading": "rad"}


def atom_robustness(compiled, cache: Mapping) -> dict[str, float]:
    """Literal label (``"NODE: not overlaps(b, works)"``) -> its per-atom robustness (module docstring)."""
    values, margins = view_columns(compiled, cache)
    n = max((np.shape(m)[-1] for m in margins if np.ndim(m)), default=1)
    pols = node_polarities(compiled.chart)
    cons = [j for j, name in enumerate(compiled.node_names) if pols.get(name) == {1}]
    # the premise keeps its truth values but not its margins' size (they would cap every term)
    margins = [np.broadcast_to(np.asarray(m, dtype=float), (n,)) if j in cons
               else np.where(np.broadcast_to(np.asarray(values[j], dtype=bool), (n,)), PREMISE_MARGIN, -PREMISE_MARGIN)
               for j, m in enumerate(margins)]
    variants: list[tuple[str, int, np.ndarray]] = []
    for j in cons:
        lits = literals(compiled.views[j].expr, 1)
        if lits is None:
            variants.append((f"{compiled.node_names[j]}: {compiled.views[j].text.strip()}", j, margins[j]))
            continue
        for atom, sign in lits:
            m = np.broadcast_to(np.asarray(cache[atom][1], dtype=float), (n,)) * sign
            text = format_atom_text(atom)
            variants.append((f"{compiled.node_names[j]}: {'not ' if sign < 0 else ''}{text}", j, m))
    if not variants:
        return {}
    B = len(variants)
    stacked = []
    for k, m in enumerate(margins):
        rows = np.empty((B, n))
        for b, (_, j, mv) in enumerate(variants):
            rows[b] = mv if j == k else (np.inf if k in cons else m)
        stacked.append(rows)
    rho = np.asarray(robustness(compiled, stacked), dtype=float).reshape(B)
    out: dict[str, float] = {}
    for (label, _, _), r in zip(variants, rho):
        out[label] = min(out.get(label, np.inf), float(r))
    return out


def terms_of(result: Mapping, charts: Sequence[str], objective: str) -> dict[str, float]:
    """The objective's terms of one evaluation: ``"CHART"`` (its robustness) and, for ``atoms``,
    ``"CHART | NODE: literal"`` (per-atom robustness)."""
    out = {c: float(result["robustness"][c]) for c in charts}
    if objective == "atoms":
        for c in charts:
            for label, r in result["atoms"].get(c, {}).items():
                out[f"{c} | {label}"] = float(r)
    return out


def scales_from(term_rows: Sequence[Mapping[str, float]]) -> dict[str, float]:
    """Frozen per-term scales ``max(std, SCALE_FLOOR * (|median| + 1))`` over the initial design
    (finite values only; a term never finite there gets scale 1)."""
    names = sorted({k for row in term_rows for k in row})
    out = {}
    for k in names:
        vals = np.array([row[k] for row in term_rows if k in row and np.isfinite(row[k])], dtype=float)
        if len(vals) == 0:
            out[k] = 1.0
            continue
        out[k] = float(max(np.std(vals), SCALE_FLOOR * (abs(float(np.median(vals))) + 1.0)))
    return out


def objective_value(terms: Mapping[str, float], scales: Mapping[str, float] | None, objective: str) -> tuple[float, str]:
    """``(J, the term that gives it)``; ``robustness``: the smallest chart robustness (unscaled)."""
    best, which = np.inf, ""
    for k, r in terms.items():
        if objective != "atoms" and " | " in k:
            continue
        v = r if objective != "atoms" or scales is None else r / scales.get(k, 1.0)
        if v < best:
            best, which = v, k
    return float(best), which
