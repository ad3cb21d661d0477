"""SAC update throughput: the project's update loops against a plain-PyTorch SAC update of the same networks.

Run: ``python scripts/bench_sac_update.py [--updates 200] [--rounds 5] [--hidden 128,128] [--batch 256] [--check]``.

Each project row is what :func:`agents.sac.train` does per update: ``buffer.sample()`` from the
``LazyTensorStorage`` replay buffer, then :meth:`agents.sac.Learner.update` (one Adam over actor,
critics and entropy coefficient, Polyak update of the target critics), with its losses computed
by ``new`` (``--update-loop plain``, the default: :mod:`agents.sac_update`, SAC's losses written
out in torch on the SACLoss module's tensors) or ``torchrl`` (``--update-loop torchrl``: TorchRL's
``SACLoss`` with two critics under ``torch.vmap``, with :class:`agents.sac._DirectWrite`'s modules).
The baseline ``plain`` is the same algorithm written directly in PyTorch, outside the project: the
same MLP sizes and activations (ReLU), a tanh-squashed Gaussian actor (scale by a biased softplus,
as TensorDict's ``NormalParamExtractor``), two critics and their target copies, the entropy
coefficient learned against the target entropy ``-action_dim``, the same smooth-L1 critic loss,
TD(0) targets, one Adam, and Polyak target updates (``torch._foreach_lerp_``), sampling its batch
by ``torch.randint`` from plain tensors. All run in this process on the same data (random
observations with the shapes of a role of ``--scenario``), one thread (as training runs),
alternating in ``--rounds`` rounds (the order reversed every other round) so that each ratio pairs
numbers taken under the same load; the rows give medians with the range, by wall clock and by the
process's CPU time. The load average is printed before and after: on a shared machine the
absolute numbers move, the ratios much less.

``--stock`` adds a row ``stock``: ``torchrl`` with TorchRL's own ``TensorDictModule`` /
``ValueOperator`` instead of :class:`agents.sac._DirectWrite`'s (the code before that change).
``--check`` first runs 15 updates from one seed and compares: ``_DirectWrite`` against the stock
modules (bit for bit), and ``new`` against ``torchrl`` (losses and parameters, to 1e-6; the
unit test is ``tests/test_sac_update.py``).

The issue's target (21, item 3): the project's loop within 1.25x of the plain one (ratio = plain
updates/s over project updates/s).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time


def project_update(n_obs: int, hidden: tuple[int, ...], batch: int, seed: int, direct_write: bool = True,
                   learner: list | None = None, loop: str = "plain"):
    """The project's update step (a closure doing one ``buffer.sample()`` + ``Learner.update``) with the
    update loop ``loop`` (``plain`` or ``torchrl``); ``direct_write=False``: with TorchRL's own modules
    (before :class:`agents.sac._DirectWrite`); ``learner``: a list that gets the learner and the
    per-update losses (for ``--check``)."""
    import torch
    from tensordict import TensorDict
    from torchrl.data import Bounded, LazyTensorStorage, ReplayBuffer
    from torchrl.data.replay_buffers.samplers import RandomSampler

    from agents.sac import Learner, SACConfig

    torch.manual_seed(seed)
    cfg = SACConfig(hidden=hidden, batch_size=batch, update_loop=loop)
    role = "r"
    spec = Bounded(-torch.ones(2), torch.ones(2), (2,), dtype=torch.float32)
    lr = Learner.build(role, n_obs, -torch.ones(2).numpy(), torch.ones(2).numpy(), cfg, spec, direct_write)
    n = 20_000
    data = TensorDict({
        (role, "observation"): torch.randn(n, n_obs), (role, "action"): torch.rand(n, 2) * 2 - 1,
        "done": torch.zeros(n, 1, dtype=torch.bool), "terminated": torch.zeros(n, 1, dtype=torch.bool),
        ("next", role, "observation"): torch.randn(n, n_obs), ("next", role, "reward"): torch.randn(n, 1),
        ("next", "done"): torch.rand(n, 1) < 0.01, ("next", "terminated"): torch.rand(n, 1) < 0.01,
    }, batch_size=[n])
    buffer = ReplayBuffer(storage=LazyTensorStorage(200_000), sampler=RandomSampler(), batch_size=batch)
    buffer.extend(data)

    losses: list[dict] = []
    if learner is not None:
        learner += [lr, losses]

    def step() -> None:
        out = lr.update(buffer.sample())
        if learner is not None:
            losses.append(out)

    return step


def check_same_bits(n_obs: int, hidden: tuple[int, ...], batch: int, updates: int = 15) -> bool:
    """The update with :class:`agents.sac._DirectWrite` against TorchRL's own modules, from one seed:
    the same parameters (actor, critics, targets, entropy coefficient) and losses, bit for bit."""
    import torch

    runs = []
    for direct, loop in ((False, "torchrl"), (True, "torchrl"), (True, "plain")):
        got: list = []
        step = project_update(n_obs, hidden, batch, 0, direct, got, loop)
        for _ in range(updates):
            step()
        runs.append(got)
    (a, la), (b, lb), (c, lc) = runs
    sa, sb, sc = a.loss.state_dict(), b.loss.state_dict(), c.loss.state_dict()
    same = la == lb and sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)
    print(f"check over {updates} updates: direct writes give the same parameters and losses as TorchRL's"
          f" modules: {'yes, bit for bit' if same else 'NO'}")
    dev = max([abs(x[k] - y[k]) for x, y in zip(lb, lc) for k in x]
              + [float((sb[k].float() - sc[k].float()).abs().max()) for k in sb])
    close = sb.keys() == sc.keys() and dev <= 1e-6
    print(f"check over {updates} updates: the plain loop gives TorchRL SACLoss's parameters and losses:"
          f" {'yes' if close else 'NO'} (largest difference {dev:.1e}; tolerance 1e-6)")
    return same and close


class PlainSAC:
    """SAC in plain PyTorch: the networks of :func:`agents.sac.make_actor` / ``make_qvalue`` and the losses of
    TorchRL's ``SACLoss`` (v2: no state-value network), written out."""

    def __init__(self, n_obs: int, n_act: int, hidden: tuple[int, ...], gamma: float = 0.99, tau: float = 0.005,
                 lr: float = 3e-4, alpha_init: float = 0.2) -> None:
        import copy

        import torch
        from torch import nn

        def mlp(i: int, o: int) -> nn.Sequential:
            layers, last = [], i
            for h in hidden:
                layers += [nn.Linear(last, h), nn.ReLU()]
                last = h
            return nn.Sequential(*layers, nn.Linear(last, o))

        self.torch, self.n_act, self.gamma, self.tau = torch, n_act, gamma, tau
        self.actor = mlp(n_obs, 2 * n_act)
        self.q = nn.ModuleList([mlp(n_obs + n_act, 1) for _ in range(2)])
        self.q_target = copy.deepcopy(self.q).requires_grad_(False)
        self.log_alpha = nn.Parameter(torch.tensor(math.log(alpha_init)))
        self.target_entropy = -float(n_act)
        self.optim = torch.optim.Adam([*self.actor.parameters(), *self.q.parameters(), self.log_alpha], lr=lr)
        self.q_params = list(self.q.parameters())
        self.target_params = list(self.q_target.parameters())
        self.soft_bias = math.log(math.expm1(1.0))  # scale = softplus(x + bias): 1 at x = 0

    def sample(self, obs):
        torch = self.torch
        loc, pre = self.actor(obs).chunk(2, -1)
        scale = torch.nn.functional.softplus(pre + self.soft_bias).clamp_min(1e-4)
        u = loc + scale * torch.randn_like(loc)
        a = torch.tanh(u)
        logp = (-0.5 * ((u - loc) / scale) ** 2 - scale.log() - 0.5 * math.log(2 * math.pi)).sum(-1)
        logp = logp - (2.0 * (math.log(2.0) - u - torch.nn.functional.softplus(-2.0 * u))).sum(-1)
        return a, logp

    def update(self, obs, act, rew, next_obs, term) -> None:
        torch = self.torch
        alpha = self.log_alpha.exp()
        with torch.no_grad():
            a2, logp2 = self.sample(next_obs)
            x2 = torch.cat([next_obs, a2], -1)
            q2 = torch.min(self.q_target[0](x2), self.q_target[1](x2)).squeeze(-1) - alpha * logp2
            y = rew.squeeze(-1) + self.gamma * (~term).squeeze(-1).float() * q2
        x = torch.cat([obs, act], -1)
        loss_q = sum(torch.nn.functional.smooth_l1_loss(q(x).squeeze(-1), y) for q in self.q)
        a, logp = self.sample(obs)
        xa = torch.cat([obs, a], -1)
        for p in self.q_params:  # the actor's loss does not move the critics
            p.requires_grad_(False)
        qa = torch.min(self.q[0](xa), self.q[1](xa)).squeeze(-1)
        for p in self.q_params:
            p.requires_grad_(True)
        loss_actor = (alpha.detach() * logp - qa).mean()
        loss_alpha = -(self.log_alpha * (logp.detach() + self.target_entropy)).mean()
        self.optim.zero_grad(set_to_none=True)
        (loss_q + loss_actor + loss_alpha).backward()
        self.optim.step()
        with torch.no_grad():
            torch._foreach_lerp_(self.target_params, self.q_params, self.tau)


