"""The report's plots, drawn with matplotlib (Agg, no pyplot) into PNG data URIs.

- :func:`trajectory_png`: the episode top down (y stretched): lanes, blocked areas, every
  vehicle's path (earlier ones wider, so paths along one lane stay visible), footprints at start
  and end, dots every 5 s, events, controller faults and each violated rule chart marked where
  and when it was broken.
- :func:`timeline_png`: one row per chart node (bars where its view held, witness segments
  outlined) and a status row per chart (the monitor's status over time, red from the violation).

Each works from the full-rate :class:`~bench.report.episode.EpisodeRecord` when given, else
from the decimated trajectory in ``report.json``. :func:`_figure` and :func:`_png` are shared
with :mod:`bench.report.html`. Colours from :mod:`tsc_core.drawing.palette`. matplotlib is imported
only when a plot is drawn.
"""

from __future__ import annotations

import base64
import io
from collections.abc import Mapping

import numpy as np

from bench.report.episode import EpisodeRecord
from tsc_core.drawing.palette import AREA_EDGE, AREA_FACE, AREA_TEXT, FAULT, PALETTE, VIOLATION, VIOLATION_TEXT
from tsc_core.evaluation.geometry import footprint_corners
from tsc_core.syntax.world import Region

__all__ = ["ROLE_COLORS", "timeline_png", "trajectory_png"]

#: Colours per vehicle, in ``states`` order: the one palette (as ``scenarios.render.ROLE_COLORS``).
ROLE_COLORS = PALETTE

_DPI = 80
_STATUS_COLORS = {
    "VIOLATED": "#ffa8a8", "PENDING": "#ffe8a3", "HOLDS": "#8ce99a", "VACUOUS": "#dee2e6",
    "ACTIVE": "#ffe8a3", "SATISFIED": "#8ce99a",
}
_EVENT_MARKERS = {"collision": ("*", "#000000", 180), "offroad": ("v", "#f08c00", 90),
                  "blocked_area": ("s", AREA_EDGE, 70)}


def _figure(w_px: int, h_px: int):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w_px / _DPI, h_px / _DPI), dpi=_DPI)
    FigureCanvasAgg(fig)
    return fig


