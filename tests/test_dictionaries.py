import cv2
import numpy as np
import pytest

from find_gcp import dictionaries
from find_gcp.errors import ConfigError


def test_frozen_3x3_set_equals_opencv_generator():
    # Markers of this set are printed and laid out on survey sites: if an OpenCV release ever
    # generates other bits, this must fail rather than silently change every id.
    generated = cv2.aruco.extendDictionary(32, 3)
    frozen = dictionaries.get_dictionary(99)
    assert np.array_equal(np.asarray(frozen.bytesList), np.asarray(generated.bytesList))
    assert frozen.markerSize == 3
    assert frozen.maxCorrectionBits == generated.maxCorrectionBits == 0
    for marker_id in range(32):
        expected = np.asarray(
            cv2.aruco.Dictionary.getBitsFromByteList(generated.bytesList[marker_id : marker_id + 1], 3)
        ).reshape(3, 3)
        assert np.array_equal(dictionaries.marker_bits("3x3", marker_id), expected)


@pytest.mark.parametrize("spelling", [99, "99", "3x3", "3X3", "DICT_3X3_32", "dict_3x3_32"])
def test_3x3_spellings(spelling):
    assert dictionaries.resolve_name(spelling) == "DICT_3X3_32"


@pytest.mark.parametrize(
    "spelling, name",
    [(0, "DICT_4X4_50"), (1, "DICT_4X4_100"), ("1", "DICT_4X4_100"), ("dict_4x4_100", "DICT_4X4_100"),
     ("4X4_100", "DICT_4X4_100"), (16, "DICT_ARUCO_ORIGINAL"), ("DICT_APRILTAG_36H11", "DICT_APRILTAG_36h11"),
     (21, "DICT_ARUCO_MIP_36h12")],
)
def test_predefined_names_and_numbers(spelling, name):
    assert dictionaries.resolve_name(spelling) == name


def test_find_gcp_numbers_are_opencv_enum_values():
    for info in dictionaries.list_dictionaries():
        if info.name != "DICT_3X3_32":
            assert getattr(cv2.aruco, info.name) == info.number
            d = dictionaries.get_dictionary(info.number)
            assert np.array_equal(np.asarray(d.bytesList),
                                  np.asarray(cv2.aruco.getPredefinedDictionary(info.number).bytesList))
    assert [i.number for i in dictionaries.list_dictionaries()] == list(range(22)) + [99]


@pytest.mark.parametrize("bad", [22, -1, 100, "DICT_4X4_99", "apriltag"])
def test_unknown_dictionary_is_a_config_error(bad):
    with pytest.raises(ConfigError, match="dictionar"):
        dictionaries.resolve_name(bad)


def test_did_you_mean():
    with pytest.raises(ConfigError, match="DICT_4X4_100"):
        dictionaries.resolve_name("DICT_4X4_10O")


def test_marker_id_out_of_range():
    with pytest.raises(ConfigError, match="0-31"):
        dictionaries.marker_bits(99, 32)


@pytest.mark.parametrize("dictionary, marker_id, border", [(99, 0, 1), (99, 31, 1), ("DICT_4X4_100", 42, 1),
                                                           ("DICT_6X6_250", 249, 2), ("DICT_APRILTAG_36h11", 5, 1)])
def test_marker_cells_are_what_opencv_draws(dictionary, marker_id, border):
    # the cells every module prints, renders and scores against must be OpenCV's own drawing
    d = dictionaries.get_dictionary(dictionary)
    n = d.markerSize + 2 * border
    drawn = np.asarray(d.generateImageMarker(marker_id, n, borderBits=border)).reshape(n, n) > 127
    cells = dictionaries.marker_cells(dictionary, marker_id, border)
    assert cells.dtype == bool and not cells.flags.writeable
    assert np.array_equal(cells, drawn)


def test_spot_like_codes_are_one_small_clump_of_white_cells():
    # worked out by hand from the 3x3 codes: 12 is an L of 3 cells, 14 and 23 are 2 cells side
    # by side; 9 has 2 cells apart, 27 has 3 cells apart, 6 has 7 cells
    from find_gcp.dictionaries import marker_bits, spot_like

    assert marker_bits("DICT_3X3_32", 12).sum() == 3
    spots = [i for i in range(32) if spot_like("DICT_3X3_32", i)]
    assert spots == [12, 14, 23]
    assert not spot_like("DICT_3X3_32", 9) and not spot_like("DICT_3X3_32", 27)
    # DICT_4X4's id 17 is a 2x2 block of white cells, a light square spot; 62 has 3 white cells
    # apart and 54 four that are no block; no 5x5 code of the 50-id set is that sparse
    assert marker_bits("DICT_4X4_100", 17).sum() == 4
    assert [i for i in range(100) if spot_like("DICT_4X4_100", i)] == [17]
    assert marker_bits("DICT_4X4_100", 62).sum() == 3 and marker_bits("DICT_4X4_100", 54).sum() == 4
    assert not any(spot_like("DICT_5X5_50", i) for i in range(50))


def _distance_by_brute_force(name, n):
    bits = [dictionaries.marker_bits(name, i).astype(bool) for i in range(n)]
    return min(int((bits[i] != np.rot90(bits[j], turn)).sum())
               for i in range(n) for j in range(n) for turn in range(4) if (i, turn) != (j, 0))


@pytest.mark.parametrize("name, n, expected", [("DICT_3X3_32", None, 1), ("DICT_4X4_50", None, 4),
                                               ("DICT_4X4_100", None, 3), ("DICT_4X4_1000", 100, 3)])
def test_min_distance_counts_the_cells_between_ids_in_any_turn(name, n, expected):
    assert dictionaries.min_distance(name, n) == expected
    assert _distance_by_brute_force(name, n or dictionaries.info(name).n_markers) == expected
