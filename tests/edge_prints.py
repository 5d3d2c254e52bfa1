"""Test prints with a shadow's straight soft edge across them (shared by several test modules)."""

from __future__ import annotations

import math
from typing import Iterable, Optional, Tuple

import cv2
import numpy as np

from find_gcp.dictionaries import marker_cells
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


def print_beside_an_edge(seed: int, *, side: Tuple[float, float] = (45, 60)):
    """(grayscale 120x120 patch, truth marker): a grey 3x3 print (black 20, white 95, 2-cell
    quiet zone) of an id whose data cells along one side of the black square are all black, and
    a half-plane's soft edge (4-8 px, darkness 0.4-0.55) running along that side, 0.2-0.8 of a
    cell out in the quiet zone, the print in the shade; blur 1.0 px, noise 2. Id, side, turn,
    and the edge drawn at random (``seed``)."""
    rng = np.random.default_rng(seed)
    side_px, rotation = float(rng.uniform(*side)), float(rng.uniform(0, 360))
    centre = (60.0 + rng.uniform(-0.5, 0.5), 60.0 + rng.uniform(-0.5, 0.5))
    choices = []  # (id, its sides k (from corner k to k + 1, the marker's own order) with black cells along)
    for marker_id in range(32):
        cells = marker_cells("DICT_3X3_32", marker_id)
        along = [cells[1, 1:-1], cells[1:-1, -2], cells[-2, 1:-1], cells[1:-1, 1]]
        sides = [k for k in range(4) if not along[k].any()]
        if sides:
            choices.append((marker_id, sides))
    marker_id, sides = choices[int(rng.integers(len(choices)))]
    k = sides[int(rng.integers(len(sides)))]
    drawn = dict(size=(120, 120), marker_id=marker_id, dictionary="DICT_3X3_32", rotation_deg=rotation,
                 white=95.0, quiet_zone_cells=2.0, background="textured", seed=seed)
    corners = np.asarray(render_marker_patch(side_px, centre, effects=Effects(), **drawn).markers[0].corners)
    p0, p1 = corners[k], corners[(k + 1) % 4]
    angle = math.atan2(p1[1] - p0[1], p1[0] - p0[0])
    normal = np.array([-math.sin(angle), math.cos(angle)])  # Shadow's: its positive side is shaded
    middle = (p0 + p1) / 2
    outwards = normal if normal @ (middle - corners.mean(axis=0)) > 0 else -normal
    line = middle + outwards * float(rng.uniform(0.2, 0.8)) * side_px / len(marker_cells("DICT_3X3_32", 0))
    shaded_print = normal @ (corners.mean(axis=0) - line) > 0
    edge = Shadow(col=float(line[0]), row=float(line[1]), angle_deg=math.degrees(angle) + (0.0 if shaded_print else 180.0),
                  darkness=float(rng.uniform(0.4, 0.55)), softness_px=float(rng.uniform(4, 8)))
    view = render_marker_patch(side_px, centre, effects=Effects(blur_sigma=1.0, noise_sigma=2.0, shadows=(edge,)),
                               **drawn)
    return cv2.cvtColor(view.image, cv2.COLOR_BGR2GRAY), view.markers[0]


def print_across_a_band(seed: int, *, side: Tuple[float, float] = (45, 60),
                        width_cells: Tuple[float, float] = (1.0, 2.0), ids: Iterable[int] = range(32)):
    """(grayscale 120x120 patch, truth marker): a grey 3x3 print (black 20, white 95, 2-cell
    quiet zone) crossed by a band of shade (a pole's shadow) ``width_cells`` wide, its middle
    within half a cell of the print's centre, at a random angle, darkness 0.4-0.55, edges 2-4 px
    soft; blur 0.7 px, noise 2. Id, side, turn and band drawn at random (``seed``)."""
    rng = np.random.default_rng(seed)
    side_px, angle = float(rng.uniform(*side)), float(rng.uniform(0, 180))
    cell = side_px / len(marker_cells("DICT_3X3_32", 0))
    centre = (60.0 + rng.uniform(-0.5, 0.5), 60.0 + rng.uniform(-0.5, 0.5))
    shift, turn = float(rng.uniform(-0.5, 0.5)) * cell, math.radians(angle)
    band = Shadow(col=centre[0] - shift * math.sin(turn), row=centre[1] + shift * math.cos(turn), angle_deg=angle,
                  darkness=float(rng.uniform(0.4, 0.55)), softness_px=float(rng.uniform(2, 4)),
                  width_px=float(rng.uniform(*width_cells)) * cell)
    ids = list(ids)
    marker_id = ids[int(rng.integers(len(ids)))]
    view = render_marker_patch(side_px, centre, size=(120, 120), marker_id=marker_id, dictionary="DICT_3X3_32",
                               rotation_deg=float(rng.uniform(0, 360)), white=95.0, quiet_zone_cells=2.0,
                               background="textured", seed=seed,
                               effects=Effects(blur_sigma=0.7, noise_sigma=2.0, shadows=(band,)))
    return cv2.cvtColor(view.image, cv2.COLOR_BGR2GRAY), view.markers[0]
