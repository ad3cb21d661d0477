"""Every shipped checkpoint loads with torch.load(weights_only=True) and reproduces its figures."""

from __future__ import annotations

import pytest

pytest.importorskip("torch")

from agents.policy import NumpyPolicy, read_meta  # noqa: E402
from agents.shipped import shipped, smoke_check  # noqa: E402

CHECKPOINTS = shipped()


def test_the_overtaking_agent_and_the_zipper_trio_are_shipped():
    names = {(p.parent.name, p.name) for p in CHECKPOINTS}
    assert {("overtaking_v0", "ego"), ("overtaking_oncoming_v0", "ego"), ("zipper_v1", "a"), ("zipper_v1", "b"),
            ("zipper_v1", "c")} <= names
    for folder in CHECKPOINTS:  # every shipped figure is a measured one: 200 held-out test episodes
        final = read_meta(folder).evaluation["final"]
        assert final["episodes"] == 200 and 0.0 <= final["success_rate"] <= 1.0


@pytest.mark.parametrize("folder", CHECKPOINTS, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_checkpoint_reproduces_its_smoke_figure(folder):
    meta = read_meta(folder)
    assert (folder / "policy.pt").stat().st_size < 1_000_000  # small enough to live in the repo
    NumpyPolicy.load(folder)
    smoke = meta.evaluation["smoke"]
    again = smoke_check(folder, smoke["episodes"])
    assert again == smoke
    final = meta.evaluation["final"]["success_rate"]
    # the first few test seeds are a subsample of the 200 of the final figure
    assert abs(again["success_rate"] - final) <= 0.35


def test_shipped_numpy_twins_equal_the_torch_weights(tmp_path):
    """Every shipped checkpoint carries policy.npz (the bench then loads it without torch): the same
    float64 weights as torch.load of its policy.pt, bit for bit; a stale or broken twin is ignored."""
    import shutil
    from pathlib import Path

    import numpy as np
    import torch

    from agents.policy import load_state_dict, read_numpy_twin, write_numpy_twin

    root = Path(__file__).resolve().parents[1] / "agents" / "checkpoints"
    folders = sorted(p.parent for p in root.glob("*/*/policy.pt"))
    assert folders
    for folder in folders:
        twin = read_numpy_twin(folder)
        assert twin is not None, f"{folder}: no current policy.npz (scripts/ship_checkpoints.py writes it)"
        ref = {k: v.numpy().astype(np.float64) for k, v in torch.load(folder / "policy.pt", weights_only=True).items()}
        assert sorted(twin) == sorted(ref)
        assert all(twin[k].tobytes() == ref[k].tobytes() and twin[k].shape == ref[k].shape for k in ref)
    copy = tmp_path / "ckpt"
    shutil.copytree(folders[0], copy)
    sd = torch.load(copy / "policy.pt", weights_only=True)
    torch.save({k: v + 1.0 for k, v in sd.items()}, copy / "policy.pt")  # retrained: the twin is stale
    assert read_numpy_twin(copy) is None
    assert all(np.array_equal(v, (sd[k] + 1.0).numpy().astype(np.float64)) for k, v in load_state_dict(copy).items())
    write_numpy_twin(copy)
    assert read_numpy_twin(copy) is not None
    (copy / "policy.npz").write_bytes(b"not a zip")
    assert read_numpy_twin(copy) is None
