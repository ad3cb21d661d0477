"""The parts of ``report.html`` that say *why*: verdict lines, signal plots and the animation.

:mod:`bench.report.page` builds the page; this module owns the pieces added with schema 2 (the sweep cells: :mod:`bench.report.cells`):

- :func:`verdict_lines_html`: per episode one line per chart (rule charts first) with its
  verdict and the explanation of :mod:`tsc_core.evaluation.explain` (the node that matters, the atom, by
  how much, when, the entities); for violated rule charts the deciding atoms as a list.
- :func:`signals_png`: time series of every vehicle's speed, the gaps (footprint distance [m])
  from the vehicle under test to each neighbour, and the margins of the failing node's atoms
  (the rule chart's explanation), with the violation time marked by a red line.
- :func:`animation_gif`: a small GIF of the last ``seconds`` of a violated episode (frames drawn
  with :func:`scenarios.render.render_topdown`, written with :func:`scenarios.render.save_animation`),
  embedded as a data URI.

Each works from the full-rate record when given, else from the decimated trajectory stored in
``report.json`` (so :func:`bench.report.document.rebuild_html` draws the same plots, at 0.2 s).
matplotlib (Agg) and the scenarios renderer are imported only when called. No torch.
"""

from __future__ import annotations

import base64
import os
import tempfile
from collections.abc import Mapping
from typing import Any

import numpy as np

from bench.report.episode import footprint
from bench.report.format import badge as _badge
from bench.report.format import esc as _e
from bench.report.format import fnum as _fnum
from bench.report.plots import _traj_arrays
from tsc_core.drawing.palette import VIOLATION, VIOLATION_TEXT
from tsc_core.io.strictjson import number

__all__ = ["animation_gif", "atom_margin_series", "signals_png", "verdict_lines_html"]



def _when(r: Mapping) -> float | None:
    va = r.get("violation_at") or {}
    return r.get("first_violation") if r.get("first_violation") is not None else va.get("t")


def verdict_lines_html(e: Mapping) -> list[str]:
    """``<ul>`` with one line per chart: verdict, explanation (schema 2) or cause, robustness atom."""
    out = ["<ul class='verdicts'>"]
    for c, r in e["charts"].items():
        tag = "rule chart" if r.get("rule") else "chart"
        ex = r.get("explanation") or {}
        line = f"<li class='verdict-line'><b>{_e(c)}</b> ({tag}) {_badge(r['verdict'])} "
        if r["verdict"] == "violated":
            tv = _when(r)
            va = r.get("violation_at") or {}
            where = f" at {_e(va.get('entity'))} (x {va['x']:.1f} m, y {va['y']:.1f} m)" if "x" in va else ""
            if r.get("first_violation") is not None:
                line += f"violated for good at <b>t = {tv:.2f} s</b>{where}"
            elif tv is not None:
                line += f"still pending when the trace ended (<b>t = {tv:.2f} s</b>){where}"
            summary = ex.get("summary") or r.get("cause") or ""
            line += f"<div class='why'>{_e(summary)}</div>"
            if r.get("rule") and ex.get("nodes"):
                facts = [f for nd in ex["nodes"] for f in nd.get("atoms", []) if f.get("holds") != f.get("wanted")]
                if facts:
                    line += "<ul class='atoms'>" + "".join(
                        f"<li><b>{_e(f['node'])}</b>: <code>{_e(f['atom'])}</code> margin "
                        f"{_e(_fnum(number(f, 'margin'), '{:.3f}'))} {_e(f.get('unit', ''))} at t = {f['t']:.2f} s"
                        + (f" · {_e(f['context'])}" if f.get("context") else "") + "</li>"
                        for f in facts[:6]) + "</ul>"
        rob = ex.get("robustness_text") or f"robustness {_fnum(number(r, 'robustness'), '{:.3f}')}"
        line += f"<div class='small'>{_e(rob)}</div></li>"
        out.append(line)
    out.append("</ul>")
    return out


# ---------------------------------------------------------------------------------------------
# Signals


