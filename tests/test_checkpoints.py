"""Every shipped checkpoint loads with torch.load(weights_only=True) and reproduces its figures."""

from __future__ import annotations

import pytest

pytest.importorskip("torch")

from agents.policy import NumpyPolicy, read_meta  # noqa: E402
from agents.shipped import shipped, smoke_check  # noqa: E402

CHECKPOINTS = shipped()


def test_the_overtaking_agent_is_shipped():
    names = {(p.parent.name, p.name) for p in CHECKPOINTS}
    assert ("overtaking_v0", "ego") in names
    # zipper_v0 a and c: not shipped yet (the best run: 64 % success, target 95 %, see docs/results.md);
    # the bench then drives them with the scripted reactive drivers and says so in the report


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
