"""The ``exec:`` wire protocol: its version, the messages the bench builds, and their encoding.

One JSON object per line each way on a controller program's stdin/stdout (``docs/protocol.md``).
This module owns what goes on the wire: :data:`PROTOCOL_VERSION`, the ``hello`` message
(:func:`make_hello`) and the one encoder every message goes through (:func:`encode_message`).

Encoding: messages are compact, deterministic JSON (:func:`encode_message`): no spaces,
keys in the order the bench builds them, floats as Python ``repr`` (shortest round-trip),
numpy values as plain numbers; a non-finite number (NaN, +-inf) in an observation or state
is sent as ``null``, since JSON has no such values.


Standard library and numpy only (no torch).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["PROTOCOL_VERSION", "encode_message", "encode_plain", "make_hello"]

#: the encoder of every protocol line, made once (``json.dumps`` with these options builds a new one
#: per call): compact separators, ASCII, no NaN; its ``encode`` is ``json.dumps``'s text
_LINE = json.JSONEncoder(separators=(",", ":"), ensure_ascii=True, allow_nan=False)

PROTOCOL_VERSION: int = 1
"""Version of the ``exec:`` line protocol (``docs/protocol.md``)."""


def _jsonable(obj: Any) -> Any:
    """Plain JSON values: numpy -> Python, non-finite floats -> None, tuples -> lists."""
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, np.integer)) and not isinstance(obj, np.bool_):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if hasattr(obj, "item") and callable(obj.item):  # other numpy scalars
        return _jsonable(obj.item())
    return str(obj)


def encode_message(msg: Mapping[str, Any]) -> bytes:
    """One protocol line: compact JSON (no spaces, keys in insertion order) and ``\\n``.

    numpy arrays and scalars become plain numbers and lists; NaN and +-inf become ``null``
    (JSON has no non-finite numbers); any other unknown object becomes its ``str``. The
    result depends only on the values, so the same message always gives the same bytes.
    """
    text = _LINE.encode(_jsonable(msg))
    return text.encode("ascii") + b"\n"


def encode_plain(msg: Mapping[str, Any]) -> bytes:
    """:func:`encode_message` of a message whose keys are all ``str``, faster where its values are
    plain JSON values already (dicts, lists, str, int, float, bool, None: then the encoding is
    theirs, the same bytes); anything else (numpy values, non-finite floats) goes through
    :func:`encode_message`."""
    try:
        text = _LINE.encode(msg)
    except (TypeError, ValueError):  # a numpy value, a non-finite float: the general path
        return encode_message(msg)
    return text.encode("ascii") + b"\n"


def make_hello(
    *,
    scenario: str,
    role: str,
    dt: float,
    observation_names: Sequence[str],
    action_low: Sequence[float],
    action_high: Sequence[float],
    regions: Mapping[str, Any],
    **extra: Any,
) -> dict[str, Any]:
    """The ``hello`` message (the runner may add fields; controllers ignore unknown ones)."""
    low = [float(v) for v in action_low]
    high = [float(v) for v in action_high]
    if len(low) != len(high) or not low:
        raise ValueError("action_low and action_high must be nonempty and of equal length")
    if any(lo > hi for lo, hi in zip(low, high)):
        raise ValueError(f"action_low {low} exceeds action_high {high}")
    return {
        "type": "hello",
        "protocol": PROTOCOL_VERSION,
        "scenario": scenario,
        "role": role,
        "dt": float(dt),
        "observation_names": list(observation_names),
        "action_low": low,
        "action_high": high,
        "regions": dict(regions),
        **extra,
    }