def _gaps(states: Mapping[str, Mapping[str, np.ndarray]], me: str, t: np.ndarray) -> dict[str, np.ndarray]:
    from tsc_core.evaluation.geometry import polygon_distance

    n = len(t)
    mine = footprint(states[me], n)
    return {o: polygon_distance(mine, footprint(s, n)) for o, s in states.items() if o != me}


def atom_margin_series(e: Mapping, rec: Any, chart_files: Mapping[str, Any] | None,
                       max_atoms: int = 4) -> tuple[np.ndarray, list[tuple[str, str, np.ndarray]]]:
    """(t, [(label, unit, margin per sample)]) of the atoms that decided the first violated rule chart."""
    from tsc_core.evaluation.explain import format_atom_text
    from tsc_core.syntax.views import Evaluator

    t, states = _traj_arrays(e, rec)
    rule = [c for c in e.get("rule_charts", []) if e["charts"][c]["verdict"] == "violated"]
    if not rule or not chart_files or not len(t):
        return t, []
    c = rule[0]
    ex = e["charts"][c].get("explanation") or {}
    cf = chart_files.get(c)
    if cf is None:
        return t, []
    signals = {f"{k}.{a}": v for k, s in states.items() for a, v in s.items()}
    ev = Evaluator(cf.board, signals)
    out = []
    for nd in ex.get("nodes", []):
        view = cf.views.get(nd["node"])
        if view is None:
            continue
        for f in nd.get("atoms", []):
            if f.get("holds") == f.get("wanted") or len(out) >= max_atoms:
                continue
            atom = next((a for a in view.atoms if format_atom_text(a) == f["atom"]), None)
            if atom is None:
                continue
            try:
                _, m = ev.atom(atom)
            except KeyError:
                continue
            m = np.broadcast_to(np.asarray(m, dtype=float), t.shape)
            sign = 1.0 if f.get("wanted", True) else -1.0  # plot "how far from what the node needs"
            label = f"{nd['node']}: {'' if sign > 0 else 'not '}{f['atom']}"
            out.append((label, f.get("unit", ""), sign * m))
    return t, out


def signals_png(e: Mapping, rec: Any = None, chart_files: Mapping[str, Any] | None = None,
                width_px: int = 900) -> str | None:
    """Speed, gaps to the neighbours and the failing atoms' margins over time, as a PNG data URI."""
    from bench.report.plots import ROLE_COLORS, _figure, _png

    t, states = _traj_arrays(e, rec)
    if not len(t) or not states:
        return None
    rut = e.get("role_under_test")
    names = list(states)
    color = {k: ROLE_COLORS[i % len(ROLE_COLORS)] for i, k in enumerate(names)}
    _, margins = atom_margin_series(e, rec, chart_files)
    panels = 3 if margins else 2
    h_px = 150 * panels + 40
    fig = _figure(width_px, h_px)
    axes = fig.subplots(panels, 1, sharex=True)
    fig.subplots_adjust(left=0.075, right=0.8, top=1 - 22 / h_px, bottom=34 / h_px, hspace=0.22)
    ax = axes[0]
    for k, s in states.items():
        if "v" in s:
            ax.plot(t, s["v"], color=color[k], lw=1.8 if k == rut else 1.2, label=f"{k}" + (" (under test)" if k == rut else ""))
    ax.set_ylabel("speed [m/s]", fontsize=8)
    ax.set_title(f"episode {e['episode']} — signals over time (red line: the rule chart's violation)", fontsize=8.5,
                 loc="left")
    ax = axes[1]
    if rut in states:
        gaps = _gaps(states, rut, t)
        for o, g in gaps.items():
            ax.plot(t, g, color=color[o], lw=1.3, label=f"gap {rut}–{o}")
        ax.axhline(0, color="#495057", lw=0.6)
        top = max((float(np.max(g)) for g in gaps.values()), default=10.0)
        if top > 80.0:  # far neighbours would flatten the close ones: show the first 80 m
            ax.set_ylim(-2.0, 80.0)
    ax.set_ylabel("gap [m]", fontsize=8)
    if margins:
        ax = axes[2]
        styles = ["-", "--", "-.", ":"]
        for i, (label, unit, m) in enumerate(margins):
            ax.plot(t, m, color="#862e9c", ls=styles[i % 4], lw=1.4, label=f"{label} [{unit or '-'}]")
        ax.axhline(0, color="#495057", lw=0.8)
        ax.axhspan(ax.get_ylim()[0], 0, color="#ffe3e3", zorder=0)
        ax.set_ylabel("atom margin", fontsize=8)
    rule = [c for c in e.get("rule_charts", []) if e["charts"][c]["verdict"] == "violated"]
    tv = _when(e["charts"][rule[0]]) if rule else None
    for ax in np.atleast_1d(axes):
        ax.tick_params(labelsize=7)
        ax.grid(color="#e9ecef", lw=0.6)
        if tv is not None:
            ax.axvline(tv, color=VIOLATION, lw=1.6, zorder=5)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    if tv is not None:
        axes[0].annotate(f"{rule[0]} t = {tv:.2f} s", (tv, 1.0), xycoords=("data", "axes fraction"),
                         xytext=(-4, -10), textcoords="offset points", ha="right", fontsize=7.5, color=VIOLATION_TEXT,
                         fontweight="bold")
    axes[-1].set_xlabel("t [s]", fontsize=8)
    return _png(fig)


