"""Totals over a bench run's episodes: verdict counts, compliance with its Wilson interval, exit status.

:func:`summarize` is the ``summary`` section of ``report.json``: per chart the count of each
verdict, compliant / violated / faulted / invalid episodes (:mod:`bench.validity`), the
compliance rate over the *valid* episodes with its 95 % Wilson score interval
(:func:`wilson_interval`), events, clipped steps, the minimum gap per pair, sweep cells
(:mod:`bench.sweep`), the returns per reward term (:mod:`bench.report.returns`) and the run's
:func:`exit_status` (from :mod:`tsc_core.io.exitstatus`, the
one table of exit codes). It accepts :class:`~bench.report.episode.EpisodeRecord` objects or
their JSON dicts, so a partial report and a rebuilt one summarize alike.

Standard library, numpy and :mod:`tsc_core` only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from bench.report.episode import EVENT_KINDS, VERDICTS, EpisodeRecord, episode_to_json, json_safe

__all__ = ["Z95", "cell_rows", "exit_status", "summarize", "wilson_interval"]

#: Two-sided 95 % normal quantile.
Z95 = 1.959964


def wilson_interval(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion k/n (95 % for the default z); (0, 1) if n = 0."""
    if n <= 0:
        return 0.0, 1.0
    if not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, got k={k}, n={n}")
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


def _as_json_episodes(records: Sequence[EpisodeRecord | Mapping]) -> list[dict]:
    return [episode_to_json(r, 0) if isinstance(r, EpisodeRecord) else dict(r) for r in records]


def summarize(records: Sequence[EpisodeRecord | Mapping]) -> dict:
    """Totals over the episodes (records or their :func:`episode_to_json` dicts)."""
    eps = _as_json_episodes(records)
    n = len(eps)
    rule: list[str] = []
    names: list[str] = []
    for e in eps:
        rule += [c for c in e["rule_charts"] if c not in rule]
        names += [c for c in e["charts"] if c not in names]
    names = rule + [c for c in names if c not in rule]
    verdicts = {c: dict.fromkeys(VERDICTS, 0) for c in names}
    for e in eps:
        for c, r in e["charts"].items():
            verdicts[c][r["verdict"]] = verdicts[c].get(r["verdict"], 0) + 1
    from bench.validity import summarize_validity

    validity = summarize_validity(eps)
    k = sum(1 for e in eps if e["compliant"])
    n_valid = n - validity["invalid"]
    lo, hi = wilson_interval(k, n_valid)
    events = dict.fromkeys(EVENT_KINDS, 0)
    for e in eps:
        for kind, cnt in e["event_counts"].items():
            events[kind] = events.get(kind, 0) + cnt
    gaps: dict[str, Any] = {}
    for e in eps:
        for pair, g in e["min_gaps"].items():
            gaps[pair] = g if pair not in gaps else min(gaps[pair], g)
    faulted = [e["episode"] for e in eps if e["faults"]]
    violated = [e["episode"] for e in eps if e.get("outcome", "violated") == "violated" and not e["compliant"]]
    script: list[str] = []
    for e in eps:
        script += [c for c in e.get("script_charts", []) if c not in script and c not in rule]
    out = {
        "episodes": n,
        "rule_charts": rule,
        "script_charts": script,
        "verdicts": verdicts,
        "compliant": k,
        "violated": len(violated),
        "faulted": len(faulted),
        "valid_episodes": n_valid,
        **validity,
        "compliance": {"k": k, "n": n_valid, "rate": k / n_valid if n_valid else None, "ci95": [lo, hi],
                       "method": "wilson", "z": Z95, "over": "valid episodes (invalid ones excluded)"},
        "faults": sum(len(e["faults"]) for e in eps),
        "faulted_episodes": faulted,
        "violated_episodes": violated,
        "events": events,
        "clipped_steps": sum(int(e["clipped_steps"]) for e in eps),
        "min_gaps": gaps,
    }
    if any(e.get("returns") for e in eps):
        from bench.report.returns import summarize_returns

        out["returns"] = summarize_returns(eps)
    if any(e.get("cell") is not None for e in eps):
        out["cells"] = cell_rows(eps)
    out["exit_status"] = exit_status(out)
    return json_safe(out)


def exit_status(summary: Mapping) -> int:
    """3 if the controller faulted in an episode (wins), else 1 if a valid episode is not compliant,
    else 5 if some episode is invalid (the traffic spoiled it), else 0."""
    from tsc_core.io.exitstatus import EXIT_FAULT, EXIT_INVALID, EXIT_OK, EXIT_VIOLATED, combine

    return combine(
        EXIT_FAULT if summary["faulted"] > 0 else EXIT_OK,
        EXIT_VIOLATED if summary.get("violated", 0) > 0 else EXIT_OK,
        EXIT_INVALID if summary.get("invalid", 0) > 0 else EXIT_OK,
        EXIT_VIOLATED if summary["compliant"] + summary.get("invalid", 0) < summary["episodes"] else EXIT_OK,
    )


def cell_rows(episodes: Sequence[Mapping]) -> list[dict]:
    """One row per sweep cell (episode dicts with ``cell``/``cell_params``): params and compliance."""
    rows: dict[int, dict] = {}
    for e in episodes:
        c = e.get("cell")
        if c is None:
            continue
        row = rows.setdefault(int(c), {"cell": int(c), "params": dict(e.get("cell_params") or {}), "episodes": 0,
                                       "compliant": 0, "violated": 0, "faulted": 0, "invalid": 0})
        row["episodes"] += 1
        row["compliant"] += bool(e["compliant"])
        row["faulted"] += bool(e["faults"])
        invalid = e.get("outcome") == "invalid"  # the traffic spoiled it (bench.validity)
        row["invalid"] += invalid
        row["violated"] += bool(not e["faults"] and not e["compliant"] and not invalid)
    out = []
    for c in sorted(rows):
        r = rows[c]
        n_valid = r["episodes"] - r["invalid"]  # compliance is over the valid episodes
        lo, hi = wilson_interval(r["compliant"], n_valid)
        r["rate"] = r["compliant"] / n_valid if n_valid else None
        r["ci95"] = [lo, hi]
        out.append(r)
    return out
