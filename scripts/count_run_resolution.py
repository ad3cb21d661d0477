"""How often one ``tscbench run`` resolves its configuration, per process (issue 23: a run resolved once).

Runs ``tscbench run SCENARIO --controller compliant --agents builtin --episodes 2 --workers W`` (by default) in
this process, with counters patched onto the scenario core's constructor
(:class:`scenarios.base.ScenarioCore`), the reward spec's resolution (:func:`bench.reward.reward_of`)
and the parameters' validation (``Params.from_kwargs``, every scenario's), and prints the counts of
the main process and of every worker process (spawned workers import this file as their main
module, so the same counters are installed there; each process writes its counts to a file in a
temporary folder named by its PID as they change).

    .venv/bin/python scripts/count_run_resolution.py [--workers 1 --workers 2] [--scenario zipper_v1] [--lockstep 2]

(the options controller and agents choose another run; agents ``shipped``: the shipped checkpoints)
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import tempfile
from pathlib import Path

ENV = "TSCBENCH_COUNT_DIR"
COUNTS = {"cores": 0, "reward_resolutions": 0, "param_validations": 0}


def _dump() -> None:
    folder = os.environ.get(ENV)
    if folder:
        (Path(folder) / f"{os.getpid()}.json").write_text(json.dumps(COUNTS))


def _counting(name: str, fn):
    def wrapped(*args, **kwargs):
        COUNTS[name] += 1
        _dump()
        return fn(*args, **kwargs)

    return wrapped


def install() -> None:
    """Count in this process (also run in every spawned worker: this module is its ``__mp_main__``)."""
    import bench.reward
    import scenarios.base
    from scenarios.declaration import Params

    real_init = scenarios.base.ScenarioCore.__init__
    scenarios.base.ScenarioCore.__init__ = _counting("cores", real_init)
    bench.reward.reward_of = _counting("reward_resolutions", bench.reward.reward_of)
    real = Params.from_kwargs.__func__
    Params.from_kwargs = classmethod(_counting("param_validations", real))


if os.environ.get(ENV):  # a spawned worker of the run below
    install()


def count(scenario: str, workers: int, controller: str = "compliant", agents: str | None = "builtin",
          lockstep: int = 1) -> dict:
    from tscbench.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "counts"
        folder.mkdir()
        os.environ[ENV] = str(folder)
        try:
            COUNTS.update(dict.fromkeys(COUNTS, 0))
            _dump()
            with contextlib.redirect_stdout(io.StringIO()):
                status = main(["run", scenario, "--controller", controller, *(["--agents", agents] if agents else []),
                               "--episodes", "2", "--workers", str(workers), "--lockstep", str(lockstep), "--out", str(Path(tmp) / "out"), "--quiet",
                               "--plots", "none"])
        finally:
            del os.environ[ENV]
        me = json.loads((folder / f"{os.getpid()}.json").read_text())
        others = [json.loads(p.read_text()) for p in sorted(folder.glob("*.json")) if p.stem != str(os.getpid())]
    return {"status": status, "main": me, "workers": others}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="zipper_v1")
    ap.add_argument("--workers", type=int, action="append", help="--workers of the run (repeatable; default: 1 and 2)")
    ap.add_argument("--controller", default="compliant", help="--controller of the run (default: compliant)")
    ap.add_argument("--agents", default="builtin",
                    help="--agents of the run; 'shipped' for none (the shipped checkpoints) (default: builtin)")
    ap.add_argument("--lockstep", type=int, default=1, help="--lockstep of the run (with --workers 1) (default: 1)")
    args = ap.parse_args()
    install()
    for w in args.workers or [1, 2]:
        res = count(args.scenario, w, args.controller, None if args.agents == "shipped" else args.agents,
                    args.lockstep if w == 1 else 1)
        lock = f" --lockstep {args.lockstep}" if w == 1 and args.lockstep > 1 else ""
        print(f"--workers {w}{lock} (exit status {res['status']}): main process {res['main']}")
        for i, c in enumerate(res["workers"]):
            print(f"  worker {i}: {c}")


if __name__ == "__main__":
    main()
