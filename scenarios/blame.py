"""Who caused an episode's events, and what the traffic did (numpy only; the definitions are
:mod:`scenarios.safety`'s): the judging half of the bench's validity rules, which
:mod:`bench.validity` documents (its docstring has the table of outcomes) and totals. It lives
below the bench so that training (``tscbench train --keep traffic``, :mod:`agents.evaluate`) counts
what the bench counts without importing the bench.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["EVENT_RULES", "NEAR_MISS_M", "judge_episode", "scenario_geometry"]

#: Event kind -> the rule name an event of that kind is charged under (besides collisions).
EVENT_RULES = {"offroad": "left_road", "blocked_area": "entered_blocked_area"}
NEAR_MISS_M = 2.0


def scenario_geometry(regions: Mapping[str, Any], blocked_regions: Sequence[str],
                      declared_lanes: Sequence[tuple[float, float]] = ()) -> tuple[list, list]:
    """``(lanes, blocked)``: the lane bands ``(y_min, y_max)`` (sorted) — the scenario's declared
    ``Scenario.lanes`` where it has them (charts may add helper bands of kind ``lane``), else the
    regions of kind ``lane`` — and the boxes ``(x_min, x_max, y_min, y_max)`` of the blocked regions,
    from ``tsc_core`` Regions."""
    if declared_lanes:
        lanes = sorted((float(a), float(b)) for a, b in declared_lanes)
    else:
        lanes = sorted(set((float(r.attribute("y_min")), float(r.attribute("y_max")))
                           for r in regions.values() if getattr(r, "kind", None) == "lane"))
    blocked = []
    for name in blocked_regions:
        r = regions[name]
        blocked.append(tuple(float(r.attribute(a)) for a in ("x_min", "x_max", "y_min", "y_max")))
    return lanes, blocked


def _sample(t: np.ndarray, tau: float) -> int:
    return int(np.clip(np.searchsorted(t, tau - 1e-6), 0, len(t) - 1))


def _touching_pairs(states: Mapping[str, Mapping[str, np.ndarray]], ents: Sequence[str], k: int) -> list[tuple[str, str]]:
    from scenarios.safety import footprints
    from tsc_core.evaluation.geometry import polygon_distance

    ents = [e for e in ents if e in states]
    if len(ents) < 2:
        return []
    fp = footprints(states, ents)
    c = fp.corners[k]
    pairs = []
    for i in range(len(ents)):
        for j in range(i + 1, len(ents)):
            if float(polygon_distance(c[i], c[j])) <= 1e-6:
                pairs.append((ents[i], ents[j]))
    if not pairs:  # flagged at this sample but no exact contact found: judge the flagged pairs
        pairs = [(ents[i], ents[j]) for i in range(len(ents)) for j in range(i + 1, len(ents))]
    return pairs


def judge_episode(
    states: Mapping[str, Mapping[str, np.ndarray]],
    t: np.ndarray,
    events: Sequence[Mapping[str, Any]],
    role: str,
    lanes: Sequence[tuple[float, float]],
    blocked: Sequence[tuple[float, float, float, float]] = (),
    parked: Sequence[str] = (),
) -> dict:
    """Blame, traffic behaviour and validity of one episode (see the module docstring).

    ``parked``: traffic roles that stand by the scenario's design (``Scenario.parked``); their stops are not
    phantom stops (their collisions are judged as any other's).

    Returns ``{"events", "near_misses", "phantom_stops", "invalid_reasons", "event_violations"}``:
    ``events`` are copies of ``events`` with the blame fields added; the other lists hold dicts
    ``{"t", "entity"/"entities", ...}`` and ``{"t", "kind", "caused_by", "rule", "why"}``.
    """
    from scenarios.safety import blame_collision, near_misses, phantom_stops

    t = np.asarray(t, dtype=np.float64)
    traffic = [r for r in states if r != role]
    out_events = []
    for ev in events:
        ev = dict(ev)
        kind = ev.get("kind")
        ents = list(ev.get("entities", []))
        if kind == "collision":
            k = _sample(t, float(ev["t"]))
            verdicts = [blame_collision(states, t, p, k, lanes) for p in _touching_pairs(states, ents, k)]
            if verdicts:
                first = verdicts[0]
                ev.update({"caused_by": first["caused_by"], "other": first["other"], "rule": first["rule"],
                           "why": first["why"]})
                if len(verdicts) > 1:
                    ev["pairs"] = [{k2: v[k2] for k2 in ("caused_by", "other", "rule", "why")} for v in verdicts]
        elif kind in EVENT_RULES and ents:
            who = role if role in ents else ents[0]
            what = "left the road" if kind == "offroad" else "entered a blocked area"
            ev.update({"caused_by": who, "rule": EVENT_RULES[kind],
                       "why": f"{', '.join(ents)} {what} at t = {float(ev['t']):.2f} s"})
        out_events.append(ev)
    invalid, violations = [], []
    for ev in out_events:
        if "caused_by" not in ev:
            continue
        culprits = [p["caused_by"] for p in ev.get("pairs", [])] or [ev["caused_by"]]
        if ev["kind"] != "collision":
            culprits = [e for e in ev.get("entities", []) if e in states] or culprits
        item = {"t": ev["t"], "kind": ev["kind"], "rule": ev["rule"], "why": ev["why"]}
        if role in culprits:
            violations.append({**item, "caused_by": role})
        for c in culprits:
            if c != role:
                invalid.append({**item, "caused_by": c})
    roles = list(states)
    nm = [m for m in near_misses(states, t, NEAR_MISS_M, roles) if any(e != role for e in m["entities"])]
    moving = [r for r in traffic if r not in set(parked)]
    ps = phantom_stops(states, t, moving, lanes, blocked) if moving and lanes else []
    return {"events": out_events, "near_misses": nm, "phantom_stops": ps, "invalid_reasons": invalid,
            "event_violations": violations}
