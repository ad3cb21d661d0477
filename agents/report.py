"""The bench report: ``report.json`` (versioned, reproducible), ``report.html`` and the terminal table.

One bench run plays N episodes of a scenario with the controller under test in one role (``b`` of
``zipper_v0``) and trained or scripted policies in the others. Each episode ends as an
:class:`EpisodeRecord` (its trajectory, the :class:`~tsc_core.monitor.CheckResult` of every chart,
events, faults); this module turns a list of them into

- ``report.json``: schema ``tscbench-report/2``, documented field by field in
  ``docs/report-schema.md``. Everything except the top-level ``created`` timestamp and the ``run``
  section (wall-clock times) is a pure function of the records and ``meta``: same seed and same
  controller give byte-identical ``meta``, ``summary`` and ``episodes``.
- ``report.html``: one self-contained page (inline CSS, PNG plots as data URIs, chart drawings as
  inline SVG; no external reference) that a reviewer reads without the tool: the run, the summary
  with the compliance rate and its 95 % Wilson interval, a table of the episodes, then per episode
  a top-down trajectory plot, a timeline of the chart nodes and the verdicts, with the violations
  marked where and when they happened.
- :func:`format_summary_table`: the same summary as plain text for the terminal, with a "why:"
  line per violated rule chart (the explanation of :mod:`tsc_core.explain`).

Schema 2 added the explanations (``charts[name].explanation``, ``violation_at`` for charts still
pending at the end) and sweep cells. Other modules own the newer parts: :mod:`agents.report_html`
(verdict lines, signal plots, the animation), :mod:`agents.sweep` (sweeps, ``--traces``),
:mod:`agents.report_api` (reading a report back: :func:`load`).

Both files are written atomically (temporary file in the same folder, ``fsync``, ``os.replace``):
a reader sees the old report or the new one, never half of one.

Verdicts and exit status
------------------------
An episode is *compliant* when none of its rule charts is ``violated`` (``satisfied`` and
``vacuous`` both comply: a premise-consequence chart whose premise never held makes no demand;
the summary counts vacuous verdicts so a run that never exercised the rule is visible) and the
controller did not fault. :func:`exit_status`: 3 when the controller faulted in some episode
(this wins), else 1 when some episode is not compliant, else 0.

API
---
>>> rec = EpisodeRecord(episode=0, seed=1, scenario="zipper_v0", role_under_test="b",
...                     controller="external:./my_ctrl", policies={"a": "...", "c": "..."},
...                     dt=0.1, t=t, states=states, charts={"zipper_rule": result},
...                     rule_charts=["zipper_rule"])                            # doctest: +SKIP
>>> paths = write_report("out/", [rec], {"scenario": "zipper_v0", "seed": 1, ...},
...                      chart_files={"zipper_rule": chart_file})               # doctest: +SKIP
>>> print(format_summary_table(summarize([rec]), [rec]))                       # doctest: +SKIP

:func:`render_html` builds the page from the JSON document alone (using the decimated
trajectory it stores) or, given the records, from the full-rate trajectories; :func:`rebuild_html`
re-renders a written ``report.json``.

Dependencies: numpy, the standard library and :mod:`tsc_core`; matplotlib (Agg, no pyplot) is
imported only when the HTML is drawn; :mod:`tsc_core.drawing` only if it is importable (the
page then shows the charts with the failed nodes highlighted). No torch.
"""

from __future__ import annotations

import base64
import datetime as _dt
import enum
import html
import io
import json
import math
import os
import re
import tempfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from tsc_core.geometry import footprint_corners, polygon_distance
from tsc_core.monitor import CheckResult, Status
from tsc_core.world import Region

__all__ = [
    "SCHEMA",
    "EpisodeRecord",
    "ReportPaths",
    "build_report",
    "dumps_report",
    "episode_to_json",
    "exit_status",
    "failed_nodes",
    "format_summary_table",
    "load",
    "min_gaps",
    "rebuild_html",
    "render_html",
    "summarize",
    "wilson_interval",
    "write_report",
]

#: Version of the ``report.json`` layout; bumped when a field changes meaning or goes away.
SCHEMA = "tscbench-report/2"
#: Two-sided 95 % normal quantile.
Z95 = 1.959964
#: Decimals kept for every float in ``report.json`` (stable diffs across platforms).
DECIMALS = 6
#: Colours per vehicle, in ``states`` order (the same palette as ``scenarios.render.ROLE_COLORS``).
ROLE_COLORS = ("#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#17becf")
EVENT_KINDS = ("collision", "offroad", "blocked_area")
#: Violated episodes (the first ones in the page's order) that get an animation of their last 10 s
#: (each takes seconds to draw and some 300 KiB).
MAX_ANIMATIONS = 5
VERDICTS = ("satisfied", "violated", "vacuous")


# ---------------------------------------------------------------------------------------------
# Records


