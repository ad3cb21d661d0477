"""Pictures of the chart language: a chart file drawn as a Traffic Sequence Chart diagram (SVG).

:mod:`~tsc_core.drawing.chart` (the entry point: :func:`~tsc_core.drawing.chart.draw_chart`,
:func:`~tsc_core.drawing.chart.save_drawing`), :mod:`~tsc_core.drawing.layout` (the chart's
structure as nested blocks), :mod:`~tsc_core.drawing.spatial` (node frames with the road and the
vehicles), :mod:`~tsc_core.drawing.views` (which atoms of a view the layout can show),
:mod:`~tsc_core.drawing.svg` (the SVG builder and the style) and :mod:`~tsc_core.drawing.palette`
(the one colour palette of every picture tscbench draws, importable without the rest).
"""
