"""``tscbench train --obs-clip C`` (stop 40): the scaled observations are clipped to [-C, C] in the
training env, in the trainer's evaluations and wherever the checkpoint drives (``meta.json``
``obs_clip``: the numpy policy, its one-row path and the bench's stacked lockstep path). A meta
without the field reads and writes as before."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.policy import CheckpointError, CheckpointMeta, NumpyPolicy, read_meta
from bench.lockstep import stacked_act

ROOT = Path(__file__).resolve().parents[1]


def _policy(clip: float | None, n: int = 6, seed: int = 0) -> NumpyPolicy:
    rng = np.random.default_rng(seed)
    weights = {"0.weight": rng.normal(0, 0.5, (16, n)), "0.bias": rng.normal(0, 0.1, 16),
               "2.weight": rng.normal(0, 0.5, (4, 16)), "2.bias": rng.normal(0, 0.1, 4)}
    meta = CheckpointMeta(scenario="overtaking_v0", role="ego", observation_names=[f"o{i}" for i in range(n)],
                          action_low=[-6.0, -0.5], action_high=[3.0, 0.5], hidden=[16], obs_scale=[20.0] * n,
                          obs_clip=clip)
    return NumpyPolicy(meta, weights)


def test_every_forward_path_sees_the_clipped_observation():
    rng = np.random.default_rng(1)
    obs = rng.normal(0, 200.0, (64, 6))  # scaled: up to ~30 units, far beyond the clip
    clipped, plain = _policy(2.0), _policy(None)
    pre = np.clip(obs / 20.0, -2.0, 2.0) * 20.0  # the same observation, already inside the clip
    want = plain.act(pre)
    assert np.allclose(clipped.act(obs), want, rtol=0, atol=1e-12)
    assert not np.allclose(plain.act(obs), want, atol=1e-3)  # the clip changes what the network is fed
    assert np.array_equal(stacked_act(clipped, obs), np.stack([clipped.act(o[None])[0] for o in obs]))
    for o in obs[:16]:
        assert clipped.act_one(o[None].copy()) == tuple(clipped.act(o[None])[0].tolist())
    inside = rng.normal(0, 10.0, (8, 6))  # within the clip: bit for bit the unclipped network
    assert np.array_equal(clipped.act(inside), plain.act(inside))


def test_meta_without_a_clip_reads_and_writes_as_before(tmp_path):
    text = _policy(None).meta.to_json()
    assert "obs_clip" not in json.loads(text)
    assert json.loads(_policy(1.5).meta.to_json())["obs_clip"] == 1.5
    (tmp_path / "meta.json").write_text(_policy(1.5).meta.to_json())
    assert read_meta(tmp_path).obs_clip == 1.5


@pytest.mark.parametrize("bad", ['"3"', "-1", "0", "true", "[1]"])
def test_a_bad_clip_in_meta_json_is_named(tmp_path, bad):
    d = json.loads(_policy(1.5).meta.to_json())
    (tmp_path / "meta.json").write_text(json.dumps(d).replace('"obs_clip": 1.5', f'"obs_clip": {bad}'))
    with pytest.raises(CheckpointError, match=r"meta\.json: malformed checkpoint metadata: field 'obs_clip'"):
        read_meta(tmp_path)


def test_the_training_env_clips_and_the_checkpoint_records_it(tmp_path):
    from agents.torchrl_env import CoreEnv

    env = CoreEnv("overtaking_oncoming_v0", 4, ("ego",), seed=3, obs_clip=1.0)
    td = env.reset()
    o = td["ego", "observation"].numpy()
    assert np.abs(o).max() <= 1.0 and (np.abs(o) == 1.0).any()  # the oncoming car's margins exceed one unit
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "tscbench", "train", "overtaking_v0", "--steps", "512",
                           "--eval-every", "512", "--eval-episodes", "2", "--final-episodes", "2",
                           "--reward-check", "off", "--obs-clip", "2.5", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert read_meta(out / "ego").obs_clip == 2.5
    bad = subprocess.run([sys.executable, "-m", "tscbench", "train", "overtaking_v0", "--steps", "512",
                          "--obs-clip", "0", "--out", str(tmp_path / "bad")], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and "--obs-clip" in bad.stderr and not (tmp_path / "bad").exists()
