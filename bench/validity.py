"""Episode validity: who caused each event, what the traffic did, and whether an episode tested
the role under test at all (numpy only; the definitions are :mod:`scenarios.safety`'s).

The bench judges one role (the scenario's role under test); the other roles are *the traffic*.
After an episode, :func:`scenarios.blame.judge_episode` (the judging half, below the bench so
that training counts what the bench counts) reads its trajectory and events and gives

- every ``collision`` event ``caused_by`` (a role), ``other``, ``rule`` and ``why``, by the
  RSS-style rule of :func:`scenarios.safety.blame_collision` (a collision of three or more
  vehicles is judged pair by pair: the event names the first pair's culprit, ``pairs`` all of
  them); ``offroad`` and ``blocked_area`` events are ``caused_by`` the vehicle that left the road
  or entered the area (``rule`` ``left_road`` / ``entered_blocked_area``);
- ``near_misses``: pairs (one of them traffic) whose footprints came closer than 2 m without
  touching; ``phantom_stops``: stops of a traffic role while its way was free (not of a car the scenario parks
  by design, ``Scenario.parked``: the overtaking scenarios' standing Other);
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

__all__ = ["summarize_validity", "traffic_lines"]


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
