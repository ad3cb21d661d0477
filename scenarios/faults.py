"""The controller fault model: fault kinds, the fallback action, and the per-episode bookkeeping.

Both controller kinds (:mod:`scenarios.exec_controller`, :mod:`scenarios.python_controller`)
record their faults and clipped actions through :class:`FaultRecorder`, which also validates
every action a controller returns.

Faults
------
Each misbehaviour is a :class:`Fault` ``(t, kind, message)``; ``kind`` is one of
:data:`FAULT_KINDS`:

==================  =====================================================================
``malformed``       a line that is not JSON, not an object, too long, an ``action`` that is
                    not a list of numbers, or an unsolicited line on stdout
``missing_action``  an answer without ``action`` (or ``"action": null``)
``non_finite``      an action component that is NaN, +-inf or ``null``
``wrong_length``    an action with the wrong number of components
``timeout``         no answer within the step timeout (or stdin not writable within it)
``crash``           the process exited with a non-zero status or a signal (the message has
                    the exit status and the last lines of its stderr)
``early_exit``      the process exited with status 0 (or closed stdout) before ``close``
``start_failed``    the command cannot be run, or no ``ready`` within the hello timeout
``exception``       an in-process Python controller raised (any ``BaseException``, e.g.
                    ``SystemExit`` or ``GeneratorExit``; ``KeyboardInterrupt`` is the user's)
==================  =====================================================================

At the first fault of an episode the controller is marked :attr:`faulted`, the process is
killed, and from then on until the next :meth:`reset` :meth:`act` returns the **fallback
action** without consulting the controller: full brake and zero steering, i.e.
``action_low[0]`` for the acceleration and every other component 0 clipped into its bounds
(:func:`fallback_action`). The runner may also end the episode at the first fault: it reads
:attr:`faulted`. At the next :meth:`reset` a faulted or dead controller is restarted (kill,
spawn, hello, ready), so one bad episode does not spoil the run. A fault found outside an
episode (a failed :meth:`start`, or the program exiting between episodes) is recorded in the
next episode, which is then faulted from its start.

Out-of-bounds actions are **clipped** into ``[action_low, action_high]`` and counted (not a
fault): :attr:`~FaultRecorder.clipped_steps` per episode, the first few in
:attr:`~FaultRecorder.clip_events`.

Standard library and numpy only (no torch).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

__all__ = ["FAULT_KINDS", "MAX_CLIP_EVENTS", "Fault", "FaultRecorder", "fallback_action"]

FAULT_KINDS: tuple[str, ...] = (
    "malformed",
    "missing_action",
    "non_finite",
    "wrong_length",
    "timeout",
    "crash",
    "early_exit",
    "start_failed",
    "exception",
)

MAX_CLIP_EVENTS = 20
"""How many clipped actions are kept per episode in ``clip_events`` (all are counted)."""


@dataclass(frozen=True)
class Fault:
    """One controller fault: simulation time ``t`` [s], ``kind`` (:data:`FAULT_KINDS`), ``message``."""

    t: float
    kind: str
    message: str

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault kind {self.kind!r}; expected one of {FAULT_KINDS}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)



def fallback_action(low: Sequence[float], high: Sequence[float]) -> np.ndarray:
    """Safe action used after a fault: full brake (``low[0]``), 0 for the rest, within bounds."""
    lo = np.asarray(low, dtype=np.float64)
    hi = np.asarray(high, dtype=np.float64)
    a = np.clip(np.zeros_like(lo), lo, hi)
    if a.size:
        a[0] = lo[0]
    return a


# ----------------------------------------------------------------------------- common part


class FaultRecorder:
    """Fault and clip bookkeeping and action validation shared by both controller kinds."""

    def __init__(self) -> None:
        self.faults: list[Fault] = []
        """Faults of the current episode (cleared at :meth:`reset`)."""
        self.faulted: bool = False
        """True once the current episode has a fault; :meth:`act` then returns the fallback."""
        self.clipped_steps: int = 0
        """Steps of the current episode whose action was clipped into the bounds."""
        self.clip_events: list[dict[str, Any]] = []
        """The first :data:`MAX_CLIP_EVENTS` clipped actions: ``{"t", "action", "clipped"}``."""
        self.episode: int | None = None
        self._pending: list[Fault] = []  # faults found outside an episode, go to the next one
        self._in_episode = False
        self._low: np.ndarray | None = None
        self._high: np.ndarray | None = None
        self._fallback = np.zeros(0)

    # -- bounds -----------------------------------------------------------------------
    def _set_bounds(self, hello: Mapping[str, Any]) -> None:
        low, high = hello.get("action_low"), hello.get("action_high")
        if low is None or high is None:
            self._low = self._high = None
            self._fallback = np.array([0.0, 0.0])
            return
        self._low = np.asarray(low, dtype=np.float64)
        self._high = np.asarray(high, dtype=np.float64)
        self._fallback = fallback_action(self._low, self._high)

    @property
    def fallback(self) -> np.ndarray:
        """The fallback action (a copy): full brake, zero steering."""
        return self._fallback.copy()

    def episode_faults(self) -> list[Fault]:
        """The current (or just ended) episode's faults, in the order they happened."""
        return list(self.faults)

    def episode_report(self) -> dict[str, Any]:
        """What the compliance report needs about the controller for the current episode."""
        return {
            "faulted": self.faulted,
            "faults": [f.to_dict() for f in self.faults],
            "clipped_steps": self.clipped_steps,
            "clip_events": [dict(e) for e in self.clip_events],
        }

    # -- recording ----------------------------------------------------------------------
    def _record(self, t: float, kind: str, message: str) -> None:
        fault = Fault(float(t), kind, message)
        if self._in_episode:
            self.faults.append(fault)
            self.faulted = True
        else:
            self._pending.append(fault)

    def _begin_episode(self, info: Mapping[str, Any]) -> None:
        ep = info.get("episode")
        self.episode = None if ep is None else int(ep)
        self.faults = self._pending
        self._pending = []
        self.faulted = bool(self.faults)
        self.clipped_steps = 0
        self.clip_events = []
        self._in_episode = True

    def _check_action(self, raw: Any, t: float) -> np.ndarray | None:
        """Validate and clip a controller's action; record a fault and return None if bad."""
        if raw is None:
            self._record(t, "missing_action", "no action")
            return None
        if isinstance(raw, np.ndarray):
            raw = raw.tolist()
        if isinstance(raw, (str, bytes, Mapping)) or not isinstance(raw, (list, tuple)):
            self._record(t, "malformed", f"action is not a list of numbers: {_short(raw)}")
            return None
        values: list[float] = []
        for v in raw:
            if v is None:
                values.append(math.nan)
            elif isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
                self._record(t, "malformed", f"action is not a list of numbers: {_short(raw)}")
                return None
            else:
                try:
                    values.append(float(v))
                except OverflowError:  # an integer too large for a float
                    values.append(math.inf)
        low, high = self._low, self._high
        if low is not None and high is not None and len(values) == low.size:
            # the usual case on floats: finite and inside the bounds, returned as given (np.clip
            # would change nothing); anything else takes the numpy checks below
            inside = True
            for v, lo, hi in zip(values, low.tolist(), high.tolist()):
                if not (lo <= v <= hi and v - v == 0.0):  # False for nan and inf too
                    inside = False
                    break
            if inside:
                return np.array(values, dtype=np.float64)
        a = np.asarray(values, dtype=np.float64)
        n = None if self._low is None else self._low.size
        if n is not None and a.size != n:
            self._record(t, "wrong_length", f"action has {a.size} components, expected {n}: {_short(raw)}")
            return None
        if not np.all(np.isfinite(a)):
            self._record(t, "non_finite", f"action has non-finite components: {_short(raw)}")
            return None
        if self._low is not None and self._high is not None:
            c = np.clip(a, self._low, self._high)
            if not np.array_equal(c, a):
                self.clipped_steps += 1
                if len(self.clip_events) < MAX_CLIP_EVENTS:
                    self.clip_events.append({"t": float(t), "action": a.tolist(), "clipped": c.tolist()})
                a = c
        return a


def _short(obj: Any, limit: int = 200) -> str:
    text = repr(obj)
    return text if len(text) <= limit else text[:limit] + "..."


_Recorder = FaultRecorder  # the name before the split of scenarios/external.py