@dataclass
class EpisodeRecord:
    """Everything the report needs about one finished episode.

    ``t``: (n,) sample times [s]; ``states``: entity -> attribute -> (n,) array (``x``, ``y`` [m],
    rear-axle centre; ``heading`` [rad]; ``v`` [m/s]; ``length``, ``width`` [m]; optional
    ``wheelbase`` [m], default 2.8). ``charts``: chart name -> its offline
    :class:`~tsc_core.monitor.CheckResult` on this trace; ``rule_charts``: the names that decide
    compliance. ``events``: ``{"t", "kind" ("collision" | "offroad" | "blocked_area"),
    "entities", "x", "y"}``; ``faults``: ``{"t", "kind", "message"}`` of the controller under test.
    ``regions``: region name -> chart-file spec (or :class:`~tsc_core.world.Region`) for the plot;
    left empty, :func:`write_report` takes them from the chart files. ``wall_s`` [s] goes only
    into the report's non-deterministic ``run`` section. ``explanations``: chart name ->
    :meth:`tsc_core.explain.Explanation.as_dict` (why the verdict: the node, atom, margin and time);
    ``cell``/``cell_params``: the sweep cell the episode belongs to (:mod:`agents.sweep`).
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
    explanations: dict[str, dict] = field(default_factory=dict)  # chart -> tsc_core.explain Explanation.as_dict()
    cell: int | None = None  # sweeps: the cell's index (agents.sweep)
    cell_params: dict | None = None  # sweeps: the cell's scenario parameters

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
    def compliant(self) -> bool:
        return not self.faults and all(self.charts[c].verdict != "violated" for c in self.rule_charts)


class ReportPaths(NamedTuple):
    json: Path
    html: Path


# ---------------------------------------------------------------------------------------------
# JSON values


def _num(x: Any) -> Any:
    """A float rounded to :data:`DECIMALS`; infinities and NaN as strings (strict JSON)."""
    x = float(x)
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return round(x, DECIMALS) + 0.0  # + 0.0: no "-0.0"


def _clean(obj: Any) -> Any:
    """Deterministic, strictly JSON-serializable copy: rounded floats, lists for tuples/arrays."""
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


def min_gaps(states: Mapping[str, Mapping[str, np.ndarray]], t: np.ndarray) -> tuple[dict[str, float], dict[str, float]]:
    """Minimum footprint distance [m] per pair of entities (``"a-b"``) and the time [s] it occurred.

    Exact Euclidean distance between the footprint rectangles (0 while they touch or overlap),
    vectorized over all samples.
    """
    t = np.asarray(t, dtype=float)
    n = len(t)
    names = list(states)
    corners = {}
    for e in names:
        s = states[e]
        corners[e] = footprint_corners(
            _attr(s, "x", 0.0, n), _attr(s, "y", 0.0, n), _attr(s, "heading", 0.0, n),
            _attr(s, "length", 4.5, n), _attr(s, "width", 1.8, n), _attr(s, "wheelbase", 2.8, n),
        )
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
            "robustness": d["robustness"],
            "first_violation": tv,
            "cause": r.cause,
            "explanation": ex,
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
        "outcome": "faulted" if rec.faulted else ("compliant" if rec.compliant else "violated"),
        "compliant": rec.compliant,
        "terminated_reason": rec.terminated_reason,
        "dt": dt,
        "samples": len(t),
        "t_start": float(t[0]),
        "duration": float(tt[-1] - t[0]),
        "rule_charts": list(rec.rule_charts),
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
    if rec.cell is not None:
        out["cell"] = rec.cell
        out["cell_params"] = dict(rec.cell_params or {})
    return _clean(out)


# ---------------------------------------------------------------------------------------------
# Totals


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
    k = sum(1 for e in eps if e["compliant"])
    lo, hi = wilson_interval(k, n)
    events = dict.fromkeys(EVENT_KINDS, 0)
    for e in eps:
        for kind, cnt in e["event_counts"].items():
            events[kind] = events.get(kind, 0) + cnt
    gaps: dict[str, Any] = {}
    for e in eps:
        for pair, g in e["min_gaps"].items():
            gaps[pair] = g if pair not in gaps else min(gaps[pair], g)
    faulted = [e["episode"] for e in eps if e["faults"]]
    violated = [e["episode"] for e in eps if not e["faults"] and not e["compliant"]]
    out = {
        "episodes": n,
        "rule_charts": rule,
        "verdicts": verdicts,
        "compliant": k,
        "violated": len(violated),
        "faulted": len(faulted),
        "compliance": {"k": k, "n": n, "rate": k / n if n else None, "ci95": [lo, hi], "method": "wilson", "z": Z95},
        "faults": sum(len(e["faults"]) for e in eps),
        "faulted_episodes": faulted,
        "violated_episodes": violated,
        "events": events,
        "clipped_steps": sum(int(e["clipped_steps"]) for e in eps),
        "min_gaps": gaps,
    }
    if any(e.get("cell") is not None for e in eps):
        from .sweep import cell_rows

        out["cells"] = cell_rows(eps)
    out["exit_status"] = exit_status(out)
    return _clean(out)


def exit_status(summary: Mapping) -> int:
    """3 if the controller faulted in an episode (wins), 1 if an episode is not compliant, else 0."""
    if summary["faulted"] > 0:
        return 3
    if summary["compliant"] < summary["episodes"]:
        return 1
    return 0


# ---------------------------------------------------------------------------------------------
# The document


def _tool_version() -> str:
    try:
        from importlib.metadata import version

        return version("tscbench")
    except Exception:  # not installed (a checkout on PYTHONPATH)
        return "0.1.0+src"


def build_report(
    records: Sequence[EpisodeRecord],
    meta: Mapping[str, Any],
    chart_files: Mapping[str, Any] | None = None,
    trajectory_every: int = 10,
) -> dict:
    """The ``report.json`` document: ``schema``, ``created``, ``meta``, ``summary``, ``episodes``, ``run``."""
    meta = dict(meta)
    created = meta.pop("created", None) or _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    meta.pop("schema", None)
    run = dict(meta.pop("run", None) or {})
    meta.setdefault("tool_version", _tool_version())
    default_regions: dict[str, Any] = {}
    for cf in (chart_files or {}).values():
        for name, reg in cf.board.regions.items():
            default_regions.setdefault(name, reg.spec)
    episodes = []
    for rec in records:
        if not rec.regions and default_regions:
            rec.regions = dict(default_regions)
        episodes.append(episode_to_json(rec, trajectory_every))
    walls = [r.wall_s for r in records]
    run.setdefault("episode_wall_s", [None if w is None else round(float(w), 3) for w in walls])
    if all(w is not None for w in walls):
        run.setdefault("episodes_wall_s_total", round(float(sum(walls)), 3))
    return {
        "schema": SCHEMA,
        "created": str(created),
        "meta": _clean(meta),
        "summary": summarize(episodes),
        "episodes": episodes,
        "run": _clean(run),
    }


def _dump(obj: Any, indent: int, out: list[str]) -> None:
    pad = "  " * indent
    if isinstance(obj, dict):
        if indent > 0 and len(obj) <= 6 and all(not isinstance(v, (dict, list)) for v in obj.values()):
            out.append(json.dumps(obj, allow_nan=False))  # a small flat record on one line
            return
        out.append("{\n")
        for i, (k, v) in enumerate(obj.items()):
            out.append(f"{pad}  {json.dumps(k)}: ")
            _dump(v, indent + 1, out)
            out.append(",\n" if i < len(obj) - 1 else "\n")
        out.append(pad + "}")
    elif isinstance(obj, list):
        if all(not isinstance(v, (dict, list)) for v in obj):
            out.append(json.dumps(obj, allow_nan=False))  # a list of scalars on one line
            return
        out.append("[\n")
        for i, v in enumerate(obj):
            out.append(pad + "  ")
            _dump(v, indent + 1, out)
            out.append(",\n" if i < len(obj) - 1 else "\n")
        out.append(pad + "]")
    else:
        out.append(json.dumps(obj, allow_nan=False))


def dumps_report(doc: Mapping) -> str:
    """The document as JSON text: indented, lists of numbers on one line, strict (no NaN)."""
    out: list[str] = []
    _dump(dict(doc), 0, out)
    return "".join(out) + "\n"


def _atomic_write(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; a report is for reading
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    try:  # make the rename durable; not every platform lets a folder be opened
        dfd = os.open(path.parent, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)


def write_report(
    out_dir: str | os.PathLike[str],
    records: Sequence[EpisodeRecord],
    meta: Mapping[str, Any],
    *,
    chart_files: Mapping[str, Any] | None = None,
    max_detailed_episodes: int = 50,
    trajectory_every: int = 10,
) -> ReportPaths:
    """Write ``report.json`` and ``report.html`` atomically under ``out_dir`` (created if needed).

    ``meta``: scenario, params, controller, seed, episodes, ... (``created`` and ``tool_version``
    are filled in when missing; a ``run`` mapping goes into the non-deterministic ``run`` section).
    ``chart_files``: chart name -> :class:`~tsc_core.chartfile.ChartFile`, for the drawings and
    the road geometry. Only the first ``max_detailed_episodes`` episodes (those that are not
    compliant first) get plots; all of them are in the table and the JSON.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    doc = build_report(records, meta, chart_files, trajectory_every)
    page = render_html(doc, records, chart_files, max_detailed_episodes=max_detailed_episodes)
    pj, ph = out / "report.json", out / "report.html"
    _atomic_write(pj, dumps_report(doc).encode("utf-8"))
    _atomic_write(ph, page.encode("utf-8"))
    return ReportPaths(pj, ph)


