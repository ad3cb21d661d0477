"""``ChartFile.dumps("json")`` is strict JSON (issue 25 item 3) and reads back as the same chart file:
every shipped chart, and a duration bound that is not finite is refused before any file exists."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from tsc_core.syntax.chartfile import ChartFileError, from_chart, load, loads
from tsc_core.syntax.charts import node, seq

CHARTS = sorted((Path(__file__).resolve().parent.parent / "tsc_core" / "charts").glob("*.yaml"))


def _reject(name):
    raise ValueError(f"non-strict JSON constant {name}")


@pytest.mark.parametrize("path", CHARTS, ids=lambda p: p.stem)
def test_shipped_chart_as_strict_json(path):
    cf = load(path)
    text = cf.dumps("json")
    json.loads(text, parse_constant=_reject)
    assert loads(text, f"{path.stem}.json", fmt="json").to_dict() == cf.to_dict()


def test_no_infinite_bound_reaches_a_chart_file():
    with pytest.raises(ChartFileError, match="finite"):
        from_chart("inf_bound", {"ego": "vehicle"}, {}, seq(node("A", "ego.v > 1", 0.2, math.inf), node("B", "ego.v <= 1")))