def _png(fig) -> str:
    """The figure as a PNG data URI, with a palette of at most 256 colours where Pillow is there
    (matplotlib needs it): a plot has few colours besides the anti-aliased edges, and the page's
    figure budget then holds about three times as many plots (issue 25)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI, metadata={"Software": None})
    data = buf.getvalue()
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - matplotlib itself needs Pillow
        Image = None
    if Image is not None:
        small = io.BytesIO()
        with Image.open(io.BytesIO(data)) as im:
            im.convert("RGB").quantize(colors=256).save(small, format="PNG", optimize=True)
        if small.tell() < len(data):
            data = small.getvalue()
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def _traj_arrays(e: Mapping, rec: EpisodeRecord | None) -> tuple[np.ndarray, dict[str, dict[str, np.ndarray]]]:
    if rec is not None:
        n = len(rec.t)
        return rec.t, {k: {a: np.broadcast_to(np.asarray(v, float), (n,)) for a, v in s.items()}
                       for k, s in rec.states.items()}
    tr = e.get("trajectory")
    if not tr:
        return np.zeros(0), {}
    t = np.asarray(tr["t"], float)
    return t, {k: {a: np.broadcast_to(np.asarray(v, float), t.shape) for a, v in s.items()}
               for k, s in tr["entities"].items()}


def trajectory_png(e: Mapping, rec: EpisodeRecord | None = None, width_px: int = 900, height_px: int = 260) -> str:
    """Top-down plot of an episode as a PNG data URI (y stretched; lanes grey, areas hatched)."""
    from matplotlib.patches import Polygon as MplPolygon
    from matplotlib.patches import Rectangle

    t, states = _traj_arrays(e, rec)
    fig = _figure(width_px, height_px)
    ax = fig.add_axes((0.055, 0.2, 0.93, 0.7))
    regions = {k: Region.from_spec(k, v) for k, v in e.get("regions", {}).items()}
    xs = [s["x"] for s in states.values()]
    ys = [s["y"] for s in states.values()]
    x0 = min((float(x.min()) for x in xs), default=0.0)
    x1 = max((float(x.max()) for x in xs), default=100.0)
    lanes = [r for r in regions.values() if r.kind == "lane"]
    areas = [r for r in regions.values() if r.kind != "lane"]
    for r in areas:
        bx0, _, bx1, _ = r.geometry.bounds
        if bx0 < x1 + 100 and bx1 > x0 - 100:
            x0, x1 = min(x0, bx0), max(x1, bx1)
    pad = 0.03 * (x1 - x0) + 5.0
    x0, x1 = x0 - pad, x1 + pad
    yb = [r.attribute(a) for r in regions.values() for a in ("y_min", "y_max")]
    y0 = min([float(y.min()) for y in ys] + yb, default=-5.0) - 1.0
    y1 = max([float(y.max()) for y in ys] + yb, default=5.0) + 1.0
    ax.set_facecolor("#eef2e6")
    for r in lanes:
        lo, hi = r.attribute("y_min"), r.attribute("y_max")
        ax.add_patch(Rectangle((x0, lo), x1 - x0, hi - lo, facecolor="#c9ccd1", edgecolor="none", zorder=0))
    bounds = sorted({round(r.attribute(a), 9) for r in lanes for a in ("y_min", "y_max")})
    outer = (bounds[0], bounds[-1]) if bounds else ()
    for yv in bounds:
        ax.axhline(yv, color="white", lw=1.2, ls="-" if yv in outer else (0, (6, 6)), zorder=1)
    for r in areas:
        ax.add_patch(MplPolygon(r.vertices, closed=True, facecolor=AREA_FACE, edgecolor=AREA_EDGE, hatch="///",
                                lw=1.0, zorder=2))
        bx0, by0, bx1, by1 = r.geometry.bounds
        cx, cy = 0.5 * (bx0 + bx1), by1 - 0.2 * (by1 - by0)  # name near the top edge
        if x0 < cx < x1:
            ax.text(cx, cy, r.name, ha="center", va="center", fontsize=8, color=AREA_TEXT, fontweight="bold",
                    zorder=3, bbox={"boxstyle": "round,pad=0.15", "facecolor": AREA_FACE, "edgecolor": "none"})
    rut = e.get("role_under_test")
    k_ent = len(states)
    for i, (name, s) in enumerate(states.items()):
        col = ROLE_COLORS[i % len(ROLE_COLORS)]
        lab = f"{name} (under test)" if name == rut else name
        # earlier paths wider, so paths along the same lane stay visible as nested stripes
        ax.plot(s["x"], s["y"], color=col, lw=1.6 + 1.5 * (k_ent - 1 - i), zorder=5, label=lab,
                solid_capstyle="butt")
        for k, alpha in ((0, 0.35), (len(t) - 1, 0.9)):  # footprints at start and end
            c = footprint_corners(s["x"][k], s["y"][k], s.get("heading", np.zeros_like(t))[k],
                                  s.get("length", np.full_like(t, 4.5))[k], s.get("width", np.full_like(t, 1.8))[k],
                                  s.get("wheelbase", np.full_like(t, 2.8))[k])
            ax.add_patch(MplPolygon(c, closed=True, facecolor=col, edgecolor="#222", lw=0.6, alpha=alpha, zorder=6))
        if len(t):
            marks = [int(np.argmin(np.abs(t - tm))) for tm in np.arange(5.0, t[-1] + 1e-9, 5.0)]
            ax.scatter(s["x"][marks], s["y"][marks], s=14, color=col, edgecolor="white", lw=0.6, zorder=7)
            if name == rut:
                for k in marks:
                    ax.annotate(f"{t[k]:.0f}s", (s["x"][k], s["y"][k]), textcoords="offset points", xytext=(0, 5),
                                ha="center", fontsize=6.5, color=col, zorder=8)
    seen = set()
    for ev in e.get("events", []):
        kind = ev.get("kind")
        if "x" not in ev or "y" not in ev:
            continue
        mk, col, size = _EVENT_MARKERS.get(kind, ("D", "#495057", 50))
        ax.scatter([ev["x"]], [ev["y"]], marker=mk, s=size, color=col, edgecolor="white", lw=0.8, zorder=9,
                   label=None if kind in seen else str(kind).replace("_", " "))
        seen.add(kind)
    if rut in states and len(t):
        for j, f in enumerate(e.get("faults", [])):
            if isinstance(f.get("t"), (int, float)):
                k = int(np.argmin(np.abs(t - f["t"])))
                ax.scatter([states[rut]["x"][k]], [states[rut]["y"][k]], marker="D", s=70, color=FAULT,
                           edgecolor="#000", lw=0.8, zorder=10, label="controller fault" if j == 0 else None)
    first = True
    for k, (cname, c) in enumerate((c, r) for c, r in e["charts"].items() if r.get("rule", True)):
        va = c.get("violation_at")  # only the rule charts: the script charts' marks would bury them
        if c["verdict"] != "violated" or not va:
            continue
        ax.scatter([va["x"]], [va["y"]], marker="X", s=170, color=VIOLATION, edgecolor="#000", lw=1.0, zorder=10,
                   label="rule chart violated" if first else None)
        first = False
        tv = c["first_violation"] if c["first_violation"] is not None else va.get("t")
        nodes = ", ".join(c.get("failed_nodes") or [])
        text = f"{cname}{': ' + nodes if nodes else ''} " + (f"broken t={tv:.1f} s" if c["first_violation"] is not None
                                                              else f"not reached by t={tv:.1f} s")
        right_half = va["x"] > 0.5 * (x0 + x1)  # keep the label inside the axes
        ax.annotate(text, (va["x"], va["y"]), textcoords="offset points",
                    xytext=(-10 if right_half else 10, -16 - 14 * k), ha="right" if right_half else "left",
                    fontsize=7.5, color=VIOLATION_TEXT, fontweight="bold", zorder=11, annotation_clip=False,
                    bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "edgecolor": VIOLATION, "alpha": 0.9})
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.tick_params(labelsize=7)
    ax.set_xlabel("x [m]", fontsize=7.5, labelpad=1)
    ax.set_ylabel("y [m]", fontsize=7.5, labelpad=1)
    ax.set_title(f"episode {e['episode']} — top down (y stretched); dots every 5 s; footprints at start (faint) and end", fontsize=8.5, loc="left")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=8, fontsize=7, frameon=False)
    return _png(fig)


def timeline_png(e: Mapping, width_px: int = 900) -> str:
    """One row per chart node (bars where its view held, witness segments outlined) and one status
    row per chart; a red line at each first violation. PNG data URI."""
    from matplotlib.patches import Patch

    rows: list[tuple[str, str, str | None]] = []  # (chart, label, node or None for status)
    for cname, c in e["charts"].items():
        rows.append((cname, f"{cname}: status", None))
        rows += [(cname, f"{cname}: {nd}", nd) for nd in c["timeline"]]
    h_px = 56 + 19 * len(rows)
    fig = _figure(width_px, h_px)
    left = 0.17
    ax = fig.add_axes((left, 36 / h_px, 0.985 - left, 1 - 56 / h_px))
    t0, dur = float(e["t_start"]), float(e["duration"])
    n = len(rows)
    for i, (cname, _, nd) in enumerate(rows):
        y = n - 1 - i
        c = e["charts"][cname]
        if nd is None:
            for a, b, st in c.get("status_runs", []):
                ax.broken_barh([(a, b - a)], (y - 0.38, 0.76), facecolors=_STATUS_COLORS.get(st, "#ccc"),
                               edgecolor="none")
                if b - a > 0.06 * dur:
                    ax.text((a + b) / 2, y, st.lower(), ha="center", va="center", fontsize=6.5, color="#333")
            va = c.get("violation_at") or {}
            tv = c["first_violation"] if c["first_violation"] is not None else va.get("t")
            if c["verdict"] == "violated" and tv is not None:
                # red from the violation on (a chart still pending at the end: from its last sample),
                # at least 1.5 % wide so that a violation in the last sample stays visible
                end = t0 + dur
                a = min(float(tv), end - 0.015 * dur)
                ax.broken_barh([(a, end - a)], (y - 0.38, 0.76), facecolors=_STATUS_COLORS["VIOLATED"],
                               edgecolor=VIOLATION, lw=0.8, zorder=3)
                word = f"violated t={float(tv):.2f} s " if c["first_violation"] is not None else "violated at the end "
                early = a < t0 + 0.25 * dur  # no room on the left: write it inside the red bar
                ax.text(a + (0.005 * dur if early else 0.0), y, word.strip() if early else word,
                        ha="left" if early else "right", va="center", fontsize=6.5, color=VIOLATION_TEXT, fontweight="bold",
                        zorder=4, bbox={"boxstyle": "round,pad=0.1", "facecolor": "white", "edgecolor": "none",
                                        "alpha": 0.8})
        else:
            ivs = [(a, b - a) for a, b in c["timeline"][nd]]
            ax.broken_barh(ivs, (y - 0.3, 0.6), facecolors="#a5d8ff", edgecolor="none")
            segs = [(s["start"], s["end"] - s["start"]) for s in c.get("segments", []) if s["node"] == nd]
            if segs:
                ax.broken_barh(segs, (y - 0.14, 0.28), facecolors="#1971c2", edgecolor="none")
            if c["first_violation"] is not None and nd in c.get("failed_nodes", []):
                ax.scatter([c["first_violation"]], [y], marker="X", s=60, color=VIOLATION, edgecolor="#000",
                           lw=0.6, zorder=5)
        if c["first_violation"] is not None:
            ax.plot([c["first_violation"]] * 2, [y - 0.5, y + 0.5], color=VIOLATION, lw=1.6, zorder=4)
        elif c["verdict"] == "violated" and nd is not None and nd in c.get("failed_nodes", []):
            ax.scatter([t0 + dur], [y], marker="X", s=60, color=VIOLATION, edgecolor="#000", lw=0.6, zorder=5,
                       clip_on=False)
    for f in e.get("faults", []):
        if isinstance(f.get("t"), (int, float)):
            ax.axvline(f["t"], color=FAULT, lw=1.6, ls=(0, (4, 2)), zorder=4)
    for i in range(1, n):  # separators between charts
        if rows[i][0] != rows[i - 1][0]:
            ax.axhline(n - i - 0.5, color="#868e96", lw=0.8)
    ax.set_yticks(range(n))
    ax.set_yticklabels([r[1] for r in reversed(rows)], fontsize=7)
    ax.set_ylim(-0.6, n - 0.4)
    ax.set_xlim(t0, t0 + dur)
    ax.tick_params(axis="x", labelsize=7)
    ax.set_xlabel("t [s]", fontsize=7.5, labelpad=1)
    ax.grid(axis="x", color="#e9ecef", lw=0.6)
    ax.set_axisbelow(True)
    handles = [Patch(color="#a5d8ff", label="view holds"), Patch(color="#1971c2", label="witness segment"),
               Patch(color="#8ce99a", label="satisfied / holds"), Patch(color="#ffe8a3", label="active / pending"),
               Patch(color="#ffa8a8", label="violated (red line: first violation)")]
    if e.get("faults"):
        handles.append(Patch(color=FAULT, label="controller fault"))
    ax.legend(handles=handles, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=6, fontsize=6.5, frameon=False,
              borderaxespad=0.2)
    return _png(fig)