def write_partial_json(
    out_dir: str | os.PathLike[str],
    episodes: Sequence[Mapping[str, Any]],
    meta: Mapping[str, Any],
) -> Path:
    """Write ``report.json`` for the episodes finished so far (``episode_to_json`` dicts), atomically,
    with ``run.partial = true``.

    The bench calls it after every episode, so an interrupted run keeps every finished episode;
    the final :func:`write_report` replaces it.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    meta = dict(meta)
    created = meta.pop("created", None) or _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    run = {**dict(meta.pop("run", None) or {}), "partial": True, "episodes_done": len(episodes)}
    meta.setdefault("tool_version", _tool_version())
    doc = {"schema": SCHEMA, "created": str(created), "meta": _clean(meta), "summary": summarize(list(episodes)),
           "episodes": list(episodes), "run": _clean(run)}
    path = out / "report.json"
    _atomic_write(path, dumps_report(doc).encode("utf-8"))
    return path


def rebuild_html(report_json: str | os.PathLike[str], out_html: str | os.PathLike[str] | None = None,
                 chart_files: Mapping[str, Any] | None = None) -> Path:
    """Re-render ``report.html`` from a ``report.json`` alone (plots from the decimated trajectory)."""
    pj = Path(report_json)
    doc = json.loads(pj.read_text(encoding="utf-8"))
    ph = Path(out_html) if out_html is not None else pj.with_name("report.html")
    _atomic_write(ph, render_html(doc, None, chart_files).encode("utf-8"))
    return ph


# ---------------------------------------------------------------------------------------------
# Terminal


def _fnum(x: Any, fmt: str = "{:.2f}") -> str:
    if isinstance(x, str):
        return {"inf": "∞", "-inf": "-∞"}.get(x, x)
    return "-" if x is None else fmt.format(x)


def _first_violation(e: Mapping) -> tuple[float, str, list[str]] | None:
    """(time, chart, failed nodes) of the earliest decided rule-chart violation: violated for good,
    or (schema 2) still pending when the trace ended, at its last sample."""
    best = None
    for c in e["rule_charts"]:
        r = e["charts"][c]
        tv = r["first_violation"]
        if tv is None and r["verdict"] == "violated" and r.get("violation_at"):
            tv = r["violation_at"].get("t")
        if tv is not None and (best is None or tv < best[0]):
            best = (tv, c, r["failed_nodes"])
    return best


def _why(e: Mapping, chart: str) -> str:
    """The explanation line of a rule chart's verdict (schema 2), else its cause."""
    r = e["charts"][chart]
    ex = r.get("explanation")
    if ex and ex.get("kind"):
        return str(ex.get("summary", ""))
    return str(r.get("cause") or "")


