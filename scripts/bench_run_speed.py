"""``tscbench run`` from process start to the written report: sim-s per CPU-s and each part's share.

Run: ``python scripts/bench_run_speed.py [--episodes 4] [--tree DIR] [--case builtin --case exec]``.
Each case is one ``tscbench run zipper_v1 --workers 1 --quiet`` in a fresh process (its
``tscbench.cli.main``, so start-up, the episodes, the offline checks and the report are all in). A
sampling profiler on the process's CPU clock (``SIGPROF`` every millisecond of CPU time) charges
each sample to the innermost of the bench's entry points on the stack (its part):

- ``start-up``: imports, planning, the charts' compilation, the checkpoints' load: everything before
  the first episode (plus the interpreter's own start, read from the process's CPU clock);
- ``sim step``: the core's single-world step apart from the parts below (dynamics, the lean sample:
  footprints, atoms, letters, observations);
- ``monitors``: the online monitor bank (:class:`tsc_core.semantics.bank.MonitorBank` step / replay);
- ``reward terms``: the core's named terms and the bench's per-episode sums;
- ``policy inference``: the traffic's trained policies (:class:`agents.policy.NumpyPolicy`);
- ``shield``: the RSS shield around them (its leader search);
- ``traffic scripts``: scripted traffic drivers (``--agents builtin``);
- ``controller``: the controller under test as the bench calls it (in process: its code; ``exec:``:
  the bench's side of the pipe, encoding, writing, waiting, reading, decoding);
- ``episode loop``: the rest of :meth:`bench.run.EpisodeRunner.run` (the info dict, the records);
- ``offline checks``: :meth:`bench.run.EpisodeRunner.finish` (verdicts, explanations, validity);
- ``report``: ``report.json`` / ``report.html``, the journal, the summary;
- ``controller process``: the ``exec:`` program's own CPU time (a child process; on a second core).

``--timers`` splits the profiled runs by exclusive CPU timers on the same entry points instead (each
call's CPU time less that of the hooked calls inside it; the episode loop is then the rest): the kernel
ticks the sampler every 4-8 ms, which under-samples the short bursts of a loop that waits on a pipe.
The sampling costs a little itself, so the rate is also measured without it (the ``bare`` rows,
the same command). Rates are simulated seconds
(the episodes' ``duration`` in ``report.json``) per CPU second of the bench process alone and of
the bench plus its controller process; the machine this was written on is shared by several
users, so wall rates are printed but the CPU ones are the ones to compare. In the same invocation,
the "physical limit": the bare B = 1 core stepped by its scripted drivers in this process (no
controller, no records, no report). ``--tree DIR`` runs the same cases with another checkout's
code (e.g. the tree before a change, with its own ``.venv``), alternating with this one, so the
before / after ratio is taken under the same load.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = "exec:python examples/zipper_b_controller.py"
CASES = {
    "builtin": ["--controller", "builtin:compliant"],
    "builtin-scripted": ["--controller", "builtin:compliant", "--agents", "builtin"],
    "exec": ["--controller", EXAMPLE],
    "exec-scripted": ["--controller", EXAMPLE, "--agents", "builtin"],
}
PARTS = ["start-up", "sim step", "monitors", "reward terms", "policy inference", "shield", "traffic scripts",
         "controller", "episode loop", "offline checks", "report", "other"]

# (module, class or None, attribute, part): the entry points charged to a part (where they exist)
HOOKS = [
    ("scenarios.single_world", "SingleWorld", "_step_one", "sim step"),
    ("scenarios.base", "ScenarioCore", "step", "sim step"),
    ("tsc_core.semantics.bank", "MonitorBank", "step", "monitors"),
    ("tsc_core.semantics.bank", "MonitorBank", "advance_one", "monitors"),
    ("scenarios.reward_terms", "RewardTerms", "compute_one", "reward terms"),
    ("bench.reward", "EpisodeReturns", "add", "reward terms"),
    ("agents.policy", "NumpyPolicy", "act_one", "policy inference"),
    ("agents.policy", "NumpyPolicy", "act", "policy inference"),
    ("agents.policy", "StackedPolicy", "act", "policy inference"),
    ("agents.shield", "ShieldedDriver", "act_one", "shield"),
    ("agents.shield", "ShieldedDriver", "act_batch", "shield"),
    ("scenarios.zipper.drivers", "ZipperA", "act_batch", "traffic scripts"),
    ("scenarios.zipper.drivers", "ZipperC", "act_batch", "traffic scripts"),
    ("scenarios.zipper.drivers", "ZipperA", "act_one", "traffic scripts"),
    ("scenarios.zipper.drivers", "ZipperC", "act_one", "traffic scripts"),
    ("scenarios.python_controller", "PythonController", "act", "controller"),
    ("scenarios.exec_controller", "ExecController", "act", "controller"),
    ("scenarios.exec_controller", "ExecController", "send_step", "controller"),
    ("scenarios.exec_controller", "ExecController", "read_step", "controller"),
    ("scenarios.exec_controller", "ExecController", "reset", "controller"),
    ("scenarios.exec_controller", "ExecController", "start", "controller"),
    ("scenarios.exec_controller", "ExecController", "end", "controller"),
    ("scenarios.exec_controller", "ExecController", "close", "controller"),
    ("bench.run", "EpisodeRunner", "run", "episode loop"),
    ("bench.run", "EpisodeRunner", "finish", "offline checks"),
    ("bench.report.episode", None, "episode_to_json", "report"),
    ("bench.report.stream", "EpisodeJournal", "add", "report"),
    ("bench.report.stream", "EpisodeJournal", "close", "report"),
    ("bench.report.document", None, "write_report", "report"),
    ("bench.report.summary", None, "summarize", "report"),
    ("bench.report.text", None, "format_summary_table", "report"),
]


# ---------------------------------------------------------------------------------------------
# The worker: one run in this (fresh) process


def _hooked(mod: str, cls: str | None, attr: str):
    """The object that holds a hooked function and the function itself ((None, None) where the module
    of this tree does not have it)."""
    import importlib

    try:
        m = importlib.import_module(mod)
    except ImportError:
        return None, None
    owner = getattr(m, cls, None) if cls else m
    return owner, (vars(owner).get(attr) if owner is not None else None)


def _sampler(counts: dict, first: list):
    """Start a CPU-time sampling profiler (``SIGPROF`` every millisecond of this process's CPU time):
    each sample goes to the innermost hooked function on the stack (its part), else to ``start-up``
    before the first episode and ``other`` after it. Returns the function that stops it."""
    import signal

    codes = {}
    for mod, cls, attr, part in HOOKS:
        _, fn = _hooked(mod, cls, attr)
        code = getattr(fn, "__code__", None)
        if code is not None:
            codes[code] = part

    def handler(signum, frame):
        f = frame
        while f is not None:
            part = codes.get(f.f_code)
            if part is not None:
                break
            f = f.f_back
        else:
            part = "other" if first else "start-up"
        counts[part] += 1

    signal.signal(signal.SIGPROF, handler)
    signal.setitimer(signal.ITIMER_PROF, 0.001, 0.001)

    def stop():
        signal.setitimer(signal.ITIMER_PROF, 0.0, 0.0)
    return stop


def _timers(acc: dict, first: list):
    """Exclusive CPU timers on the hooked entry points (``--timers``): each call's process CPU time,
    less that of the hooked calls inside it, goes to its part, from the first episode on. Unlike the
    sampler this sees the short CPU bursts of a loop that waits on a pipe at every step (the kernel
    charges a sampling timer's ticks to whatever runs at the tick, so those bursts are under-sampled
    next to long ones such as the report); each timed call costs about 1 us itself."""

    clock = time.process_time
    stack: list = []

    def wrap(fn, part):
        def timed(*a, **k):
            if not first:
                return fn(*a, **k)
            t0 = clock()
            stack.append(0.0)
            try:
                return fn(*a, **k)
            finally:
                dt = clock() - t0
                acc[part] += dt - stack.pop()
                if stack:
                    stack[-1] += dt
        return timed

    for mod, cls, attr, part in HOOKS:
        if part == "episode loop":  # the rest of the episodes' time (a generator in lockstep runs)
            continue
        owner, fn = _hooked(mod, cls, attr)
        if callable(fn):
            setattr(owner, attr, wrap(fn, part))


def worker(argv: list[str], parts: bool, timers: bool = False) -> None:
    """``tscbench run ARGV`` here; prints one JSON line of its times (and, with ``parts``, the CPU
    samples per part)."""
    t_start = time.perf_counter()
    cpu_start = time.process_time()  # the interpreter's start, before this line
    counts = dict.fromkeys(PARTS, 0)
    first: list = []
    stop = _sampler(counts, first) if parts and not timers else None
    timed = dict.fromkeys(PARTS, 0.0)
    if timers:
        _timers(timed, first)
    import bench.run as br

    for name in ("run", "episode"):  # (episode: the generator a lockstep run steps; run calls it)
        orig = vars(br.EpisodeRunner).get(name)
        if orig is None:
            continue

        def marked(self, *a, _orig=orig, **k):
            if not first:
                first.append((time.process_time(), time.perf_counter()))
            return _orig(self, *a, **k)
        setattr(br.EpisodeRunner, name, marked)
    from tscbench.cli import main

    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    if stop:
        stop()
    ru, ch = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = ru.ru_utime + ru.ru_stime
    acc = None
    if timers:  # the timed parts; start-up: the CPU time to the first episode; the rest: the episode loop
        acc = dict(timed)
        acc["start-up"] = first[0][0] if first else cpu
        acc["episode loop"] = cpu - sum(acc.values())
    elif parts:  # the sampled CPU time split by the samples' shares, plus the interpreter's start
        n = max(sum(counts.values()), 1)
        acc = {p: (cpu - cpu_start) * c / n for p, c in counts.items()}
        acc["start-up"] += cpu_start
    out = {"rc": rc, "cpu": cpu, "kids": ch.ru_utime + ch.ru_stime, "samples": sum(counts.values()),
           "wall_in": time.perf_counter() - t_start, "parts": acc,
           "first_cpu": first[0][0] if first else None, "first_wall_in": first[0][1] - t_start if first else None}
    sys.stdout.flush()
    print("BENCH_RUN_SPEED " + json.dumps(out), flush=True)


_WORKER = "import runpy, sys; sys.argv = sys.argv[1:]; runpy.run_path({path!r}, run_name='__worker__')"


def _env(tree: Path, pycache: Path | None) -> dict:
    """The run's environment: with ``pycache``, byte code cached there (as an installed tscbench has it)."""
    env = dict(os.environ)
    if pycache is not None:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(pycache / tree.name)
    return env


def run_case(tree: Path, case: str, episodes: int, parts: bool, extra: list[str], pycache: Path | None = None,
             timers: bool = False) -> dict:
    out = Path(tempfile.mkdtemp(prefix="bench_run_speed_"))
    py = tree / ".venv" / "bin" / "python"
    argv = ["run", "zipper_v1", *CASES[case], "--workers", "1", "--episodes", str(episodes), "--out", str(out / "r"),
            "--quiet", *extra]
    # -c: the tree (the working folder) comes first on the path, so its own packages are imported
    cmd = [str(py), "-c", _WORKER.format(path=str(Path(__file__).resolve())), "--", ("timers" if timers else "parts") if parts else "bare", *argv]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=tree, capture_output=True, text=True, env=_env(tree, pycache))
    wall = time.perf_counter() - t0
    try:
        line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("BENCH_RUN_SPEED ")), None)
        if line is None or proc.returncode not in (0, 1):
            raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr[-3000:]}")
        res = json.loads(line.split(" ", 1)[1])
        doc = json.loads((out / "r" / "report.json").read_text())
    finally:
        shutil.rmtree(out, ignore_errors=True)
    res["wall"] = wall
    res["sim"] = sum(e["duration"] for e in doc["episodes"])
    return res


