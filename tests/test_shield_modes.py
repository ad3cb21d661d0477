"""How a run deploys checkpoint traffic's shield: as ``meta.json`` declares it (default), never
(``--no-shield``) or always (``--shield``), in :func:`agents.shield.deployed`, the bench's
``EpisodeRunner``, ``tscbench stress`` and ``tscbench run``."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from agents.policy import NumpyPolicy
from agents.policy_drivers import PolicyDriver
from agents.shield import ShieldedDriver, deployed
from bench.config import BenchConfig, BenchError
from bench.run import EpisodeRunner
from tscbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "agents" / "checkpoints" / "zipper_v1"


def _undeclared(tmp_path: Path) -> Path:
    """The shipped A and C, with the shield's declaration removed (as a training run writes them)."""
    out = tmp_path / "undeclared"
    for r in ("a", "c"):
        shutil.copytree(SHIPPED / r, out / r)
        meta = json.loads((out / r / "meta.json").read_text())
        meta["config"].pop("deployment", None)
        (out / r / "meta.json").write_text(json.dumps(meta))
    return out


def test_deployed_follows_the_mode(tmp_path):
    declared = NumpyPolicy.load(SHIPPED / "c")
    plain = NumpyPolicy.load(_undeclared(tmp_path) / "c")
    for pol, mode, shielded in ((declared, "declared", True), (declared, "off", False), (declared, "rss", True),
                                (plain, "declared", False), (plain, "off", False), (plain, "rss", True)):
        drv, name = deployed(PolicyDriver(pol, "p"), pol.meta, mode)
        assert isinstance(drv, ShieldedDriver) is shielded, (mode, shielded)
        assert name == ("rss" if shielded else None)
        if shielded:
            assert isinstance(drv.driver, PolicyDriver)
    with pytest.raises(ValueError, match="unknown shield mode 'on'"):
        deployed(PolicyDriver(plain, "p"), plain.meta, "on")


def test_the_runner_deploys_the_traffic_by_mode(tmp_path):
    undeclared = str(_undeclared(tmp_path))
    for agents, mode, shielded in ((None, "declared", True), (None, "off", False),
                                   (undeclared, "declared", False), (undeclared, "rss", True)):
        runner = EpisodeRunner(BenchConfig("zipper_v1", "builtin:compliant", episodes=1, agents=agents, shield=mode))
        try:
            for r in ("a", "c"):
                assert isinstance(runner.drivers[r], ShieldedDriver) is shielded, (agents, mode, r)
        finally:
            runner.close()
    with pytest.raises(BenchError, match="unknown"):
        EpisodeRunner(BenchConfig("zipper_v1", "builtin:compliant", shield="sometimes"))
    with pytest.raises(BenchError, match="apply to checkpoint traffic"):
        EpisodeRunner(BenchConfig("zipper_v1", "builtin:compliant", agents="builtin", shield="off"))


def test_stress_and_run_cli_take_the_shield_flags(tmp_path, capsys):
    base = ["stress", "zipper_v1", "--episodes", "1", "--seed", "11", "--behaviour", "brake3_twice", "--quiet"]
    docs = {}
    for flag in ("", "--no-shield"):
        out = tmp_path / (flag or "declared")
        main(base + ["--out", str(out)] + ([flag] if flag else []))
        docs[flag] = json.loads((out / "stress.json").read_text())
    assert docs[""]["meta"]["shield"] == "declared" and docs["--no-shield"]["meta"]["shield"] == "off"
    for r in ("a", "c"):
        assert docs[""]["meta"]["traffic"][r].endswith("+shield:rss")
        assert "shield" not in docs["--no-shield"]["meta"]["traffic"][r]
    capsys.readouterr()
    assert main(base + ["--out", str(tmp_path / "x"), "--shield", "--no-shield"]) == 2  # they exclude each other
    assert "not allowed with argument" in capsys.readouterr().err
    assert main(base + ["--out", str(tmp_path / "y"), "--agents", "builtin", "--shield"]) == 2
    assert "apply to checkpoint traffic" in capsys.readouterr().err

    out = tmp_path / "run"
    main(["run", "zipper_v1", "--controller", "builtin:compliant", "--episodes", "1", "--seed", "11",
          "--agents", str(_undeclared(tmp_path)), "--shield", "--out", str(out), "--quiet"])
    report = json.loads((out / "report.json").read_text())
    assert report["meta"]["shield"] == "rss"


