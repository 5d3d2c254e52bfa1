"""The strata benchmark's scene mix and scoring (bench/detect_strata.py): what its figures rest on."""

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
import detect_strata as strata  # noqa: E402  (a script in bench/, not a package)


def test_every_eighth_scene_and_every_extra_one_is_marker_free():
    for k in range(16):
        specs = strata.compose(k, 1, "DICT_3X3_32", (1600, 1200))[2]
        assert (len(specs) == 0) == (k % 8 == 7)
    for k in (160, 161, 175):  # the extra negatives come after the mix, whatever their index
        cam, ground, specs, labels, stones, lookalikes, effects, cond = strata.compose(k, 1, "DICT_3X3_32", (1600, 1200),
                                                                                     negative=True)
        assert not specs and cond["negative"] and len(lookalikes) >= 8
    # seeded: the same scene twice
    a, b = (strata.compose(3, 1, "DICT_3X3_32", (1600, 1200))[2] for _ in range(2))
    assert a == b and 12 <= len(a) <= 16


def test_marker_sides_are_drawn_over_the_bins_asked_for():
    sides = ((60, 100), (100, 160), (160, 250))
    scene = strata.make_scene((2, 1, "DICT_3X3_32", (1600, 1200), None, False, strata.SHADE_DARKNESS, sides))
    got = [t.side_px for t in scene.truths]
    assert got and all(60 <= s < 250 for s in got)
    assert len({strata._bin(s, sides) for s in got}) >= 2
    labels = [label for label, _ in strata.strata(scene.truths, sides)]
    assert "side 160-250 px" in labels and "side 9-12 px" not in labels
    # the default bins leave the scenes as they were
    assert strata.compose(2, 1, "DICT_3X3_32", (1600, 1200))[2] == strata.compose(
        2, 1, "DICT_3X3_32", (1600, 1200), sides=strata.SIDE_BINS)[2]


def test_ragged_shadows_leave_the_scenes_as_they_are_but_the_edges():
    for k in (0, 1, 2, 4):  # scenes with a shadow
        plain = strata.compose(k, 1, "DICT_3X3_32", (1600, 1200))
        ragged = strata.compose(k, 1, "DICT_3X3_32", (1600, 1200), ragged=True)
        assert plain[:6] == ragged[:6] and plain[7] == ragged[7]
        assert [replace(s, ragged=()) for s in ragged[6].shadows] == list(plain[6].shadows)
        assert all(s.ragged and all(3 <= a <= 18 for a, _, _ in s.ragged[:1]) for s in ragged[6].shadows)
    assert any(strata.compose(k, 1, "DICT_3X3_32", (1600, 1200), ragged=True)[6].shadows for k in range(4))


def truth(marker_id, centre, side=20.0, visible=True):
    return strata.Truth(marker_id, centre, side, visible, "grey", "none", "normal", "nadir", "none", "none")


def test_score_tells_hits_from_false_reads_and_ignores_cut_markers():
    gray = np.zeros((10, 10), np.uint8)
    scene = strata.Scene(0, gray, [truth(3, (100.0, 100.0)), truth(5, (300.0, 300.0)), truth(7, (5.0, 5.0), visible=False)],
                         False, [("blobs", (600.0, 600.0), 30.0)])
    found = [(3, (100.3, 99.8)),   # a hit, 0.36 px off
             (3, (101.0, 100.0)),  # the same marker again: each truth matches once
             (9, (300.5, 300.0)),  # a wrong id on a survey marker
             (7, (5.5, 5.0)),      # a marker cut by the image border: neither hit nor false
             (20, (601.0, 600.0)),  # on a look-alike, id outside the survey
             (2, (900.0, 100.0))]  # on the ground
    sc = strata.score([scene], [found])
    assert sc.hits[0] == pytest.approx((0.3, -0.2)) and sc.hits[1] is None
    assert sorted(sc.false) == sorted([(0, 3, True, "a survey marker (twice)"),
                                       (0, 9, True, "a survey marker (wrong id)"),
                                       (0, 20, False, "look-alike: blobs"),
                                       (0, 2, True, "ground or stone")])


def test_extra_negatives_are_run_once_and_left_out_of_the_time():
    calls = []

    def method(gray):
        calls.append(gray.shape)
        return []

    scenes = [strata.Scene(0, np.zeros((4, 4), np.uint8), [], False, []),
              strata.Scene(1, np.zeros((6, 6), np.uint8), [], True, [], extra=True)]
    found, times = strata.run_methods({"m": method}, scenes, repeats=3)
    assert calls.count((4, 4)) == 3 and calls.count((6, 6)) == 1
    assert found["m"] == [[], []] and times["m"] >= 0


@pytest.mark.parametrize("dictionary", ["DICT_4X4_100", "DICT_3X3_32"])
def test_a_foreign_look_alike_is_never_one_of_the_surveys_markers(dictionary):
    # DICT_4X4_50's markers are DICT_4X4_100's first 50: drawn as "foreign" look-alikes of a 4x4_100
    # survey they were true markers scored as false reads
    from find_gcp.dictionaries import info, marker_cells

    survey = {np.rot90(marker_cells(dictionary, i), r).tobytes() for i in range(info(dictionary).n_markers)
              for r in range(4)}
    n = marker_cells(dictionary, 0).shape[0]
    looks = [la for k in range(48) for la in strata.compose(k, 1, dictionary, (1600, 1200))[5]]
    foreign = [la for la in looks if la.kind == "foreign"]
    assert len(foreign) >= 10
    for la in foreign:
        cells = np.asarray(la.cells, dtype=bool)
        assert cells.shape != (n, n) or cells.tobytes() not in survey
