"""Re-record the golden outputs under ``tests/golden/`` (``tests/golden_outputs.py`` says what they pin).

    .venv/bin/python scripts/record_golden.py                  # everything
    .venv/bin/python scripts/record_golden.py --only linform   # or: --only reward_engine

Run it only when a change of these bits is meant (the tests compare against the files bit for bit);
it prints, per file, whether the recording changed it.
"""

from __future__ import annotations

import argparse
import importlib.util
import io
import json
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _golden_module():
    spec = importlib.util.spec_from_file_location("golden_outputs", ROOT / "tests" / "golden_outputs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _write(path: Path, data: bytes) -> None:
    old = path.read_bytes() if path.exists() else None
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    print(f"{path.relative_to(ROOT)}: {'unchanged' if old == data else 'new' if old is None else 'CHANGED'}")


def record_reward_engine(g) -> None:
    for case in g.REWARD_CASES:
        scenario, config, decisions = g.case_config(case)
        rewards = g.drive_rewards(config, scenario, decisions=decisions)
        buf = io.BytesIO()
        np.savez_compressed(buf, rewards=rewards)
        old = g.reward_file(case)
        if old.exists() and np.array_equal(np.load(old)["rewards"], rewards):
            print(f"{old.relative_to(ROOT)}: unchanged")  # (npz bytes carry no meaning beyond the array)
            continue
        _write(old, buf.getvalue())


def record_linform(g) -> None:
    _write(g.LINFORM, (json.dumps(g.linform_digests(), indent=0) + "\n").encode())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=("reward_engine", "linform"), help="one of the two (default: both)")
    args = ap.parse_args()
    g = _golden_module()
    if args.only in (None, "linform"):
        record_linform(g)
    if args.only in (None, "reward_engine"):
        record_reward_engine(g)


if __name__ == "__main__":
    main()
