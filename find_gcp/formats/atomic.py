"""Write a file so that readers see either the old file or the complete new one, never half.

A GCP file is often written over the one a surveyor already checked; a crash, a full disk or a
bug in a writer must not leave a truncated ``gcp_list.txt`` that ODM would then read happily.
So the text goes to a temporary file in the *same folder* (``os.replace`` is only atomic within
one file system), is flushed and fsync'ed, and only then replaces the target.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path
from typing import Iterator, TextIO, Union

PathLike = Union[str, "os.PathLike[str]"]


def _open_temp(target: Path) -> tuple[Path, int]:
    """Create a new, unique temporary file next to ``target``; return its path and descriptor."""
    while True:
        temp = target.with_name(f".{target.name}.{secrets.token_hex(4)}.tmp")
        try:
            # 0o666 lets the process umask decide the mode, as for a plain open(..., "w");
            # tempfile.mkstemp would make every GCP file private (0o600) instead.
            fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
        except FileExistsError:
            continue
        return temp, fd


@contextlib.contextmanager
def atomic_write_text(path: PathLike, *, encoding: str = "utf-8", newline: str = "\n") -> Iterator[TextIO]:
    """Context manager yielding a text stream; on a clean exit it replaces ``path`` atomically.

    On an exception inside the block the temporary file is removed, ``path`` is left as it was
    and the exception propagates. Defaults: UTF-8 without BOM, LF line endings on every OS.
    An existing target keeps its permission bits.
    """
    target = Path(path)
    temp, fd = _open_temp(target)
    try:
        with os.fdopen(fd, "w", encoding=encoding, newline=newline) as stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        with contextlib.suppress(FileNotFoundError):
            os.chmod(temp, os.stat(target).st_mode & 0o7777)
        os.replace(temp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(temp)
        raise
    _fsync_folder(target.parent)


def _fsync_folder(folder: Path) -> None:
    """Make the rename itself durable (POSIX); folders cannot be opened for this on Windows."""
    if os.name != "posix":
        return
    with contextlib.suppress(OSError):
        fd = os.open(folder if str(folder) else ".", os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