def format_summary_table(summary: Mapping, records: Sequence[EpisodeRecord | Mapping], max_rows: int = 50) -> str:
    """The terminal summary: one row per episode (if more than ``max_rows``, only those not
    compliant, up to ``max_rows``), then the totals with the 95 % Wilson interval."""
    eps = _as_json_episodes(records)
    rule = list(summary["rule_charts"])
    shown = eps
    note = None
    if len(eps) > max_rows:
        bad = [e for e in eps if not e["compliant"]]
        shown = bad[:max_rows]
        note = f"({len(eps) - len(shown)} of {len(eps)} episodes not listed"
        note += ", all compliant)" if len(bad) <= max_rows else f"; {len(bad) - len(shown)} of them not compliant)"
    head = ["ep", "seed"] + rule + ["first violation", "faults", "clipped", "min gap [m]"]
    rows = []
    for e in shown:
        fv = _first_violation(e)
        fv_s = "-" if fv is None else f"{fv[0]:.2f} s {fv[1]}" + (f": {', '.join(fv[2])}" if fv[2] else "")
        if fv is not None and e["charts"][fv[1]]["first_violation"] is None:
            fv_s += " (at the end)"
        faults = "-" if not e["faults"] else f"{len(e['faults'])} ({e['faults'][0].get('kind', '?')})"
        gap = min((g for g in e["min_gaps"].values() if not isinstance(g, str)), default=None)
        verdicts = [e["charts"][c]["verdict"].upper() if e["charts"][c]["verdict"] == "violated"
                    else e["charts"][c]["verdict"] for c in rule]
        rows.append([str(e["episode"]), str(e["seed"])] + verdicts + [fv_s, faults, str(e["clipped_steps"]),
                                                                   _fnum(gap)])
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(head)]
    right = {0, 1, len(head) - 2, len(head) - 1}

    def line(cells: list[str]) -> str:
        return "  ".join(c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(cells, widths))).rstrip()

    lines = [line(head), "  ".join("-" * w for w in widths)] + [line(r) for r in rows]
    if note:
        lines.append(note)
    whys = [(e["episode"], c, _why(e, c)) for e in shown for c in rule if e["charts"][c]["verdict"] == "violated"]
    if whys:
        lines.append("")
        lines.append("why:")
        lines += [f"  ep {ep} {c}: {_short(w, 220)}" for ep, c, w in whys if w]
    comp = summary["compliance"]
    lo, hi = comp["ci95"]
    rate = "-" if comp["rate"] is None else f"{100 * comp['rate']:.1f} %"
    lines.append("")
    lines.append(f"episodes {summary['episodes']}   compliant {comp['k']}/{comp['n']} = {rate} "
                 f"(95 % Wilson CI {100 * lo:.1f}-{100 * hi:.1f} %)")
    for c, v in summary["verdicts"].items():
        tag = " (rule)" if c in rule else ""
        lines.append(f"{c}{tag}: " + ", ".join(f"{k} {v.get(k, 0)}" for k in VERDICTS))
    ev = ", ".join(f"{k} {v}" for k, v in summary["events"].items())
    lines.append(f"faults {summary['faults']} in {summary['faulted']} episode(s)   events: {ev}   "
                 f"clipped steps {summary['clipped_steps']}")
    word = {0: "PASS", 1: "FAIL (rule chart violated)", 3: "FAULT (controller faulted)"}[summary["exit_status"]]
    lines.append(f"result: {word}, exit status {summary['exit_status']}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Plots (matplotlib Agg, no pyplot)

_DPI = 80
_STATUS_COLORS = {
    "VIOLATED": "#ffa8a8", "PENDING": "#ffe8a3", "HOLDS": "#8ce99a", "VACUOUS": "#dee2e6",
    "ACTIVE": "#ffe8a3", "SATISFIED": "#8ce99a",
}
_EVENT_MARKERS = {"collision": ("*", "#000000", 180), "offroad": ("v", "#f08c00", 90),
                  "blocked_area": ("s", "#e8590c", 70)}


def _figure(w_px: int, h_px: int):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w_px / _DPI, h_px / _DPI), dpi=_DPI)
    FigureCanvasAgg(fig)
    return fig


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI, metadata={"Software": None})
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _traj_arrays(e: Mapping, rec: EpisodeRecord | None) -> tuple[np.ndarray, dict[str, dict[str, np.ndarray]]]:
    if rec is not None:
        n = len(rec.t)
        return rec.t, {k: {a: np.broadcast_to(np.asarray(v, float), (n,)) for a, v in s.items()}
                       for k, s in rec.states.items()}
    tr = e.get("trajectory")
    if not tr:
        return np.zeros(0), {}
    t = np.asarray(tr["t"], float)
    return t, {k: {a: np.broadcast_to(np.asarray(v, float), t.shape) for a, v in s.items()}
               for k, s in tr["entities"].items()}


