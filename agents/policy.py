"""Trained policies for inference: checkpoints (weights + JSON metadata) and a cheap forward pass.

A checkpoint is a folder with

- ``policy.pt``: the actor's ``state_dict`` (an MLP ``obs -> (loc, scale)``), loaded with
  ``torch.load(weights_only=True)``;
- ``meta.json``: scenario id, role, observation names, action bounds, network shape, training
  config and seed, evaluation results and wall time (see :class:`CheckpointMeta`).

Inference is deterministic: the network's normalised action is ``u = tanh(loc)`` in [-1, 1]^2 (the
mode of the TanhNormal the actor was trained with, TorchRL's ``ExplorationType.DETERMINISTIC``),
mapped to the vehicle by :func:`to_vehicle_action`: ``u = 0`` is "keep speed, wheels straight",
``accel = u0 * a_max`` for ``u0 > 0`` and ``u0 * (-a_min)`` below, ``steer = u1 * delta_max``. A
zero-centred map matters for exploration: with the plain affine map onto [-6, 3] m/s^2 the
untrained policy and uniform random actions brake on average, and the car learns to stand still.
:class:`NumpyPolicy` evaluates the same network in numpy: one call costs microseconds instead
of the ~0.5 ms of a torch module call, which is what the bench and the scripted rollouts use.
Loading needs torch only (not torchrl), and not even that where the checkpoint carries
``policy.npz``, the numpy twin of its ``policy.pt`` (:func:`write_numpy_twin`, written by
:func:`save_checkpoint`; used only while it names the sha256 of the ``policy.pt`` beside it).
"""

from __future__ import annotations

import errno
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

META_VERSION = 1
#: The action maps whose normalised action ``u`` maps zero-centred onto the bounds: ``zero_centred``
#: ([accel, steer]), ``lane_offset`` ([accel, offset from the lane centre]) and ``road_position``
#: ([accel, offset from the road's middle]) (:mod:`scenarios.lateral`).
ZERO_CENTRED = ("zero_centred", "lane_offset", "road_position")


class CheckpointError(ValueError):
    pass


@dataclass
class CheckpointMeta:
    scenario: str
    role: str
    observation_names: list[str]
    action_low: list[float]
    action_high: list[float]
    hidden: list[int]
    obs_scale: list[float] = field(default_factory=list)
    #: the scaled observations are clipped to [-obs_clip, obs_clip] (``tscbench train --obs-clip``); None: not clipped
    obs_clip: float | None = None
    action_map: str = "zero_centred"
    activation: str = "relu"
    config: dict[str, Any] = field(default_factory=dict)
    evaluation: dict[str, Any] = field(default_factory=dict)
    training: dict[str, Any] = field(default_factory=dict)
    version: int = META_VERSION

    def to_json(self) -> str:
        from tsc_core.io.strictjson import dumps_strict

        d = asdict(self)
        if d["obs_clip"] is None:  # not written where unused: every earlier meta.json reads and writes the same
            del d["obs_clip"]
        return dumps_strict(d, indent=2, sort_keys=False) + "\n"


