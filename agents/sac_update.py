"""One SAC update written out in plain PyTorch, on the parameters of a TorchRL ``SACLoss``.

:class:`agents.sac.Learner` builds TorchRL's ``SACLoss`` (actor, two critics stacked for
``torch.vmap``, their target copies, the entropy coefficient ``log_alpha``); checkpoints, the
saved training state (:mod:`agents.train_state`), the collectors and the policy export all read
those modules. :class:`PlainSACUpdate` computes the same three losses from the same tensors
without TorchRL's machinery in the way (no tensordicts, no ``to_module`` parameter swaps, no
vmap, no distribution objects):

- critics: TD(0) target ``r + gamma * (1 - terminated) * min_i(Q'_i(s', a') - alpha * log pi(a'|s'))``
  with ``a' ~ pi(.|s')`` and the target critics ``Q'_i``, the smooth-L1 distance of each critic's
  ``Q_i(s, a)`` to it, summed over the two critics, averaged over the batch;
- actor: ``alpha * log pi(a~|s) - min_i Q_i(s, a~)``, ``a~ ~ pi(.|s)`` reparametrised, the critics'
  parameters detached (the actor's loss does not move them);
- entropy coefficient: ``-log_alpha * (log pi(a~|s) + target_entropy)``, with ``log_alpha`` first
  clamped to the floor ``log(alpha_min)`` as TorchRL's ``SACLoss._alpha`` does;

then one backward of their sum, the learner's Adam step and its Polyak update of the target
critics. The policy is TorchRL's ``TanhNormal`` with bounds [-1, 1] (what :func:`agents.sac.train`
builds): ``u = loc + scale * eps``, ``a = tanh(u)`` clamped off +-1 by the float's resolution
(``safetanh``), ``log pi = sum log N(u; loc, scale) - sum 2 (log 2 - u - softplus(-2u))``. The
operations and the random draws come in TorchRL's order (the next actions' noise first, then the
actor's), so the same batch from the same generator state gives the same numbers to float
rounding (``tests/test_sac_update.py`` compares losses, gradients and parameters after several
updates, with an entropy floor and terminal transitions).
"""

from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

_LIM = 1.0 - torch.finfo(torch.float32).resolution  # torchrl's safetanh: tanh kept off +-1
_HALF_LOG_2PI = math.log(math.sqrt(2 * math.pi))
_LOG2 = math.log(2.0)


class _SafeTanh(torch.autograd.Function):
    """``tanh(x)`` clamped to ``[-_LIM, _LIM]`` with the gradient ``1 - tanh(x)^2`` everywhere (the clamp
    does not zero it), as TorchRL's ``safetanh_noeps``."""

    @staticmethod
    def forward(ctx, x):
        out = x.tanh().clamp(-_LIM, _LIM)
        ctx.save_for_backward(out)
        return out

    @staticmethod
    def backward(ctx, grad):
        (out,) = ctx.saved_tensors
        return grad * (1 - out.pow(2))


def _critics(params: list[torch.Tensor], x: torch.Tensor) -> torch.Tensor:
    """The stacked critics (weights ``[2, out, in]``, biases ``[2, out]``) on ``x`` (``[*batch, in]``, the
    same for both), ReLU between the layers: ``[2, *batch, 1]``, as ``torch.vmap`` over the critics gives."""
    extra = x.dim() - 2  # batch dimensions beyond the first (a group of agents)
    h = x if extra == 0 else x.unsqueeze(0)
    last = len(params) // 2 - 1
    for i in range(last + 1):
        w, b = params[2 * i], params[2 * i + 1]
        wt, b = w.transpose(-1, -2), b.unsqueeze(-2)
        if extra:
            wt = wt.reshape(wt.shape[0], *([1] * extra), *wt.shape[1:])
            b = b.reshape(b.shape[0], *([1] * extra), *b.shape[1:])
        h = torch.matmul(h, wt) + b
        if i < last:
            h = torch.relu(h)
    return h


