"""bench.falsify: ``tscbench falsify``, a search of a scenario's parameter space for failures.

:mod:`~bench.falsify.search` (the command and the search loop), :mod:`~bench.falsify.evaluator`
(one episode per point, in this process, in workers or on Ray),
:mod:`~bench.falsify.objective` (what a point scores: the normalised per-atom robustness) and
:mod:`~bench.falsify.outputs` (clusters of failures, ``falsify.json`` and the printed result).
Importing this package loads nothing.
"""
