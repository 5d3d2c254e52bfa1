"""Hand-built RunResults for the writer tests."""

from __future__ import annotations

import types
from typing import Dict, List, Optional, Sequence, Tuple

import pytest

from find_gcp.types import (
    ControlPoint,
    ControlPointSet,
    CoordinateText,
    GcpMeasurement,
    ImageResult,
    MarkerDetection,
    Problem,
    RunResult,
    RunSummary,
)


@pytest.fixture
def odm_crs_header():
    """The function the ODM and JSON writers take their CRS line from."""
    from find_gcp.coordinates import odm_crs_header

    return odm_crs_header


def detection(image: str, marker_id: int, centre=(100.0, 200.0), side: float = 40.0,
              score: float = 0.9, corners=None, decode_margin=None, fit_residual=None,
              contrast=None) -> MarkerDetection:
    """An axis-aligned square marker of ``side`` pixels around ``centre`` unless ``corners``."""
    col, row = centre
    h = side / 2
    if corners is None:
        corners = ((col - h, row - h), (col + h, row - h), (col + h, row + h), (col - h, row + h))
    return MarkerDetection(image=image, marker_id=marker_id, corners=tuple(corners),
                           centre=(col, row), side_px=side, score=score, decode_margin=decode_margin,
                           fit_residual=fit_residual, contrast=contrast)


def point(label: str, x: str, y: str, z: str, marker_id: Optional[int] = None) -> ControlPoint:
    if marker_id is None and label.isdigit():
        marker_id = int(label)
    return ControlPoint(label=label, x=float(x), y=float(y), z=float(z),
                        text=CoordinateText(x, y, z), marker_id=marker_id, source="gcps.txt:1")


def result(
    images: Dict[str, Sequence[MarkerDetection]],
    points: Optional[Sequence[ControlPoint]] = None,
    crs="default",
    drop: Sequence[Tuple[str, int]] = (),
    problems: Sequence[Problem] = (),
) -> RunResult:
    """A RunResult as the pipeline would build it: measurements for every detection of a known
    id, except (image, marker_id) pairs in ``drop`` (as --limit would), sorted by label, image."""
    image_results = tuple(
        ImageResult(path=path, width=4000, height=3000,
                    detections=tuple(sorted(dets, key=lambda d: d.marker_id)))
        for path, dets in sorted(images.items())
    )
    control_points = None
    measurements: List[GcpMeasurement] = []
    if points is not None:
        if crs == "default":
            import pyproj

            crs = pyproj.CRS.from_epsg(32633)
        control_points = ControlPointSet(points=tuple(points), crs=crs, source="gcps.txt")
        by_id = control_points.by_marker_id()
        for r in image_results:
            for d in r.detections:
                if d.marker_id in by_id and (r.path, d.marker_id) not in drop:
                    measurements.append(GcpMeasurement(point=by_id[d.marker_id], image=r.path,
                                                       col=d.col, row=d.row, detection=d))
        measurements.sort(key=lambda m: (m.point.label, m.image))
    summary = RunSummary(images_total=len(image_results), images_read=len(image_results),
                         markers_found=sum(len(r.detections) for r in image_results))
    return RunResult(images=image_results, measurements=tuple(measurements),
                     problems=tuple(problems), summary=summary,
                     control_points=control_points, dictionary="DICT_4X4_100")


A = "/flight/a/DJI_0001.JPG"
B = "/flight/a/DJI_0002.JPG"

GCP1 = ("1", "647394.012", "5219874.50", "102.3")
GCP7 = ("7", "647410.5", "5219880.125", "101.07")


@pytest.fixture
def survey() -> RunResult:
    """Two photos: GCP 1 in both, GCP 7 in the second, unknown marker 5 in the first."""
    return result(
        {
            A: [detection(A, 1, (1024.5, 768.25)), detection(A, 5, (30.0, 40.0))],
            B: [detection(B, 1, (1100.125, 800.0)), detection(B, 7, (2000.0, 1500.3333))],
        },
        points=[point(*GCP1), point(*GCP7)],
    )


@pytest.fixture
def make():
    """The factory helpers, for tests that build their own runs."""
    return types.SimpleNamespace(detection=detection, point=point, result=result, A=A, B=B,
                                 GCP1=GCP1, GCP7=GCP7)
