"""Reports compared apart from their times: the fields a rerun may change (``wall_s``, ``created``, ``run``)."""

from __future__ import annotations

TIME_KEYS = ("wall_s", "created", "run")


def without_times(o):
    """``o`` (a report.json value) with every ``TIME_KEYS`` field dropped, at any depth."""
    if isinstance(o, dict):
        return {k: without_times(v) for k, v in o.items() if k not in TIME_KEYS}
    if isinstance(o, list):
        return [without_times(v) for v in o]
    return o