def trajectory_png(e: Mapping, rec: EpisodeRecord | None = None, width_px: int = 900, height_px: int = 260) -> str:
    """Top-down plot of an episode as a PNG data URI (y stretched; lanes grey, areas hatched)."""
    from matplotlib.patches import Polygon as MplPolygon
    from matplotlib.patches import Rectangle

    t, states = _traj_arrays(e, rec)
    fig = _figure(width_px, height_px)
    ax = fig.add_axes((0.055, 0.2, 0.93, 0.7))
    regions = {k: Region.from_spec(k, v) for k, v in e.get("regions", {}).items()}
    xs = [s["x"] for s in states.values()]
    ys = [s["y"] for s in states.values()]
    x0 = min((float(x.min()) for x in xs), default=0.0)
    x1 = max((float(x.max()) for x in xs), default=100.0)
    lanes = [r for r in regions.values() if r.kind == "lane"]
    areas = [r for r in regions.values() if r.kind != "lane"]
    for r in areas:
        bx0, _, bx1, _ = r.geometry.bounds
        if bx0 < x1 + 100 and bx1 > x0 - 100:
            x0, x1 = min(x0, bx0), max(x1, bx1)
    pad = 0.03 * (x1 - x0) + 5.0
    x0, x1 = x0 - pad, x1 + pad
    yb = [r.attribute(a) for r in regions.values() for a in ("y_min", "y_max")]
    y0 = min([float(y.min()) for y in ys] + yb, default=-5.0) - 1.0
    y1 = max([float(y.max()) for y in ys] + yb, default=5.0) + 1.0
    ax.set_facecolor("#eef2e6")
    for r in lanes:
        lo, hi = r.attribute("y_min"), r.attribute("y_max")
        ax.add_patch(Rectangle((x0, lo), x1 - x0, hi - lo, facecolor="#c9ccd1", edgecolor="none", zorder=0))
    bounds = sorted({round(r.attribute(a), 9) for r in lanes for a in ("y_min", "y_max")})
    outer = (bounds[0], bounds[-1]) if bounds else ()
    for yv in bounds:
        ax.axhline(yv, color="white", lw=1.2, ls="-" if yv in outer else (0, (6, 6)), zorder=1)
    for r in areas:
        ax.add_patch(MplPolygon(r.vertices, closed=True, facecolor="#ffd8a8", edgecolor="#e8590c", hatch="///",
                                lw=1.0, zorder=2))
        bx0, by0, bx1, by1 = r.geometry.bounds
        cx, cy = 0.5 * (bx0 + bx1), by1 - 0.2 * (by1 - by0)  # name near the top edge
        if x0 < cx < x1:
            ax.text(cx, cy, r.name, ha="center", va="center", fontsize=8, color="#a33a00", fontweight="bold",
                    zorder=3, bbox={"boxstyle": "round,pad=0.15", "facecolor": "#ffd8a8", "edgecolor": "none"})
    rut = e.get("role_under_test")
    k_ent = len(states)
    for i, (name, s) in enumerate(states.items()):
        col = ROLE_COLORS[i % len(ROLE_COLORS)]
        lab = f"{name} (under test)" if name == rut else name
        # earlier paths wider, so paths along the same lane stay visible as nested stripes
        ax.plot(s["x"], s["y"], color=col, lw=1.6 + 1.5 * (k_ent - 1 - i), zorder=5, label=lab,
                solid_capstyle="butt")
        for k, alpha in ((0, 0.35), (len(t) - 1, 0.9)):  # footprints at start and end
            c = footprint_corners(s["x"][k], s["y"][k], s.get("heading", np.zeros_like(t))[k],
                                  s.get("length", np.full_like(t, 4.5))[k], s.get("width", np.full_like(t, 1.8))[k],
                                  s.get("wheelbase", np.full_like(t, 2.8))[k])
            ax.add_patch(MplPolygon(c, closed=True, facecolor=col, edgecolor="#222", lw=0.6, alpha=alpha, zorder=6))
        if len(t):
            marks = [int(np.argmin(np.abs(t - tm))) for tm in np.arange(5.0, t[-1] + 1e-9, 5.0)]
            ax.scatter(s["x"][marks], s["y"][marks], s=14, color=col, edgecolor="white", lw=0.6, zorder=7)
            if name == rut:
                for k in marks:
                    ax.annotate(f"{t[k]:.0f}s", (s["x"][k], s["y"][k]), textcoords="offset points", xytext=(0, 5),
                                ha="center", fontsize=6.5, color=col, zorder=8)
    seen = set()
    for ev in e.get("events", []):
        kind = ev.get("kind")
        if "x" not in ev or "y" not in ev:
            continue
        mk, col, size = _EVENT_MARKERS.get(kind, ("D", "#495057", 50))
        ax.scatter([ev["x"]], [ev["y"]], marker=mk, s=size, color=col, edgecolor="white", lw=0.8, zorder=9,
                   label=None if kind in seen else str(kind).replace("_", " "))
        seen.add(kind)
    if rut in states and len(t):
        for j, f in enumerate(e.get("faults", [])):
            if isinstance(f.get("t"), (int, float)):
                k = int(np.argmin(np.abs(t - f["t"])))
                ax.scatter([states[rut]["x"][k]], [states[rut]["y"][k]], marker="D", s=70, color="#f76707",
                           edgecolor="#000", lw=0.8, zorder=10, label="controller fault" if j == 0 else None)
    first = True
    for k, (cname, c) in enumerate((c, r) for c, r in e["charts"].items() if r.get("rule", True)):
        va = c.get("violation_at")  # only the rule charts: the script charts' marks would bury them
        if c["verdict"] != "violated" or not va:
            continue
        ax.scatter([va["x"]], [va["y"]], marker="X", s=170, color="#e03131", edgecolor="#000", lw=1.0, zorder=10,
                   label="rule chart violated" if first else None)
        first = False
        tv = c["first_violation"] if c["first_violation"] is not None else va.get("t")
        nodes = ", ".join(c.get("failed_nodes") or [])
        text = f"{cname}{': ' + nodes if nodes else ''} " + (f"broken t={tv:.1f} s" if c["first_violation"] is not None
                                                              else f"not reached by t={tv:.1f} s")
        right_half = va["x"] > 0.5 * (x0 + x1)  # keep the label inside the axes
        ax.annotate(text, (va["x"], va["y"]), textcoords="offset points",
                    xytext=(-10 if right_half else 10, -16 - 14 * k), ha="right" if right_half else "left",
                    fontsize=7.5, color="#c92a2a", fontweight="bold", zorder=11, annotation_clip=False,
                    bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "edgecolor": "#e03131", "alpha": 0.9})
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.tick_params(labelsize=7)
    ax.set_xlabel("x [m]", fontsize=7.5, labelpad=1)
    ax.set_ylabel("y [m]", fontsize=7.5, labelpad=1)
    ax.set_title(f"episode {e['episode']} — top down (y stretched); dots every 5 s; footprints at start (faint) and end", fontsize=8.5, loc="left")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=8, fontsize=7, frameon=False)
    return _png(fig)


