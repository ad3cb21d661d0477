"""Reading untrusted input files with limits: size, file kind, YAML aliases, nesting, duplicate keys.

Chart files and traces come from users and from other programs, so reading them must neither
hang (a FIFO without a writer, ``/dev/zero``), nor exhaust memory (a huge file, YAML aliases
that expand a 400-byte file into a million nodes), nor crash (a 10,000-deep nesting), nor
silently pick one of two values (a duplicated key). This module owns those checks:

- :func:`read_bounded`: the path must name a regular file (checked on the open descriptor, which
  is opened non-blocking so a FIFO cannot block) no larger than a limit, and at most that many
  bytes are read. Limits: :data:`MAX_CHART_BYTES` (4 MiB) for chart files, :data:`MAX_TRACE_BYTES`
  (512 MiB) for traces; override them with the environment variables ``TSCBENCH_MAX_CHART_BYTES``
  and ``TSCBENCH_MAX_TRACE_BYTES`` (bytes) or the ``max_bytes`` argument of the readers.
- :func:`load_yaml`: YAML through the safe loader (libyaml when available), after one pass over
  the parser's events that refuses nesting deeper than :data:`MAX_NESTING`, aliases that would
  expand to more than :data:`MAX_YAML_NODES` nodes and recursive aliases, all *before* anything is
  expanded. Then duplicate keys in a mapping are an error naming both lines. Plain scalars such
  as ``1e3`` (a string in YAML 1.1) are read as numbers, as YAML 1.2 and JSON do.
- :func:`load_json`: JSON after one linear scan that refuses nesting deeper than
  :data:`MAX_NESTING` and finds duplicate keys (named with both lines).

Every problem raises :class:`InputError` with a 1-based line (and column) where known; the
chart-file and trace readers turn it into their own located errors. Standard library and
PyYAML only.
"""

from __future__ import annotations

import bisect
import json
import os
import re
import stat
from typing import Any

import yaml

__all__ = [
    "MAX_CHART_BYTES",
    "MAX_NESTING",
    "MAX_TRACE_BYTES",
    "MAX_YAML_NODES",
    "InputError",
    "chart_byte_limit",
    "load_json",
    "load_yaml",
    "read_bounded",
    "trace_byte_limit",
]

MAX_CHART_BYTES = 4 * 1024 * 1024
"""Default size limit of a chart file [bytes]."""
MAX_TRACE_BYTES = 512 * 1024 * 1024
"""Default size limit of a trace file [bytes]."""
MAX_NESTING = 100
"""Deepest nesting of mappings / lists in a chart file (a chart level is about two)."""
MAX_YAML_NODES = 200_000
"""Most nodes a YAML document may have once its aliases are expanded."""


class InputError(ValueError):
    """Bad input: ``message``, and ``line`` / ``col`` (1-based) where known."""

    def __init__(self, message: str, line: int | None = None, col: int | None = None) -> None:
        super().__init__(message)
        self.message, self.line, self.col = message, line, col


def _env_limit(name: str, default: int) -> int:
    text = os.environ.get(name, "").strip()
    if not text:
        return default
    try:
        value = int(float(text))
    except ValueError:
        return default
    return value if value > 0 else default


def chart_byte_limit() -> int:
    """The chart-file size limit in force (``TSCBENCH_MAX_CHART_BYTES`` or :data:`MAX_CHART_BYTES`)."""
    return _env_limit("TSCBENCH_MAX_CHART_BYTES", MAX_CHART_BYTES)


def trace_byte_limit() -> int:
    """The trace size limit in force (``TSCBENCH_MAX_TRACE_BYTES`` or :data:`MAX_TRACE_BYTES`)."""
    return _env_limit("TSCBENCH_MAX_TRACE_BYTES", MAX_TRACE_BYTES)


