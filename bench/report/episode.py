"""One finished episode of a bench run: the record, and its deterministic JSON form.

:class:`EpisodeRecord` is what the bench hands the report about one episode (trajectory, the
:class:`~tsc_core.semantics.monitor.CheckResult` of every chart, events, faults, validity findings,
explanations). :func:`episode_to_json` turns it into the ``episodes[i]`` entry of
``report.json`` (``docs/report-schema.md``): every float rounded to :data:`DECIMALS`,
infinities and NaN as strings, so the same record gives the same bytes. The per-episode
quantities it computes live here too: :func:`min_gaps` (footprint distances between every pair),
:func:`failed_nodes` (the nodes whose failure made a chart violated), where to mark a violation
in the plot, the run-length encoded monitor status and the decimated trajectory.

numpy and :mod:`tsc_core` only.
"""

from __future__ import annotations

import enum
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from tsc_core.evaluation.geometry import footprint_corners, polygon_distance
from tsc_core.io.strictjson import CHART_NOTES, unstring
from tsc_core.semantics.monitor import CheckResult, Status
from tsc_core.syntax.world import Region

__all__ = ["DECIMALS", "EVENT_KINDS", "NOTES", "VERDICTS", "EpisodeRecord", "ReportPaths", "episode_to_json", "failed_nodes",
           "json_safe", "min_gaps", "unstring"]

#: Decimals kept for every float in ``report.json`` (stable diffs across platforms).
DECIMALS = 6
EVENT_KINDS = ("collision", "offroad", "blocked_area")
VERDICTS = ("satisfied", "violated", "vacuous")


# ---------------------------------------------------------------------------------------------
# Records


@dataclass
class EpisodeRecord:
    """Everything the report needs about one finished episode.

    ``t``: (n,) sample times [s]; ``states``: entity -> attribute -> (n,) array (``x``, ``y`` [m],
    rear-axle centre; ``heading`` [rad]; ``v`` [m/s]; ``length``, ``width`` [m]; optional
    ``wheelbase`` [m], default 2.8). ``charts``: chart name -> its offline
    :class:`~tsc_core.semantics.monitor.CheckResult` on this trace; ``rule_charts``: the names that decide
    compliance. ``events``: ``{"t", "kind" ("collision" | "offroad" | "blocked_area"),
    "entities", "x", "y"}``; ``faults``: ``{"t", "kind", "message"}`` of the controller under test.
    ``regions``: region name -> chart-file spec (or :class:`~tsc_core.syntax.world.Region`) for the plot;
    left empty, :func:`write_report` takes them from the chart files. ``wall_s`` [s] goes only
    into the report's non-deterministic ``run`` section. ``explanations``: chart name ->
    :meth:`tsc_core.evaluation.explain.Explanation.as_dict` (why the verdict: the node, atom, margin and time);
    ``cell``/``cell_params``: the sweep cell the episode belongs to (:mod:`bench.sweep`);
    ``returns``: role -> ``{"return", "terms": {name: value}}``, the episode's sums of the core's
    reward terms (:mod:`bench.reward`).
    """

    episode: int
    seed: int
    scenario: str
    role_under_test: str
    controller: str
    policies: dict[str, str]
    dt: float
    t: np.ndarray
    states: dict[str, dict[str, np.ndarray]]
    charts: dict[str, CheckResult]
    rule_charts: list[str]
    events: list[dict] = field(default_factory=list)
    faults: list[dict] = field(default_factory=list)
    clipped_steps: int = 0
    clipped_actions: list = field(default_factory=list)  # the first few clipped actions, as sent
    terminated_reason: str = "time_limit"
    regions: Mapping[str, Any] = field(default_factory=dict)
    wall_s: float | None = None
    # validity (scenarios.blame.judge_episode): traffic-caused events, events caused by the role
    # under test, near misses and phantom stops of the traffic; charts shown beside the rule
    invalid_reasons: list = field(default_factory=list)
    event_violations: list = field(default_factory=list)
    near_misses: list = field(default_factory=list)
    phantom_stops: list = field(default_factory=list)
    script_charts: list = field(default_factory=list)
    explanations: dict[str, dict] = field(default_factory=dict)  # chart -> tsc_core.evaluation.explain Explanation.as_dict()
    cell: int | None = None  # sweeps: the cell's index (bench.sweep)
    cell_params: dict | None = None  # sweeps: the cell's scenario parameters
    # role -> {"return": float, "terms": {term: float}}: the episode's sum of the core's reward terms
    # (bench.reward); None when the runner gave none
    returns: dict | None = None
    # the episode's point of the scenario's declared parameter space (scenarios.space): name -> value
    point: dict | None = None

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        if self.t.ndim != 1 or len(self.t) == 0:
            raise ValueError(f"episode {self.episode}: t must be a non-empty 1-D array, got shape {self.t.shape}")
        n = len(self.t)
        for ent, attrs in self.states.items():
            for attr in ("x", "y"):
                if attr not in attrs:
                    raise ValueError(f"episode {self.episode}: states[{ent!r}] has no {attr!r}")
            for attr, arr in attrs.items():
                if np.shape(arr) not in ((n,), ()):
                    raise ValueError(
                        f"episode {self.episode}: states[{ent!r}][{attr!r}] has shape {np.shape(arr)}, expected ({n},)"
                    )
        missing = [c for c in self.rule_charts if c not in self.charts]
        if missing:
            raise ValueError(f"episode {self.episode}: no result for rule chart(s) {', '.join(missing)}")

    @property
    def faulted(self) -> bool:
        return bool(self.faults)

    @property
    def invalid(self) -> bool:
        """The traffic spoiled the episode (and the role under test neither faulted nor caused an event)."""
        return bool(self.invalid_reasons) and not self.faults and not self.event_violations

    @property
    def compliant(self) -> bool:
        return (not self.faults and not self.invalid_reasons and not self.event_violations
                and all(self.charts[c].verdict != "violated" for c in self.rule_charts))

    @property
    def outcome(self) -> str:
        if self.faulted:
            return "faulted"
        if self.compliant:
            return "compliant"
        return "invalid" if self.invalid else "violated"