def timeline_png(e: Mapping, width_px: int = 900) -> str:
    """One row per chart node (bars where its view held, witness segments outlined) and one status
    row per chart; a red line at each first violation. PNG data URI."""
    from matplotlib.patches import Patch

    rows: list[tuple[str, str, str | None]] = []  # (chart, label, node or None for status)
    for cname, c in e["charts"].items():
        rows.append((cname, f"{cname}: status", None))
        rows += [(cname, f"{cname}: {nd}", nd) for nd in c["timeline"]]
    h_px = 56 + 19 * len(rows)
    fig = _figure(width_px, h_px)
    left = 0.17
    ax = fig.add_axes((left, 36 / h_px, 0.985 - left, 1 - 56 / h_px))
    t0, dur = float(e["t_start"]), float(e["duration"])
    n = len(rows)
    for i, (cname, _, nd) in enumerate(rows):
        y = n - 1 - i
        c = e["charts"][cname]
        if nd is None:
            for a, b, st in c.get("status_runs", []):
                ax.broken_barh([(a, b - a)], (y - 0.38, 0.76), facecolors=_STATUS_COLORS.get(st, "#ccc"),
                               edgecolor="none")
                if b - a > 0.06 * dur:
                    ax.text((a + b) / 2, y, st.lower(), ha="center", va="center", fontsize=6.5, color="#333")
            va = c.get("violation_at") or {}
            tv = c["first_violation"] if c["first_violation"] is not None else va.get("t")
            if c["verdict"] == "violated" and tv is not None:
                # red from the violation on (a chart still pending at the end: from its last sample),
                # at least 1.5 % wide so that a violation in the last sample stays visible
                end = t0 + dur
                a = min(float(tv), end - 0.015 * dur)
                ax.broken_barh([(a, end - a)], (y - 0.38, 0.76), facecolors=_STATUS_COLORS["VIOLATED"],
                               edgecolor="#e03131", lw=0.8, zorder=3)
                word = f"violated t={float(tv):.2f} s " if c["first_violation"] is not None else "violated at the end "
                early = a < t0 + 0.25 * dur  # no room on the left: write it inside the red bar
                ax.text(a + (0.005 * dur if early else 0.0), y, word.strip() if early else word,
                        ha="left" if early else "right", va="center", fontsize=6.5, color="#c92a2a", fontweight="bold",
                        zorder=4, bbox={"boxstyle": "round,pad=0.1", "facecolor": "white", "edgecolor": "none",
                                        "alpha": 0.8})
        else:
            ivs = [(a, b - a) for a, b in c["timeline"][nd]]
            ax.broken_barh(ivs, (y - 0.3, 0.6), facecolors="#a5d8ff", edgecolor="none")
            segs = [(s["start"], s["end"] - s["start"]) for s in c.get("segments", []) if s["node"] == nd]
            if segs:
                ax.broken_barh(segs, (y - 0.14, 0.28), facecolors="#1971c2", edgecolor="none")
            if c["first_violation"] is not None and nd in c.get("failed_nodes", []):
                ax.scatter([c["first_violation"]], [y], marker="X", s=60, color="#e03131", edgecolor="#000",
                           lw=0.6, zorder=5)
        if c["first_violation"] is not None:
            ax.plot([c["first_violation"]] * 2, [y - 0.5, y + 0.5], color="#e03131", lw=1.6, zorder=4)
        elif c["verdict"] == "violated" and nd is not None and nd in c.get("failed_nodes", []):
            ax.scatter([t0 + dur], [y], marker="X", s=60, color="#e03131", edgecolor="#000", lw=0.6, zorder=5,
                       clip_on=False)
    for f in e.get("faults", []):
        if isinstance(f.get("t"), (int, float)):
            ax.axvline(f["t"], color="#f76707", lw=1.6, ls=(0, (4, 2)), zorder=4)
    for i in range(1, n):  # separators between charts
        if rows[i][0] != rows[i - 1][0]:
            ax.axhline(n - i - 0.5, color="#868e96", lw=0.8)
    ax.set_yticks(range(n))
    ax.set_yticklabels([r[1] for r in reversed(rows)], fontsize=7)
    ax.set_ylim(-0.6, n - 0.4)
    ax.set_xlim(t0, t0 + dur)
    ax.tick_params(axis="x", labelsize=7)
    ax.set_xlabel("t [s]", fontsize=7.5, labelpad=1)
    ax.grid(axis="x", color="#e9ecef", lw=0.6)
    ax.set_axisbelow(True)
    handles = [Patch(color="#a5d8ff", label="view holds"), Patch(color="#1971c2", label="witness segment"),
               Patch(color="#8ce99a", label="satisfied / holds"), Patch(color="#ffe8a3", label="active / pending"),
               Patch(color="#ffa8a8", label="violated (red line: first violation)")]
    if e.get("faults"):
        handles.append(Patch(color="#f76707", label="controller fault"))
    ax.legend(handles=handles, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncol=6, fontsize=6.5, frameon=False,
              borderaxespad=0.2)
    return _png(fig)


# ---------------------------------------------------------------------------------------------
# HTML

_CSS = """
body{font-family:-apple-system,'Segoe UI',Helvetica,Arial,sans-serif;color:#212529;margin:0;background:#f1f3f5}
main{max-width:1000px;margin:0 auto;padding:18px 24px 48px;background:#fff}
h1{font-size:22px;margin:6px 0 4px}h2{font-size:17px;margin:26px 0 8px;border-bottom:1px solid #dee2e6;padding-bottom:4px}
h3{font-size:15px;margin:4px 0 6px}
table{border-collapse:collapse;font-size:12.5px;margin:6px 0}
th,td{border-bottom:1px solid #e9ecef;padding:3px 8px;text-align:left;vertical-align:top}
th{background:#f8f9fa;font-weight:600}
td.num{text-align:right;font-variant-numeric:tabular-nums}
code,.mono{font-family:'DejaVu Sans Mono',Menlo,Consolas,monospace;font-size:11.5px}
.banner{padding:10px 14px;border-radius:6px;font-size:16px;font-weight:600;margin:10px 0}
.pass{background:#d3f9d8;color:#2b8a3e}.fail{background:#ffe3e3;color:#c92a2a}.fault{background:#ffe8cc;color:#d9480f}
.badge{display:inline-block;padding:1px 7px;border-radius:9px;font-size:11.5px;font-weight:600}
.b-satisfied,.b-compliant{background:#d3f9d8;color:#2b8a3e}.b-violated{background:#ffe3e3;color:#c92a2a}
.b-vacuous{background:#e9ecef;color:#495057}.b-faulted{background:#ffe8cc;color:#d9480f}
.meta td:first-child{color:#868e96;white-space:nowrap}
section.episode{border-top:2px solid #dee2e6;margin-top:26px;padding-top:8px}
img{max-width:100%;height:auto;display:block;margin:4px 0}
svg.tsc-chart{max-width:100%;height:auto}
ul.verdicts{margin:4px 0;padding-left:18px;font-size:13px}ul.verdicts li{margin:3px 0}
.cause{color:#495057;font-size:12px}
.why{color:#862e9c;font-size:12.5px;font-weight:600;margin:2px 0}ul.atoms{margin:2px 0 4px;font-size:12px}
img.anim{border:1px solid #dee2e6}
details{margin:6px 0}summary{cursor:pointer;font-size:13px;color:#1864ab}
.small{font-size:12px;color:#495057}
"""


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _badge(verdict: str) -> str:
    return f'<span class="badge b-{_e(verdict)}">{_e(verdict)}</span>'