def plain_update(n_obs: int, hidden: tuple[int, ...], batch: int, seed: int):
    import torch

    torch.manual_seed(seed)
    sac = PlainSAC(n_obs, 2, hidden)
    n = 20_000
    obs, act, rew = torch.randn(n, n_obs), torch.rand(n, 2) * 2 - 1, torch.randn(n, 1)
    nxt, term = torch.randn(n, n_obs), torch.rand(n, 1) < 0.01

    def step() -> None:
        i = torch.randint(n, (batch,))
        sac.update(obs[i], act[i], rew[i], nxt[i], term[i])

    return step


def rate(step, updates: int) -> tuple[float, float]:
    """Updates per second of ``step`` over ``updates`` calls: by wall clock and by this process's CPU time."""
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(updates):
        step()
    return updates / (time.perf_counter() - t0), updates / max(time.process_time() - c0, 1e-9)


def profile(step, updates: int) -> None:
    """``torch.profiler`` over ``updates`` calls of ``step``: the operators by their own CPU time."""
    from torch.profiler import ProfilerActivity
    from torch.profiler import profile as torch_profile

    with torch_profile(activities=[ProfilerActivity.CPU]) as prof:
        for _ in range(updates):
            step()
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=25))


def n_observations(scenario: str, role: str | None) -> tuple[str, int]:
    import scenarios

    sc = scenarios.get(scenario)
    role = role or sc.agent_roles[0]
    core = scenarios.ScenarioCore(sc, 1, external=tuple(sc.agent_roles))
    return role, len(core.observation_names(role))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--updates", type=int, default=200, help="updates per measurement (default: 200)")
    ap.add_argument("--rounds", type=int, default=5, help="alternating rounds (default: 5)")
    ap.add_argument("--hidden", default="128,128", help="MLP widths, as training's default (default: 128,128)")
    ap.add_argument("--batch", type=int, default=256, help="replay samples per update (default: 256)")
    ap.add_argument("--scenario", default="zipper_v1", help="whose observation size to use (default: zipper_v1)")
    ap.add_argument("--role", default=None, help="the role (default: the scenario's first agent role)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads; training uses 1 (default: 1)")
    ap.add_argument("--check", action="store_true",
                    help="first check that the project's update gives TorchRL's stock modules' numbers, bit for bit")
    ap.add_argument("--stock", action="store_true",
                    help="also time the torchrl loop with TorchRL's stock modules (before agents.sac._DirectWrite)")
    ap.add_argument("--profile", type=int, default=0, metavar="N",
                    help="then profile N updates of the new loop with torch.profiler and print where the time goes")
    args = ap.parse_args()

    import torch

    torch.set_num_threads(args.threads)
    hidden = tuple(int(h) for h in args.hidden.split(","))
    role, n_obs = n_observations(args.scenario, args.role)
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} cores)")
    print(f"torch {torch.__version__}, {args.threads} thread(s); {args.scenario} {role}: {n_obs} observations,"
          f" 2 actions; hidden {hidden}; batch {args.batch}; {args.updates} updates x {args.rounds} rounds")
    if args.check and not check_same_bits(n_obs, hidden, args.batch):
        raise SystemExit(1)
    steps = {"new": project_update(n_obs, hidden, args.batch, 0, loop="plain"),
             "torchrl": project_update(n_obs, hidden, args.batch, 0, loop="torchrl"),
             "plain": plain_update(n_obs, hidden, args.batch, 0)}
    if args.stock:
        steps["stock"] = project_update(n_obs, hidden, args.batch, 0, direct_write=False, loop="torchrl")
    for step in steps.values():  # warm up (allocator, lazy initialisation)
        rate(step, 20)
    rows: dict[str, list[tuple[float, float]]] = {k: [] for k in steps}
    for k in range(args.rounds):
        order = list(steps) if k % 2 == 0 else list(steps)[::-1]  # alternate which goes first
        for name in order:
            rows[name].append(rate(steps[name], args.updates))
    print(f"{'':8s} {'updates/s (wall)':>28s}   {'updates/s (CPU)':>28s}")
    for name, v in rows.items():
        w, c = [x[0] for x in v], [x[1] for x in v]
        print(f"{name:8s} {statistics.median(w):8.1f} (range {min(w):6.1f} - {max(w):6.1f})"
              f"   {statistics.median(c):8.1f} (range {min(c):6.1f} - {max(c):6.1f})")
    for name in [n for n in steps if n != "plain"]:
        for clock, i in (("wall", 0), ("CPU", 1)):
            ratios = [p[i] / q[i] for p, q in zip(rows["plain"], rows[name])]
            print(f"ratio plain / {name} ({clock}): {statistics.median(ratios):.2f}  (range {min(ratios):.2f} -"
                  f" {max(ratios):.2f}; target <= 1.25)")
    gain = [p[1] / q[1] for p, q in zip(rows["new"], rows["torchrl"])]
    print(f"ratio new / torchrl (CPU; the plain loop's gain): {statistics.median(gain):.2f}"
          f"  (range {min(gain):.2f} - {max(gain):.2f})")
    if args.profile:
        profile(steps["new"], args.profile)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