class ReportPaths(NamedTuple):
    json: Path
    html: Path


# ---------------------------------------------------------------------------------------------
# JSON values


NOTES = CHART_NOTES
"""The reasons written beside a non-finite value of report.json (``KEY_note``, next to ``null``
and ``KEY_nonfinite``: :mod:`tsc_core.io.strictjson`, schema ``tscbench-report/5``), by key; any other
key gets :data:`tsc_core.io.strictjson.NOTES`."""


def _num(x: Any) -> Any:
    """A float rounded to :data:`DECIMALS`; infinities and NaN as they are (:func:`json_safe` makes
    them null with the reason)."""
    x = float(x)
    if not math.isfinite(x):
        return x
    return round(x, DECIMALS) + 0.0  # + 0.0: no "-0.0"


def json_safe(obj: Any) -> Any:
    """``_clean(obj)`` with every non-finite number as ``null`` + ``KEY_nonfinite`` + ``KEY_note``
    (:data:`NOTES`): the one form report.json, its journal and the page's document share."""
    from tsc_core.io.strictjson import sanitize

    return sanitize(_clean(obj), NOTES)


def _clean(obj: Any) -> Any:
    """Deterministic JSON-able copy: rounded floats (non-finite ones as they are: :func:`json_safe`), lists for tuples/arrays."""
    if obj is None or isinstance(obj, (bool, np.bool_)):
        return None if obj is None else bool(obj)
    if isinstance(obj, enum.Enum):
        return obj.name
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return _num(obj)
    if isinstance(obj, str):
        return obj
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, Mapping):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return [_clean(v) for v in obj.tolist()]
    if isinstance(obj, (list, tuple, set, frozenset)):
        items = sorted(obj, key=repr) if isinstance(obj, (set, frozenset)) else obj
        return [_clean(v) for v in items]
    if hasattr(obj, "__dataclass_fields__"):
        return {k: _clean(getattr(obj, k)) for k in obj.__dataclass_fields__}
    return str(obj)


def _region_spec(r: Any) -> dict:
    return dict(r.spec) if isinstance(r, Region) else dict(r)


# ---------------------------------------------------------------------------------------------
# Per-episode quantities


def _attr(states: Mapping[str, np.ndarray], key: str, default: float, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(states.get(key, default), dtype=float), (n,))


def footprint(s: Mapping[str, np.ndarray], n: int) -> np.ndarray:
    """(n, 4, 2) footprint corners of one entity's ``states`` entry (vehicle defaults for missing
    ``heading`` 0, ``length`` 4.5, ``width`` 1.8, ``wheelbase`` 2.8 [m])."""
    return footprint_corners(
        _attr(s, "x", 0.0, n), _attr(s, "y", 0.0, n), _attr(s, "heading", 0.0, n),
        _attr(s, "length", 4.5, n), _attr(s, "width", 1.8, n), _attr(s, "wheelbase", 2.8, n),
    )


