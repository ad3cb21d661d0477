"""Every shipped checkpoint loads with torch.load(weights_only=True) and reproduces its figures."""

from __future__ import annotations

import pytest

pytest.importorskip("torch")

from agents.policy import NumpyPolicy, read_meta  # noqa: E402
from agents.shipped import shipped, smoke_check  # noqa: E402

CHECKPOINTS = shipped()


def test_the_overtaking_agent_and_the_zipper_trio_are_shipped():
    names = {(p.parent.name, p.name) for p in CHECKPOINTS}
    assert {("overtaking_v0", "ego"), ("overtaking_oncoming_v0", "ego"), ("zipper_v0", "a"), ("zipper_v0", "b"),
            ("zipper_v0", "c")} <= names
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
