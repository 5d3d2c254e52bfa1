"""``find-gcp undistort``: undistorted copies of photos, EXIF kept, and their camera model."""

from __future__ import annotations

import argparse
import logging
import os
import sys

from ..calibration.model import CameraModel
from ..calibration.undistort import Undistorter
from ..errors import ConfigError

logger = logging.getLogger("find_gcp.cli")


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser("undistort", help="write undistorted copies of photos (EXIF kept) and their camera model",
                       description="Undistort photos with a camera model; the pinhole model of the outputs is "
                                   "written beside them as camera.yml and camera.json.")
    p.add_argument("names", metavar="PATH", nargs="+", help="photos and/or folders")
    p.add_argument("--camera", required=True, help="camera model (.yml/.yaml/.xml, find-gcp .json, ODM cameras.json)")
    p.add_argument("-o", "--output", required=True, metavar="OUTDIR", help="folder for the undistorted photos")
    p.add_argument("--alpha", type=float, default=0.0,
                   help="0 keeps valid pixels only (crops the border, default), 1 keeps all source pixels")
    p.add_argument("--no-recursive", dest="recursive", action="store_false")
    p.add_argument("-v", "--verbose", action="count", default=0)
    p.add_argument("-q", "--quiet", action="store_true")
    return p


def run(args: argparse.Namespace) -> int:
    from ..images import discover_images

    model = CameraModel.load(args.camera)
    found = discover_images(args.names, recursive=args.recursive)
    if not found.images:
        raise ConfigError(f"no photos found in {', '.join(args.names)}")
    os.makedirs(args.output, exist_ok=True)
    undistorter = Undistorter(model, args.alpha)
    out_models = {}
    for path in found.images:
        dst = os.path.join(args.output, os.path.basename(path))
        if os.path.abspath(dst) == os.path.abspath(path):
            raise ConfigError(f"{dst}: output would overwrite the input; choose another -o folder")
        cam = undistorter.undistort_file(path, dst)
        out_models[cam.size] = cam
    for size, cam in out_models.items():
        stem = "camera" if len(out_models) == 1 else f"camera_{size[0]}x{size[1]}"
        cam.save(os.path.join(args.output, stem + ".yml"))
        cam.save(os.path.join(args.output, stem + ".json"))
    if not args.quiet:
        print(f"undistorted {len(found.images)} photos into {args.output} (alpha {args.alpha:g})", file=sys.stderr)
    return 0
