"""Regenerate the sample flights shipped in ``samples/``.

    python bench/make_samples.py            # writes samples/ next to this script's parent
    python bench/make_samples.py --check    # regenerate into a temporary folder and compare

Deterministic: running it again reproduces byte-identical files (with the same OpenCV, numpy
and Pillow builds -- JPEG encoders and interpolation code can differ between releases).

Two flights, both at a site near Budapest in UTM 34N (EPSG:32634):

- ``flight_3x3/``: Find-GCP's field set-up -- its 3x3 dictionary (``DICT_3X3_32``), black on
  grey prints (white = 95), markers ~25 px in the photos, GCPs labelled by id 0..5;
  coordinates in ``gcp_3x3.txt`` (``label x y z``, space separated), truth in
  ``truth_3x3.json``.
- ``flight_4x4/``: ``DICT_4X4_100``, white prints, markers ~33 px, labels ``GCP11`` ...
  and check points ``CHK-2`` ...; coordinates in ``gcp_4x4.csv``
  (``label,easting,northing,elevation``), truth in ``truth_4x4.json``.
"""

from __future__ import annotations

import argparse
import filecmp
import hashlib
import sys
import tempfile
from pathlib import Path

from find_gcp.synthetic.effects import Effects
from find_gcp.synthetic.flight import make_flight

ROOT = Path(__file__).resolve().parent.parent / "samples"

#: shared by both flights: a 1600x1200 frame, 40 m above ground, f = 1100 px (a 20 MP survey
#: camera's field of view, downscaled): ground sampling distance 3.6 cm. JPEG quality 88 and
#: mild noise keep the twelve photos near 3 MB in the repository.
COMMON = dict(n_images=6, width=1600, height=1200, altitude_m=40.0, focal_px=1100.0, jpeg_quality=88,
              epsg=32634, effects=Effects(blur_sigma=0.6, noise_sigma=1.5, vignetting=0.15))


def make_samples(root: Path) -> list[Path]:
    """Write both sample flights under ``root``; return the files written."""
    root.mkdir(parents=True, exist_ok=True)
    make_flight(root / "flight_3x3", dictionary="DICT_3X3_32", markers=6, grey=True, marker_side_m=0.9,
                seed=3, origin=(351842.0, 5262317.0), elevation=112.0,
                coordinates_path=root / "gcp_3x3.txt", truth_path=root / "truth_3x3.json", **COMMON)
    make_flight(root / "flight_4x4", dictionary="DICT_4X4_100", markers=[11, 12, 13, 14, 2, 7],
                labels=["GCP11", "GCP12", "GCP13", "GCP14", "CHK-2", "CHK-7"], grey=False, marker_side_m=1.2,
                seed=4, origin=(354210.0, 5259630.0), elevation=138.0,
                coordinates_path=root / "gcp_4x4.csv", truth_path=root / "truth_4x4.json", **COMMON)
    return sorted(p for p in root.rglob("*") if p.is_file() and p.name != "README.md")


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT, help="output folder (default: the repo's samples/)")
    parser.add_argument("--check", action="store_true",
                        help="regenerate into a temporary folder and compare with --out byte for byte")
    args = parser.parse_args(argv)
    if not args.check:
        for path in make_samples(args.out):
            print(f"{_digest(path)}  {path.stat().st_size:>8}  {path.relative_to(args.out)}")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        fresh = make_samples(Path(tmp))
        bad = []
        for path in fresh:
            rel = path.relative_to(tmp)
            old = args.out / rel
            if not old.exists() or not filecmp.cmp(path, old, shallow=False):
                bad.append(str(rel))
        if bad:
            print("differ from a fresh run: " + ", ".join(bad), file=sys.stderr)
            return 1
    print(f"{len(fresh)} files reproduced byte for byte")
    return 0


if __name__ == "__main__":
    sys.exit(main())
