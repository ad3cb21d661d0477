"""``tscbench falsify --method adversarial`` (issue 22 item 4) end to end on a tiny budget, with the
committed adversarial traffic of examples/adversary_zipper_v1 (A and C trained with an
``:adversary`` reward term, experiments/recipes/adv.sh), and its usage errors."""

from __future__ import annotations

import json

from bench.falsify.adversary import adversary_terms
from tscbench.cli import main

ADV = "examples/adversary_zipper_v1"
SHORT = ["--param", "episode_time=4", "--param", "action_repeat=2"]


def test_the_committed_traffic_is_adversarial():
    terms = adversary_terms("zipper_v1", ADV)
    assert set(terms) == {"a", "c"} and all(t[0].startswith("zipper_rule") for t in terms.values())
    assert adversary_terms("zipper_v1", "agents/checkpoints/zipper_v1") == {}  # the shipped traffic is not


def test_adversarial_falsify_end_to_end(tmp_path, capsys):
    out = tmp_path / "f"
    status = main(["falsify", "zipper_v1", "--controller", "tests/falsify_controllers.py:CornerB", "--method",
                   "adversarial", "--agents", ADV, "--budget", "2", "--popsize", "2", *SHORT, "--seed", "0",
                   "--out", str(out), "--quiet"])
    doc = json.loads((out / "falsify.json").read_text())
    assert doc["method"] == "adversarial" and doc["agents"] == ADV and doc["evaluations"] == 2
    assert status == (1 if doc["counterexample_evaluations"] else (5 if doc["valid"] == 0 else 0))
    for r in doc["evaluations_list"]:  # the validity rules of every method: a spoiled episode is no counterexample
        assert r["outcome"] in ("compliant", "counterexample", "invalid")
        assert (r["outcome"] == "invalid") == bool(r["invalid_reasons"])
    # the same points as --method random with the same seed: only the traffic differs
    ref = tmp_path / "r"
    main(["falsify", "zipper_v1", "--controller", "tests/falsify_controllers.py:CornerB", "--method", "random",
          "--agents", ADV, "--budget", "2", "--popsize", "2", *SHORT, "--seed", "0", "--out", str(ref), "--quiet"])
    rdoc = json.loads((ref / "falsify.json").read_text())
    assert [r["point"] for r in rdoc["evaluations_list"]] == [r["point"] for r in doc["evaluations_list"]]
    assert [r["robustness"] for r in rdoc["evaluations_list"]] == [r["robustness"] for r in doc["evaluations_list"]]
    capsys.readouterr()


def test_adversarial_needs_adversarial_agents(tmp_path, capsys):
    base = ["falsify", "zipper_v1", "--controller", "builtin:compliant", "--method", "adversarial", "--budget", "2",
            "--out", str(tmp_path / "o"), "--quiet"]
    assert main(base) == 2
    assert "--method adversarial: give --agents DIR" in capsys.readouterr().err
    assert main(base + ["--agents", "builtin"]) == 2
    capsys.readouterr()
    assert main(base + ["--agents", "agents/checkpoints/zipper_v1"]) == 2
    assert "no checkpoint there was trained with an :adversary" in capsys.readouterr().err
    assert main(base + ["--agents", str(tmp_path / "nope")]) == 2
    assert not (tmp_path / "o" / "falsify.json").exists()
