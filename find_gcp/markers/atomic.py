"""Write several files all-or-nothing (as far as a file system allows).

Every output is first written in full to a temporary file next to its target, then the
temporaries are renamed over the targets. A failure while writing (unwritable folder, full
disk) leaves no target touched and no temporary behind. Same idea as
``find_gcp.formats.atomic.atomic_write_text``, for bytes and for a set of files (a PDF, or one
PNG per marker), which that text-stream context manager does not cover.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path
from typing import Dict, List

from ..errors import OutputError


def write_files_atomically(files: Dict[Path, bytes]) -> List[Path]:
    for target in files:
        # checked up front: os.replace would fail only after earlier files had been replaced
        if target.is_dir():
            raise OutputError(f"cannot write {target}: it is a folder; choose another output name")
    temps: List[Path] = []
    try:
        for target, data in files.items():
            temp = target.with_name(f".{target.name}.{secrets.token_hex(4)}.tmp")
            try:
                with open(temp, "xb") as f:
                    temps.append(temp)
                    f.write(data)
                    f.flush()
                    os.fsync(f.fileno())
            except OSError as exc:
                raise OutputError(f"cannot write {target}: {exc.strerror or exc}; check that the folder "
                                  f"{target.parent} exists and is writable") from exc
        for temp, target in zip(temps, files):
            os.replace(temp, target)
    except BaseException:
        for temp in temps:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(temp)
        raise
    return list(files)
