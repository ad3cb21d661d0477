"""The public status of an online monitor after each sample: :class:`Status`.

Every monitor of :mod:`tsc_core` (the online monitor, the batched bank, the offline checks' per-sample
status) answers with one of these codes per trace; docs/design.md sec. 3 defines them. A plain
``IntEnum``, so arrays of codes compare with the members directly.
"""

from __future__ import annotations

import enum

__all__ = ["Status"]


class Status(enum.IntEnum):
    """Per-trace monitor status after a sample."""

    VIOLATED = 0  #: no continuation can satisfy the chart any more (violated for good)
    PENDING = 1  #: basic chart: does not hold on [0, now], some continuation can make it hold
    HOLDS = 2  #: basic chart: holds on [0, now]
    VACUOUS = 3  #: premise-consequence: the history has not been seen (no obligation yet)
    ACTIVE = 4  #: premise-consequence: history seen, the consequence is still open
    SATISFIED = 5  #: premise-consequence: premise holds on [0, now] and so does the consequence
