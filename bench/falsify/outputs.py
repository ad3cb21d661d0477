"""The outputs of ``tscbench falsify`` (:mod:`bench.falsify.search`): the clusters of counterexamples, the
falsify.json document, each counterexample's trace, explanation, replay command and plot, the HTML
page and the printed result. The search itself is in :mod:`bench.falsify.search`; this module imports
nothing from it (the search hands its config, dimensions and evaluations in).
"""

from __future__ import annotations

import shlex
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bench.falsify.objective import PENALTY

SCHEMA = "tscbench-falsify/1"

__all__ = ["build_document", "cluster", "failure_mode", "json_ready", "print_result", "replay_command", "SCHEMA", "write_outputs"]


def failure_mode(failed: Mapping[str, Mapping], events: Sequence[Mapping]) -> list[str]:
    """How an episode fails, for :func:`cluster`: for each violated chart (its explanation in
    ``failed``) ``"CHART:NODE: ATOM"`` for every atom the explanation names in a failing node (the
    node alone when it names none), and ``"event:KIND by ROLE"`` for each event the role under test
    caused; sorted, without repeats."""
    out: set[str] = set()
    for chart, ex in failed.items():
        nodes = (ex or {}).get("nodes") or []
        if not nodes:
            out.add(f"{chart}:?")
        for nd in nodes:
            atoms = [a.get("atom", "") for a in nd.get("atoms") or []]
            for a in atoms or [""]:
                out.add(f"{chart}:{nd.get('node', '')}" + (f": {a}" if a else ""))
    for e in events:
        out.add(f"event:{e.get('kind')}" + (f" by {e['caused_by']}" if e.get("caused_by") else ""))
    return sorted(out)


