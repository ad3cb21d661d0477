"""The reward of a scenario core in one table: each role's terms, their weights and pay rules.

:func:`explain` (``RewardSpec.explain(core)``, ``tscbench reward-spec SCENARIO [SPEC]``) reads the
terms the core computes (``ScenarioCore.chart_terms`` and ``term_names``, so the table cannot
differ from what is paid) and words each one: where its level comes from (Eq. 3 of the seed paper,
its clipped ``cost`` form, or the monitor's progress with its bonuses), how it is paid (as its
level on every ``reward_period``-th decision, or as its change on every decision) and what it
pays once the chart is violated for good; then the safety terms with their penalties (the
scenario's Params). A role's reward is the sum of its rows. numpy only.
"""

from __future__ import annotations

from typing import Any

__all__ = ["explain", "explain_rows", "pay_rule"]

_SAFETY = {"collision": ("collision_penalty", "a collision of the role"),
           "offroad": ("offroad_penalty", "a footprint off the road"),
           "blocked_area": ("blocked_penalty", "a footprint in a blocked area")}


def _g(x: float) -> str:
    return f"{x:g}"


def _ordinal(n: int) -> str:
    suffix = "th" if 10 <= n % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"{n}{suffix}"


def pay_rule(term: Any, period: int) -> str:
    """How a :class:`~scenarios.reward_spec.ChartTerm` is paid, in words (``period``: reward_period)."""
    every = "every decision" if period == 1 else f"every {_ordinal(period)} decision (0 between)"
    if term.paper:
        return f"Eq. 3 of the current sample (paper), paid {every}"
    if term.cost:
        return f"Eq. 3 of the current sample clipped to <= 0 (cost), paid {every}"
    if getattr(term, "adversary", False):
        return ("drop of the role under test's clipped margins on the chart (adversary: previous level - level),"
                " paid every decision")
    level = "progress"
    if term.shaping:
        level += f" + robustness bonus {_g(term.shaping)}/d(s0)*tanh(rho/{_g(term.scale)} m)"
    if term.hold:
        level += f" + hold bonus {_g(term.hold)}*tanh(rho/{_g(term.hold_scale)} m)"
    level += f"; {_g(term.violated)} once violated for good"
    if term.delta:
        g = "" if term.discount == 1.0 else f"{_g(term.discount)} * "
        return f"change of [{level}] ({g}level - previous level), paid every decision"
    return f"level of [{level}], paid {every}"


def explain_rows(spec: Any, core: Any) -> list[tuple[str, str, str, str, str]]:
    """``(role, term, weight, spec text, pay rule)`` per term of every role, in the core's order."""
    if core.reward_spec != spec:
        raise ValueError(f"the core was built with the reward spec {str(core.reward_spec)!r}, not {str(spec)!r}:"
                         " build it with this one (scenarios.make_batched(id, 1, reward=spec))")
    p = core.params
    rows = []
    for role in core.roles:
        terms = core.chart_terms(role)
        names = core.term_names(role)
        for name, t in zip(names, terms):
            rows.append((role, name, _g(t.weight), t.to_text(), pay_rule(t, int(p.reward_period))))
        for name in names[len(terms):]:
            field, what = _SAFETY.get(name, (None, name))
            pen = getattr(p, field) if field else float("nan")
            ends = "" if name != "blocked_area" or p.terminate_on_blocked else " (the episode goes on)"
            ends = ends or " (it ends the episode)"
            rows.append((role, name, _g(-pen), f"Params.{field}" if field else "", f"on the decision with {what}{ends}"))
    return rows


def explain(spec: Any, core: Any) -> str:
    """The table of :func:`explain_rows` with a heading line (scenario, spec, decision, pay period)."""
    p = core.params
    head = (f"{core.scenario.id}: reward spec {str(spec)!r}, reward_mode {p.reward_mode}, one decision = "
            f"{_g(p.step_dt)} s, reward_period {p.reward_period}; a role's reward is the sum of its rows")
    rows = [("role", "term", "weight", "spec", "pay rule"), *explain_rows(spec, core)]
    widths = [max(len(r[k]) for r in rows) for k in range(4)]
    lines = [head, ""]
    for k, r in enumerate(rows):
        lines.append("  ".join(c.ljust(w) for c, w in zip(r[:4], widths)) + "  " + r[4])
        if k == 0:
            lines.append("  ".join("-" * w for w in widths) + "  " + "-" * len(r[4]))
    return "\n".join(line.rstrip() for line in lines)
