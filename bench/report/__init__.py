"""bench.report: what a bench run writes and prints, one module per part.

:mod:`~bench.report.document` (``report.json`` and ``report.html`` written atomically),
:mod:`~bench.report.episode` (one episode's record and its JSON), :mod:`~bench.report.summary`
(compliance, the Wilson interval, the exit status), :mod:`~bench.report.text` (the terminal table),
:mod:`~bench.report.page` and :mod:`~bench.report.html` (the page and its "why" parts),
:mod:`~bench.report.cells` (the sweep cells on the page),
:mod:`~bench.report.plots`, :mod:`~bench.report.returns` (returns per reward term),
:mod:`~bench.report.stream` (the journal of finished episodes), :mod:`~bench.report.api`
(reading a report back) and :mod:`~bench.report.format` (the helpers they share).

Importing this package loads nothing; there are no re-exports: import from the module that owns a name.
"""
