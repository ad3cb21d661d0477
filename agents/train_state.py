"""The saved state of a training run, so that ``tscbench train --resume DIR`` continues where it stopped.

What is saved, into ``DIR/state/state.pt`` (one file, written atomically, read back with
``torch.load(weights_only=True)``: tensors and plain Python values only, no pickled objects):

- per trained role, the SAC loss module's state (actor, both critics, the target critics, the
  entropy coefficient ``log_alpha``) and the Adam state of its optimiser (one optimiser holds the
  actor's, the critics' and the entropy coefficient's parameters);
- the random generators of the process: torch's, numpy's global one and Python's ``random``;
- the counters (sim steps, updates, collections, the next evaluation and the next save, whether
  the actor's learning rate has switched), the log rows, the evaluations and the keep-best record
  (score, step and the best actors' weights);
- every action the collector sent to the environment (the policy's outputs, one entry per decision
  and world) and the last collected batch;
- the options of the command and the SAC configuration, which a resumed run must repeat.

What is *not* saved, and why: the environment's worlds (positions, monitor states, the scripted
drivers' draws) and the replay buffer. Both are rebuilt exactly by *replaying* the run: a fresh
environment, seeded as before, is driven through the same collector with the recorded actions
(:class:`ReplayPolicy`), and every replayed batch goes into a fresh buffer, so the worlds end in
the very state they had (mid-episode) and the buffer holds the very transitions (in the same
slots). The environment is deterministic given its seed and its actions; the replay checks that
(the last batch and the collector's counters must come out equal, bit for bit) and refuses to go
on otherwise. The replay costs the simulation of the run so far, without the policy or the
updates; the state file stays small (the networks, their optimiser states and the actions: the
action, the Gaussian's loc and scale, 24 bytes per decision and role).

``DIR/state/state.json`` repeats the counters and the options for people to read; ``state.pt`` is
what resuming trusts.
"""

from __future__ import annotations

import argparse
import random
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase

from tsc_core.io.atomic import atomic_path, atomic_write
from tsc_core.io.strictjson import dumps_strict

FORMAT = 1  #: version of the state file's layout
STATE_DIR = "state"
STATE_FILE = "state.pt"
SUMMARY_FILE = "state.json"

#: ``tscbench train`` options a resumed run may change: they choose where and how often the
#: state is written, or what is printed before training, never what is computed.
FREE_OPTIONS = ("out", "resume", "state_every", "reward_check")

#: what a state saved before an option or a SACConfig field existed ran with: ``--update-loop``
#: came later, every earlier run used TorchRL's SACLoss
LEGACY = {"update_loop": "torchrl"}


def state_path(folder: str | Path) -> Path:
    return Path(folder) / STATE_DIR / STATE_FILE


# -- the command's options -------------------------------------------------------------------------


def run_options(args: argparse.Namespace, dests: Iterable[str]) -> dict[str, Any]:
    """The options of the command that decide what a run computes (``dests``: the parser's, less
    :data:`FREE_OPTIONS`), as plain values."""
    out = {}
    for d in sorted(set(dests) - set(FREE_OPTIONS)):
        v = getattr(args, d, None)
        out[d] = list(v) if isinstance(v, (list, tuple)) else v
    return out


def check_options(saved: Mapping[str, Any], now: Mapping[str, Any], path: Path) -> None:
    """Refuse (ValueError naming the option and the file) a resumed command whose options differ from
    the saved run's."""
    for k in sorted(set(saved) | set(now)):
        a, b = saved.get(k, LEGACY.get(k)), now.get(k)
        if a != b:
            opt = "the scenario" if k == "scenario" else "--" + k.replace("_", "-")
            raise ValueError(f"--resume: {opt} is {_show(b)} here but {_show(a)} in the saved run ({path});"
                             f" a resumed run must repeat the saved run's options")


def _show(v: Any) -> str:
    if v is None or v is False:
        return "not given"
    if v is True:
        return "given"
    if isinstance(v, list):
        return " ".join(map(repr, v)) if v else "not given"
    return repr(v)


# -- reading and writing -------------------------------------------------------------------------


