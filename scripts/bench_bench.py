"""Bench throughput: simulated seconds per wall-clock second of ``tscbench run``, next to the env's own.

Run: ``python scripts/bench_bench.py [--episodes 2] [--tree DIR ...]``. Each case is one
``tscbench run zipper_v1 --workers 1 --quiet`` in a fresh process, timed from process start to the
written report (the wall clock of the whole command, start-up and report included); its simulated
time is the sum of the episodes' ``duration`` in the written ``report.json``. Next to it, in the
same run, the PettingZoo env's own steps/s (``scripts/bench_env.py``'s zero-action loop) turned into
simulated seconds per wall second (steps/s times the decision period ``dt``): the ratio says which
share of the env's speed the bench keeps around it (1.0 = the bench costs nothing beyond the env
itself, including the controller under test and the traffic).

Cases: the controller under test ``builtin:compliant`` (in process) and the bundled
``exec:python examples/zipper_b_controller.py`` (a separate process over the line protocol), each
with scripted traffic (``--agents builtin``) and the shipped checkpoint traffic with its declared
shield. ``--tree DIR`` runs the same cases with another checkout's code (its ``.venv``, e.g.
``--tree /work/main`` for the tree before a change), alternating with this one, so before and after
are measured under the same load. "Per core": ``--workers 1``, one bench process; the CPU seconds of
the bench and its controller processes are printed too (sim-s per CPU-s), since an ``exec:``
controller runs on a second core while the bench waits for it; "x env CPU" compares the rates per
CPU second, which a loaded machine changes less than the wall rates. ``--lockstep K`` (repeatable)
runs this tree's cases with ``tscbench run --lockstep K`` (default: K = 1 and K = 8 or the default). Last, the time from starting
``tscbench run`` to the start of its first episode (``--startup N`` runs, median), with scripted
and with checkpoint traffic.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# bench.lockstep.DEFAULT_LOCKSTEP, read from the file (this script imports no bench code)
DEFAULT_LOCKSTEP = int(re.search(r"^DEFAULT_LOCKSTEP = (\d+)", (ROOT / "bench" / "lockstep.py").read_text(), re.M).group(1))

CONTROLLERS = {
    "builtin": "builtin:compliant",
    "exec": "exec:python examples/zipper_b_controller.py",
}
TRAFFIC = {"scripted": ["--agents", "builtin"], "checkpoint": []}


def env_sim_rate(seconds: float) -> tuple[float, float, float]:
    """(steps/s, sim-s per wall-s, sim-s per CPU-s) of the zipper_v1 PettingZoo env in this process."""
    from bench_env import bench_pettingzoo  # scripts/ is on the path: this file's folder

    import scenarios

    dt = float(scenarios.make_batched("zipper_v1", 1).dt)  # one decision [s]
    c0, w0 = time.process_time(), time.perf_counter()
    sps = bench_pettingzoo("zipper_v1", seconds)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    return sps, sps * dt, sps * dt * wall / max(cpu, 1e-9)


def run_case(tree: Path, controller: str, traffic: list[str], episodes: int, extra: list[str]) -> dict:
    """One ``tscbench run`` in a fresh process of ``tree``: wall, CPU and simulated seconds."""
    out = Path(tempfile.mkdtemp(prefix="bench_bench_"))
    py = tree / ".venv" / "bin" / "python"
    cmd = [str(py), "-m", "tscbench", "run", "zipper_v1", "--controller", controller, *traffic,
           "--workers", "1", "--episodes", str(episodes), "--out", str(out / "r"), "--quiet", *extra]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=tree, capture_output=True, text=True)  # -m: the tree's own packages come first
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        if proc.returncode not in (0, 1):
            raise RuntimeError(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr[-2000:]}")
        doc = json.loads((out / "r" / "report.json").read_text())
    finally:
        shutil.rmtree(out, ignore_errors=True)
    sim = sum(e["duration"] for e in doc["episodes"])
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall": wall, "cpu": cpu, "sim": sim, "episodes_wall": doc["run"].get("wall_s")}


_FIRST = """import os, sys, time
import bench.run as bench
def first(self, k):
    print("FIRST", time.time(), flush=True)
    os._exit(0)
