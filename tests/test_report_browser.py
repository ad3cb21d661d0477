"""report.html in a real headless browser (Debian's ``chromium``; ``.ci/run`` installs it).

The page of a bench run with a B that drives into the works is loaded by chromium; a copy with a
small probe script appended (the report itself has no script) records, after the load event,
each image's decoded size and on-screen box and whether the banner and the explanation are
laid out visibly; ``--dump-dom`` returns that. A screenshot is checked for not being blank.
Skipped, with the reason, where no chromium is installed.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from bench.config import BenchConfig
from bench.run import run_bench

BROWSER = next((shutil.which(b) for b in ("chromium", "chromium-browser", "google-chrome") if shutil.which(b)), None)
pytestmark = pytest.mark.skipif(BROWSER is None, reason="no chromium on PATH (apt-get install -y chromium; .ci/run does)")

PROBE = """<script>
window.addEventListener('load', function () {
  function vis(el) { if (!el) return false; var r = el.getBoundingClientRect(), s = getComputedStyle(el);
    return r.width > 0 && r.height > 0 && s.visibility !== 'hidden' && s.display !== 'none'; }
  var out = {
    images: Array.from(document.images).map(function (i) {
      return {cls: i.className, w: i.naturalWidth, h: i.naturalHeight, shown: vis(i)}; }),
    banner: (document.querySelector('.banner') || {}).textContent || '',
    banner_shown: vis(document.querySelector('.banner')),
    why: Array.from(document.querySelectorAll('.why')).filter(vis).map(function (d) { return d.textContent; }),
    height: document.body.scrollHeight
  };
  var pre = document.createElement('pre'); pre.id = 'probe'; pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def chromium(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars",
             f"--user-data-dir={cwd / 'profile'}"]
    return subprocess.run([BROWSER, *flags, *args], cwd=cwd, capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("browser")
    cfg = BenchConfig(scenario="zipper_v1", controller="tests/report_b_controllers.py:IntoWorks", role="b",
                      episodes=1, seed=2, agents="builtin")
    status, _ = run_bench(cfg, tmp / "report", quiet=True)
    assert status == 1
    return tmp, tmp / "report" / "report.html"


def test_rendered_page_shows_banner_plots_and_explanation(page):
    tmp, html = page
    probed = tmp / "probed.html"
    probed.write_text(html.read_text().replace("</body>", PROBE + "</body>"))
    res = chromium("--virtual-time-budget=10000", "--window-size=1200,1800", "--dump-dom", probed.as_uri(), cwd=tmp)
    m = re.search(r'<pre id="probe">(.*?)</pre>', res.stdout, re.S)
    assert m, f"no probe output (rc {res.returncode}): {res.stderr[-500:]}"
    out = json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&").replace("&lt;", "<").replace("&gt;", ">"))
    assert out["banner_shown"] and out["banner"].startswith("FAIL")
    imgs = {i["cls"]: i for i in out["images"]}
    for cls in ("plot-trajectory", "plot-signals", "plot-timeline", "anim"):
        assert cls in imgs, f"no {cls} image"
        assert imgs[cls]["w"] > 100 and imgs[cls]["h"] > 50 and imgs[cls]["shown"], imgs[cls]  # decoded and laid out
    assert any(w.startswith("NW broken at t = ") and "overlaps(b, works)" in w for w in out["why"]), out["why"]
    assert out["height"] > 1500


def test_screenshot_is_not_blank(page):
    tmp, html = page
    shot = tmp / "shot.png"
    res = chromium("--window-size=1100,2600", f"--screenshot={shot}", html.as_uri(), cwd=tmp)
    assert shot.exists(), res.stderr[-500:]
    from PIL import Image

    img = np.asarray(Image.open(shot).convert("RGB"), dtype=np.int16)
    assert img.shape[0] >= 2000 and img.shape[1] >= 1000
    assert img.std() > 20  # not a blank page
    banner = (np.abs(img - np.array([0xFF, 0xE3, 0xE3])).sum(axis=2) < 6).sum()
    assert banner > 2000  # the red FAIL banner's background is on screen
    colours = len(np.unique(img.reshape(-1, 3)[::7], axis=0))
    assert colours > 200  # plots, not just text