def min_gaps(states: Mapping[str, Mapping[str, np.ndarray]], t: np.ndarray) -> tuple[dict[str, float], dict[str, float]]:
    """Minimum footprint distance [m] per pair of entities (``"a-b"``) and the time [s] it occurred.

    Exact Euclidean distance between the footprint rectangles (0 while they touch or overlap),
    vectorized over all samples.
    """
    t = np.asarray(t, dtype=float)
    n = len(t)
    names = list(states)
    corners = {e: footprint(states[e], n) for e in names}
    gaps: dict[str, float] = {}
    when: dict[str, float] = {}
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            d = polygon_distance(corners[a], corners[b])
            k = int(np.argmin(d))
            gaps[f"{a}-{b}"] = float(d[k])
            when[f"{a}-{b}"] = float(t[k])
    return gaps, when


def _held_at(intervals: Iterable[Sequence[float]], tau: float, eps: float) -> bool:
    return any(s - eps <= tau < e - eps for s, e in intervals)


_CAUSE_PART = re.compile(r"^\s*([^\s;()]+) \((holds|fails): (.*)\)\s*$", re.S)


def _cause_nodes(cause: str | None) -> list[tuple[str, bool, str]]:
    """(node, holds, view text) of the "in progress:" list of a CheckResult cause."""
    if not cause or "in progress:" not in cause:
        return []
    out = []
    for part in cause.split("in progress:", 1)[1].split(";"):  # views never contain ";"
        m = _CAUSE_PART.match(part)
        if m:
            out.append((m.group(1), m.group(2) == "holds", m.group(3)))
    return out


def failed_nodes(result: CheckResult, t: np.ndarray) -> list[str]:
    """The node(s) whose failure made the chart violated for good at ``result.first_violation``.

    Of the nodes in progress at that sample (named in ``result.cause``) those whose view fails
    there; of these, the ones that still held one sample earlier if there are any (a node that
    had been failing all along, such as a queue that has not formed yet, did not cause the
    violation). Falls back to every node whose view fails at that time.
    """
    tv = result.first_violation
    if tv is None:
        return []
    t = np.asarray(t, dtype=float)
    i = int(np.argmin(np.abs(t - tv)))
    eps = 1e-9 * max(1.0, abs(tv))
    tl = result.timeline
    in_progress = [name for name, _, _ in _cause_nodes(result.cause) if name in tl]
    candidates = in_progress or list(tl)
    failing = [nd for nd in candidates if not _held_at(tl[nd], float(t[i]), eps)]
    if i > 0:
        newly = [nd for nd in failing if _held_at(tl[nd], float(t[i - 1]), eps)]
        if newly:
            return newly
    return failing or in_progress


def _status_runs(status: np.ndarray, tt: np.ndarray) -> list[list]:
    """Run-length encoding of per-sample Status codes: ``[[t_start, t_end, "ACTIVE"], ...]``."""
    status = np.asarray(status)
    if status.size == 0:
        return []
    edges = np.flatnonzero(np.diff(status)) + 1
    starts = np.concatenate([[0], edges])
    ends = np.concatenate([edges, [len(status)]])
    return [[float(tt[a]), float(tt[b]), Status(int(status[a])).name] for a, b in zip(starts, ends)]


def _position(rec: EpisodeRecord, entity: str, tau: float) -> tuple[float, float]:
    i = int(np.argmin(np.abs(rec.t - tau)))
    s = rec.states[entity]
    return float(np.broadcast_to(s["x"], rec.t.shape)[i]), float(np.broadcast_to(s["y"], rec.t.shape)[i])


def _violation_at(rec: EpisodeRecord, tv: float) -> dict:
    """Where to mark a violation: the entity of an event at that time, else the role under test."""
    near = [ev for ev in rec.events if ev.get("entities") and abs(float(ev["t"]) - tv) <= 1.5 * rec.dt]
    entity = None
    if near:
        ents = [e for e in near[0]["entities"] if e in rec.states]
        entity = rec.role_under_test if rec.role_under_test in ents else (ents[0] if ents else None)
    if entity is None:
        entity = rec.role_under_test if rec.role_under_test in rec.states else next(iter(rec.states))
    x, y = _position(rec, entity, tv)
    return {"entity": entity, "x": x, "y": y}


def _explained_at(rec: EpisodeRecord, ex: Mapping | None, tv: float | None) -> dict | None:
    """Where and when a violated chart's verdict was decided: the first violation, or for a chart
    still pending at the end the last sample; the entity is the one the deciding atom reads (the
    role under test when it is among them)."""
    if tv is None and not (ex and ex.get("kind") == "pending"):
        return None
    if tv is None:
        tv = float(ex["t"])
    ents: list[str] = []
    for nd in (ex or {}).get("nodes", []):
        for f in nd.get("atoms", []):
            if f.get("holds") != f.get("wanted"):
                ents += [k.split(".")[0] for k in f.get("values", {}) if k.split(".")[0] in rec.states]
    if ents:
        entity = rec.role_under_test if rec.role_under_test in ents else ents[0]
        x, y = _position(rec, entity, tv)
        out = {"entity": entity, "x": x, "y": y}
    else:
        out = _violation_at(rec, tv)
    return {"t": tv, "kind": (ex or {}).get("kind") or "violated", **out}