def _log_normal(u: torch.Tensor, loc: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    """``torch.distributions.Normal(loc, scale).log_prob(u)``, written out (the same operations)."""
    return -((u - loc) ** 2) / (2 * scale**2) - scale.log() - _HALF_LOG_2PI


def _log_det_tanh(u: torch.Tensor) -> torch.Tensor:
    """``log |d tanh(u) / du|`` as ``torch.distributions.TanhTransform`` computes it."""
    return 2.0 * (_LOG2 - u - F.softplus(-2.0 * u))


def tanh_normal_log_prob(loc: torch.Tensor, scale: torch.Tensor, action: torch.Tensor, bounds=None) -> torch.Tensor:
    """TorchRL's ``TanhNormal(loc, scale, low, high).log_prob(action)`` over the last dimension, in its order
    of operations: the preimage (the action mapped back from ``bounds = (mid, half)``, clamped off +-1,
    ``atanh``), the Jacobian's sum subtracted first, then the Gaussian's added (what the cloning terms
    of :meth:`agents.sac.Learner.update` score the stored actions by). ``bounds`` None: [-1, 1]."""
    if bounds is None:
        u = action.clamp(-_LIM, _LIM).atanh()
        return (0.0 - _log_det_tanh(u).sum(-1)) + _log_normal(u, loc, scale).sum(-1)
    mid, half = bounds
    u = ((action - mid) / half).clamp(-_LIM, _LIM).atanh()
    jac = _log_det_tanh(u) + half.abs().log().expand(u.shape)
    return (0.0 - jac.sum(-1)) + _log_normal(u, loc, scale).sum(-1)


class PlainSACUpdate:
    """SAC's losses and update for one :class:`agents.sac.Learner`, on its loss module's tensors."""

    def __init__(self, learner) -> None:
        from tensordict.nn import NormalParamExtractor

        loss = learner.loss
        self.loss = loss
        self.obs_key = learner.actor.in_keys[0]
        dist_kwargs = learner.actor.module[-1].distribution_kwargs
        low = torch.as_tensor(dist_kwargs.get("low", -1.0), dtype=torch.float32)
        high = torch.as_tensor(dist_kwargs.get("high", 1.0), dtype=torch.float32)
        # TanhNormal's affine map after the tanh, where the bounds are not [-1, 1]
        self.bounds = None if bool((low == -1).all() and (high == 1).all()) else ((high + low) / 2, (high - low) / 2)
        self.actor_net = learner.actor_net
        self.extract = next(m for m in learner.actor.modules() if isinstance(m, NormalParamExtractor))
        q = loss.qvalue_network_params
        self.q_params = [q.get(k) for k in _layer_keys(q)]
        t = loss.target_qvalue_network_params
        self.target_params = [t.get(k) for k in _layer_keys(t)]
        self.log_alpha: nn.Parameter = loss.log_alpha
        self.min_log_alpha = getattr(loss, "min_log_alpha", None)
        self.max_log_alpha = getattr(loss, "max_log_alpha", None)
        self.target_entropy = loss.target_entropy  # a buffer of the loss (its state_dict's _target_entropy)
        self.gamma = loss.value_estimator.gamma
        if loss.loss_function != "smooth_l1":
            raise ValueError(f"the plain SAC update computes the smooth-L1 critic loss, not {loss.loss_function}")

    def _alpha(self) -> torch.Tensor:
        """``SACLoss._alpha``: clamp ``log_alpha`` to its floor in place, then ``exp`` without gradient."""
        if self.min_log_alpha is not None or self.max_log_alpha is not None:
            self.log_alpha.data.clamp_(self.min_log_alpha, self.max_log_alpha)
        with torch.no_grad():
            return self.log_alpha.exp()

    def _policy(self, obs: torch.Tensor):
        """``(loc, scale)`` of the actor on ``obs``, a reparametrised action and its log-probability."""
        loc, scale = self.extract(self.actor_net(obs))
        eps = torch.empty(loc.shape, dtype=loc.dtype).normal_()  # torch.distributions.Normal.rsample's draw
        u = loc + eps * scale
        # in TorchRL's order (the action, the Gaussian's log-density, the Jacobian): autograd then sums
        # the three gradients that reach u in the same order, to the same bits
        a = _SafeTanh.apply(u)
        if self.bounds is not None:
            mid, half = self.bounds
            a = mid + half * a
        logp = _log_normal(u, loc, scale).sum(-1)
        jac = _log_det_tanh(u)
        if self.bounds is not None:
            jac = jac + half.abs().log().expand(u.shape)
        return loc, scale, a, logp - jac.sum(-1)

    def losses(self, batch) -> dict[str, torch.Tensor]:
        """The losses of ``batch`` (a replay sample, TorchRL's keys), with graphs: ``loss_qvalue``,
        ``loss_actor``, ``loss_alpha``, ``alpha``, and ``loc`` / ``scale`` (the actor's on the batch's
        observations, for a cloning term)."""
        keys = self.loss.tensor_keys  # read at each call: a loss's keys may be set after it is built
        obs, act = batch.get(self.obs_key), batch.get(keys.action)
        rew, next_obs = batch.get(_next(keys.reward)), batch.get(_next(self.obs_key))
        term = batch.get(_next(keys.terminated), None)
        if term is None:
            term = batch.get(_next(keys.done))
        # the critics' target (no gradient): the next state's soft value under the target critics
        with torch.no_grad():
            _, _, a2, logp2 = self._policy(next_obs)
            q2 = _critics(self.target_params, torch.cat([next_obs, a2], -1))
            v2 = (q2 - self._alpha() * logp2.unsqueeze(-1)).min(0)[0]
            target = (rew + self.gamma * (~term).int() * v2).squeeze(-1)
        pred = _critics(self.q_params, torch.cat([obs, act], -1)).squeeze(-1)
        loss_q = F.smooth_l1_loss(pred, target.expand_as(pred), reduction="none").sum(0).mean()
        # the actor's loss, through the critics with their parameters detached
        loc, scale, a, logp = self._policy(obs)
        qa = _critics([p.detach() for p in self.q_params], torch.cat([obs, a], -1))
        loss_actor = (self._alpha() * logp - qa.min(0)[0].squeeze(-1)).mean()
        loss_alpha = (-self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        return {"loss_actor": loss_actor, "loss_qvalue": loss_q, "loss_alpha": loss_alpha, "alpha": self._alpha(),
                "loc": loc, "scale": scale}


def _next(key) -> tuple:
    return ("next", *key) if isinstance(key, tuple) else ("next", key)


def _layer_keys(params) -> list:
    """The keys of a critic's stacked parameters, layer by layer (weight, bias), in the MLP's order."""
    keys = [k for k in params.keys(True, True)]
    return sorted(keys, key=lambda k: (int(k[-2]), 0 if k[-1] == "weight" else 1))
