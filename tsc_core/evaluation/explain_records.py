"""The records of an explanation (:mod:`tsc_core.evaluation.explain`): what they hold, how they read, their JSON.

- :class:`AtomFact`: one atom at one sample: its value and the value its node needed, its signed
  margin with the unit, the attribute values it read and a context such as "b is 2.3 m behind a".
- :class:`NodeReason`: a node that matters for the verdict at its decisive sample, with its atoms.
- :class:`Explanation`: the verdict's nodes, the one-line summary, and the robustness decomposed
  to the (node, sample, atom) whose margin is the chart's robustness.

Each has ``text()`` (or ``summary``) for people and ``as_dict()`` for the reports (non-finite numbers
as the strings ``"inf"``, ``"-inf"``, ``"nan"``). They are frozen values; :func:`tsc_core.evaluation.explain.explain`
builds them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..robust import RobustnessResult

__all__ = ["SUMMARY_ATOMS", "AtomFact", "Explanation", "NodeReason"]

#: Atoms named per node in the one-line summary (all of them are in the records).
SUMMARY_ATOMS = 2


@dataclass(frozen=True)
class AtomFact:
    """One atom at one sample: its value, the value its node needed, its margin and context."""

    node: str
    atom: str  # the atom's text, e.g. "b.x < a.x - 5"
    t: float  # [s] the sample's time
    index: int  # the sample
    holds: bool  # the atom's value there
    wanted: bool  # the value the node needed (False for an atom under `not`)
    margin: float  # signed margin (positive: the atom holds) [unit]
    unit: str  # "m", "m/s", "rad" or "" (mixed or unknown)
    values: dict[str, float] = field(default_factory=dict)  # "b.x" -> value at the sample
    context: str = ""  # e.g. "b is 2.3 m behind a"

    @property
    def ok(self) -> bool:
        return self.holds == self.wanted

    def text(self) -> str:
        """``b.x < a.x - 5 fails by 7.3 m (b is 2.3 m behind a)``."""
        u = f" {self.unit}" if self.unit else ""
        m = abs(self.margin)
        if not np.isfinite(m):
            by = ""
        else:
            by = f" by {_g(m)}{u}"
        if self.holds and self.wanted:
            s = f"{self.atom} holds{by}"
        elif not self.holds and self.wanted:
            s = f"{self.atom} fails{by}"
        elif self.holds:
            s = f"{self.atom} holds{by}, which it must not"
        else:
            s = f"{self.atom} fails{by}, which it must not"
        return s + (f" ({self.context})" if self.context else "")

    def as_dict(self) -> dict:
        return {
            "node": self.node, "atom": self.atom, "t": self.t, "index": self.index, "holds": self.holds,
            "wanted": self.wanted, "margin": _jf(self.margin), "unit": self.unit, "values": dict(self.values),
            "context": self.context, "text": self.text(),
        }


@dataclass(frozen=True)
class NodeReason:
    """A node that matters for the verdict, at its decisive sample, with the atoms that decide it."""

    node: str
    view: str
    t: float  # [s]
    index: int
    view_holds: bool
    kind: str  # "broken" (violated for good there) | "not reached" (pending at the end)
    atoms: tuple[AtomFact, ...]

    def text(self, limit: int = SUMMARY_ATOMS) -> str:
        facts = "; ".join(a.text() for a in self.atoms[:limit])
        more = f"; and {len(self.atoms) - limit} more" if len(self.atoms) > limit else ""
        if self.kind == "broken":
            head = f"{self.node} broken at t = {self.t:.2f} s"
        else:
            head = f"{self.node} not reached (t = {self.t:.2f} s, the last sample)"
        return f"{head}: {facts}{more}" if facts else head

    def as_dict(self) -> dict:
        return {"node": self.node, "view": self.view, "t": self.t, "index": self.index,
                "view_holds": self.view_holds, "kind": self.kind, "atoms": [a.as_dict() for a in self.atoms],
                "text": self.text()}


@dataclass(frozen=True)
class Explanation:
    """Why a chart got its verdict on one trace (see the module docstring)."""

    chart: str
    verdict: str
    kind: str | None  # "violated" (for good) | "pending" (trace ended) | None (not violated)
    t: float | None  # [s] first violation (violated) or the last sample (pending)
    nodes: tuple[NodeReason, ...]
    robustness: float
    robustness_atom: AtomFact | None
    robustness_sign: int = 1  # -1: the atom's margin enters negated (a premise's node, or under a not)
    premise_chart: bool = False  # a premise-consequence chart
    #: the robustness with per-node and per-atom margins (tsc_core.robust.robustness_result), read once
    robust: RobustnessResult | None = field(default=None, repr=False, compare=False)

    @property
    def failed_nodes(self) -> list[str]:
        return [r.node for r in self.nodes]

    @property
    def summary(self) -> str:
        """One line: every node that matters with its deciding atoms; else the robustness atom."""
        if self.kind is None:
            return self.robustness_text()
        if not self.nodes:
            if self.kind == "violated":
                return f"{self.chart} violated for good at t = {self.t:.2f} s"
            return f"{self.chart} still pending when the trace ends (t = {self.t:.2f} s)"
        return "; ".join(r.text() for r in self.nodes)

    def robustness_text(self) -> str:
        ra = self.robustness_atom
        rob = _g(self.robustness) if np.isfinite(self.robustness) else ("∞" if self.robustness > 0 else "-∞")
        if ra is None:
            return f"robustness {rob}"
        u = f" {ra.unit}" if ra.unit else ""
        text = f"robustness {rob}: {ra.atom} in {ra.node} at t = {ra.t:.2f} s (margin {_g(ra.margin)}{u})"
        if self.robustness_sign < 0:
            text += (f"; {ra.node} is in the premise, so |robustness| is bounded by how firmly the premise held"
                     if self.premise_chart else f"; {ra.node} occurs under a not: its margin counts negated")
        return text

    def as_dict(self) -> dict:
        return {
            "kind": self.kind,
            "t": self.t,
            "summary": self.summary,
            "nodes": [r.as_dict() for r in self.nodes],
            "robustness": _jf(self.robustness),
            "robustness_atom": None if self.robustness_atom is None else self.robustness_atom.as_dict(),
            "robustness_sign": self.robustness_sign,
            "robustness_text": self.robustness_text(),
        }


def _g(x: float) -> str:
    """Compact number: one decimal from 10 on, else up to three significant digits."""
    ax = abs(x)
    if ax >= 10:
        return f"{x:.1f}"
    if ax >= 1:
        return f"{x:.2f}".rstrip("0").rstrip(".")
    return f"{x:.3g}"


def _jf(x: float) -> float | str:
    x = float(x)
    if np.isnan(x):
        return "nan"
    if np.isinf(x):
        return "inf" if x > 0 else "-inf"
    return x
