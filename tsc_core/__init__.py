"""tsc_core: Traffic Sequence Charts as a formal language (numpy and shapely only).

Charts (:mod:`tsc_core.syntax.charts`), views (:mod:`tsc_core.syntax.views`), chart files
(:mod:`tsc_core.syntax.chartfile`), exact monitors and robustness (:mod:`tsc_core.semantics.monitor`), staged
rewards (:mod:`tsc_core.evaluation.rewards`) and recorded traces (:mod:`tsc_core.io.trace`).

>>> from tsc_core import load_chart, check
>>> chart = load_chart("charts/overtaking.yaml")            # doctest: +SKIP
>>> check(chart, read_csv("trace.csv")).verdict            # doctest: +SKIP
'satisfied'
"""

from __future__ import annotations

from pathlib import Path

from .io.trace import Trace, TraceError, read_csv, write_csv
from .semantics.monitor import CheckResult, CompiledChart, OnlineMonitor, check_trace, compile_chart
from .status import Status
from .syntax.chartfile import ChartFile, ChartFileError, chart_to_dict, from_chart, load, loads
from .syntax.charts import (
    TRUE,
    Chart,
    Choice,
    Concurrent,
    Node,
    Not,
    PremiseConsequence,
    Seq,
    TrueChart,
    choice,
    concurrent,
    has_durations,
    neg,
    node,
    premise_consequence,
    seq,
)

load_chart = load

#: Chart files shipped with the package (overtaking, zipper rule and script).
CHARTS_DIR = Path(__file__).resolve().parent / "charts"


def shipped_chart(name: str) -> Path:
    """Path of a shipped chart file by stem, e.g. ``shipped_chart("overtaking")``."""
    p = CHARTS_DIR / f"{name}.yaml"
    if not p.exists():
        known = ", ".join(sorted(q.stem for q in CHARTS_DIR.glob("*.yaml")))
        raise FileNotFoundError(f"no shipped chart {name!r} (known: {known})")
    return p


def check(chart: ChartFile, trace: Trace) -> CheckResult:
    """Check a recorded trace against a chart file: verdict, robustness, witness, timeline."""
    keys = {f"{e}.{a}" for v in chart.views.values() for e, a in v.attributes()}
    needed = {k for k in keys if chart.board.entities[k.split(".")[0]].attributes.get(k.split(".")[1]) is None}
    trace.require(needed, durations=has_durations(chart.chart))
    dt = trace.dt
    compiled = chart.compile(dt)
    return check_trace(compiled, trace.signals, trace.t, dt)


__all__ = [
    "CHARTS_DIR",
    "TRUE",
    "Chart",
    "ChartFile",
    "ChartFileError",
    "CheckResult",
    "Choice",
    "CompiledChart",
    "Concurrent",
    "Node",
    "Not",
    "OnlineMonitor",
    "PremiseConsequence",
    "Seq",
    "Status",
    "Trace",
    "TraceError",
    "TrueChart",
    "chart_to_dict",
    "check",
    "check_trace",
    "choice",
    "compile_chart",
    "concurrent",
    "from_chart",
    "load",
    "load_chart",
    "loads",
    "neg",
    "node",
    "premise_consequence",
    "read_csv",
    "seq",
    "shipped_chart",
    "write_csv",
]
