"""The sweep cells in ``report.html``: one row per cell, or for a large sweep a page-sized summary.

A sweep (``tscbench run --param NAME=V1,V2,...`` or ``NAME=LO:HI:STEP``) runs the cartesian product
of its swept values as cells. Up to :data:`MAX_CELL_ROWS` cells the page lists each one (its
swept values, episodes, compliance k/n, rate, 95 % Wilson interval). Beyond that a table of one row
per cell would make the page as long as the sweep (10,000 cells are allowed), so
:func:`cells_table_html` gives instead

- per swept parameter with at most :data:`MAX_CELL_ROWS` values, the compliance pooled over the
  cells with each value (the marginal: where along that parameter the controller fails);
- the cells in at most :data:`MAX_CELL_ROWS` blocks of consecutive cells (the range of each swept
  value in the block, the pooled compliance);
- the :data:`MAX_WORST_CELLS` cells with the lowest compliance rate, one row each;

and says that every cell's row is ``summary.cells`` in ``report.json``. Compliance is over the valid
episodes, as everywhere in the report (:func:`bench.report.summary.cell_rows`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from bench.report.format import esc as _e
from bench.report.summary import wilson_interval

__all__ = ["MAX_CELL_ROWS", "MAX_WORST_CELLS", "cells_table_html"]

#: Cells listed one per row; a larger sweep gets the summary of the module docstring.
MAX_CELL_ROWS = 100
#: Cells with the lowest compliance rate listed one per row in a large sweep.
MAX_WORST_CELLS = 20

_HEAD = "<th>episodes</th><th>compliant</th><th>rate</th><th>95 % Wilson interval</th></tr>"


def _stats(rows: Sequence[Mapping]) -> str:
    n = sum(int(r["episodes"]) for r in rows)
    k = sum(int(r["compliant"]) for r in rows)
    valid = n - sum(int(r.get("invalid", 0)) for r in rows)
    lo, hi = wilson_interval(k, valid)
    rate = f"{100 * k / valid:.1f} %" if valid else "-"
    return (f"<td class='num'>{n}</td><td class='num'>{k}/{valid}</td><td class='num'>{rate}</td>"
            f"<td class='num'>[{100 * lo:.1f} %, {100 * hi:.1f} %]</td></tr>")


def _cell_row(c: Mapping, names: Sequence[str]) -> str:
    lo, hi = c["ci95"]
    rate = "-" if c.get("rate") is None else f"{100 * c['rate']:.1f} %"
    return (f"<tr><td class='num'>{c['cell']}</td>" + "".join(f"<td class='num'>{_e(c['params'].get(k))}</td>" for k in names)
            + f"<td class='num'>{c['episodes']}</td><td class='num'>{c['compliant']}/{c['episodes']}</td>"
            f"<td class='num'>{rate}</td><td class='num'>[{100 * lo:.1f} %, {100 * hi:.1f} %]</td></tr>")


def _span(values: list) -> str:
    if all(v == values[0] for v in values):
        return str(values[0])
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return f"{min(values)} to {max(values)}"
    return f"{len(set(map(str, values)))} values"


def cells_table_html(summary: Mapping) -> list[str]:
    """The sweep's cells (``summary["cells"]``) as HTML parts (the module docstring); [] for no sweep."""
    cells = summary.get("cells") or []
    if not cells:
        return []
    names = list(cells[0].get("params", {}))
    cols = "".join(f"<th>{_e(k)}</th>" for k in names)
    if len(cells) <= MAX_CELL_ROWS:
        out = ["<h3 id='cells'>Sweep: one row per cell</h3>", f"<table class='cells'><tr><th>cell</th>{cols}{_HEAD}"]
        return [*out, *(_cell_row(c, names) for c in cells), "</table>"]
    out = [f"<h3 id='cells'>Sweep: {len(cells)} cells</h3>",
           f"<p class='small'>More than {MAX_CELL_ROWS} cells: the page gives the compliance by swept value, by"
           f" blocks of consecutive cells and the {MAX_WORST_CELLS} cells with the lowest rate. Every cell's row"
           " (its values, episodes, compliant, violated, faulted, invalid, rate, interval) is"
           " <code>summary.cells</code> in report.json.</p>"]
    for k in names:
        groups: dict[str, list] = {}
        for c in cells:
            groups.setdefault(str(c["params"].get(k)), []).append(c)
        if 1 < len(groups) <= MAX_CELL_ROWS:
            out.append(f"<table class='cells'><tr><th>{_e(k)}</th><th>cells</th>{_HEAD}")
            out += [f"<tr><td class='num'>{_e(v)}</td><td class='num'>{len(rows)}</td>" + _stats(rows)
                    for v, rows in groups.items()]
            out.append("</table>")
    size = -(-len(cells) // MAX_CELL_ROWS)
    out.append(f"<table class='cells'><tr><th>cells ({size} per row)</th>{cols}{_HEAD}")
    for i in range(0, len(cells), size):
        block = cells[i: i + size]
        span: Any = block[0]["cell"] if len(block) == 1 else f"{block[0]['cell']}-{block[-1]['cell']}"
        out.append(f"<tr><td class='num'>{span}</td>"
                   + "".join(f"<td class='num'>{_e(_span([c['params'].get(k) for c in block]))}</td>" for k in names)
                   + _stats(block))
    out.append("</table>")
    rated = [c for c in cells if c.get("rate") is not None and c["rate"] < 1]
    worst = sorted(rated, key=lambda c: (c["rate"], c["cell"]))[:MAX_WORST_CELLS]
    if worst:
        out.append(f"<p class='small'>The {len(worst)} cell(s) with the lowest compliance rate (of {len(rated)} below"
                   " 100 %):</p>")
        out.append(f"<table class='cells'><tr><th>cell</th>{cols}{_HEAD}")
        out += [_cell_row(c, names) for c in worst]
        out.append("</table>")
    return out