def cluster(evals: Sequence[dict], dims: Sequence[Any], radius: float) -> list[dict]:
    """Counterexamples grouped by failure mode first, then by where they lie.

    - *Failure mode* (``mode``, :func:`failure_mode`): the violated charts with the nodes and atoms
      that failed, and the events with the role that caused them. Counterexamples of different modes
      are never one cluster.
    - Within one mode, two counterexamples are *linked* when nothing separates them: no valid
      evaluation that does not fail this way (a compliant one, or a counterexample of another mode)
      lies strictly inside the ball that has the two as the ends of a diameter (Euclidean, unit
      coordinates of the searched ranges: the Gabriel-graph test), or when they are at most
      ``radius`` apart (max norm). A cluster is a chain of links (single linkage). So a failure
      found all over the space is one cluster, and two corners of one mode are two only when the
      search saw the rule kept between them.

    Each cluster is represented by its lowest objective; best cluster first."""
    cxs = sorted((r for r in evals if r["counterexample"]), key=lambda r: (r["objective"], r["index"]))
    parent = list(range(len(cxs)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def mode(r: Mapping) -> tuple:
        return tuple(r.get("mode") or r["signature"])

    by_mode: dict[tuple, list[int]] = {}
    for i, r in enumerate(cxs):
        by_mode.setdefault(mode(r), []).append(i)
    d = len(dims) or (len(cxs[0]["unit"]) if cxs else 0)
    for key, members in by_mode.items():
        U = np.array([cxs[i]["unit"] for i in members], dtype=float).reshape(len(members), d)
        sep = [r["unit"] for r in evals if r.get("valid", True) and not (r["counterexample"] and mode(r) == key)]
        K = np.array(sep, dtype=float).reshape(len(sep), d)
        P, kk = U @ K.T, np.einsum("kd,kd->k", K, K)  # (k - u_a).(k - u_b) = |k|^2 - k.u_a - k.u_b + u_a.u_b
        for a in range(1, len(members)):
            near = np.max(np.abs(U[:a] - U[a]), axis=1) <= radius + 1e-12
            if len(K):  # a negative product: k strictly inside the ball on the diameter u_a u_b
                dots = (kk - P[a])[None, :] - P[:a] + (U[:a] @ U[a])[:, None]
                free = ~np.any(dots < -1e-12, axis=1)
            else:
                free = np.ones(a, dtype=bool)
            for b in np.nonzero(near | free)[0]:
                ra, rb = root(members[a]), root(members[int(b)])
                parent[max(ra, rb)] = min(ra, rb)
    groups: dict[int, list[int]] = {}
    for i in range(len(cxs)):
        groups.setdefault(root(i), []).append(i)
    out = []
    for k, (first, members) in enumerate(sorted(groups.items())):
        r = cxs[first]  # the lowest objective (cxs is sorted)
        out.append({"id": f"cx-{k:03d}", "signature": r["signature"], "mode": list(mode(r)), "best": r["index"],
                    "members": sorted(cxs[i]["index"] for i in members)})
    return out


def replay_command(cfg: Any, params: Mapping[str, Any], point: Mapping[str, Any]) -> str:
    from scenarios.space import format_point

    parts = ["tscbench", "run", cfg.scenario, "--controller", cfg.controller, "--episodes", "1", "--seed", str(cfg.seed)]
    if cfg.role:
        parts += ["--role", cfg.role]
    if cfg.agents:
        parts += ["--agents", cfg.agents]
    if cfg.step_timeout != 1.0:
        parts += ["--step-timeout", repr(float(cfg.step_timeout))]
    for k, v in params.items():
        if k != "episode_time" and k not in point:  # the point's Params fields go with --at
            parts += ["--param", f"{k}={v!r}" if isinstance(v, float) else f"{k}={v}"]
    parts += ["--at", format_point(point)]
    return " ".join(shlex.quote(p) for p in parts)


def _influence(evals: Sequence[dict], dims: Sequence[Any]) -> list[float]:
    """|Spearman rank correlation| of each searched coordinate with the objective (valid evaluations)."""
    rows = [r for r in evals if r["objective"] is not None and np.isfinite(r["objective"])]
    if len(rows) < 3:
        return [0.0] * len(dims)
    J = np.array([r["objective"] for r in rows])
    U = np.array([r["unit"] for r in rows])

    def ranks(a):
        return np.argsort(np.argsort(a, kind="stable"), kind="stable").astype(float)

    rj = ranks(J)
    out = []
    for k in range(len(dims)):
        ru = ranks(U[:, k])
        if np.std(ru) == 0 or np.std(rj) == 0:
            out.append(0.0)
        else:
            out.append(float(abs(np.corrcoef(ru, rj)[0, 1])))
    return out


def build_document(cfg, sc, space, dims, fix, params, charts, evals, clusters, scales, wall, first_cx) -> dict:
    from bench.falsify.objective import SCALE_FLOOR

    valid = [r for r in evals if r["objective"] is not None]
    best = min(valid, key=lambda r: (r["objective"], r["index"])) if valid else None
    best_rob = {c: min((r["robustness"][c] for r in valid), default=None) for c in charts}
    influence = _influence(evals, dims)
    doc = {
        "schema": SCHEMA,
        "scenario": cfg.scenario,
        "controller": cfg.controller,
        "role": cfg.role or sc.role_under_test,
        "agents": cfg.agents or "default (shipped checkpoints, else scripted drivers)",
        "method": cfg.method,
        "optimiser": ("cmaes " + _cmaes_version()) if cfg.method == "cmaes" else "uniform random (numpy default_rng)",
        "seed": cfg.seed,
        "budget": cfg.budget,
        "charts": list(charts),
        "params": dict(params),
        "fixed": dict(fix),
        "search": [{"name": d.name, "unit": d.unit, "kind": d.kind, "low": d.lo, "high": d.hi,
                    **({"values": list(d.values)} if d.values else {}),
                    "influence": round(i, 4)} for d, i in zip(dims, influence)],
        "objective": {
            "kind": cfg.objective,
            "definition": ("J = min over terms t of rho_t / s_t; terms: each selected chart's robustness and the per-atom "
                           "robustness of every literal of its consequence nodes; s_t = max(std_t, "
                           f"{SCALE_FLOOR:g} * (|median_t| + 1)) over the first batch (valid evaluations), then frozen"
                           if cfg.objective == "atoms" else
                           "J = min over the selected charts of their robustness (unscaled: metres, m/s or s)"),
            "scales": dict(sorted(scales.items())) if cfg.objective == "atoms" else {},
            "penalty_invalid": PENALTY,
        },
        "popsize": None,  # set by run_falsify
        "cluster_radius": cfg.cluster_radius,
        "evaluations": len(evals),
        "valid": len(valid),
        "invalid": sum(r["outcome"] == "invalid" for r in evals),
        "faulted": sum(r["outcome"] == "faulted" for r in evals),
        "counterexample_evaluations": sum(r["counterexample"] for r in evals),
        "first_counterexample": first_cx,
        "best": None if best is None else {"index": best["index"], "objective": best["objective"],
                                           "term": best["objective_term"], "point": best["point"]},
        "best_robustness": best_rob,
        "clusters": [],
        "run": {"wall_s": round(wall, 3), "workers": cfg.workers, "ray": getattr(cfg, "ray", None),
                "episodes_per_minute": round(60.0 * len(evals) / wall, 2) if wall > 0 else None},
        "evaluations_list": [],
    }
    for c in clusters:
        r = evals[c["best"]]
        doc["clusters"].append({
            "id": c["id"], "size": len(c["members"]), "best": c["best"], "members": c["members"],
            "signature": c["signature"], "mode": c["mode"], "objective": r["objective"], "robustness": r["robustness"],
            "point": r["point"], "replay": replay_command(cfg, params, r["point"]),
            "trace": f"counterexamples/{c['id']}/trace.csv",
            "explanation": {ch: _summary(r, ch) for ch in r["violated"]},
            "event_violations": r["event_violations"],
        })
    for r in evals:
        doc["evaluations_list"].append({
            "index": r["index"], "point": r["point"], "unit": r["unit"], "outcome": r["outcome"],
            "mode": r.get("mode", []) if r["counterexample"] else [],
            "objective": r["objective"], "objective_term": r["objective_term"], "verdicts": r["verdicts"],
            "robustness": r["robustness"], "atoms": r["atoms"], "invalid_reasons": r["invalid_reasons"],
            "event_violations": r["event_violations"], "faults": r["faults"], "wall_s": round(r["wall_s"], 4),
        })
    return doc


def _summary(r: Mapping, chart: str) -> str:
    rec = r.get("record")
    ex = rec.explanations.get(chart) if rec is not None else None
    return (ex or {}).get("summary", "")


def _cmaes_version() -> str:
    try:
        import cmaes

        return str(cmaes.__version__)
    except Exception:  # noqa: BLE001
        return "?"


# ---------------------------------------------------------------------------------------------
# Outputs


NOTES = {
    "robustness": {"inf": "+inf: the chart holds at every robustness threshold: no margin of this episode bounds it",
                   "-inf": "-inf: the chart fails at every robustness threshold: no margin could make it hold (e.g. a"
                           " duration bound fails, or the episode ends first)"},
    "atoms": {"inf": "+inf: the chart weakened to this literal holds at every threshold: no margin of this episode"
                     " bounds the term (the literal decides nothing here)",
              "-inf": "-inf: the chart weakened to this literal fails at every threshold (e.g. a duration bound fails,"
                      " or the episode ends first)"},
    "objective": {"inf": "+inf: every term of the objective is +inf (see robustness and atoms)",
                  "-inf": "-inf: a term of the objective is -inf (see robustness and atoms)"},
}
"""The reason written beside an infinite robustness value in falsify's JSON (``KEY_note``, next to
the strict writer's ``null`` and ``KEY_nonfinite``), by the kind of value: a chart's robustness
(``robustness``, ``best_robustness``), a per-atom term (``atoms``, ``terms``), the objective."""
_NOTED = {"robustness": "robustness", "best_robustness": "robustness", "atoms": "atoms", "terms": "terms"}


def json_ready(obj: Any) -> Any:
    """Plain Python values (numpy scalars unwrapped, str keys), each infinite robustness value with
    its reason (:data:`NOTES`). A non-finite float stays a float:
    :func:`tsc_core.io.strictjson.dumps_strict` writes it as ``null`` with ``KEY_nonfinite`` alongside."""
    return _plain(obj)


def _inf_word(v: Any) -> str | None:
    return ("inf" if v > 0 else "-inf") if isinstance(v, float) and np.isinf(v) else None


def _noted(d: Mapping, key: str) -> dict:
    """``d`` (the value of ``key``: chart -> robustness, chart -> {literal: term}, or the terms,
    where a key with " | " is a per-atom term) with ``KEY_note`` after each infinite value."""
    out: dict = {}
    for k, v in d.items():
        out[k] = _noted(v, "atom") if key == "atoms" and isinstance(v, Mapping) else v
        word = _inf_word(v)
        if word is not None:
            atom = key == "atom" or (key == "terms" and " | " in k)
            out[f"{k}_note"] = NOTES["atoms" if atom else "robustness"][word]
    return out


def _plain(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj
    if isinstance(obj, Mapping):
        out: dict = {}
        for k, v in obj.items():
            k, v = str(k), _plain(v)
            out[k] = _noted(v, _NOTED[k]) if k in _NOTED and isinstance(v, Mapping) else v
            word = _inf_word(v)
            if k == "objective" and word is not None:
                out[f"{k}_note"] = NOTES["objective"][word]
        return out
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (np.floating,)):
        return _plain(float(obj))
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_outputs(out: Path, cfg: Any, doc: dict, evals: Sequence[dict], clusters: Sequence[dict],
                  dims: Sequence[Any]) -> None:
    from tsc_core.io.atomic import atomic_path, atomic_write
    from tsc_core.io.strictjson import CHART_NOTES as REPORT_NOTES
    from tsc_core.io.strictjson import dumps_strict, unstring
    from tsc_core.io.trace import write_csv

    for c, entry in zip(clusters, doc["clusters"]):
        r = evals[c["best"]]
        rec = r["record"]
        folder = out / "counterexamples" / c["id"]
        folder.mkdir(parents=True, exist_ok=True)
        n = len(rec.t)
        signals = {f"{e}.{a}": np.broadcast_to(np.asarray(v, dtype=float), (n,))
                   for e, attrs in rec.states.items() for a, v in attrs.items()}
        with atomic_path(folder / "trace.csv") as tmp:
            write_csv(tmp, rec.t, signals)
        why = unstring({ch: rec.explanations.get(ch) for ch in rec.explanations})  # "inf" strings -> floats -> noted nulls
        atomic_write(folder / "explanation.json", (dumps_strict(json_ready(why), REPORT_NOTES, indent=1) + "\n").encode())
        atomic_write(folder / "replay.txt", (entry["replay"] + "\n").encode())
        try:
            _plot_cx(folder / "plot.png", rec, entry)
            entry["plot"] = f"counterexamples/{c['id']}/plot.png"
        except ImportError:
            pass
    atomic_write(out / "falsify.json", (dumps_strict(json_ready(doc), indent=1) + "\n").encode())
    try:
        _write_html(out, doc, dims)
    except ImportError:
        pass


def _savefig(fig, path: Path) -> None:
    from tsc_core.io.atomic import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90)


def _plot_cx(path: Path, rec, entry: Mapping) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 2.6))
    for name, spec in rec.regions.items():
        if isinstance(spec, Mapping) and all(k in spec for k in ("x_min", "x_max", "y_min", "y_max")):
            ax.add_patch(plt.Rectangle((spec["x_min"], spec["y_min"]), spec["x_max"] - spec["x_min"],
                                       spec["y_max"] - spec["y_min"], color="#f4a261", alpha=0.5))
            ax.text(spec["x_min"], spec["y_max"], name, fontsize=7, va="bottom")
    for ent, st in rec.states.items():
        ax.plot(st["x"], st["y"], lw=1.5 if ent == rec.role_under_test else 0.8, label=ent)
    ax.axhline(0.0, color="grey", lw=0.5, ls="--")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_ylim(-4.5, 4.5)
    ax.legend(fontsize=7, loc="upper left")
    ax.set_title(f"{entry['id']}: {'; '.join(entry['mode'])}", fontsize=8)
    fig.tight_layout()
    _savefig(fig, path)
    plt.close(fig)


