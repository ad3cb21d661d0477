"""The figures of ``report.html``'s detailed episodes, drawn within the page's budgets.

:func:`_plots_html` (trajectory, signals, timeline) and :func:`_animation_html` (the last 10 s)
make an episode's figures as HTML; :class:`SharedFigures` holds what the episodes of one page share:
the chart drawings made, and the figure *slots* that :meth:`SharedFigures.fill` draws, in page order,
while the figures stay within ``max_figure_bytes`` and the whole page within ``max_page_bytes``
(:func:`bench.report.page.render_html`; issue 25: a 1,000-cell sweep's page was 3.6 MB).
"""

from __future__ import annotations

import re
import uuid
from collections.abc import Mapping
from typing import Any

from bench.report.episode import EpisodeRecord
from bench.report.format import esc as _e
from bench.report.plots import timeline_png, trajectory_png

__all__ = ["NO_ANIMATION", "NO_PLOTS", "SharedFigures"]

NO_PLOTS = ("<p class='small'>(no plots: the page's figure budget is spent on the episodes above; the numbers"
             " are in report.json, and a run of this episode alone (its seed, <code>--episodes 1</code>) draws"
             " them)</p>")
NO_ANIMATION = "<p class='small'>(no animation: the page's figure budget is spent on the episodes above)</p>"


def _plots_html(e: Mapping, rec: EpisodeRecord | None, chart_files: Mapping[str, Any] | None) -> str:
    """The episode's trajectory, signal and timeline plots, as ``<img>`` elements."""
    from bench.report.html import signals_png

    ep = e["episode"]
    try:
        p = [f"<img class='plot-trajectory' alt='top-down trajectories of episode {ep}' src='{trajectory_png(e, rec)}'>"]
        sig = signals_png(e, rec, chart_files)
        if sig:
            p.append(f"<img class='plot-signals' alt='speed, gaps and atom margins of episode {ep}' src='{sig}'>")
        p.append(f"<img class='plot-timeline' alt='chart timeline of episode {ep}' src='{timeline_png(e)}'>")
    except ImportError as exc:  # matplotlib missing: the text still tells the story
        return f"<p class='small'>(no plots: {_e(exc)})</p>"
    return "\n".join(p)


def _animation_html(e: Mapping, rec: EpisodeRecord | None) -> str:
    """The animation of the episode's last 10 s, or a line that says why there is none."""
    from bench.report.html import animation_gif

    ep = e["episode"]
    why: Any = "the trajectory is too short"
    try:
        gif = animation_gif(e, rec)
    except (ImportError, RuntimeError, ValueError) as exc:  # no imageio/Pillow: say so, go on
        gif, why = None, exc
    if gif:
        return (f"<p class='small'>The last 10 s of episode {ep} (a frame every 0.2 s):</p>"
                f"<img class='anim' alt='animation of the last 10 s of episode {ep}' src='{gif}'>")
    return f"<p class='small'>(no animation: {_e(why)})</p>"



class SharedFigures:
    """What the episodes of one page share: the figure budgets and the chart drawings made.

    The episodes' figures are *slots* (:meth:`slot`): the page is laid out with a short note in
    each, then :meth:`fill` draws the slots in page order while the figures stay within
    ``budget`` bytes and the whole page within ``page_budget`` bytes; the first slot that does not
    fit, and every later one, keeps its note (so the drawing stops there)."""

    def __init__(self, budget: int | None, page_budget: int | None = None) -> None:
        self.budget = budget
        self.page_budget = page_budget
        self.used = 0
        self.skipped: list[int] = []
        self.drawn: dict[tuple, int] = {}
        self.files: dict[str, Any] = {}  # regions (as JSON) -> the chart files with them (files_for)
        self.slots: list[tuple[int, Any, str]] = []
        self._nonce = uuid.uuid4().hex  # a slot's token: no text of the page can contain it by chance

    def left(self) -> bool:
        return self.budget is None or self.used < self.budget

    def slot(self, ep: int, draw: Any, fallback: str) -> str:
        """A place for figures that ``draw()`` makes (HTML); ``fallback`` where they do not fit."""
        self.slots.append((ep, draw, fallback))
        return f"<!--slot-{self._nonce}-{len(self.slots) - 1}-->"

    def fill(self, page: str, reserve: int = 0) -> str:
        """``page`` with its slots drawn, within the budgets (``reserve``: bytes still to come)."""
        parts = re.split(f"<!--slot-{self._nonce}-(\\d+)-->", page)  # text, slot number, text, ...
        size = sum(len(x.encode("utf-8")) for i, x in enumerate(parts) if i % 2 == 0) + reserve
        size += sum(len(fb.encode("utf-8")) for _, _, fb in self.slots)
        filled: dict[int, str] = {}
        stop = False
        for k, (ep, draw, fallback) in enumerate(self.slots):
            if not stop:
                html = draw()
                grow = len(html.encode("utf-8")) - len(fallback.encode("utf-8"))
                figs = sum(len(m) for m in re.findall(r"src='(data:[^']*)'", html))
                if ((self.budget is None or self.used + figs <= self.budget)
                        and (self.page_budget is None or size + grow <= self.page_budget)):
                    filled[k] = html
                    self.used += figs
                    size += grow
                    continue
                stop = True
            if ep not in self.skipped and fallback is NO_PLOTS:
                self.skipped.append(ep)
        for i in range(1, len(parts), 2):
            k = int(parts[i])
            parts[i] = filled.get(k, self.slots[k][2])
        return "".join(parts)