# ---------------------------------------------------------------------------------------------
# Animation


def _sample(s: Mapping[str, Any], attr: str, default: float, i: int) -> float:
    arr = np.asarray(s.get(attr, default), dtype=float).reshape(-1)
    return float(arr[min(i, arr.size - 1)])


def animation_gif(e: Mapping, rec: Any = None, seconds: float = 10.0, frame_dt: float = 0.2,
                  width_px: int = 560, height_px: int = 140) -> str | None:
    """The last ``seconds`` of the episode as a GIF data URI (a frame every ``frame_dt`` s), or None."""
    from scenarios.render import render_topdown, save_animation
    from tsc_core.syntax.world import Region

    t, states = _traj_arrays(e, rec)
    if len(t) < 2 or not states:
        return None
    regions = {k: Region.from_spec(k, v) for k, v in e.get("regions", {}).items()}
    t_end = float(t[-1])
    picks = []
    tau = t_end
    while tau >= max(float(t[0]), t_end - seconds) - 1e-9:
        picks.append(int(np.argmin(np.abs(t - tau))))
        tau -= frame_dt
    picks = sorted(set(picks))
    rule = [c for c in e.get("rule_charts", []) if e["charts"][c]["verdict"] == "violated"]
    tv = _when(e["charts"][rule[0]]) if rule else None
    rut = e.get("role_under_test")
    ys = [float(r.attribute(a)) for r in regions.values() for a in ("y_min", "y_max")] or [-5.0, 5.0]
    frames = []
    for i in picks:
        vehicles = []
        for k, s in states.items():
            vehicles.append({"name": k, **{a: _sample(s, a, d, i) for a, d in
                                           (("x", 0.0), ("y", 0.0), ("heading", 0.0), ("length", 4.5), ("width", 1.8))}})
        mark = " — VIOLATED" if tv is not None and float(t[i]) >= tv - 1e-9 else ""
        me = next((v for v in vehicles if v["name"] == rut), vehicles[0])
        view = (me["x"] - 70.0, me["x"] + 70.0, min(ys) - 1.0, max(ys) + 1.0)  # follow the vehicle under test
        frames.append(render_topdown(regions, vehicles, width_px=width_px, height_px=height_px, view=view,
                                     title=f"episode {e['episode']}  t = {float(t[i]):.1f} s{mark}"))
    fd, tmp = tempfile.mkstemp(suffix=".gif")
    os.close(fd)
    try:
        save_animation(frames, tmp, fps=1.0 / frame_dt)
        with open(tmp, "rb") as fh:
            data = fh.read()
    finally:
        os.unlink(tmp)
    return "data:image/gif;base64," + base64.b64encode(data).decode("ascii")

