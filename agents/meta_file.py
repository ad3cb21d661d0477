"""Reading a checkpoint's ``meta.json`` under hostile input (issue 25), standard library and
``tsc_core`` only.

:func:`read_meta_dict` reads only a regular file (a FIFO or a device is refused without waiting
on it) of at most :data:`MAX_META_BYTES`, decodes it as UTF-8, parses strict JSON (no ``NaN`` or
``Infinity``, at most ``tsc_core.syntax.inputs.MAX_NESTING`` levels, duplicate keys named with their
lines, no integer of more digits than Python reads) and checks that it is an object whose known
fields have their JSON types. Every fault is a :class:`MetaFileError` naming the file and the
field; :func:`agents.policy.read_meta` turns it into a ``CheckpointError`` (exit status 2).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["MAX_META_BYTES", "MetaFileError", "read_meta_dict"]

MAX_META_BYTES = 4 * 2**20
"""The largest ``meta.json`` read (a shipped one is a few KiB)."""
FIELD_TYPES: dict[str, type] = {
    "scenario": str, "role": str, "observation_names": list, "action_low": list, "action_high": list,
    "hidden": list, "obs_scale": list, "action_map": str, "activation": str, "config": dict,
    "evaluation": dict, "training": dict, "version": int,
}
"""The JSON type of each field of ``agents.policy.CheckpointMeta``."""
_TYPE_WORDS = {str: "a string", list: "an array", dict: "an object", int: "an integer"}


class MetaFileError(ValueError):
    """A ``meta.json`` that cannot be used; the message names the file and what is wrong."""


def read_meta_dict(path: str | Path) -> dict[str, Any]:
    """The object in the ``meta.json`` at ``path``, checked (see the module docstring)."""
    from tsc_core.io.strictjson import loads_strict
    from tsc_core.syntax.inputs import InputError, load_json, read_bounded

    p = Path(path)
    try:
        text = read_bounded(str(p), MAX_META_BYTES, "agents.meta_file.MAX_META_BYTES").decode("utf-8")
        data = load_json(text)
        loads_strict(text)  # NaN / Infinity are not JSON
    except InputError as exc:
        where = f" (line {exc.line}, column {exc.col})" if exc.line else ""
        raise MetaFileError(f"{p}: cannot read checkpoint metadata: {exc.message}{where}") from None
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:  # JSONDecodeError is a ValueError
        raise MetaFileError(f"{p}: cannot read checkpoint metadata: {type(exc).__name__}: {str(exc)[:200]}") from None
    if not isinstance(data, dict):
        raise MetaFileError(f"{p}: malformed checkpoint metadata: expected a JSON object, got {type(data).__name__}")
    clip = data.get("obs_clip")
    if clip is not None and (isinstance(clip, bool) or not isinstance(clip, (int, float)) or not clip > 0):
        raise MetaFileError(f"{p}: malformed checkpoint metadata: field 'obs_clip' must be a number > 0 or null,"
                            f" got {clip!r}"[:300])
    for key, typ in FIELD_TYPES.items():
        v = data.get(key)
        if key in data and (not isinstance(v, typ) or (typ is int and isinstance(v, bool))):
            raise MetaFileError(f"{p}: malformed checkpoint metadata: field {key!r} must be {_TYPE_WORDS[typ]},"
                                f" got {type(v).__name__}")
    return data