bench.EpisodeRunner.run = first
from tscbench.cli import main
sys.exit(main(sys.argv[1:]))
"""


def time_to_first_episode(tree: Path, traffic: list[str]) -> float:
    """Seconds from starting ``tscbench run`` (builtin:compliant) to its first episode's start."""
    out = Path(tempfile.mkdtemp(prefix="bench_first_"))
    try:
        # -c: the working folder (the tree) comes first on the path, so its own packages are imported
        cmd = [str(tree / ".venv" / "bin" / "python"), "-c", _FIRST, "run", "zipper_v1", "--controller",
               "builtin:compliant", *traffic, "--episodes", "1", "--out", str(out / "r"), "--quiet"]
        t0 = time.time()
        proc = subprocess.run(cmd, cwd=tree, capture_output=True, text=True)
        line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("FIRST ")), None)
        if line is None:
            raise RuntimeError(f"no first episode: {proc.stderr[-2000:]}")
        return float(line.split()[1]) - t0
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=2, help="episodes per case (default: 2; 40 s each)")
    ap.add_argument("--seconds", type=float, default=2.0, help="measuring time of the env reference [s] (default: 2)")
    ap.add_argument("--tree", action="append", default=[], metavar="DIR",
                    help="also run the cases with this checkout's code (its .venv), alternating (e.g. /work/main)")
    ap.add_argument("--controller", action="append", choices=sorted(CONTROLLERS), help="only these controllers")
    ap.add_argument("--traffic", action="append", choices=sorted(TRAFFIC), help="only this traffic")
    ap.add_argument("--startup", type=int, default=3, metavar="N",
                    help="time to the first episode, N runs per tree and traffic (default: 3; 0: skip)")
    ap.add_argument("--lockstep", action="append", type=int, metavar="K",
                    help="run this tree's cases with --lockstep K (repeatable; default: 1 and max(the default K, 8))")
    ap.add_argument("--extra", default="", help="extra arguments for every run of this tree, e.g. '--plots all'")
    args = ap.parse_args()
    if args.episodes < 1 or args.seconds <= 0:
        ap.error("--episodes must be >= 1 and --seconds > 0")
    trees = [("this tree", ROOT, args.extra.split())] + [(str(t), Path(t).resolve(), []) for t in args.tree]
    print("load average " + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    sps, env_rate, env_cpu = env_sim_rate(args.seconds)
    print(f"env zipper_v1 PettingZoo: {sps:.0f} steps/s = {env_rate:.1f} sim-s per wall-s, {env_cpu:.1f} per CPU-s"
          " (zero actions, this process)")
    print(f"{'tree':12s} {'controller':8s} {'traffic':10s} {'K':>3s} {'wall s':>7s} {'CPU s':>6s} {'sim s':>6s}"
          f" {'sim-s/wall-s':>12s} {'sim-s/CPU-s':>11s} {'x env wall':>10s} {'x env CPU':>9s}")
    ks = args.lockstep or [1, max(DEFAULT_LOCKSTEP, 8)]
    for c in args.controller or list(CONTROLLERS):
        for tr in args.traffic or list(TRAFFIC):
            for name, tree, extra in trees:
                for k in ks if tree == ROOT else [1]:  # another tree may not know --lockstep
                    lock = ["--lockstep", str(k)] if tree == ROOT else []
                    r = run_case(tree, CONTROLLERS[c], TRAFFIC[tr], args.episodes, extra + lock)
                    rate, per_cpu = r["sim"] / r["wall"], r["sim"] / r["cpu"]
                    print(f"{name[-12:]:12s} {c:8s} {tr:10s} {k:3d} {r['wall']:7.2f} {r['cpu']:6.2f} {r['sim']:6.0f}"
                          f" {rate:12.1f} {per_cpu:11.1f} {rate / env_rate:10.3f} {per_cpu / env_cpu:9.3f}", flush=True)
    for tr in (args.traffic or list(TRAFFIC)) if args.startup else ():
        for name, tree, _ in trees:
            ts = sorted(time_to_first_episode(tree, TRAFFIC[tr]) for _ in range(args.startup))
            print(f"{name[-12:]:12s} time to the first episode, {tr} traffic: median {ts[len(ts) // 2]:.2f} s"
                  f" [{ts[0]:.2f}-{ts[-1]:.2f}] of {len(ts)}", flush=True)
    sps2, env_rate2, env_cpu2 = env_sim_rate(args.seconds)
    print(f"env zipper_v1 PettingZoo again: {sps2:.0f} steps/s = {env_rate2:.1f} sim-s per wall-s, {env_cpu2:.1f} per CPU-s")
    print("load average " + " ".join(f"{x:.2f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