def test_standstill_gap_keeps_a_follower_off_a_standing_car():
    import numpy as np

    import scenarios
    from scenarios.follower import rss_brake

    gap, v, vl = np.array([1.0, 2.2, 2.5, 30.0]), np.zeros(4), np.zeros(4)
    acc, hit = rss_brake(gap, v, vl, np.full(4, 1.0))
    assert hit.tolist() == [False] * 4 and acc.tolist() == [1.0] * 4  # RSS alone: 0.375 m at a stand
    acc, hit = rss_brake(gap, v, vl, np.full(4, 1.0), standstill_gap=2.0)
    assert hit.tolist() == [True, True, False, False] and acc.tolist() == [-4.0, -4.0, 1.0, 1.0]

    class Gas:
        def act_batch(self, world, role):
            return np.tile([1.0, 0.0], (len(world.t), 1))

    sc = scenarios.get("zipper_v1")
    core = scenarios.ScenarioCore(sc, 2, sc.params_cls(), external=("a", "b"), drivers={"c": "compliant"})
    core.reset(seed=0)
    core._buf[:, :4, core.role_index["b"]] = [[55.7, -2.0, 0.0, 0.0], [57.5, -2.0, 0.0, 0.0]]  # gaps 1.2, 3.0 m
    core._buf[:, :4, core.role_index["c"]] = [[50.0, -2.0, 0.0, 0.0], [50.0, -2.0, 0.0, 0.0]]
    assert ShieldedDriver(Gas()).act_batch(core, "c")[:, 0].tolist() == [1.0, 1.0]
    sh = ShieldedDriver(Gas(), standstill_gap=2.0)
    assert sh.act_batch(core, "c")[:, 0].tolist() == [-4.0, 1.0] and sh.interventions == 1
    with pytest.raises(ValueError, match="finite number >= 0"):
        ShieldedDriver(Gas(), standstill_gap=-1.0)


def test_the_standstill_gap_is_declared_in_the_checkpoint(tmp_path):
    from agents.shield import standstill_gap_of

    ck = _undeclared(tmp_path)
    path = ck / "c" / "meta.json"
    meta = json.loads(path.read_text())
    for dep, gap, err in (({"shield": "rss", "standstill_gap": 2.0}, 2.0, None),
                          ({"shield": "rss"}, 0.0, None),
                          ({"shield": "rss", "standstill_gap": -1}, None, "finite number >= 0"),
                          ({"shield": "rss", "standstill_gap": "2"}, None, "finite number >= 0"),
                          ({"standstill_gap": 2.0}, None, "without a shield"),
                          ({"shield": "rss", "gap": 2.0}, None, "unknown key")):
        meta["config"]["deployment"] = dep
        path.write_text(json.dumps(meta))
        pol = NumpyPolicy.load(ck / "c")
        if err:
            with pytest.raises(ValueError, match=err):
                deployed(PolicyDriver(pol, "p"), pol.meta)
            continue
        drv, name = deployed(PolicyDriver(pol, "p"), pol.meta)
        assert standstill_gap_of(pol.meta) == gap == drv.standstill_gap
        assert name == ("rss(gap 2 m)" if gap else "rss")
        drv, _ = deployed(PolicyDriver(pol, "p"), pol.meta, "rss")  # forced: the declared gap too
        assert drv.standstill_gap == gap