def physical_limit(episodes: int) -> tuple[float, float]:
    """(sim-s per CPU-s, per wall-s) of the bare B = 1 zipper core stepped by its scripted drivers."""
    import scenarios
    from scenarios.registry import get

    sc = get("zipper_v1")
    core = scenarios.ScenarioCore(sc, 1, drivers={r: d["compliant"] for r, d in sc.drivers.items()})
    sim = 0.0
    c0, w0 = time.process_time(), time.perf_counter()
    for k in range(episodes):
        core.reset(seed=k)
        while True:
            term, trunc = core.step_world(None)
            if term or trunc:
                break
        sim += float(core.t[0])
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    return sim / cpu, sim / wall


def _s(seconds: float | None) -> str:
    return "-" if seconds is None else f"{seconds:.2f} s"  # (None: a run whose episodes the marks did not see)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=4, help="episodes per run (default: 4; 40 s each)")
    ap.add_argument("--case", action="append", choices=sorted(CASES), help="only these cases (default: builtin, exec)")
    ap.add_argument("--tree", action="append", default=[], metavar="DIR",
                    help="also run the cases with this checkout's code (its .venv), alternating")
    ap.add_argument("--rounds", type=int, default=1, help="runs per case and tree, alternating (default: 1)")
    ap.add_argument("--no-parts", action="store_true", help="only the runs without the sampling profiler")
    ap.add_argument("--no-pycache", action="store_true",
                    help="keep this environment's byte-code setting (default: byte code cached in a temporary folder,"
                         " as an installed tscbench has it, after one warm-up run per tree)")
    ap.add_argument("--timers", action="store_true",
                    help="split the profiled runs' CPU time by exclusive timers on the entry points instead of the"
                         " sampler (the episode loop is then the rest of the episodes' time)")
    ap.add_argument("--extra", default="", help="extra arguments for every run, e.g. '--lockstep 8'")
    args = ap.parse_args()
    trees = [("this tree", ROOT)] + [(t, Path(t).resolve()) for t in args.tree]
    cases = args.case or ["builtin", "exec"]
    pycache = None if args.no_pycache else Path(tempfile.mkdtemp(prefix="bench_run_speed_pyc_"))
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    try:
        if pycache is not None:
            for _, tree in trees:  # writes the byte code
                run_case(tree, cases[0], 1, False, args.extra.split(), pycache)
        lim_cpu, lim_wall = physical_limit(2)
        print(f"physical limit (bare B=1 zipper core, scripted drivers, this process): {lim_cpu:.1f} sim-s per CPU-s,"
              f" {lim_wall:.1f} per wall-s")
        rows = []
        for case in cases:
            for _ in range(args.rounds):
                for name, tree in trees:
                    for parts in ([False] if args.no_parts else [False, True]):
                        r = run_case(tree, case, args.episodes, parts, args.extra.split(), pycache, args.timers)
                        rows.append((case, name, parts, r))
                        cpu = r["cpu"] + r["kids"]
                        print(f"{case:16s} {name[-16:]:16s} {'parts' if parts else 'bare':5s} sim {r['sim']:5.0f} s"
                              f"  bench CPU {r['cpu']:6.2f} s  +controller {r['kids']:5.2f} s  wall {r['wall']:6.1f} s"
                              f"  sim-s/CPU-s {r['sim'] / r['cpu']:6.1f} (bench) {r['sim'] / cpu:6.1f} (all)"
                              f"  sim-s/wall-s {r['sim'] / r['wall']:6.1f}  first episode at CPU {_s(r['first_cpu'])}"
                              f"  load {os.getloadavg()[0]:.1f}", flush=True)
    finally:
        if pycache is not None:
            shutil.rmtree(pycache, ignore_errors=True)
    print()
    for case in cases:
        for parts in (False, True):
            tot = {}
            for c, name, p, r in rows:
                if c == case and p == parts:
                    t = tot.setdefault(name, {"sim": 0.0, "cpu": 0.0, "kids": 0.0, "first": [], "parts": dict.fromkeys(PARTS, 0.0)})
                    t["sim"] += r["sim"]
                    t["cpu"] += r["cpu"]
                    t["kids"] += r["kids"]
                    t["first"].append(r["first_cpu"])
                    for k, v in (r["parts"] or {}).items():
                        t["parts"][k] += v
            if not tot:
                continue
            names = list(tot)
            base = tot[names[-1]]
            if not parts:
                print(f"{case}, without the profiler: sim-s per CPU-s (bench + controller process), CPU-s to the first episode")
                for n in names:
                    t = tot[n]
                    rate, rate0 = t["sim"] / (t["cpu"] + t["kids"]), base["sim"] / (base["cpu"] + base["kids"])
                    print(f"  {n[-22:]:22s} {rate:6.1f} sim-s/CPU-s ({t['sim'] / t['cpu']:6.1f} bench alone)"
                          f"  x {names[-1][-16:]}: {rate / rate0:5.2f}  first episode at CPU"
                          f" {_s(min((f for f in t['first'] if f is not None), default=None))} (best)")
                continue
            print(f"{case}: CPU seconds per part (share of the bench's and the controller's CPU time)")
            print(f"  {'part':20s}" + "".join(f" {n[-22:]:>22s}" for n in names))
            for p in [*PARTS, "controller process"]:
                cells = []
                for n in names:
                    t = tot[n]
                    v = t["kids"] if p == "controller process" else t["parts"][p]
                    cells.append(f" {v:8.2f} s {100 * v / (t['cpu'] + t['kids']):9.1f} %")
                print(f"  {p:20s}" + "".join(cells))
            cells = [f" {tot[n]['cpu'] + tot[n]['kids']:8.2f} s {tot[n]['sim'] / (tot[n]['cpu'] + tot[n]['kids']):5.1f} sim/CPU"
                     for n in names]
            print(f"  {'total':20s}" + "".join(cells))
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__worker__":
    worker(sys.argv[2:], sys.argv[1] in ("parts", "timers"), sys.argv[1] == "timers")
elif __name__ == "__main__":
    main()
