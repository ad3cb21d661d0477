"""Top-down frames and animations (scenarios.render)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from scenarios.render import TopDownRenderer, render_topdown, save_animation
from tsc_core.syntax.world import Region

REGIONS = {
    "right_lane": Region.from_spec("right_lane", {"y_min": -4.0, "y_max": 0.0}),
    "left_lane": Region.from_spec("left_lane", {"y_min": 0.0, "y_max": 4.0}),
    "works": Region.from_spec("works", {"x_min": 200.0, "x_max": 260.0, "y_min": 0.0, "y_max": 4.0}),
}
VIEW = (150.0, 250.0, -12.5, 12.5)  # 100 m x 25 m: 1:1 at 960 x 240


def vehicles(dx: float = 0.0) -> list[dict]:
    return [
        {"name": "a", "x": 185.0 + dx, "y": 2.0, "heading": -0.1, "length": 4.5, "width": 1.8, "color": "red"},
        {"name": "b", "x": 178.0, "y": -2.0, "heading": 0.0, "length": 4.5, "width": 1.8, "color": "blue"},
        {"name": "c", "x": 160.0, "y": -2.0, "heading": 0.0, "length": 4.5, "width": 1.8, "color": "green"},
    ]


def to_pixel(x: float, y: float, view=VIEW, w: int = 960, h: int = 240) -> tuple[int, int]:
    x0, x1, y0, y1 = view
    return int(round((y1 - y) / (y1 - y0) * h)), int(round((x - x0) / (x1 - x0) * w))


def test_frame_shape_dtype_and_sizes():
    frame = render_topdown(REGIONS, vehicles(), labels={"a": "A2", "b": "B1"}, title="t = 0 s")
    assert frame.shape == (240, 960, 3) and frame.dtype == np.uint8
    small = render_topdown(REGIONS, vehicles(), width_px=320, height_px=100)
    assert small.shape == (100, 320, 3)
    assert frame.std() > 10  # not a blank canvas


def test_deterministic_fresh_and_reused():
    args = (REGIONS, vehicles())
    kw = {"labels": {"a": "A2", "b": "B1", "c": "C1"}, "title": "zipper"}
    first = TopDownRenderer().render(*args, **kw)
    reused = TopDownRenderer()
    reused.render({"only": REGIONS["left_lane"]}, vehicles(30.0), labels={"a": "X"}, title="other")
    reused.render(*args, **kw, view=(0.0, 10.0, -1.0, 1.0))
    again = reused.render(*args, **kw)
    assert np.array_equal(first, again)
    assert np.array_equal(render_topdown(*args, **kw), render_topdown(*args, **kw))


def test_vehicle_changes_pixels_at_its_position():
    one = [vehicles()[0]]
    with_car = render_topdown(REGIONS, one, view=VIEW)
    without = render_topdown(REGIONS, [], view=VIEW)
    # Footprint centre: wheelbase / 2 ahead of the rear axle along the heading.
    v = one[0]
    cx = v["x"] + 1.4 * np.cos(v["heading"])
    cy = v["y"] + 1.4 * np.sin(v["heading"])
    r, c = to_pixel(cx + 1.5, cy)  # on the body, behind the windscreen band
    assert not np.array_equal(with_car[r, c], without[r, c])
    red = with_car[r, c].astype(int)
    assert red[0] > 200 and red[1] < 60 and red[2] < 60
    # Far from the vehicle (and its tag) nothing changes.
    r2, c2 = to_pixel(160.0, -2.0)
    assert np.array_equal(with_car[r2 - 5 : r2 + 5, c2 - 5 : c2 + 5], without[r2 - 5 : r2 + 5, c2 - 5 : c2 + 5])


def test_view_follows_vehicles():
    renderer = TopDownRenderer()
    x0, x1, y0, y1 = renderer.auto_view(vehicles(), REGIONS)
    xs = [v["x"] for v in vehicles()]
    assert x0 < min(xs) and max(xs) < x1
    assert np.isclose((x1 - x0) / (y1 - y0), 960 / 240)  # 1:1 aspect
    assert y0 < -4.0 and 4.0 < y1
    far = renderer.auto_view([dict(v, x=v["x"] + 1000.0) for v in vehicles()], REGIONS)
    assert np.isclose(far[0], x0 + 1000.0)


def test_gif_round_trip(tmp_path):
    import imageio.v3 as iio

    renderer = TopDownRenderer(width_px=320, height_px=80)
    frames = [renderer.render(REGIONS, vehicles(2.0 * i), labels={"a": f"A{i}"}) for i in range(5)]
    out = save_animation(frames, tmp_path / "sub" / "episode.gif", fps=25)
    assert out.exists() and not [p for p in out.parent.iterdir() if p.name != "episode.gif"]
    back = iio.imread(out, index=None)
    assert back.shape[0] == 5 and back.shape[1:3] == (80, 320)


def test_save_animation_rejects_bad_input(tmp_path):
    frame = np.zeros((8, 8, 3), np.uint8)
    with pytest.raises(ValueError):
        save_animation([], tmp_path / "x.gif")
    with pytest.raises(ValueError):
        save_animation([frame], tmp_path / "x.avi")
    with pytest.raises(ValueError):
        save_animation([frame, np.zeros((9, 8, 3), np.uint8)], tmp_path / "x.gif")
    with pytest.raises(ValueError):
        save_animation([frame.astype(float)], tmp_path / "x.gif")
    assert not list(tmp_path.iterdir())


def test_import_is_light():
    code = "import sys, scenarios.render; print('matplotlib' in sys.modules, 'torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_mp4_without_ffmpeg_says_what_to_install(tmp_path):
    import importlib.util

    if importlib.util.find_spec("imageio_ffmpeg") is not None:
        pytest.skip("imageio-ffmpeg is installed")
    with pytest.raises(RuntimeError, match="imageio-ffmpeg"):
        save_animation([np.zeros((16, 16, 3), np.uint8)], tmp_path / "x.mp4")
    assert not list(tmp_path.iterdir())


def test_render_script_with_the_shipped_agents(tmp_path):
    """scripts/render_episode.py drives every role from a checkpoint folder and prints the verdicts."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    out = tmp_path / "trio.gif"
    proc = subprocess.run([sys.executable, str(root / "scripts" / "render_episode.py"), "zipper_v1", str(out), "--seed", "3",
                           "--agents", str(root / "agents" / "checkpoints" / "zipper_v1"), "--every", "500"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "checkpoint:" in proc.stdout and "'zipper_rule': 'satisfied'" in proc.stdout
    assert out.stat().st_size > 0
