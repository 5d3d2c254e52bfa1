"""Calibration accuracy on synthetic board photos rendered through a known camera.

    python bench/calibration.py [--views 24] [--size 1600x1200]

Two flights of the board: views covering the whole frame, and views only near the centre.
For each, find-gcp's calibration and plain cv2.calibrateCamera (full model, same detections)
are compared with the true camera: focal error, principal point error, and the image-space
model error (where true and estimated intrinsics send the same ray) over the whole image and
at its corners. Uses the test suite's renderer adapter (tests/calibration/synth.py).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

import cv2
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests", "calibration"))

from synth import TRUE_DIST, model_error, render_fast, views_covering  # noqa: E402

from find_gcp.calibration import BoardDetector, BoardSpec, calibrate  # noqa: E402
from find_gcp.synthetic.camera import Camera  # noqa: E402


def run(name, spec, K, size, dist, **kw):
    true = Camera(size[0], size[1], K, dist=dist)
    cams = views_covering(spec, K, size, dist, **kw)
    det = BoardDetector(spec)
    t0 = time.perf_counter()
    views = [det.detect(render_fast(c, spec, supersample=4, seed=i), f"{name}{i}") for i, c in enumerate(cams)]
    t1 = time.perf_counter()
    cal = calibrate(views, board=spec)
    t2 = time.perf_counter()
    used = [v for v in views if v.count >= 8]
    _, Kp, dp, _, _ = cv2.calibrateCamera([v.object_points.astype(np.float32) for v in used],
                                          [v.image_points.astype(np.float32) for v in used], size, None, None)
    f = K[0][0]
    print(f"\n{name}: {len(views)} views, {sum(v.count for v in views)} corners; render+detect {t1 - t0:.1f} s, "
          f"calibrate {t2 - t1:.2f} s; coverage reach {cal.coverage.reach:.0%}, corner cells "
          f"{sum(cal.coverage.corner_cells_covered)}/4")
    for w in cal.warnings:
        print(f"  warning: {w}")
    for label, Ke, de, model in (("find-gcp", cal.camera.K_array, cal.camera.dist_array, cal.camera.model),
                                 ("plain cv2.calibrateCamera", Kp, dp.reshape(-1), "full")):
        worst, corners = model_error(true, Ke, de, size, step=10)
        print(f"  {label:26s} model {model:8s} focal {100 * (Ke[0, 0] - f) / f:+.4f} % "
              f"pp err {np.hypot(Ke[0, 2] - K[0][2], Ke[1, 2] - K[1][2]):.2f} px  "
              f"model error max {worst:.2f} px, at image corners {corners:.2f} px")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--views", type=int, default=24)
    ap.add_argument("--size", default="1600x1200")
    a = ap.parse_args()
    w, h = (int(v) for v in a.size.split("x"))
    f = 0.875 * w
    K = ((f, 0.0, (w - 1) / 2 + 1.3), (0.0, f, (h - 1) / 2 - 1.7), (0.0, 0.0, 1.0))
    spec = BoardSpec("charuco", (14, 10), 16, 12, "DICT_4X4_100")
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, {os.cpu_count()} cpus; "
          f"python {platform.python_version()}, OpenCV {cv2.__version__}, numpy {np.__version__}")
    print(f"true camera {w}x{h}, f {f:g} px, pp ({K[0][2]:g}, {K[1][2]:g}), dist {TRUE_DIST}; board {spec.describe()}")
    run("whole frame", spec, K, (w, h), TRUE_DIST, n=a.views, spread=1.2, distance=0.33)
    run("centre only", spec, K, (w, h), TRUE_DIST, n=max(8, a.views // 2), spread=0.0, distance=0.42)


if __name__ == "__main__":
    main()
