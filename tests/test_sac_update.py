"""The plain-torch SAC update (agents.sac_update, issue 21 item 3) against TorchRL's SACLoss: from one seed
and the same batches, the same losses, gradients, parameters (actor, critics, target critics, entropy
coefficient), Adam state and random generator state after several updates, with an entropy floor
that binds, terminal transitions, and the cloning terms."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from agents.sac import Learner, SACConfig

ATOL = RTOL = 1e-6  # float rounding: the cloning terms sum one actor pass's gradients in another order
N_OBS, B = 9, 64


def _learner(loop: str, low=(-1.0, -1.0), high=(1.0, 1.0), **cfg) -> Learner:
    torch.manual_seed(0)
    spec = Bounded(torch.tensor(low), torch.tensor(high), (2,), dtype=torch.float32)
    c = SACConfig(hidden=(32, 32), batch_size=B, update_loop=loop, **cfg)
    return Learner.build("r", N_OBS, np.array(low), np.array(high), c, spec)


def _batches(n: int, extra: bool = False) -> list[TensorDict]:
    g = torch.Generator().manual_seed(1)
    out = []
    for _ in range(n):
        term = torch.rand(B, 1, generator=g) < 0.25  # terminal transitions: no bootstrapped value
        d = {("r", "observation"): torch.randn(B, N_OBS, generator=g),
             ("r", "action"): torch.rand(B, 2, generator=g) * 2 - 1,
             "done": torch.zeros(B, 1, dtype=torch.bool), "terminated": torch.zeros(B, 1, dtype=torch.bool),
             ("next", "r", "observation"): torch.randn(B, N_OBS, generator=g),
             ("next", "r", "reward"): torch.randn(B, 1, generator=g),
             ("next", "done"): term | (torch.rand(B, 1, generator=g) < 0.1), ("next", "terminated"): term}
        if extra:
            d[("r", "guided")] = torch.rand(B, 1, generator=g) < 0.5
        out.append(TensorDict(d, batch_size=[B]))
    return out


def _close(a, b, what: str) -> None:
    assert a.keys() == b.keys(), what
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, torch.Tensor):
            assert torch.allclose(x, y, rtol=RTOL, atol=ATOL), f"{what}: {k} differs by {(x - y).abs().max()}"
        elif isinstance(x, dict):
            _close(x, y, f"{what}/{k}")
        else:
            assert x == y, f"{what}: {k}"


def _run(loop: str, batches, updates: list[dict], **cfg):
    lr = _learner(loop, **cfg)
    torch.manual_seed(7)
    outs, grads, log_alpha = [], [], []
    for b, kw in zip(batches, updates):
        outs.append(lr.update(b.clone(), **kw))
        grads.append({n: p.grad.clone() for n, p in lr.loss.named_parameters() if p.grad is not None})
        log_alpha.append(float(lr.loss.log_alpha.detach()))
    return lr, outs, grads, log_alpha, torch.get_rng_state()


def _same(a, b) -> None:
    (la, oa, ga, _, ra), (lb, ob, gb, _, rb) = a, b
    for k, (x, y) in enumerate(zip(oa, ob)):
        assert x.keys() == y.keys()
        for key in x:
            assert math.isclose(x[key], y[key], rel_tol=RTOL, abs_tol=ATOL), f"update {k}: {key} {x[key]} vs {y[key]}"
    for k, (x, y) in enumerate(zip(ga, gb)):
        _close(x, y, f"update {k} gradients")
    _close(la.loss.state_dict(), lb.loss.state_dict(), "parameters")
    sa, sb = la.optim.state_dict()["state"], lb.optim.state_dict()["state"]
    assert sa.keys() == sb.keys()
    for i in sa:
        _close(sa[i], sb[i], f"Adam state {i}")
    assert torch.equal(ra, rb)  # the same random draws: training goes on alike


def test_plain_update_gives_torchrls_losses_gradients_and_parameters_with_a_binding_floor():
    batches = _batches(6)
    kw = [{}] * 6
    plain = _run("plain", batches, kw, alpha_min=0.2)
    stock = _run("torchrl", batches, kw, alpha_min=0.2)
    _same(plain, stock)
    # the floor binds: the step takes log_alpha below log(0.2), the next update clamps it back
    assert min(plain[3]) < math.log(0.2) - 1e-6 and min(stock[3]) < math.log(0.2) - 1e-6
    assert all(math.isclose(o["alpha"], 0.2, rel_tol=1e-6) for o in plain[1])


def test_plain_update_without_floor_and_with_the_cloning_terms():
    batches = _batches(6, extra=True)
    kw = [{"clone": True}, {"clone": True}, {"bc_weight": 0.5}, {"bc_weight": 0.5}, {}, {}]
    plain = _run("plain", batches, kw)
    stock = _run("torchrl", batches, kw)
    _same(plain, stock)
    assert plain[1][-1]["alpha"] != 0.2  # no floor: the coefficient moved
    relabelled = _batches(3)
    for b in relabelled:
        b["r", "expert"] = torch.rand(B, 2) * 2 - 1
    kw = [{"clone": True}, {"bc_weight": 1.0}, {"bc_weight": 1.0}]
    _same(_run("plain", relabelled, kw), _run("torchrl", relabelled, kw))


def test_plain_update_with_other_action_bounds():
    """TanhNormal's affine map after the tanh (bounds other than [-1, 1]: the PettingZoo wrapper's path)."""
    batches = _batches(4, extra=True)
    kw = [{"clone": True}, {"bc_weight": 0.5}, {}, {}]
    bounds = {"low": (-3.0, -0.5), "high": (2.0, 0.5)}
    _same(_run("plain", batches, kw, **bounds), _run("torchrl", batches, kw, **bounds))


def test_update_loop_is_checked():
    with pytest.raises(ValueError, match="update_loop"):
        SACConfig(update_loop="jax")


def test_a_state_saved_before_the_option_resumes_only_with_the_torchrl_loop(tmp_path):
    """States saved before --update-loop existed record neither the option nor the SACConfig field: they
    were trained with TorchRL's SACLoss, and resuming them asks for --update-loop torchrl."""
    from agents import train_state

    train_state.check_options({"seed": 0}, {"seed": 0, "update_loop": "torchrl"}, tmp_path)
    train_state.check_config({"seed": 0}, {"seed": 0, "update_loop": "torchrl"})
    with pytest.raises(ValueError, match=r"--update-loop is 'plain' here but 'torchrl' in the saved run"):
        train_state.check_options({"seed": 0}, {"seed": 0, "update_loop": "plain"}, tmp_path)
    with pytest.raises(ValueError, match="update_loop is 'torchrl'"):
        train_state.check_config({"seed": 0}, {"seed": 0, "update_loop": "plain"})
