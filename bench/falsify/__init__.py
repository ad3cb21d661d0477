"""bench.falsify: ``tscbench falsify``, a search of a scenario's parameter space for failures.

:mod:`~bench.falsify.search` (the command, the search loop and its evaluator),
:mod:`~bench.falsify.objective` (what a point scores: the normalised per-atom robustness) and
:mod:`~bench.falsify.outputs` (clusters of failures, ``falsify.json`` and the printed result).
Importing this package loads nothing.
"""
