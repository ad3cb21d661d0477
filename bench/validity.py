"""Episode validity: who caused each event, what the traffic did, and whether an episode tested
the role under test at all (numpy only; the definitions are :mod:`scenarios.safety`'s).

The bench judges one role (the scenario's role under test); the other roles are *the traffic*.
After an episode, :func:`judge_episode` reads its trajectory and events and gives

- every ``collision`` event ``caused_by`` (a role), ``other``, ``rule`` and ``why``, by the
  RSS-style rule of :func:`scenarios.safety.blame_collision` (a collision of three or more
  vehicles is judged pair by pair: the event names the first pair's culprit, ``pairs`` all of
  them); ``offroad`` and ``blocked_area`` events are ``caused_by`` the vehicle that left the road
  or entered the area (``rule`` ``left_road`` / ``entered_blocked_area``);
- ``near_misses``: pairs (one of them traffic) whose footprints came closer than 2 m without
  touching; ``phantom_stops``: stops of a traffic role while its way was free;
- the episode's *validity*:

  ========================  ===============================================================
  outcome                   when
  ========================  ===============================================================
  ``invalid``               the traffic spoiled the test: a traffic role caused a collision,
                            left the road or entered a blocked area (``invalid_reasons``).
                            Not counted as a violation; excluded from the compliance rate.
  event violation           the role under test caused a collision, left the road or entered
                            a blocked area (``event_violations``): the episode is *not
                            compliant* whatever the rule charts say (a car that leaves the
                            road between a and c must not pass because its rear axle ends
                            in a compliant place).
  ========================  ===============================================================

:func:`summarize_validity` adds the run's totals to the report summary, and
:func:`traffic_lines` says, for the first screen of the report, who misbehaved and why.
Lanes are the chart regions of kind ``lane``; blocked boxes are the scenario's
``blocked_regions`` (their bounding boxes). Nothing here names a scenario or a role.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["EVENT_RULES", "judge_episode", "scenario_geometry", "summarize_validity", "traffic_lines"]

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
) -> dict:
    """Blame, traffic behaviour and validity of one episode (see the module docstring).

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
    ps = phantom_stops(states, t, traffic, lanes, blocked) if traffic and lanes else []
    return {"events": out_events, "near_misses": nm, "phantom_stops": ps, "invalid_reasons": invalid,
            "event_violations": violations}


def summarize_validity(eps: Sequence[Mapping[str, Any]]) -> dict:
    """Totals over episode dicts (``episode_to_json``): invalid episodes and why, collisions by
    culprit, near misses, phantom stops, event violations."""
    invalid = [e["episode"] for e in eps if e.get("outcome") == "invalid"]
    by: dict[str, int] = {}
    for e in eps:
        for ev in e.get("events", []):
            if ev.get("kind") == "collision" and "caused_by" in ev:
                by[ev["caused_by"]] = by.get(ev["caused_by"], 0) + 1
    misbehaved = []
    for e in eps:
        for r in e.get("invalid_reasons", []):
            misbehaved.append({"episode": e["episode"], "caused_by": r["caused_by"], "kind": r["kind"],
                               "rule": r["rule"], "why": r["why"]})
    ps: dict[str, int] = {}
    for e in eps:
        for s in e.get("phantom_stops", []):
            ps[s["entity"]] = ps.get(s["entity"], 0) + 1
    return {
        "invalid": len(invalid),
        "invalid_episodes": invalid,
        "traffic_misbehaved": misbehaved,
        "collisions_caused_by": dict(sorted(by.items())),
        "near_misses": sum(len(e.get("near_misses", [])) for e in eps),
        "phantom_stops": dict(sorted(ps.items())),
        "event_violations": sum(len(e.get("event_violations", [])) for e in eps),
    }


def traffic_lines(summary: Mapping[str, Any], limit: int = 5) -> list[str]:
    """Plain-text lines for the report's first screen when the traffic misbehaved (else [])."""
    out = []
    n_inv = summary.get("invalid", 0)
    if n_inv:
        eps = summary.get("episodes", 0)
        out.append(f"TRAFFIC MISBEHAVED: {n_inv} of {eps} episode(s) invalid (the traffic caused the event; "
                   "not counted as violations, excluded from the compliance rate)")
        items = summary.get("traffic_misbehaved", [])
        for m in items[:limit]:
            out.append(f"  episode {m['episode']}: {m['caused_by']} caused the {m['kind'].replace('_', ' ')} "
                       f"({m['rule']}): {m['why']}")
        if len(items) > limit:
            out.append(f"  ... and {len(items) - limit} more (report.json: summary.traffic_misbehaved)")
    ps = summary.get("phantom_stops") or {}
    if ps:
        out.append("traffic phantom stops (stood still on a free way): "
                   + ", ".join(f"{r} {n}" for r, n in ps.items()))
    return out