def to_vehicle_action(u: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Normalised action(s) ``u`` in [-1, 1] to [accel, steer] with 0 -> 0 (bounds ``low < 0 < high``)."""
    u = np.clip(np.asarray(u, dtype=np.float64), -1.0, 1.0)
    return np.where(u >= 0.0, u * high, -u * low)


def from_vehicle_action(a: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Inverse of :func:`to_vehicle_action`: [accel, steer] (clipped to the bounds) to [-1, 1]."""
    a = np.clip(np.asarray(a, dtype=np.float64), low, high)
    return np.where(a >= 0.0, a / high, -a / low)


def read_meta(path: str | Path) -> CheckpointMeta:
    """``meta.json`` of a checkpoint folder, read and checked by :func:`agents.meta_file.read_meta_dict`
    (a hostile file is a :class:`CheckpointError` naming the file and the field)."""
    from .meta_file import MetaFileError, read_meta_dict

    p = Path(path) / "meta.json"
    try:
        data = read_meta_dict(p)
    except MetaFileError as exc:
        raise CheckpointError(str(exc)) from None
    try:
        return CheckpointMeta(**data)
    except TypeError as exc:
        raise CheckpointError(f"{p}: malformed checkpoint metadata: {exc}") from None


NPZ_DIGEST = "__policy_pt_sha256__"  #: the key of ``policy.npz`` naming the ``policy.pt`` it was made from


def load_state_dict(path: str | Path) -> dict[str, np.ndarray]:
    """The actor weights as numpy arrays: from ``policy.npz`` where it is the numpy twin of this
    ``policy.pt`` (:func:`write_numpy_twin`; no torch import), else ``torch.load(weights_only=True)``."""
    p = Path(path) / "policy.pt"
    _regular_or_absent(p)  # a FIFO here would block the digest and torch.load for ever
    _regular_or_absent(Path(path) / "policy.npz")
    twin = read_numpy_twin(Path(path))
    if twin is not None:
        return twin
    import torch

    try:
        sd = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unreadable file is a checkpoint error
        raise CheckpointError(f"{p}: cannot load weights: {_torch_why(exc)}") from None
    if not isinstance(sd, dict) or not all(isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in sd.items()):
        raise CheckpointError(f"{p}: cannot load weights: not a state dict (names -> tensors), got {type(sd).__name__}")
    return {k: v.detach().cpu().numpy().astype(np.float64) for k, v in sd.items()}


def _pt_digest(folder: Path) -> str:
    import hashlib

    return hashlib.sha256((folder / "policy.pt").read_bytes()).hexdigest()


def read_numpy_twin(folder: Path) -> dict[str, np.ndarray] | None:
    """``policy.npz``'s weights (as float64) where it names this ``policy.pt``'s sha256, else None
    (missing, unreadable or stale: the caller loads ``policy.pt``)."""
    f = folder / "policy.npz"
    if not f.is_file():
        return None
    try:
        with np.load(f, allow_pickle=False) as z:
            if str(z[NPZ_DIGEST]) != _pt_digest(folder):
                return None
            return {k: z[k].astype(np.float64) for k in z.files if k != NPZ_DIGEST}
    except Exception:  # noqa: BLE001 - any unreadable twin: fall back to policy.pt
        return None


def write_numpy_twin(path: str | Path) -> Path:
    """Write ``policy.npz`` beside ``policy.pt``: its tensors as numpy arrays (their own dtype, so
    the float64 weights :func:`load_state_dict` returns are the same bit for bit) and the sha256
    of the ``policy.pt`` they came from. Loading a checkpoint then needs no torch."""
    import torch

    from tsc_core.io.atomic import atomic_path

    folder = Path(path)
    sd = torch.load(folder / "policy.pt", map_location="cpu", weights_only=True)
    arrays = {k: v.detach().cpu().numpy() for k, v in sd.items()}
    arrays[NPZ_DIGEST] = np.array(_pt_digest(folder))
    with atomic_path(folder / "policy.npz") as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    return folder / "policy.npz"


def _regular_or_absent(p: Path) -> None:
    """A CheckpointError unless ``p`` is missing or (after symlinks) a regular file."""
    import stat

    try:
        mode = p.stat().st_mode
    except OSError:
        return  # missing or unreadable: torch.load says so
    if not stat.S_ISREG(mode):
        kind = ("a folder" if stat.S_ISDIR(mode) else "a FIFO" if stat.S_ISFIFO(mode)
                else "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "a socket" if stat.S_ISSOCK(mode)
                else "not a file")
        raise CheckpointError(f"{p}: cannot load weights: not a regular file but {kind}: only regular files are read")


def _torch_why(exc: BaseException) -> str:
    """torch.load's many-line advice as one line of ours (the file is never unpickled)."""
    text = str(exc)
    if "Weights only load failed" in text and ("Unsupported global" in text or "GLOBAL" in text):
        return ("it holds pickled Python objects, not only tensors; tscbench loads weights only"
                " (torch.load(weights_only=True)) and never runs a pickle: save the state dict of tensors")
    if isinstance(exc, OSError) and exc.errno == errno.EINVAL:  # torch's zip reader on a cut-off file
        return "not a complete torch file (truncated or corrupt: the zip archive cannot be read)"
    if isinstance(exc, OSError):
        return getattr(exc, "strerror", None) or text.splitlines()[0][:200]
    if "Weights only load failed" in text:  # torch's advice is about trusting pickles: not what is wrong here
        return "not a readable torch file (corrupt, truncated or not written by torch.save)"
    first = " ".join(text.split())[:160] if text else type(exc).__name__
    return f"not a readable torch file (corrupt or truncated: {type(exc).__name__}: {first})"


def save_checkpoint(path: str | Path, state_dict: dict, meta: CheckpointMeta) -> None:
    """Write ``policy.pt``, its numpy twin ``policy.npz`` and ``meta.json`` (each atomically)."""
    import torch

    from tsc_core.io.atomic import atomic_path

    out = Path(path)
    out.mkdir(parents=True, exist_ok=True)
    writers = {"policy.pt": lambda fh: torch.save(state_dict, fh), "meta.json": lambda fh: fh.write(meta.to_json().encode())}
    for name, write in writers.items():
        with atomic_path(out / name) as tmp, open(tmp, "wb") as fh:
            write(fh)
    write_numpy_twin(out)


class NumpyPolicy:
    """Deterministic actor forward pass in numpy; ``act(obs) -> action`` for one or a batch."""

    def __init__(self, meta: CheckpointMeta, weights: dict[str, np.ndarray]) -> None:
        self.meta = meta
        keys = sorted({k.rsplit(".", 1)[0] for k in weights if k.endswith(".weight")}, key=_layer_order)
        self.layers = [(weights[f"{k}.weight"].T.copy(), weights[f"{k}.bias"].copy()) for k in keys]
        self.low = np.asarray(meta.action_low, dtype=np.float64)
        n = len(meta.observation_names)
        self.inv_scale = 1.0 / np.asarray(meta.obs_scale or [1.0] * n, dtype=np.float64)
        self.obs_clip = None if meta.obs_clip is None else float(meta.obs_clip)
        self.high = np.asarray(meta.action_high, dtype=np.float64)
        n_obs = len(meta.observation_names)
        self._in_shape = (1, n_obs)
        self._bufs: list[np.ndarray] | None = None  # act_one's buffers, one per layer (made on first use)
        self._bounds = (self.low.tolist(), self.high.tolist())
        if self.layers[0][0].shape[0] != n_obs:
            raise CheckpointError(
                f"checkpoint for {meta.role}: network takes {self.layers[0][0].shape[0]} inputs,"
                f" metadata lists {n_obs} observations"
            )

    @classmethod
    def load(cls, path: str | Path) -> NumpyPolicy:
        return cls(read_meta(path), load_state_dict(path))

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic action(s) for raw (unscaled) observation(s) ``(..., n_obs)``."""
        h = np.asarray(obs, dtype=np.float64) * self.inv_scale
        if self.obs_clip is not None:
            np.clip(h, -self.obs_clip, self.obs_clip, out=h)
        for i, (w, b) in enumerate(self.layers):
            h = h @ w + b
            if i < len(self.layers) - 1:
                h = np.maximum(h, 0.0)
        loc = h[..., : len(self.low)]
        if self.meta.action_map in ZERO_CENTRED:  # lane_offset: [accel, offset] (agents.policy_drivers steers)
            return to_vehicle_action(np.tanh(loc), self.low, self.high)
        return self.low + (np.tanh(loc) + 1.0) * 0.5 * (self.high - self.low)

    __call__ = act

    def act_one(self, obs: np.ndarray) -> tuple[float, float] | None:
        """:meth:`act` of one ``(1, n_obs)`` observation as ``(accel, steer)`` floats, bit for bit
        (the same numpy calls on the same shapes, into one preallocated buffer per layer; the
        action map on floats); None for another shape or action map (use :meth:`act`)."""
        if obs.shape != self._in_shape or self.meta.action_map not in ZERO_CENTRED or len(self.low) != 2:
            return None
        bufs = self._bufs
        if bufs is None:
            bufs = self._bufs = [np.empty((1, w.shape[1])) for w, _ in self.layers]
            self._h0 = np.empty(self._in_shape)
        h = np.multiply(obs, self.inv_scale, out=self._h0)  # (obs as float64) * inv_scale
        if self.obs_clip is not None:
            np.clip(h, -self.obs_clip, self.obs_clip, out=h)
        last = len(self.layers) - 1
        for i, (w, b) in enumerate(self.layers):
            out = bufs[i]
            np.matmul(h, w, out=out)
            np.add(out, b, out=out)
            if i < last:
                np.maximum(out, 0.0, out=out)
            h = out
        u0, u1 = np.tanh(h[..., :2]).tolist()[0]
        (lo0, lo1), (hi0, hi1) = self._bounds
        u0 = u0 if u0 > -1.0 else -1.0  # np.clip: maximum, then minimum
        u0 = u0 if u0 < 1.0 else 1.0
        u1 = u1 if u1 > -1.0 else -1.0
        u1 = u1 if u1 < 1.0 else 1.0
        if not (u0 - u0 == 0.0 and u1 - u1 == 0.0):  # nan: np.clip keeps it, the floats would not
            return None
        return (u0 * hi0 if u0 >= 0.0 else -u0 * lo0), (u1 * hi1 if u1 >= 0.0 else -u1 * lo1)


def _layer_order(key: str) -> tuple:
    return tuple(int(p) if p.isdigit() else p for p in key.split("."))
