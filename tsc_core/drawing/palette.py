"""The one colour palette of every picture tscbench draws.

The chart drawings (:mod:`tsc_core.drawing.chart`), the top-down renders and animations
(:mod:`scenarios.render`) and the report's plots (:mod:`bench.report.plots`,
:mod:`bench.report.html`) take their colours from here, so an entity has the same colour in
the chart, the render and the report, and a violation is marked in the same red everywhere.
Standard library only (no import at all): every layer may import it.
"""

from __future__ import annotations

__all__ = ["AREA_EDGE", "AREA_FACE", "AREA_TEXT", "FAULT", "PALETTE", "VIOLATION", "VIOLATION_TEXT"]

#: Entity / role colours in bulletin-board (or ``states``) order; colour ``i % 8`` for the i-th.
PALETTE = ("#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")

#: Blocked areas (road works) in renders and plots: fill, outline and the area's name.
AREA_FACE = "#ffd8a8"
AREA_EDGE = "#e8590c"
AREA_TEXT = "#a33a00"

#: A rule chart's violation: marks and lines, and the text that labels them.
VIOLATION = "#e03131"
VIOLATION_TEXT = "#c92a2a"

#: A fault of the controller under test.
FAULT = "#f76707"