def _trajectory(rec: EpisodeRecord, every: int) -> dict | None:
    if every <= 0:
        return None
    n = len(rec.t)
    idx = np.arange(0, n, every)
    if idx[-1] != n - 1:
        idx = np.append(idx, n - 1)
    ents = {}
    for e, attrs in rec.states.items():
        out = {}
        for k, v in attrs.items():
            arr = np.broadcast_to(np.asarray(v, dtype=float), (n,))
            out[k] = float(arr[0]) if np.all(arr == arr[0]) and k in ("length", "width", "wheelbase") else arr[idx]
        ents[e] = out
    return {"every": every, "index": idx, "t": rec.t[idx], "entities": ents}


def episode_to_json(rec: EpisodeRecord, trajectory_every: int = 10) -> dict:
    """The episode as a deterministic JSON-able dict (schema in ``docs/report-schema.md``).

    ``trajectory_every``: keep every k-th sample (and the last) of the trajectory, 0 for none.
    """
    t = rec.t
    dt = float(rec.dt)
    tt = np.append(t, t[-1] + dt)
    order = list(rec.rule_charts) + [c for c in rec.charts if c not in rec.rule_charts]
    charts = {}
    for name in order:
        r = rec.charts[name]
        d = r.as_dict()
        tv = r.first_violation
        ex = rec.explanations.get(name)
        charts[name] = {
            "rule": name in rec.rule_charts,
            "verdict": r.verdict,
            "robustness": float(r.robustness),
            "first_violation": tv,
            "cause": r.cause,
            "explanation": unstring(ex),
            "failed_nodes": [nd["node"] for nd in ex["nodes"]] if ex and ex.get("kind") else failed_nodes(r, t),
            "violation_at": _explained_at(rec, ex, tv) if r.verdict == "violated" else None,
            "switching_points": d["switching_points"],
            "segments": d["segments"],
            "timeline": d["timeline"],
            "status_runs": _status_runs(r.status, tt) if getattr(r, "status", None) is not None else [],
        }
    gaps, gap_t = min_gaps(rec.states, t)
    counts = dict.fromkeys(EVENT_KINDS, 0)
    for ev in rec.events:
        counts[str(ev.get("kind"))] = counts.get(str(ev.get("kind")), 0) + 1
    events = []
    for ev in rec.events:
        ev = dict(ev)
        ents = [e for e in ev.get("entities", []) if e in rec.states]
        if ("x" not in ev or "y" not in ev) and ents:
            ev["x"], ev["y"] = _position(rec, ents[0], float(ev["t"]))
        events.append(ev)
    out = {
        "episode": rec.episode,
        "seed": rec.seed,
        "scenario": rec.scenario,
        "role_under_test": rec.role_under_test,
        "controller": rec.controller,
        "policies": dict(sorted(rec.policies.items())),
        "outcome": rec.outcome,
        "compliant": rec.compliant,
        "invalid": rec.invalid,
        "invalid_reasons": [dict(r) for r in rec.invalid_reasons],
        "event_violations": [dict(r) for r in rec.event_violations],
        "near_misses": [dict(r) for r in rec.near_misses],
        "phantom_stops": [dict(r) for r in rec.phantom_stops],
        "terminated_reason": rec.terminated_reason,
        "dt": dt,
        "samples": len(t),
        "t_start": float(t[0]),
        "duration": float(tt[-1] - t[0]),
        "rule_charts": list(rec.rule_charts),
        "script_charts": [c for c in rec.script_charts if c in rec.charts],
        "charts": charts,
        "events": events,
        "event_counts": counts,
        "faults": [dict(f) for f in rec.faults],
        "clipped_steps": int(rec.clipped_steps),
        "clipped_actions": list(rec.clipped_actions),
        "min_gaps": gaps,
        "min_gap_times": gap_t,
        "regions": {k: _region_spec(v) for k, v in rec.regions.items()},
        "trajectory": _trajectory(rec, trajectory_every),
    }
    if rec.returns is not None:
        out["returns"] = {r: {"return": d["return"], "terms": dict(d["terms"])} for r, d in rec.returns.items()}
    if rec.cell is not None:
        out["cell"] = rec.cell
        out["cell_params"] = dict(rec.cell_params or {})
    out = _clean(out)
    if rec.point is not None:  # exact floats (not rounded): `tscbench run --at` replays the point from them
        out["point"] = {str(k): float(v) for k, v in rec.point.items()}
    from tsc_core.io.strictjson import sanitize

    return sanitize(out, NOTES)