def _svg_inline(svg: str) -> str:
    svg = re.sub(r"^\s*<\?xml[^>]*\?>\s*", "", svg)
    return re.sub(r'\s+xmlns(:\w+)?="[^"]*"', "", svg, count=2)  # HTML5 needs no namespace URL


def _draw(chart_files: Mapping[str, Any] | None, name: str, highlight: Iterable[str] = ()) -> str | None:
    if not chart_files or name not in chart_files:
        return None
    try:
        from tsc_core.drawing import draw_chart
    except Exception:  # drawing module missing or broken: the report goes on without drawings
        return None
    try:
        return _svg_inline(draw_chart(chart_files[name], highlight=set(highlight)))
    except Exception as exc:
        return f'<p class="small">(no drawing of {_e(name)}: {_e(exc)})</p>'


def _gap_text(gaps: Mapping, sep: str = ", ") -> str:
    return sep.join(f"{_e(k)} {_e(_fnum(v))}" for k, v in gaps.items()) or "-"


def _sp_text(sp: list) -> str:
    if not sp:
        return "none"
    if len(sp) == 1:
        return f"{sp[0]:.2f} s"
    return f"{len(sp)}, from {sp[0]:.2f} s to {sp[-1]:.2f} s"


def _detailed(eps: list[dict], k: int) -> set[int]:
    order = [i for i, e in enumerate(eps) if not e["compliant"]] + [i for i, e in enumerate(eps) if e["compliant"]]
    return set(order[: max(0, k)])


def render_html(
    doc: Mapping,
    records: Sequence[EpisodeRecord] | None = None,
    chart_files: Mapping[str, Any] | None = None,
    *,
    max_detailed_episodes: int = 50,
) -> str:
    """The self-contained ``report.html`` page for a :func:`build_report` document."""
    meta, summ, eps = doc.get("meta", {}), doc["summary"], doc["episodes"]
    by_ep = {r.episode: r for r in records} if records else {}
    status = summ["exit_status"]
    comp = summ["compliance"]
    lo, hi = comp["ci95"]
    rule = summ["rule_charts"]
    title = f"tscbench report — {meta.get('scenario', '?')} — {meta.get('controller', '?')}"
    p: list[str] = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        f"<title>{_e(title)}</title><style>{_CSS}</style></head><body><main>",
        f"<h1>{_e(title)}</h1>",
    ]
    # -- run
    p.append('<table class="meta">')
    rows = [("schema", doc.get("schema")), ("created", doc.get("created"))]
    rows += [(k, v) for k, v in meta.items() if k != "params"]
    for k, v in rows:
        p.append(f"<tr><td>{_e(k)}</td><td class='mono'>{_e(v if isinstance(v, str) else json.dumps(v))}</td></tr>")
    if "params" in meta:
        params = meta["params"] if isinstance(meta["params"], Mapping) else {"": meta["params"]}
        text = ", ".join(f"{k}={v if isinstance(v, str) else json.dumps(v)}" for k, v in params.items())
        p.append(f"<tr><td>params</td><td class='mono'>{_e(text) or '-'}</td></tr>")
    p.append("</table>")
    # -- summary
    p.append("<h2 id='summary'>Summary</h2>")
    n = summ["episodes"]
    if status == 3:
        more = f"; {summ['violated']} other(s) violate a rule chart" if summ["violated"] else ""
        p.append(f'<div class="banner fault">FAULT — the controller faulted in {summ["faulted"]} of {n} episode(s)'
                 f"{more} (exit status 3)</div>")
    elif status == 1:
        p.append(f'<div class="banner fail">FAIL — {n - summ["compliant"]} of {n} episode(s) violate a rule chart'
                 f" (exit status 1)</div>")
    else:
        p.append(f'<div class="banner pass">PASS — all {n} episode(s) comply with every rule chart (exit status 0)'
                 "</div>")
    rate = "-" if comp["rate"] is None else f"{100 * comp['rate']:.1f} %"
    p.append(f"<p><b>Compliance rate</b> {comp['k']}/{comp['n']} = <b>{_e(rate)}</b>, "
             f"95 % Wilson interval [{100 * lo:.1f} %, {100 * hi:.1f} %]. "
             "An episode complies when no rule chart is violated and the controller did not fault "
             "(vacuous verdicts comply).</p>")
    p.append("<table><tr><th>chart</th><th>rule</th>" + "".join(f"<th>{v}</th>" for v in VERDICTS) + "</tr>")
    for c, v in summ["verdicts"].items():
        p.append(f"<tr><td>{_e(c)}</td><td>{'yes' if c in rule else 'no'}</td>"
                 + "".join(f"<td class='num'>{v.get(k, 0)}</td>" for k in VERDICTS) + "</tr>")
    p.append("</table>")
    from .report_html import cells_table_html

    p += cells_table_html(summ)
    ev = ", ".join(f"{_e(k.replace('_', ' '))} {v}" for k, v in summ["events"].items())
    fe = ", ".join(f'<a href="#episode-{i}">{i}</a>' for i in summ["faulted_episodes"]) or "none"
    p.append(f"<p class='small'>Faults: {summ['faults']} (episodes: {fe}). Events: {ev}. "
             f"Clipped steps: {summ['clipped_steps']}. Minimum gaps over all episodes [m]: "
             f"{_gap_text(summ['min_gaps'])}.</p>")
    drawings = [(c, _draw(chart_files, c)) for c in rule]
    drawings = [(c, s) for c, s in drawings if s]
    if drawings:
        p.append("<details><summary>The rule charts</summary>")
        p += [s for _, s in drawings]
        p.append("</details>")
    # -- episode table
    p.append("<h2 id='episodes'>Episodes</h2>")
    p.append("<table><tr><th>episode</th><th>seed</th><th>outcome</th>" + "".join(f"<th>{_e(c)}</th>" for c in rule)
             + "<th>first violation</th><th>faults</th><th>min gaps [m]</th></tr>")
    detailed = _detailed(list(eps), max_detailed_episodes)
    animated: list[int] = []
    for i, e in enumerate(eps):
        fv = _first_violation(e)
        if fv is None:
            fv_s = "-"
        else:
            why = _why(e, fv[1])
            if not why:
                views = {nd: v for nd, _, v in _cause_nodes(e["charts"][fv[1]]["cause"])}
                why = "; ".join(f"{nd} fails: {views[nd]}" for nd in fv[2] if nd in views)
            end = " (at the end)" if e["charts"][fv[1]]["first_violation"] is None else ""
            fv_s = (f"{fv[0]:.2f} s{end}, {_e(fv[1])}" + (f": {_e(', '.join(fv[2]))}" if fv[2] else "")
                    + f"<div class='why'>{_e(_short(why, 240))}</div>")
        faults = "; ".join(f"{_e(f.get('kind'))} at {_e(_fnum(f.get('t')))} s" for f in e["faults"]) or "-"
        ep = e["episode"]
        link = f'<a href="#episode-{ep}">{ep}</a>' if i in detailed else str(ep)
        p.append(f"<tr id='row-{ep}'><td>{link}</td><td class='num'>{_e(e['seed'])}</td><td>{_badge(e['outcome'])}</td>"
                 + "".join(f"<td>{_badge(e['charts'][c]['verdict'])}</td>" for c in rule)
                 + f"<td>{fv_s}</td><td>{faults}</td><td class='small'>{_gap_text(e['min_gaps'], '<br>')}</td></tr>")
    p.append("</table>")
    if len(detailed) < len(eps):
        p.append(f"<p class='small'>Details below for {len(detailed)} of {len(eps)} episodes (those that do not comply "
                 "first); the others are in the table and in report.json.</p>")
    n_bad = sum(1 for e in eps if not e["compliant"] and not e["faults"])
    if n_bad > MAX_ANIMATIONS:
        p.append(f"<p class='small'>Animations of the last 10 s for the first {MAX_ANIMATIONS} of the {n_bad} violated "
                 "episodes.</p>")
    # -- per episode
    for i, e in enumerate(eps):
        if i not in detailed:
            continue
        animate = not e["compliant"] and not e["faults"] and len(animated) < MAX_ANIMATIONS
        if animate:
            animated.append(e["episode"])
        p += _episode_html(e, by_ep.get(e["episode"]), chart_files, animate)
    p.append("</main></body></html>\n")
    return "\n".join(p)


