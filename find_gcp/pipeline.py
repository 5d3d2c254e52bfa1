"""Run detection over a set of photos and assemble the GCP measurements.

``find_gcps`` is the one library call behind ``find-gcp detect``; a survey script calls it too.
One unreadable photo is a *problem* recorded in the result, never an exception that ends a run
of 2,000 photos.
"""

from __future__ import annotations

import logging
import os
import time
from typing import Callable, Iterable, List, Optional, Sequence, Union

from .detect import Detector, DetectorConfig, preset_config
from .errors import ImageReadError
from .images import discover_images, read_gray
from .measurements import assemble
from .types import ControlPointSet, ImageResult, Problem, RunResult, RunSummary

logger = logging.getLogger(__name__)

#: called after each image: (images done, images in total, that image's result)
Progress = Callable[[int, int, ImageResult], None]

PathLike = Union[str, "os.PathLike[str]"]


def process_image(path: str, detector: Detector) -> ImageResult:
    """Read one photo and detect its markers; a read failure becomes the result's problem."""
    try:
        gray = read_gray(path)
    except ImageReadError as exc:
        logger.warning("%s", exc)
        message = str(exc)
        prefix = f"{path}: "
        if message.startswith(prefix):
            message = message[len(prefix):]
        return ImageResult(path=path, width=0, height=0, problems=(Problem(path, message, "unreadable"),))
    result = detector.detect(gray, image=path)
    for problem in result.problems:
        logger.warning("%s", problem)
    return result


def find_gcps(
    paths: Union[PathLike, Iterable[PathLike]],
    config: Optional[DetectorConfig] = None,
    control_points: Optional[ControlPointSet] = None,
    *,
    limit: Optional[int] = None,
    recursive: bool = True,
    progress: Optional[Progress] = None,
) -> RunResult:
    """Detect markers in every photo under ``paths`` and match them to ``control_points``.

    ``paths`` are image files and/or folders (walked as ``find_gcp.images.discover_images``
    says). ``limit`` keeps the N best observations of each GCP. Results are in sorted path
    order and do not depend on the order of ``paths``.
    """
    started = time.perf_counter()
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    config = config if config is not None else preset_config()
    discovery = discover_images(paths, recursive=recursive)
    for problem in discovery.problems:
        logger.warning("%s", problem)
    detector = Detector(config)
    total = len(discovery.images)
    results: List[ImageResult] = []
    for done, path in enumerate(discovery.images, start=1):
        result = process_image(path, detector)
        results.append(result)
        if progress is not None:
            progress(done, total, result)
    return assemble_result(results, config, control_points, discovery.problems, limit=limit, started=started)


def assemble_result(
    results: Sequence[ImageResult],
    config: DetectorConfig,
    control_points: Optional[ControlPointSet],
    input_problems: Sequence[Problem] = (),
    *,
    limit: Optional[int] = None,
    started: Optional[float] = None,
) -> RunResult:
    """Per-image results -> the run's measurements, problems and summary."""
    results = sorted(results, key=lambda r: r.path)
    assembly = assemble(results, control_points, limit=limit)
    problems: List[Problem] = list(input_problems)
    for r in results:
        problems.extend(r.problems)
    problems.extend(assembly.problems)
    read = [r for r in results if r.ok]
    summary = RunSummary(
        images_total=len(results),
        images_read=len(read),
        images_skipped=len(results) - len(read),
        markers_found=sum(len(r.detections) for r in results),
        gcp_images=dict(assembly.gcp_images),
        unknown_ids=tuple(assembly.unknown_ids),
        duplicates=sum(1 for p in problems if p.kind == "duplicate"),
        elapsed_s=(time.perf_counter() - started) if started is not None else 0.0,
    )
    return RunResult(
        images=tuple(results),
        measurements=assembly.measurements,
        problems=tuple(problems),
        summary=summary,
        control_points=control_points,
        dictionary=config.dictionary,
    )

