"""Returns per reward term in the bench report: the summary over episodes, the terminal table, the HTML table.

Each episode of ``report.json`` has ``returns`` (role -> ``{"return", "terms": {name: value}}``,
the episode's sums of the scenario core's reward terms under the run's reward spec,
:mod:`bench.reward`). This module owns what is made of them:

- :func:`summarize_returns`: ``summary.returns``, per role the mean, min and max over the
  episodes of its return and of each term;
- :func:`returns_lines`: the compact per-term table of the role under test for the terminal;
- :func:`returns_html`: the same for every role on the page, with the run's spec and where each
  role's terms come from (``meta.reward_spec``).

Episodes without ``returns`` (reports written before schema 4) are skipped. Standard library only.
"""

from __future__ import annotations

import html
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["returns_html", "returns_lines", "summarize_returns"]


def _stats(values: list[float]) -> dict:
    return {"mean": sum(values) / len(values), "min": min(values), "max": max(values)}


def summarize_returns(eps: Sequence[Mapping]) -> dict:
    """role -> ``{"episodes", "return": {"mean", "min", "max"}, "terms": {name: {...}}}`` over the
    episodes that carry returns (roles and terms in the episodes' order)."""
    per: dict[str, dict[str, list]] = {}
    for e in eps:
        for r, d in (e.get("returns") or {}).items():
            acc = per.setdefault(r, {"return": [], "terms": {}})
            acc["return"].append(d["return"])
            for name, v in d["terms"].items():
                acc["terms"].setdefault(name, []).append(v)
    return {r: {"episodes": len(acc["return"]), "return": _stats(acc["return"]),
                "terms": {n: _stats(v) for n, v in acc["terms"].items()}} for r, acc in per.items()}


def _f(x: Any) -> str:
    return f"{x:.3f}" if isinstance(x, (int, float)) else str(x)


def returns_lines(summary: Mapping, role: str | None) -> list[str]:
    """The terminal table of ``role``'s returns per term (mean, min, max over the episodes)."""
    rs = (summary.get("returns") or {}).get(role) if role is not None else None
    if not rs:
        return []
    rows = [(n, s) for n, s in rs["terms"].items()] + [("= return", rs["return"])]
    w = max(len("term"), *(len(n) for n, _ in rows))
    cols = [[_f(s[k]) for _, s in rows] for k in ("mean", "min", "max")]
    cw = [max(len(h), *(len(c) for c in col)) for h, col in zip(("mean", "min", "max"), cols)]
    out = [f"returns of {role} per reward term over {rs['episodes']} episode(s) (meta.reward_spec says which terms):",
           "  " + "term".ljust(w) + "".join("  " + h.rjust(c) for h, c in zip(("mean", "min", "max"), cw))]
    for i, (n, _) in enumerate(rows):
        out.append("  " + n.ljust(w) + "".join("  " + col[i].rjust(c) for col, c in zip(cols, cw)))
    return out


def returns_html(summary: Mapping, meta: Mapping, role: str | None) -> list[str]:
    """The page's section: the spec, then per role (the role under test first) a table of its
    terms' mean [min, max] returns."""
    rs = summary.get("returns") or {}
    if not rs:
        return []
    e = html.escape
    spec = meta.get("reward_spec") or {}
    text = spec.get("text") or ""
    p = ["<h3 id='returns'>Returns per reward term</h3>",
         f"<p class='small'>Sums over each episode of the scenario core's reward terms (the same terms training pays),"
         f" under the reward spec <span class='mono'>{e(repr(text)) if text else 'the defaults'}</span>"
         f"{' (--reward-spec)' if spec.get('given') is not None else ''}: mean [min, max] over the episodes.</p>"]
    sources = spec.get("roles") or {}
    order = ([role] if role in rs else []) + [r for r in rs if r != role]
    p.append("<table><tr><th>role</th><th>terms from</th><th>term</th><th>mean</th><th>min</th><th>max</th></tr>")
    for r in order:
        d = rs[r]
        rows = list(d["terms"].items()) + [("= return", d["return"])]
        src = (sources.get(r) or {}).get("source", "")
        for i, (n, s) in enumerate(rows):
            head = (f"<td rowspan='{len(rows)}'>{e(r)}{' (under test)' if r == role else ''}</td>"
                    f"<td rowspan='{len(rows)}' class='small mono'>{e(src)}</td>") if i == 0 else ""
            b0, b1 = ("<b>", "</b>") if n == "= return" else ("", "")
            p.append(f"<tr>{head}<td>{b0}{e(n)}{b1}</td>" + "".join(f"<td class='num'>{b0}{_f(s[k])}{b1}</td>"
                                                                   for k in ("mean", "min", "max")) + "</tr>")
    p.append("</table>")
    return p
