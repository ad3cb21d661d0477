"""The meaning of a chart over sampled time, and the exact monitors that decide it.

:mod:`~tsc_core.semantics.terms` (the regular-expression terms), :mod:`~tsc_core.semantics.automata`
(their normal form and derivatives), :mod:`~tsc_core.semantics.search` (distances to acceptance and
blame), :mod:`~tsc_core.semantics.lazy` (the automaton explored on the fly),
:mod:`~tsc_core.semantics.clocks` (duration bounds as clocks), :mod:`~tsc_core.semantics.dfa` and
:mod:`~tsc_core.semantics.tabulate` (full tables for small charts), :mod:`~tsc_core.semantics.compiled`
(a chart bound to its board and compiled), :mod:`~tsc_core.semantics.monitor` (online, offline and
robustness checks), :mod:`~tsc_core.semantics.witness` (a satisfying segmentation) and
:mod:`~tsc_core.semantics.bank` (many monitors stepped for a batch of worlds). The single-pass
robustness is :mod:`tsc_core.robust` and the public status is :mod:`tsc_core.status`.
"""
