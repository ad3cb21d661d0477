"""Atomic file writes: a reader sees the old file or the new one, never half of one.

One implementation for every file tscbench writes in place of another (``report.json``,
``report.html``, ``stress.json``, checkpoints, traces, animations): the data goes to a temporary
file in the same folder, is flushed and ``fsync``-ed, made readable (0644, where ``mkstemp``
makes 0600) and renamed over the target with ``os.replace``; the folder is ``fsync``-ed so the
rename survives a crash where the platform allows it. On any error (a full disk, Ctrl-C) the
temporary file is removed and the target is untouched. Standard library only: ``tsc_core``,
``scenarios`` and ``agents`` all import it.

>>> atomic_write(Path("out/report.json"), b"{}")                      # doctest: +SKIP
>>> with atomic_path(Path("out/run.gif")) as tmp:                      # doctest: +SKIP
...     writer_that_needs_a_file_name(tmp)
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_path", "atomic_write"]


@contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str = ".tmp") -> Iterator[Path]:
    """A temporary file name next to ``path``; on leaving the block without an error it becomes
    ``path`` (mode 0644, ``os.replace``, folder fsync-ed), on an error it is removed.

    ``suffix``: the temporary file's ending (a writer that picks its format by the file name,
    such as imageio, needs the real one).
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; what we write is for reading
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    _fsync_folder(path.parent)


def atomic_write(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (see the module docstring); the data is fsync-ed."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def _fsync_folder(folder: Path) -> None:
    """Make a rename in ``folder`` durable; not every platform lets a folder be opened."""
    try:
        dfd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(dfd)
    except OSError:
        pass
    finally:
        os.close(dfd)
