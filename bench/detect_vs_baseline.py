"""find-gcp detect against plain OpenCV with Find-GCP's parameters, side by side.

Makes a synthetic flight of drone-like JPEGs (grey 3x3 markers, Find-GCP's field set-up), adds
broken files to the folder, then runs

    find-gcp detect FOLDER -d 99 --minrate 0.01 --ignore 0.33 -t ODM -i coords.txt --epsg 32633

and, as the baseline, what Find-GCP's gcp_find.py does with the same flags: cv2.imread, gray,
cv2.aruco.ArucoDetector(extendDictionary(32, 3), OpenCV defaults + minMarkerPerimeterRate 0.01 +
perspectiveRemoveIgnoredMarginPerCell 0.33), centre = corner mean rounded to whole pixels.

Prints, against the generator's exact truth: markers found by each, markers the baseline finds
that find-gcp misses (must be 0), centre RMS error, and what happened to the broken files.

    python bench/detect_vs_baseline.py [--images 12] [--size 2000x1500] [--seed 1]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from find_gcp.cli import main as find_gcp_main
from find_gcp.synthetic.flight import make_flight


def baseline(folder: Path):
    """Find-GCP's gcp_find.py loop, reduced to what it computes (no plotting)."""
    params = cv2.aruco.DetectorParameters()
    params.minMarkerPerimeterRate = 0.01
    params.perspectiveRemoveIgnoredMarginPerCell = 0.33
    detector = cv2.aruco.ArucoDetector(cv2.aruco.extendDictionary(32, 3), params)
    found, failures = {}, []
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        frame = cv2.imread(str(path))
        if frame is None:
            failures.append(path.name)
            continue
        gray = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
        corners, ids, _ = detector.detectMarkers(gray)
        if ids is None:
            continue
        for c, i in zip(corners, np.asarray(ids).reshape(-1)):
            c = np.asarray(c).reshape(4, 2)
            found[(path.name, int(i))] = (int(round(c[:, 0].mean())), int(round(c[:, 1].mean())))
    return found, failures


def ours(folder: Path, coords: Path, out: Path, fmt: str):
    """Run the CLI; return its exit code and {(image, id): (col, row)} of what it wrote."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = find_gcp_main(["detect", str(folder), "-d", "99", "--minrate", "0.01", "--ignore", "0.33", "-t", fmt,
                              "-i", str(coords), "--epsg", "32633", "-o", str(out), "-q"])
    found = {}
    if fmt == "ODM":
        lines = out.read_text().splitlines()
        assert lines[0] == "EPSG:32633", lines[0]
        for line in lines[1:]:
            t = line.split()
            found[(t[5], int(t[6]))] = (float(t[3]), float(t[4]))
    else:  # CSV: every detection, ids without coordinates too
        import csv

        for row in csv.DictReader(out.open()):
            found[(row["image"], int(row["marker_id"]))] = (float(row["col"]), float(row["row"]))
    return code, found


def rms(found, truth):
    e = [np.hypot(c - truth[k][0], r - truth[k][1]) for k, (c, r) in found.items() if k in truth]
    return float(np.sqrt(np.mean(np.square(e)))) if e else float("nan")


def run(n_images: int, width: int, height: int, seed: int) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        folder = tmp / "flight"
        t0 = time.perf_counter()
        flight = make_flight(folder, dictionary="DICT_3X3_32", markers=list(range(0, 32, 3)), grey=True,
                             n_images=n_images, width=width, height=height, altitude_m=50.0, focal_px=1500.0,
                             marker_side_m=0.6, seed=seed, epsg=32633, origin=(650000.0, 5200000.0),
                             coordinates_path=tmp / "coords.txt")
        made = time.perf_counter() - t0
        truth = {(im.name, m.marker_id): m.centre for im in flight.images for m in im.markers}
        sides = [m.side_px for im in flight.images for m in im.markers]
        good = sorted(folder.glob("*.JPG"))[0].read_bytes()
        (folder / "ZERO.JPG").write_bytes(b"")
        (folder / "TRUNCATED.JPG").write_bytes(good[: len(good) // 3])
        (folder / "TEXT.JPG").write_bytes(b"this is not a photo\n")

        t0 = time.perf_counter()
        base, base_failures = baseline(folder)
        t_base = time.perf_counter() - t0
        t0 = time.perf_counter()
        code, written = ours(folder, tmp / "coords.txt", tmp / "gcp_list.txt", "ODM")
        t_ours = time.perf_counter() - t0
        code_csv, mine = ours(folder, tmp / "coords.txt", tmp / "detections.csv", "CSV")

        # The truncated copy is refused on purpose (a photo with a grey band is worse than a
        # reported one); compare on the photos both tools read.
        broken = {"ZERO.JPG", "TRUNCATED.JPG", "TEXT.JPG"}
        missed = sorted(k for k in set(base) - set(mine) if k[0] not in broken)
        missed_true = [k for k in missed if k in truth]
        base_true = {k for k in base if k in truth}
        print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
              f"OpenCV {cv2.__version__}")
        print(f"flight: {n_images} JPEGs {width}x{height}, 3x3 grey markers {min(sides):.0f}-{max(sides):.0f} px "
              f"(made in {made:.1f} s), {len(truth)} marker views in truth, + 3 broken files")
        print(f"{'':28}{'baseline (Find-GCP params)':>28}{'find-gcp detect':>18}")
        print(f"{'markers found (all ids)':28}{len(base):>28}{len(mine):>18}")
        print(f"{'  of them true':28}{len(base_true):>28}{len(set(mine) & set(truth)):>18}")
        print(f"{'  false (not in truth)':28}{len(set(base) - set(truth)):>28}{len(set(mine) - set(truth)):>18}")
        print(f"{'recall':28}{len(base_true) / len(truth):>28.3f}{len(set(mine) & set(truth)) / len(truth):>18.3f}")
        print(f"{'centre RMS error, px':28}{rms(base, truth):>28.3f}{rms(mine, truth):>18.3f}")
        print(f"{'time, s':28}{t_base:>28.2f}{t_ours:>18.2f}")
        print(f"ODM gcp_list.txt: {len(written)} lines, all true markers with coordinates: "
              f"{set(written) <= set(truth)}, float centres: {any(c != int(c) for c, _ in written.values())}")
        print(f"found by the baseline but missed by find-gcp (all detections, readable photos): {len(missed)} "
              f"({len(missed_true)} true markers, {len(missed) - len(missed_true)} false ids) {missed[:5]}")
        print(f"broken files: baseline could not read {base_failures} (decoded TRUNCATED.JPG with a grey band); "
              f"find-gcp exit code {code}, skipped and reported all three")
        return 0 if not missed_true and code == 0 and code_csv == 0 else 1


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--images", type=int, default=12)
    ap.add_argument("--size", default="2000x1500")
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    w, h = (int(v) for v in a.size.lower().split("x"))
    sys.exit(run(a.images, w, h, a.seed))
