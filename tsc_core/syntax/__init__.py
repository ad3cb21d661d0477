"""The syntax of the chart language: what a chart file says, read and checked, before any meaning.

:mod:`~tsc_core.syntax.charts` (charts as immutable values and the DSL that builds them),
:mod:`~tsc_core.syntax.world` (entity types and the bulletin board's static regions),
:mod:`~tsc_core.syntax.view_syntax` (a spatial view's text parsed into a whitelisted expression
tree), :mod:`~tsc_core.syntax.views` (a view bound to its board and evaluated per sample),
:mod:`~tsc_core.syntax.linform` (linear forms of view expressions), :mod:`~tsc_core.syntax.chartfile`
(YAML / JSON chart files, round-tripped losslessly) and :mod:`~tsc_core.syntax.inputs` (reading
untrusted files under limits). Nothing here imports the other rooms of :mod:`tsc_core` at import
time.
"""
