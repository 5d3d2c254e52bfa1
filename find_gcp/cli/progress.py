"""Progress bars for the CLI (tqdm on stderr), fed by the library's progress callback."""

from __future__ import annotations

import sys
from contextlib import contextmanager
from typing import Callable, Iterator, Optional

from ..pipeline import Progress
from ..types import ImageResult


def wanted(quiet: bool) -> bool:
    """A bar only for a person watching: not with -q, not when stderr is a file or a pipe."""
    return not quiet and hasattr(sys.stderr, "isatty") and sys.stderr.isatty()


@contextmanager
def _tqdm(enabled: bool, unit: str):
    """A tqdm bar on stderr (closed on exit), or None when disabled."""
    if not enabled:
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(total=0, unit=unit, file=sys.stderr, dynamic_ncols=True, leave=False)
    try:
        yield bar
    finally:
        bar.close()


@contextmanager
def progress_bar(enabled: bool, unit: str = "img") -> Iterator[Optional[Progress]]:
    """Yield a callback for ``find_gcps(progress=...)`` drawing images done / total, markers
    found, rate and ETA; yield None when disabled."""
    with _tqdm(enabled, unit) as bar:
        if bar is None:
            yield None
            return
        markers = 0

        def update(done: int, total: int, result: ImageResult) -> None:
            nonlocal markers
            if bar.total != total:
                bar.total = total
            markers += len(result.detections)
            bar.set_postfix(markers=markers, refresh=False)
            bar.update(done - bar.n)

        yield update


@contextmanager
def count_bar(enabled: bool, unit: str = "img") -> Iterator[Optional[Callable[[int, int], None]]]:
    """Yield a ``progress(done, total)`` callback drawing done / total, rate and ETA (for
    ``undistort_photos``); yield None when disabled."""
    with _tqdm(enabled, unit) as bar:
        if bar is None:
            yield None
            return

        def update(done: int, total: int) -> None:
            if bar.total != total:
                bar.total = total
            bar.update(done - bar.n)

        yield update
