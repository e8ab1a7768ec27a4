"""Atomic file writes: readers see either the old complete file or the new complete file, never a half-written one.

The data go to a temporary file in the destination folder (same file system, so the final rename is atomic),
which is flushed and ``fsync``-ed, given the permissions a plain ``open`` would have given it (``mkstemp``
creates files readable by the owner only), and moved over the destination with ``os.replace``; the folder is then
``fsync``-ed where the platform allows. If writing fails, the temporary file is removed and an existing file is
left untouched. Every model file, checkpoint, table and figure road_env writes goes through here.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any


def _default_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path`` for a writer that wants a file name (``model.save(tmp)``,
    ``fig.savefig(tmp)``); on success it replaces ``path`` atomically. The folder is created if needed."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    directory.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix or ".tmp", dir=directory)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, _default_mode())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    # Persist the rename itself; not possible on every platform (e.g. Windows), hence best effort.
    with contextlib.suppress(OSError):
        dir_fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)


def atomic_write(
    path: str | os.PathLike[str], write: Callable[[IO[Any]], None], *, text: bool = False
) -> Path:
    """Write ``path`` atomically: ``write`` is called once with the open temporary file (binary, or text with
    ``text=True``, UTF-8, universal newlines off). Returns the destination path."""
    path = Path(path)
    kwargs: dict[str, Any] = {"encoding": "utf-8", "newline": ""} if text else {}
    # The file closes before atomic_path's exit fsyncs and renames it.
    with atomic_path(path) as tmp, open(tmp, "w" if text else "wb", **kwargs) as f:
        write(f)
    return path