def _write_html(out: Path, doc: dict, dims: Sequence[Any]) -> None:
    import html

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tsc_core.io.atomic import atomic_write

    ev = doc["evaluations_list"]
    idx = [e["index"] for e in ev if e["objective"] is not None]
    J = [e["objective"] for e in ev if e["objective"] is not None]
    fig, ax = plt.subplots(figsize=(6, 3))
    if J:
        ax.plot(idx, J, ".", color="#999999", ms=3, label="evaluation")
        ax.plot(idx, np.minimum.accumulate(J), color="#d62828", label="best so far")
        ax.axhline(0.0, color="black", lw=0.6)
        ax.set_yscale("symlog", linthresh=1.0)
    ax.set_xlabel("evaluation")
    ax.set_ylabel("objective J")
    if J:
        ax.legend(fontsize=7)
    fig.tight_layout()
    _savefig(fig, out / "progress.png")
    plt.close(fig)
    order = sorted(range(len(dims)), key=lambda k: -doc["search"][k]["influence"])[:2]
    has_map = len(order) == 2
    if has_map:
        a, b = order
        pts = [e for e in ev if e["objective"] is not None]
        fig, ax = plt.subplots(figsize=(5, 4))
        if pts:
            xa = [e["point"].get(dims[a].name, np.nan) for e in pts]
            xb = [e["point"].get(dims[b].name, np.nan) for e in pts]
            sc_ = ax.scatter(xa, xb, c=[max(min(e["objective"], 50.0), -5.0) for e in pts], cmap="viridis", s=12)
            fig.colorbar(sc_, ax=ax, label="objective J (clipped to [-5, 50])")
        bad = [e for e in ev if e["outcome"] in ("invalid", "faulted")]
        if bad:
            ax.scatter([e["point"].get(dims[a].name) for e in bad], [e["point"].get(dims[b].name) for e in bad],
                       marker="x", color="grey", s=14, label="invalid / faulted")
        cx = [e for e in ev if e["outcome"] == "counterexample"]
        if cx:
            ax.scatter([e["point"].get(dims[a].name) for e in cx], [e["point"].get(dims[b].name) for e in cx],
                       marker="*", color="#d62828", s=40, label="counterexample")
        ax.set_xlabel(f"{dims[a].name} [{dims[a].unit}]")
        ax.set_ylabel(f"{dims[b].name} [{dims[b].unit}]")
        if bad or cx:
            ax.legend(fontsize=7)
        fig.tight_layout()
        _savefig(fig, out / "map.png")
        plt.close(fig)
    esc = html.escape
    best = doc["best"]
    rows = "".join(
        f"<tr><td>{esc(c['id'])}</td><td>{c['size']}</td><td>{esc('; '.join(c['mode']))}</td>"
        f"<td>{c['objective']:.4g}</td><td><code>{esc(c['replay'])}</code></td></tr>" for c in doc["clusters"])
    plots = "".join(f"<h3>{esc(c['id'])}</h3><p>{esc(' '.join(c['explanation'].values()))}</p>"
                    + (f"<img src='{esc(c['plot'])}'>" if c.get("plot") else "") for c in doc["clusters"])
    scales = "".join(f"<tr><td>{esc(k)}</td><td>{v:.4g}</td></tr>" for k, v in doc["objective"]["scales"].items())
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>falsify {esc(doc['scenario'])}</title>
<style>body{{font-family:sans-serif;max-width:1000px;margin:1em auto}}td,th{{border:1px solid #ccc;padding:2px 6px;font-size:13px}}
table{{border-collapse:collapse}}code{{font-size:11px}}</style></head><body>
<h1>tscbench falsify: {esc(doc['scenario'])}</h1>
<p>controller <code>{esc(doc['controller'])}</code>, role {esc(str(doc['role']))}, charts {esc(', '.join(doc['charts']))};
method {esc(doc['method'])} ({esc(doc['optimiser'])}), seed {doc['seed']}, budget {doc['budget']}.</p>
<p><b>{len(doc['clusters'])} distinct counterexample(s)</b> from {doc['counterexample_evaluations']} violating evaluations;
{doc['evaluations']} evaluations ({doc['valid']} valid, {doc['invalid']} invalid, {doc['faulted']} faulted);
first counterexample at evaluation {doc['first_counterexample']}; best objective
{'-' if best is None else f"{best['objective']:.4g} ({esc(str(best['term']))})"}.</p>
<h2>Progress</h2><img src="progress.png">
<h2>Robustness map</h2>{'<img src="map.png"><p>the two searched parameters whose rank correlation with J is largest</p>' if has_map else '<p>(one searched parameter)</p>'}
<h2>Counterexamples</h2><table><tr><th>id</th><th>found</th><th>how it fails</th><th>J</th><th>replay</th></tr>{rows}</table>
{plots}
<h2>Objective</h2><p>{esc(doc['objective']['definition'])}</p><table><tr><th>term</th><th>scale</th></tr>{scales}</table>
</body></html>
"""
    atomic_write(out / "falsify.html", page.encode())


def print_result(doc: dict, out: Path) -> None:
    best = doc["best"]
    rob = ", ".join(f"{c} {v:.4g}" for c, v in doc["best_robustness"].items() if v is not None)
    if doc["clusters"]:
        print(f"falsify: {len(doc['clusters'])} distinct counterexample(s) ({doc['counterexample_evaluations']} violating"
              f" evaluations of {doc['evaluations']}; first at evaluation {doc['first_counterexample']})")
        for c in doc["clusters"][:10]:
            print(f"  {c['id']} (found {c['size']}x): {'; '.join(c['mode'])}")
            for s in c["explanation"].values():
                if s:
                    print(f"    {s}")
            print(f"    replay: {c['replay']}")
    else:
        print(f"falsify: no counterexample in {doc['evaluations']} evaluations ({doc['valid']} valid, {doc['invalid']} invalid,"
              f" {doc['faulted']} faulted); best objective "
              + ("-" if best is None else f"{best['objective']:.4g} ({best['term']})") + f"; best robustness {rob or '-'}")
    print(f"output: {out / 'falsify.json'} and {out / 'falsify.html'}")
