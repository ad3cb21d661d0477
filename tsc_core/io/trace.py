"""Recorded traces: CSV files with a column ``t`` [s] and one column per ``entity.attribute``.

Only the attributes a chart reads need a column; attributes with a world-model default
(``length``, ``width``, ``wheelbase`` of a vehicle) may be omitted. Times must be finite and
strictly increasing; a chart with duration bounds also needs uniform sampling (within 1e-6
relative), because a segment of k samples lasts ``k * dt``.

A trace file must be a regular file of at most 512 MiB (``TSCBENCH_MAX_TRACE_BYTES``, or the
``max_bytes`` argument; see :mod:`tsc_core.syntax.inputs`); a UTF-8 byte-order mark is skipped.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..syntax.inputs import InputError, open_regular, trace_byte_limit


class TraceError(ValueError):
    """Bad trace input: names the file, the place (row, column) and the problem."""

    def __init__(self, path: str, message: str, row: int | None = None, column: str | None = None) -> None:
        self.path, self.message, self.row, self.column = path, message, row, column
        where = path + (f":{row}" if row is not None else "")
        if column is not None:
            where += f": column {column!r}"
        super().__init__(f"{where}: {message}")


@dataclass(frozen=True, eq=False)
class Trace:
    """Sample times ``t`` (n,) and signals ``"entity.attr"`` -> (n,) float arrays."""

    t: np.ndarray
    signals: Mapping[str, np.ndarray]
    path: str = "<trace>"

    def __len__(self) -> int:
        return len(self.t)

    @property
    def dt(self) -> float | None:
        """The sample period if the trace is uniformly sampled, else None."""
        if len(self.t) < 2:
            return None
        d = np.diff(self.t)
        dt = float(d.mean())
        return dt if np.all(np.abs(d - dt) <= 1e-6 * max(dt, 1e-12)) else None

    def require(self, keys: Iterable[str], durations: bool = False) -> None:
        missing = sorted(k for k in keys if k not in self.signals)
        if missing:
            raise TraceError(self.path, f"missing column(s) {', '.join(missing)} that the chart reads")
        if durations and len(self.t) > 1 and self.dt is None:
            raise TraceError(self.path, "the chart has duration bounds, so the trace must be uniformly sampled")


MAX_TIME_S = 1e9
"""The largest time a trace may hold, in seconds (about 31 years): beyond it a sampling step is
lost in the float's rounding, and near 1e308 the step past the last sample overflowed to inf."""


def _bounded_lines(fh, limit: int, path: str):
    total = 0
    for line in fh:
        total += len(line)
        if total > limit:
            raise TraceError(path, f"the file grew past the limit of {limit:,} bytes while being read"
                                   " (set TSCBENCH_MAX_TRACE_BYTES)")
        yield line


def read_csv(path: str | Path, needed: Iterable[str] | None = None, max_bytes: int | None = None) -> Trace:
    """Read a trace CSV; only the ``needed`` columns (and ``t``) are parsed when given.

    The file must be a regular file of at most ``max_bytes`` (default
    :func:`tsc_core.syntax.inputs.trace_byte_limit`)."""
    p = str(path)
    limit = trace_byte_limit() if max_bytes is None else max_bytes
    try:
        fd, _ = open_regular(p, limit, "TSCBENCH_MAX_TRACE_BYTES")
    except InputError as exc:
        raise TraceError(p, exc.message) from None
    fh = open(fd, newline="", encoding="utf-8-sig")  # noqa: SIM115 - closed by the with below
    with fh:
        reader = csv.reader(_bounded_lines(fh, limit, p))
        try:
            header = next(reader)
        except StopIteration:
            raise TraceError(p, "the file is empty (expected a header row with t and entity.attribute columns)") from None
        except (csv.Error, UnicodeDecodeError) as exc:
            raise TraceError(p, f"not a readable CSV file: {exc}", 1) from None
        header = [h.strip() for h in header]
        if "t" not in header:
            raise TraceError(p, "no column 't' (sample time in seconds)", 1)
        seen: set[str] = set()
        for h in header:
            if h in seen:
                raise TraceError(p, "duplicate column", 1, h)
            seen.add(h)
        needed_set = None if needed is None else set(needed)
        wanted = ["t"] + [h for h in header if h != "t" and (needed_set is None or h in needed_set)]
        index = {h: i for i, h in enumerate(header)}
        cols = {h: index[h] for h in wanted}
        data: dict[str, list[float]] = {h: [] for h in wanted}
        try:
            for rowno, row in enumerate(reader, start=2):
                if not row or all(not c.strip() for c in row):
                    continue
                if len(row) != len(header):
                    raise TraceError(p, f"expected {len(header)} fields, found {len(row)}", rowno)
                for h, i in cols.items():
                    cell = row[i].strip()
                    try:
                        value = float(cell)
                    except ValueError:
                        raise TraceError(p, f"{cell!r} is not a number", rowno, h) from None
                    if not math.isfinite(value):
                        raise TraceError(p, f"{cell!r} is not a finite number", rowno, h)
                    data[h].append(value)
        except (csv.Error, UnicodeDecodeError) as exc:
            raise TraceError(p, f"not a readable CSV file: {exc}") from None
    t = np.asarray(data.pop("t"), dtype=float)
    if len(t) == 0:
        raise TraceError(p, "the trace has no samples (a trace needs at least one row)")
    far = np.flatnonzero(np.abs(t) > MAX_TIME_S)
    if len(far):  # the monitors add a step past the last sample: near 1e308 that overflowed to inf
        raise TraceError(p, f"a time of {t[far[0]]:g} s: times must be within +-{MAX_TIME_S:g} s", int(far[0]) + 2, "t")
    bad = np.flatnonzero(np.diff(t) <= 0)
    if len(bad):
        raise TraceError(p, "times must be strictly increasing", int(bad[0]) + 3, "t")
    return Trace(t, {k: np.asarray(v, dtype=float) for k, v in data.items()}, p)


def write_csv(path: str | Path, t: np.ndarray, signals: Mapping[str, np.ndarray]) -> None:
    """Write a trace CSV (``repr`` floats: the round trip is exact)."""
    keys = list(signals)
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["t"] + keys)
        for i in range(len(t)):
            w.writerow([repr(float(t[i]))] + [repr(float(signals[k][i])) for k in keys])
