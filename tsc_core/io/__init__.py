"""What the chart language reads and writes: recorded traces, atomic files, strict JSON, exit statuses.

:mod:`~tsc_core.io.trace` (CSV traces), :mod:`~tsc_core.io.atomic` (a reader sees the old file or the
new one), :mod:`~tsc_core.io.strictjson` (no ``NaN`` or infinity reaches a file) and
:mod:`~tsc_core.io.exitstatus` (the one table of exit statuses of every ``tscbench`` command).
"""