def _short(cause: str, limit: int = 160) -> str:
    return cause if len(cause) <= limit else cause[: limit - 1] + "…"


def _episode_html(e: Mapping, rec: EpisodeRecord | None, chart_files: Mapping[str, Any] | None,
                  animate: bool = False) -> list[str]:
    ep = e["episode"]
    p = [f"<section class='episode' id='episode-{ep}'>",
         f"<h3>Episode {ep} {_badge(e['outcome'])} <a class='small' href='#row-{ep}'>↑ table</a></h3>"]
    pol = ", ".join(f"{_e(k)}: <code>{_e(v)}</code>" for k, v in e["policies"].items()) or "-"
    p.append(f"<p class='small'>seed {_e(e['seed'])} · {_e(e['role_under_test'])} driven by "
             f"<code>{_e(e['controller'])}</code> · others: {pol} · duration {e['duration']:.2f} s "
             f"({e['samples']} samples, dt {e['dt']} s) · ended: {_e(e['terminated_reason'])} · "
             f"clipped steps {e['clipped_steps']} · min gaps [m]: {_gap_text(e['min_gaps'])}</p>")
    from .report_html import animation_gif, signals_png, verdict_lines_html

    p += verdict_lines_html(e)
    try:
        p.append(f"<img class='plot-trajectory' alt='top-down trajectories of episode {ep}' src='{trajectory_png(e, rec)}'>")
        sig = signals_png(e, rec, chart_files)
        if sig:
            p.append(f"<img class='plot-signals' alt='speed, gaps and atom margins of episode {ep}' src='{sig}'>")
        p.append(f"<img class='plot-timeline' alt='chart timeline of episode {ep}' src='{timeline_png(e)}'>")
    except ImportError as exc:  # matplotlib missing: the text still tells the story
        p.append(f"<p class='small'>(no plots: {_e(exc)})</p>")
    if animate:
        why: Any = "the trajectory is too short"
        try:
            gif = animation_gif(e, rec)
        except (ImportError, RuntimeError, ValueError) as exc:  # no imageio/Pillow: say so, go on
            gif, why = None, exc
        if gif:
            p.append(f"<p class='small'>The last 10 s of episode {ep} (a frame every 0.2 s):</p>"
                     f"<img class='anim' alt='animation of the last 10 s of episode {ep}' src='{gif}'>")
        else:
            p.append(f"<p class='small'>(no animation: {_e(why)})</p>")
    sps = "; ".join(f"{_e(c)}: {_e(_sp_text(r['switching_points']))}" for c, r in e["charts"].items()
                    if r["switching_points"])
    if sps:
        p.append(f"<p class='small'>Switching points (premise-consequence charts): {sps}</p>")
    if e["faults"]:
        p.append("<p><b>Faults</b></p><ul class='verdicts'>")
        p += [f"<li>t = {_e(_fnum(f.get('t')))} s · <b>{_e(f.get('kind'))}</b> · {_e(f.get('message', ''))}</li>"
              for f in e["faults"]]
        p.append("</ul>")
    if e["events"]:
        p.append("<p><b>Events</b></p><ul class='verdicts'>")
        p += [f"<li>t = {_e(_fnum(v.get('t')))} s · {_e(v.get('kind'))} · {_e(', '.join(map(str, v.get('entities', []))))}"
              + (f" at x {v['x']:.1f} m, y {v['y']:.1f} m" if "x" in v and "y" in v else "") + "</li>"
              for v in e["events"]]
        p.append("</ul>")
    for c, r in e["charts"].items():
        if r["verdict"] != "violated":
            continue
        svg = _draw(chart_files, c, r["failed_nodes"])
        if svg:
            p.append(f"<details open><summary>{_e(c)} with the failed node(s) "
                     f"{_e(', '.join(r['failed_nodes']) or '-')} highlighted</summary>{svg}</details>")
    p.append("</section>")
    return p


def load(path: str | os.PathLike[str]):
    """Read a written report into typed records: see :func:`agents.report_api.load`."""
    from .report_api import load as _load

    return _load(path)
