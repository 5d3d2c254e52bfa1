"""Test prints with a shadow's straight soft edge across them (shared by several test modules)."""

from __future__ import annotations

import math
from typing import Iterable, Optional, Tuple

import cv2
import numpy as np

from find_gcp.synthetic.effects import Effects, Shadow
from find_gcp.synthetic.scene import render_marker_patch


def print_across_an_edge(seed: int, image_seed: int, *, side: Tuple[float, float], offset: float,
                         darkness: Tuple[float, float], softness: Tuple[float, float], grey: bool,
                         ids: Iterable[int] = range(32), shadow: bool = True,
                         jpeg_quality: Optional[int] = None):
    """(grayscale 120x120 patch, truth marker): a 3x3 print on the textured ground, grey (black
    20, white 95, 2-cell quiet zone) or white (230, 1 cell), its side, id and turn drawn at
    random (``seed``), and a half-plane's edge across it at a random angle, within ``offset`` of
    the side from its centre, of a random darkness and softness (px) in the ranges given; with
    ``shadow=False`` the same print in full light. Blur 0.7 px, noise 2 (``image_seed``)."""
    rng = np.random.default_rng(seed)
    side_px, angle = float(rng.uniform(*side)), float(rng.uniform(0, 180))
    centre = (60.0 + rng.uniform(-0.5, 0.5), 60.0 + rng.uniform(-0.5, 0.5))
    shift, turn = float(rng.uniform(-offset, offset)) * side_px, math.radians(angle)
    edge = Shadow(col=centre[0] - shift * math.sin(turn), row=centre[1] + shift * math.cos(turn), angle_deg=angle,
                  darkness=float(rng.uniform(*darkness)), softness_px=float(rng.uniform(*softness)))
    ids = list(ids)
    marker_id = ids[int(rng.integers(len(ids)))]
    view = render_marker_patch(side_px, centre, size=(120, 120), marker_id=marker_id, dictionary="DICT_3X3_32",
                               rotation_deg=float(rng.uniform(0, 360)), white=95.0 if grey else 230.0,
                               quiet_zone_cells=2.0 if grey else 1.0, background="textured", seed=image_seed,
                               effects=Effects(blur_sigma=0.7, noise_sigma=2.0, jpeg_quality=jpeg_quality,
                                               shadows=(edge,) if shadow else ()))
    return cv2.cvtColor(view.image, cv2.COLOR_BGR2GRAY), view.markers[0]