def load_state(folder: str | Path, option: str = "--resume") -> dict[str, Any]:
    """The saved state of the run in ``folder`` (its ``state/state.pt``); a missing or unreadable file
    is a ValueError naming ``option`` and the file."""
    path = state_path(folder)
    if not Path(folder).is_dir():
        raise ValueError(f"{option} {folder}: no such folder (name the --out folder of the run to continue)")
    if not path.is_file():
        raise ValueError(f"{option} {folder}: no saved state ({path} is missing): the run stopped before its"
                         f" first save, or saved none (--state-every 0)")
    try:
        state = torch.load(path, weights_only=True)
    except Exception as exc:  # truncated, not a torch file, or holding objects weights_only refuses
        raise ValueError(f"{option} {folder}: cannot read the saved state {path}: {exc}") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT:
        raise ValueError(f"{option} {folder}: {path} is not a training state of format {FORMAT}")
    return state


def save_state(folder: str | Path, state: dict[str, Any]) -> Path:
    """Write ``state`` to ``folder/state/state.pt`` (atomically), then its readable summary."""
    path = state_path(folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        torch.save(state, tmp)
    summary = {"format": FORMAT, "counters": state["counters"], "options": state.get("options"),
               "config": state["config"], "evaluations": len(state["result"]["evaluations"])}
    atomic_write(path.parent / SUMMARY_FILE, (dumps_strict(summary, indent=2, default=str) + "\n").encode("utf-8"))
    return path


# -- the generators -------------------------------------------------------------------------------


def rng_state() -> dict[str, Any]:
    """torch's, numpy's (global) and Python's random states, as tensors and plain values."""
    name, keys, pos, has_gauss, gauss = np.random.get_state()
    return {"torch": torch.get_rng_state(),
            "numpy": [name, torch.as_tensor(keys.astype(np.int64)), int(pos), int(has_gauss), float(gauss)],
            "python": random.getstate()}


def set_rng_state(state: Mapping[str, Any]) -> None:
    torch.set_rng_state(state["torch"])
    name, keys, pos, has_gauss, gauss = state["numpy"]
    np.random.set_state((name, keys.numpy().astype(np.uint32), pos, has_gauss, gauss))
    version, internal, gauss_next = state["python"]
    random.setstate((version, tuple(internal), gauss_next))


# -- tensordicts as plain dicts -------------------------------------------------------------------


def td_to_plain(td: TensorDictBase) -> dict[str, Any]:
    """A tensordict as ``{"batch_size": [...], "items": [(key tuple, tensor), ...]}``."""
    items = [((k,) if isinstance(k, str) else tuple(k), v.clone()) for k, v in td.items(True, True)]
    return {"batch_size": list(td.batch_size), "items": items}


def td_from_plain(d: Mapping[str, Any]) -> TensorDict:
    td = TensorDict({}, batch_size=d["batch_size"])
    for k, v in d["items"]:
        td.set(k if len(k) > 1 else k[0], v)
    return td


# -- the replay --------------------------------------------------------------------------------


class ReplayPolicy(TensorDictModuleBase):
    """The collector's policy: the actors, except while replaying, when it writes the recorded
    outputs instead (one ``[worlds]`` entry per call, in order). It records what the collector
    sends out (:meth:`record`) for the next save."""

    def __init__(self, policy: TensorDictModuleBase) -> None:
        super().__init__()
        self.policy = policy
        self.in_keys = list(policy.in_keys)
        self.out_keys = list(policy.out_keys)
        self._queue: list[TensorDictBase] = []
        self._pos = 0
        self.recorded: list[TensorDictBase] = []  #: per collection: the policy's outputs, [worlds, decisions]

    def forward(self, td: TensorDictBase) -> TensorDictBase:
        if self._pos < len(self._queue):
            td.update(self._queue[self._pos])
            self._pos += 1
            return td
        return self.policy(td)

    def replay(self, batches: list[TensorDictBase]) -> None:
        """Serve ``batches`` (each ``[worlds, decisions]``, as recorded) one decision per call."""
        self._queue = [b[:, t] for b in batches for t in range(b.shape[1])]
        self._pos = 0
        self.recorded = list(batches)

    @property
    def replaying(self) -> bool:
        return self._pos < len(self._queue)

    def record(self, batch: TensorDictBase) -> None:
        self.recorded.append(batch.select(*self.out_keys).clone())

    def recorded_plain(self) -> dict[str, Any]:
        stacked = torch.stack(self.recorded, 0) if self.recorded else TensorDict({}, batch_size=[0])
        return td_to_plain(stacked)


def recorded_batches(d: Mapping[str, Any]) -> list[TensorDictBase]:
    stacked = td_from_plain(d)
    return [stacked[k] for k in range(stacked.shape[0])] if stacked.batch_size[0] else []


def same_batch(a: TensorDictBase, b: TensorDictBase) -> str | None:
    """None if ``a`` and ``b`` hold the same keys and bit-identical values, else the first difference."""
    ka = {(k,) if isinstance(k, str) else tuple(k) for k in a.keys(True, True)}
    kb = {(k,) if isinstance(k, str) else tuple(k) for k in b.keys(True, True)}
    if ka != kb:
        return f"keys differ: {sorted(map(str, ka ^ kb))}"
    for k in sorted(ka):
        x, y = a.get(k if len(k) > 1 else k[0]), b.get(k if len(k) > 1 else k[0])
        if x.shape != y.shape or x.dtype != y.dtype or not _bits_equal(x, y):
            return f"{'/'.join(k)} differs"
    return None


def _bits_equal(x: torch.Tensor, y: torch.Tensor) -> bool:
    """Equal bit for bit (a NaN equals the same NaN, unlike ``torch.equal``)."""
    return torch.equal(x.contiguous().view(torch.uint8), y.contiguous().view(torch.uint8))


class ReplayDiverged(ValueError):
    """The replayed environment did not reproduce the saved run (not deterministic given its seed, or
    built by other code than the saved run's): ``tscbench train`` exits 2 with the reason."""


# -- what the training loop saves and restores ---------------------------------------------------------


def capture(learners: Mapping[str, Any], result: Any, counters: Mapping[str, Any], policy: ReplayPolicy,
            batch: TensorDictBase, config: Mapping[str, Any]) -> dict[str, Any]:
    """The state of :func:`agents.sac.train` after a collection (its updates, evaluation and log row done)."""
    return {
        "format": FORMAT,
        "config": dict(config),
        "learners": {r: {"loss": lr.loss.state_dict(), "optim": lr.optim.state_dict()} for r, lr in learners.items()},
        "rng": rng_state(),
        "counters": dict(counters),
        "result": {"log": list(result.log), "evaluations": list(result.evaluations), "best_score": result.best_score,
                   "best_step": result.best_step, "env_steps": result.env_steps, "updates": result.updates},
        "best_state": result.best_state,
        "actions": policy.recorded_plain(),
        "last_batch": td_to_plain(batch),
    }


def restore_learners(learners: Mapping[str, Any], state: Mapping[str, Any]) -> None:
    saved = state["learners"]
    if set(saved) != set(learners):
        raise ValueError(f"the saved run trained {', '.join(sorted(saved))}, not {', '.join(sorted(learners))}")
    for r, lr in learners.items():
        lr.loss.load_state_dict(saved[r]["loss"])  # in place: the optimisers keep their parameters
        lr.optim.load_state_dict(saved[r]["optim"])


def restore_result(result: Any, state: Mapping[str, Any]) -> None:
    saved = state["result"]
    result.log = list(saved["log"])
    result.evaluations = list(saved["evaluations"])
    result.best_score, result.best_step = saved["best_score"], saved["best_step"]
    result.env_steps, result.updates = saved["env_steps"], saved["updates"]
    result.best_state = state["best_state"]


def check_config(saved: Mapping[str, Any], now: Mapping[str, Any]) -> None:
    for k in sorted(set(saved) | set(now)):
        a = saved.get(k, LEGACY.get(k))
        if a != now.get(k):
            raise ValueError(f"resume: the saved run's SACConfig.{k} is {a!r}, this run's {now.get(k)!r}")


def replay(collector: Any, iterator: Any, policy: ReplayPolicy, buffer: Any, state: Mapping[str, Any]) -> None:
    """Drive the fresh environment through ``collector`` with the saved run's actions and refill
    ``buffer`` with what it collects; check that the last batch and the collector's counters come out
    as saved (:class:`ReplayDiverged` otherwise)."""
    batches = recorded_batches(state["actions"])
    n = state["counters"]["collections"]
    if len(batches) != n:
        raise ValueError(f"the saved state holds {len(batches)} recorded collections, its counters say {n}")
    policy.replay(batches)
    random_frames = collector.init_random_frames
    collector.init_random_frames = 0  # the recorded actions include the uniform-random ones
    batch = None
    try:
        for _ in range(n):
            batch = next(iterator)
            buffer.extend(batch.reshape(-1))
    finally:
        collector.init_random_frames = random_frames
    if policy.replaying:
        raise ReplayDiverged("--resume: the replay did not use every recorded action")
    if batch is not None:
        why = same_batch(batch, td_from_plain(state["last_batch"]))
        if why is not None:
            raise ReplayDiverged(f"--resume: the replayed environment does not reproduce the saved run ({why}): is a driver"
                                 " or the environment not deterministic given its seed?")
