"""bench: the test bench of a controller under test, judged by the scenario's rule charts.

A run (:mod:`bench.run`, ``tscbench run`` and ``demo`` in :mod:`bench.run_cli`) drives one role
by the controller under test and the other roles by trained policies or scripted drivers, checks
every episode against the charts and writes the report (:mod:`bench.report`). Beside it: the
configuration and its errors (:mod:`bench.config`), reward resolution (:mod:`bench.reward`),
sweeps (:mod:`bench.sweep`), preflight checks (:mod:`bench.preflight`), blame
(:mod:`bench.validity`), the stress suite (:mod:`bench.stress`), ``tscbench eval``
(:mod:`bench.eval`), the reward check (:mod:`bench.reward_check`) and the falsifier
(:mod:`bench.falsify`). The bench uses the trained policies, the shield and the shared option
parsers of :mod:`agents`, never the training itself (docs/design.md sec. 1).

Importing this package loads nothing: each module imports what it needs.
"""