_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def open_regular(path: str, limit: int, env_name: str) -> tuple[int, int]:
    """Open ``path`` for reading without blocking; (fd, size) if it is a regular file within
    ``limit`` bytes, else :class:`InputError` (the descriptor is then closed)."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise InputError(f"cannot read the file: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = next((k for test, k in _KINDS if test(st.st_mode)), "a special file")
            raise InputError(f"not a regular file but {kind}: only regular files are read")
        if st.st_size > limit:
            raise InputError(f"the file has {st.st_size:,} bytes, more than the limit of {limit:,} (set {env_name})")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd, st.st_size


def read_bounded(path: str, limit: int, env_name: str = "TSCBENCH_MAX_CHART_BYTES") -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them (more is an error)."""
    fd, _ = open_regular(path, limit, env_name)
    chunks = []
    total = 0
    try:
        while True:
            chunk = os.read(fd, min(1 << 20, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > limit:
                raise InputError(f"the file grew past the limit of {limit:,} bytes while being read (set {env_name})")
    except OSError as exc:
        raise InputError(f"cannot read the file: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    return b"".join(chunks)


# ---------------------------------------------------------------------------------------------
# YAML


_Base = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class ChartLoader(_Base):  # type: ignore[misc, valid-type]
    """The safe loader, with YAML 1.2 / JSON floats (``1e3``, ``-2E-5``) read as numbers."""


ChartLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def _check_events(text: str) -> None:
    """Depth, alias expansion and recursive aliases, from the event stream (nothing expanded)."""
    sizes: dict[str, int] = {}
    stack: list[list] = []  # [anchor, nodes in it so far, itself included]
    total = 0  # every node of the expanded document, counted once (linear in the events)
    try:
        for ev in yaml.parse(text, Loader=ChartLoader):
            if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                if len(stack) >= MAX_NESTING:
                    m = ev.start_mark
                    raise InputError(f"nested more than {MAX_NESTING} levels deep", m.line + 1, m.column + 1)
                stack.append([ev.anchor, 1])
                n = 1  # the container itself; its children are counted as they come
            elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                anchor, size = stack.pop()
                if anchor is not None:
                    sizes[anchor] = size
                if stack:
                    stack[-1][1] += size  # the parent's size (an alias of it expands to all of it)
                continue  # its nodes are already in total
            elif isinstance(ev, yaml.ScalarEvent):
                n = 1
                if ev.anchor is not None:
                    sizes[ev.anchor] = 1
                if stack:
                    stack[-1][1] += 1
            elif isinstance(ev, yaml.AliasEvent):
                m = ev.start_mark
                if ev.anchor not in sizes:
                    open_anchors = {a for a, _ in stack}
                    why = "a recursive alias" if ev.anchor in open_anchors else "an undefined alias"
                    raise InputError(f"{why} *{ev.anchor}", m.line + 1, m.column + 1)
                n = sizes[ev.anchor]
                if stack:
                    stack[-1][1] += n
            else:
                continue
            total += n
            if total > MAX_YAML_NODES:
                m = ev.start_mark
                raise InputError(
                    f"the document expands to more than {MAX_YAML_NODES:,} nodes (aliases are expanded)",
                    m.line + 1, m.column + 1,
                )
    except yaml.YAMLError:
        return  # reported with its place by the loader itself


def _key_id(node: Any) -> tuple | None:
    if isinstance(node, yaml.ScalarNode):
        return (node.tag, node.value)
    return None


def _check_duplicates(root: Any) -> None:
    seen: set[int] = set()
    stack = [root]
    while stack:
        node = stack.pop()
        if node is None or id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, yaml.MappingNode):
            first: dict[tuple, Any] = {}
            for k, v in node.value:
                kid = _key_id(k)
                if kid is not None:
                    if kid in first:
                        a, b = first[kid].start_mark, k.start_mark
                        raise InputError(
                            f"duplicate key {k.value!r} (first at line {a.line + 1}, again at line {b.line + 1})",
                            b.line + 1, b.column + 1,
                        )
                    first[kid] = k
                stack.append(k)
                stack.append(v)
        elif isinstance(node, yaml.SequenceNode):
            stack.extend(node.value)


def load_yaml(text: str) -> tuple[Any, Any]:
    """(data, root node) of one YAML document, checked as the module docstring says.

    Raises :class:`InputError` for a limit or a duplicate key, ``yaml.YAMLError`` for bad YAML.
    """
    _check_events(text)
    loader = ChartLoader(text)
    try:
        root = loader.get_single_node()
        _check_duplicates(root)
        data = None if root is None else loader.construct_document(root)
    finally:
        loader.dispose()
    return data, root


# ---------------------------------------------------------------------------------------------
# JSON


_JSON_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|[{}\[\]:]')


def load_json(text: str) -> Any:
    """One JSON document, checked for nesting depth and duplicate keys (named with both lines).

    Raises :class:`InputError` for a limit or a duplicate key, ``json.JSONDecodeError`` for bad JSON.
    """
    newlines = [m.start() for m in re.finditer("\n", text)]

    def where(pos: int) -> tuple[int, int]:
        line = bisect.bisect_right(newlines, pos)
        return line + 1, pos - (newlines[line - 1] + 1 if line else 0) + 1

    stack: list[dict | None] = []  # one per open container: its keys (an object) or None (an array)
    last: tuple[str, int] | None = None
    dup: InputError | None = None
    for m in _JSON_TOKEN.finditer(text):
        tok = m.group()
        if tok in ("{", "["):
            if len(stack) >= MAX_NESTING:
                raise InputError(f"nested more than {MAX_NESTING} levels deep", *where(m.start()))
            stack.append({} if tok == "{" else None)
        elif tok in ("}", "]"):
            if stack:
                stack.pop()
        elif tok == ":":
            keys = stack[-1] if stack else None
            if keys is not None and last is not None and dup is None:
                key, pos = last
                if key in keys:
                    (l1, _), (l2, c2) = where(keys[key]), where(pos)
                    dup = InputError(f"duplicate key {key!r} (first at line {l1}, again at line {l2})", l2, c2)
                else:
                    keys[key] = pos
            last = None
            continue
        else:
            try:
                last = (json.loads(tok), m.start())
            except ValueError:
                last = None
            continue
        last = None
    data = json.loads(text)  # syntax errors first: a duplicate in broken JSON means little
    if dup is not None:
        raise dup
    return data
