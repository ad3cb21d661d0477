"""Top-down frames and animations of a scenario (numpy and matplotlib's Agg backend only).

A frame shows the road seen from above: lanes as grey strips with solid edge lines and dashed
markings between adjacent lanes, boxes and polygons (a construction area, a merge zone) hatched
orange with their name, and the vehicles as rotated rectangles (their footprint, see
:func:`tsc_core.evaluation.geometry.footprint_corners`; ``x, y`` is the rear-axle centre) with a windscreen
that shows which way they face. Each vehicle carries a tag in its colour: its role and, where
``labels`` gives one, the chart node it is in (``"a: A2"``). Small tick labels along the bottom
edge give x in metres.

>>> from scenarios.render import TopDownRenderer, save_animation
>>> renderer = TopDownRenderer(width_px=960, height_px=240)
>>> frame = renderer.render(regions, [{"name": "a", "x": 10.0, "y": -2.0, "heading": 0.0,
...                                    "length": 4.5, "width": 1.8}], labels={"a": "A1"})  # doctest: +SKIP
>>> save_animation([frame, ...], "episode.gif", fps=25)                                  # doctest: +SKIP

View
----
Without ``view`` the window follows the vehicles: it is centred on their mean x, wide enough
to show all of them (plus a margin), at least ``min_x_span`` [m] (default 80 m) wide and at
least as wide as the road needs at a true 1:1 aspect ratio; the y window is centred on the
road. Shapes are never distorted. An explicit ``view = (x0, x1, y0, y1)`` [m] is drawn exactly
as given, stretched to fill the frame if its aspect ratio differs from the frame's.

Speed and determinism
---------------------
A :class:`TopDownRenderer` keeps one matplotlib figure (no pyplot, no global state) and reuses
the road's artists while the regions stay the same; only the vehicles, tags, markings and limits
change per frame (about 10-20 ms per 960 x 240 frame on one CPU core). The same input always
gives the same array, whether the renderer is fresh or has drawn other frames before.
:func:`render_topdown` is the one-call form; it keeps one renderer per frame size.

Matplotlib is imported when the first frame is drawn, so ``import scenarios`` stays light.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from tsc_core.drawing.palette import AREA_EDGE, AREA_FACE, AREA_TEXT, PALETTE
from tsc_core.evaluation.geometry import footprint_corners
from tsc_core.io.atomic import atomic_path
from tsc_core.syntax.world import Region

__all__ = ["ROLE_COLORS", "TopDownRenderer", "render_topdown", "save_animation"]

#: Colours given to vehicles without a ``color``, in the order they appear in ``vehicles``.
ROLE_COLORS = PALETTE  # the one palette (tsc_core.drawing.palette): plots, renders and drawings agree

_BACKGROUND = "#d9e3d0"  # verge
_ASPHALT = "#8a8d91"
_MARKING = "#ffffff"
_DASH, _GAP = 3.0, 6.0  # lane-marking dash and gap [m]
_MARGIN_X = 8.0  # room left and right of the outermost vehicles [m]
_MARGIN_Y = 1.5  # verge shown above and below the road [m]

View = tuple[float, float, float, float]


def _regions_key(regions: Mapping[str, Region]) -> tuple:
    return tuple((name, r.kind, r.vertices.tobytes()) for name, r in regions.items())


def _lane_intervals(regions: Mapping[str, Region]) -> list[tuple[float, float]]:
    return sorted((r.attribute("y_min"), r.attribute("y_max")) for r in regions.values() if r.kind == "lane")


def _markings(lanes: list[tuple[float, float]]) -> tuple[list[float], list[float]]:
    """Solid lines (outer edges of the paved strips) and dashed lines (boundaries inside them)."""
    if not lanes:
        return [], []
    merged: list[list[float]] = []
    for y0, y1 in lanes:
        if merged and y0 <= merged[-1][1] + 1e-9:
            merged[-1][1] = max(merged[-1][1], y1)
        else:
            merged.append([y0, y1])
    solid = sorted({y for m in merged for y in m})
    inner = {y for lane in lanes for y in lane}
    dashed = sorted(y for y in inner if all(abs(y - s) > 1e-9 for s in solid))
    return solid, dashed


class TopDownRenderer:
    """Draws top-down frames into one reusable figure of ``width_px`` x ``height_px`` pixels.

    ``min_x_span`` [m] is the narrowest window the automatic view uses.
    """

    def __init__(self, width_px: int = 960, height_px: int = 240, *, dpi: int = 100, min_x_span: float = 80.0) -> None:
        if width_px < 16 or height_px < 16:
            raise ValueError(f"frame must be at least 16 x 16 pixels, got {width_px} x {height_px}")
        if not min_x_span > 0:
            raise ValueError(f"min_x_span must be positive, got {min_x_span}")
        self.min_x_span = float(min_x_span)
        self.width_px = int(width_px)
        self.height_px = int(height_px)
        self.dpi = int(dpi)
        self._fig: Any = None
        self._ax: Any = None
        self._static_key: tuple | None = None
        self._static: list[Any] = []
        self._dynamic: list[Any] = []
        self._road: tuple[float, float] | None = None
        self._dashed: list[float] = []
        self._areas: list[tuple[str, np.ndarray]] = []

    # -- figure and road (built once per figure / per set of regions) -----------------------------

    def _ensure_figure(self) -> None:
        if self._fig is not None:
            return
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(self.width_px / self.dpi, self.height_px / self.dpi), dpi=self.dpi)
        FigureCanvasAgg(fig)
        fig.patch.set_facecolor(_BACKGROUND)
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_facecolor(_BACKGROUND)
        ax.set_autoscale_on(False)
        for spine in ax.spines.values():
            spine.set_visible(False)
        ax.yaxis.set_visible(False)
        ax.tick_params(axis="x", direction="in", pad=-11, labelsize=7, labelcolor="#555555", color="#555555",
                       length=4, bottom=True, top=False)
        self._fig, self._ax = fig, ax

    def _build_static(self, regions: Mapping[str, Region]) -> None:
        key = _regions_key(regions)
        if key == self._static_key:
            return
        from matplotlib.patches import Polygon as PolygonPatch

        for artist in self._static:
            artist.remove()
        self._static = []
        self._areas = []
        ax = self._ax
        lanes = _lane_intervals(regions)
        for y0, y1 in lanes:
            self._static.append(ax.axhspan(y0, y1, facecolor=_ASPHALT, edgecolor="none", zorder=1))
        solid, self._dashed = _markings(lanes)
        for y in solid:
            self._static.append(ax.axhline(y, color=_MARKING, linewidth=1.6, zorder=2))
        for name, region in regions.items():
            if region.kind == "lane":
                y0, y1 = region.attribute("y_min"), region.attribute("y_max")
                self._static.append(
                    ax.text(0.004, y1 - 0.12 * (y1 - y0), name, transform=ax.get_yaxis_transform(), fontsize=6.5,
                            color="#eeeeee", va="top", ha="left", zorder=3)
                )
                continue
            patch = PolygonPatch(region.vertices, closed=True, facecolor=AREA_FACE, edgecolor=AREA_EDGE,
                                 hatch="///", linewidth=1.4, alpha=0.95, zorder=4)
            ax.add_patch(patch)
            self._static.append(patch)
            self._areas.append((name, region.vertices))
        ys = [y for lane in lanes for y in lane]
        ys += [float(v) for r in regions.values() if r.kind != "lane" for v in (r.vertices[:, 1].min(),
                                                                                 r.vertices[:, 1].max())]
        self._road = (min(ys), max(ys)) if ys else None
        self._static_key = key

    # -- per frame --------------------------------------------------------------------------------

    def auto_view(self, vehicles: Sequence[Mapping[str, Any]], regions: Mapping[str, Region]) -> View:
        """The window that follows ``vehicles`` at a 1:1 aspect ratio (see the module docstring)."""
        ratio = self.width_px / self.height_px
        xs = np.array([float(v["x"]) for v in vehicles]) if vehicles else np.zeros(1)
        vys = np.array([float(v["y"]) for v in vehicles]) if vehicles else np.zeros(0)
        road = self._road if self._road is not None else _road_span(regions)
        lo = [road[0]] if road else []
        hi = [road[1]] if road else []
        if len(vys):
            lo.append(float(vys.min()) - 2.0)
            hi.append(float(vys.max()) + 2.0)
        y_lo, y_hi = (min(lo), max(hi)) if lo else (-5.0, 5.0)
        y_lo, y_hi = y_lo - _MARGIN_Y, y_hi + _MARGIN_Y
        xc = float(xs.mean())
        half_x = max(float(np.abs(xs - xc).max()) + _MARGIN_X, 0.5 * (y_hi - y_lo) * ratio, 0.5 * self.min_x_span)
        half_y = half_x / ratio
        yc = 0.5 * (y_lo + y_hi)
        return (xc - half_x, xc + half_x, yc - half_y, yc + half_y)

    def render(
        self,
        regions: Mapping[str, Region],
        vehicles: Sequence[Mapping[str, Any]],
        *,
        labels: Mapping[str, str] | None = None,
        view: View | None = None,
        title: str | None = None,
    ) -> np.ndarray:
        """One frame, ``(height_px, width_px, 3)`` uint8 RGB.

        Args:
            regions: name -> :class:`~tsc_core.syntax.world.Region` (lanes, boxes, polygons).
            vehicles: dicts with ``name``, ``x``, ``y`` [m] (rear-axle centre), ``heading`` [rad],
                ``length``, ``width`` [m], optional ``wheelbase`` [m] (default 2.8) and ``color``
                (any matplotlib colour; default :data:`ROLE_COLORS` in list order).
            labels: role -> current chart node, shown in the vehicle's tag.
            view: ``(x0, x1, y0, y1)`` [m]; None follows the vehicles.
            title: text in the top-left corner (scenario, time, ...).
        """
        from matplotlib.collections import LineCollection, PolyCollection

        self._ensure_figure()
        self._build_static(regions)
        ax = self._ax
        for artist in self._dynamic:
            artist.remove()
        self._dynamic = []

        x0, x1, y0, y1 = view if view is not None else self.auto_view(vehicles, regions)
        if not (x0 < x1 and y0 < y1):
            raise ValueError(f"view must satisfy x0 < x1 and y0 < y1, got {(x0, x1, y0, y1)}")
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)

        if self._dashed:
            period = _DASH + _GAP
            starts = np.arange(math.floor(x0 / period) * period, x1 + period, period)
            segs = [((s, y), (s + _DASH, y)) for y in self._dashed for s in starts]
            lc = LineCollection(segs, colors=_MARKING, linewidths=1.4, zorder=2, capstyle="butt")
            ax.add_collection(lc)
            self._dynamic.append(lc)

        for name, verts in self._areas:  # name at the middle of the area's visible part
            ax_lo, ax_hi = max(x0, float(verts[:, 0].min())), min(x1, float(verts[:, 0].max()))
            if ax_lo >= ax_hi:
                continue
            self._dynamic.append(
                ax.text(0.5 * (ax_lo + ax_hi), float(verts[:, 1].mean()), name, fontsize=8, fontweight="bold",
                        color=AREA_TEXT, ha="center", va="center", zorder=5, clip_on=True,
                        bbox={"boxstyle": "round,pad=0.15", "facecolor": AREA_FACE, "edgecolor": "none"})
            )

        if vehicles:
            get = np.array
            corners = footprint_corners(
                get([v["x"] for v in vehicles], dtype=float),
                get([v["y"] for v in vehicles], dtype=float),
                get([v["heading"] for v in vehicles], dtype=float),
                get([v["length"] for v in vehicles], dtype=float),
                get([v["width"] for v in vehicles], dtype=float),
                get([v.get("wheelbase", 2.8) for v in vehicles], dtype=float),
            )
            colors = [v.get("color") or ROLE_COLORS[i % len(ROLE_COLORS)] for i, v in enumerate(vehicles)]
            bodies = PolyCollection(corners, facecolors=colors, edgecolors="#111111", linewidths=0.8, zorder=6)
            ax.add_collection(bodies)
            self._dynamic.append(bodies)
            # Windscreen: the band from 55 % to 75 % of the length, inset by 12 % of the width.
            rr, fr, fl, rl = (corners[:, k] for k in range(4))
            a, b = rr + 0.55 * (fr - rr), rr + 0.75 * (fr - rr)
            d, c = rl + 0.55 * (fl - rl), rl + 0.75 * (fl - rl)
            glass = np.stack([a + 0.12 * (d - a), b + 0.12 * (c - b), c + 0.12 * (b - c), d + 0.12 * (a - d)], axis=1)
            screens = PolyCollection(glass, facecolors="#dbe9f5", edgecolors="none", alpha=0.9, zorder=7)
            ax.add_collection(screens)
            self._dynamic.append(screens)
            span_y = y1 - y0
            for i, v in enumerate(vehicles):
                name = str(v["name"])
                node = (labels or {}).get(name)
                text = f"{name}: {node}" if node else name
                top = float(corners[i, :, 1].max())
                cx = float(corners[i, :, 0].mean())
                ty = top + 0.04 * span_y
                va = "bottom"
                if ty > y1 - 0.12 * span_y:  # near the top edge: put the tag below the vehicle
                    ty, va = float(corners[i, :, 1].min()) - 0.04 * span_y, "top"
                tag = ax.text(cx, ty, text, fontsize=8, fontweight="bold", color="#111111", ha="center", va=va,
                              zorder=8, clip_on=True,
                              bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "edgecolor": colors[i],
                                    "linewidth": 1.5, "alpha": 0.9})
                self._dynamic.append(tag)
        if title:
            self._dynamic.append(
                ax.text(0.006, 0.96, title, transform=ax.transAxes, fontsize=8.5, color="#111111", ha="left",
                        va="top", zorder=9,
                        bbox={"boxstyle": "round,pad=0.25", "facecolor": "white", "edgecolor": "none", "alpha": 0.8})
            )

        canvas = self._fig.canvas
        canvas.draw()
        rgba = np.asarray(canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[: self.height_px, : self.width_px, :3])

    def close(self) -> None:
        """Drop the figure (a later :meth:`render` builds a new one)."""
        self._fig = self._ax = None
        self._static_key = None
        self._static, self._dynamic = [], []


def _road_span(regions: Mapping[str, Region]) -> tuple[float, float] | None:
    ys = [r.attribute(a) for r in regions.values() for a in ("y_min", "y_max")]
    return (min(ys), max(ys)) if ys else None


_RENDERERS: dict[tuple[int, int], TopDownRenderer] = {}


def render_topdown(
    regions: Mapping[str, Region],
    vehicles: list[dict],
    *,
    labels: dict[str, str] | None = None,
    view: View | None = None,
    width_px: int = 960,
    height_px: int = 240,
    title: str | None = None,
) -> np.ndarray:
    """One top-down frame ``(height_px, width_px, 3)`` uint8; see :meth:`TopDownRenderer.render`.

    Keeps one :class:`TopDownRenderer` per frame size, so calling this in a loop is as fast as
    holding a renderer yourself.
    """
    key = (int(width_px), int(height_px))
    renderer = _RENDERERS.get(key)
    if renderer is None:
        renderer = _RENDERERS[key] = TopDownRenderer(*key)
    return renderer.render(regions, vehicles, labels=labels, view=view, title=title)


def save_animation(frames: Sequence[np.ndarray], path: str | os.PathLike[str], fps: float = 25) -> Path:
    """Write ``frames`` (each ``(H, W, 3)`` uint8, all the same shape) as a GIF or, for ``.mp4``, a video.

    GIFs go through imageio's Pillow plugin (frame durations are rounded to 10 ms, and Pillow
    merges identical consecutive frames into one longer frame); MP4 needs ``imageio-ffmpeg``.
    The file is written to a temporary name in the same folder and moved into place, so a
    reader never sees half a file. Returns the path.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"unsupported animation format {path.suffix!r}: use .gif or .mp4")
    if not frames:
        raise ValueError("no frames to save")
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    shape = np.shape(frames[0])
    if len(shape) != 3 or shape[2] != 3:
        raise ValueError(f"frames must be (H, W, 3) arrays, got shape {shape}")
    checked = []
    for i, frame in enumerate(frames):  # validate without copying: a long episode is hundreds of MB
        arr = np.asarray(frame)
        if arr.shape != shape:
            raise ValueError(f"frame {i} has shape {arr.shape}, expected {shape}")
        if arr.dtype != np.uint8:
            raise ValueError(f"frame {i} has dtype {arr.dtype}, expected uint8")
        checked.append(arr)

    if suffix == ".mp4":
        import importlib.util

        if importlib.util.find_spec("imageio_ffmpeg") is None:
            raise RuntimeError("writing .mp4 needs the imageio-ffmpeg package (pip install imageio-ffmpeg); "
                               "or save a .gif instead")
    import imageio.v2 as iio

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path, suffix=suffix) as tmp:
        if suffix == ".gif":
            iio.mimwrite(str(tmp), checked, format="GIF", duration=1000.0 / fps, loop=0)
        else:
            with iio.get_writer(str(tmp), format="FFMPEG", mode="I", fps=fps, macro_block_size=1) as writer:
                for frame in checked:
                    writer.append_data(frame)
    return path


def record_episode(
    env: Any,
    path: str | os.PathLike[str] | None = None,
    *,
    seed: int = 0,
    actions: Any = None,
    every: int = 5,
    fps: float = 25,
    max_steps: int | None = None,
) -> list[np.ndarray]:
    """Run one episode of a PettingZoo env made with ``render_mode="rgb_array"`` and keep a frame
    every ``every`` steps (and the last); write them to ``path`` (.gif or .mp4) when given.

    ``actions(agent, observation) -> action`` drives the env's agents (default: zero actions,
    i.e. keep speed and lane heading); roles attached to controllers drive themselves.
    """
    obs, _ = env.reset(seed=seed)
    frames = [env.render()]
    steps = 0
    while env.agents:
        act = {a: (np.zeros(2, dtype=np.float32) if actions is None else actions(a, obs[a])) for a in env.agents}
        obs, _, term, trunc, _ = env.step(act)
        steps += 1
        done = not env.agents or all(term.get(a, False) or trunc.get(a, False) for a in act)
        if steps % every == 0 or done:
            frames.append(env.render())
        if done or (max_steps is not None and steps >= max_steps):
            break
    if path is not None:
        save_animation(frames, path, fps=fps)
    return frames
