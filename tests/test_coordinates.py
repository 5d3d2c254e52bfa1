"""Tests for find_gcp.coordinates: control point files, CRS parsing, ODM's CRS header.

Expected values are written from the rules in the module docstring and the task brief, not
copied from the code's output.
"""

from __future__ import annotations

import io
import logging

import pyproj
import pytest

from find_gcp.coordinates import (
    MAX_MARKER_ID,
    MAX_REPORTED_ERRORS,
    declared_crs,
    odm_crs_header,
    parse_crs,
    read_control_points,
)
from find_gcp.errors import ConfigError, CoordinateFileError, CrsError, FindGcpError


def read(text: str, **kwargs):
    return read_control_points(io.StringIO(text), **kwargs)


def error_of(text: str, **kwargs) -> str:
    with pytest.raises(CoordinateFileError) as info:
        read(text, **kwargs)
    return str(info.value)


def triples(points):
    return [(p.label, p.text.x, p.text.y, p.text.z, p.marker_id) for p in points]


# ------------------------------------------------------------------------------ separators

FIND_GCP_SAMPLE = "5;65.7885;287.7204;2.0694;\n6;70.1;290.2;2.5;\n"


def test_find_gcp_sample_with_trailing_separator():
    points = read(FIND_GCP_SAMPLE)
    assert triples(points.points) == [("5", "65.7885", "287.7204", "2.0694", 5),
                                      ("6", "70.1", "290.2", "2.5", 6)]
    first = points.points[0]
    assert (first.x, first.y, first.z) == (65.7885, 287.7204, 2.0694)
    assert first.source == "<stream>:1"
    assert points.source == "<stream>"
    assert points.crs is None


@pytest.mark.parametrize("text", [
    "GCP1;650123.4100;5000123.20;101.5\n",
    "GCP1,650123.4100,5000123.20,101.5\n",
    "GCP1\t650123.4100\t5000123.20\t101.5\n",
    "GCP1 650123.4100   5000123.20 101.5\n",
    "  GCP1 ; 650123.4100 ; 5000123.20 ; 101.5 ;;\n",
    '"GCP1","650123.4100","5000123.20","101.5"\n',
])
def test_separators_detected_and_text_kept_exact(text):
    (point,) = read(text).points
    assert point.label == "GCP1"
    assert (point.text.x, point.text.y, point.text.z) == ("650123.4100", "5000123.20", "101.5")
    assert point.x == 650123.41 and point.marker_id == 1


def test_tab_detected_in_space_aligned_file_hints_at_space():
    text = "GCP1   650123.4100\t 5000123.20  101.5\n"
    message = error_of(text)
    assert message.startswith("<stream>:1: expected 4 columns (label x y z), got 2 (separator "
                              "tab detected from the file;")
    assert "separator='space'" in message
    (point,) = read(text, separator="space").points
    assert (point.text.x, point.text.y, point.text.z) == ("650123.4100", "5000123.20", "101.5")


@pytest.mark.parametrize("spelling", [";", "semicolon", " ; ", "SEMICOLON"])
def test_semicolon_spellings(spelling):
    assert len(read("1;2;3;4\n", separator=spelling)) == 1


@pytest.mark.parametrize("spelling", ["\t", "\\t", "tab", "TAB"])
def test_tab_spellings(spelling):
    # a label with a space survives because the separator is not whitespace
    (point,) = read("P 12\t1\t2\t3\n", separator=spelling).points
    assert point.label == "P 12" and point.marker_id == 12


@pytest.mark.parametrize("spelling", [" ", "space", "whitespace"])
def test_space_spellings_mean_runs_of_whitespace(spelling):
    (point,) = read("7    1.5 \t 2.5  3.5\n", separator=spelling).points
    assert (point.label, point.text.x, point.text.y, point.text.z) == ("7", "1.5", "2.5", "3.5")


def test_comma_spelling_and_explicit_separator_overrides_detection():
    # ';' would be detected, but the user says comma: the ';' then belongs to the label
    (point,) = read("a;1,10,20,30\n", separator="comma").points
    assert point.label == "a;1" and point.text.x == "10"


def test_unknown_separator_is_a_config_error():
    with pytest.raises(ConfigError, match="unknown separator 'x'"):
        read("1;2;3;4\n", separator="x")


def test_semicolon_anywhere_wins_detection():
    # the header has commas only; a data line has ';' -> ';'
    points = read("# exported, 2024\nname,e,n,h\n1;10;20;30\n", columns="label,x,y,z")
    assert triples(points.points) == [("1", "10", "20", "30", 1)]


# ---------------------------------------------------------------------------- decimal comma

@pytest.mark.parametrize("sep", [";", "\t"])
def test_decimal_comma_normalised_with_semicolon_or_tab(sep, caplog):
    text = sep.join(["5", "65,7885", "287,7204", "-2,0694"]) + "\n"
    text += sep.join(["6", "1.5", "2", "3"]) + "\n"
    with caplog.at_level(logging.INFO, logger="find_gcp.coordinates"):
        points = read(text).points
    assert (points[0].text.x, points[0].text.y, points[0].text.z) == ("65.7885", "287.7204",
                                                                      "-2.0694")
    assert points[0].z == -2.0694
    assert (points[1].text.x, points[1].text.y, points[1].text.z) == ("1.5", "2", "3")
    comma_logs = [r for r in caplog.records if "decimal comma" in r.getMessage()]
    assert len(comma_logs) == 1  # logged once, not once per value


def test_decimal_comma_with_comma_separator_splits_columns():
    # "5,65,7885,287,7204,2,0694" is 7 comma-separated fields: label 5, x 65, y 7885, z 287
    (point,) = read("5,65,7885,287,7204,2,0694\n").points
    assert (point.text.x, point.text.y, point.text.z) == ("65", "7885", "287")


def test_decimal_comma_with_whitespace_is_not_a_number_with_hint():
    message = error_of("5 65,7885 287,7204 2,0694\n", separator="space")
    assert message.startswith("<stream>:1: x value '65,7885' (column 2) is not a number")
    assert "separator=';'" in message


# ------------------------------------------------------------------- comments, blank, CRLF

def test_comments_and_blank_lines_skipped_and_line_numbers_count_them():
    text = "# GCPs of site A\n\n   # indented comment\n1;10;20;30\n\n2;11;21;abc\n"
    message = error_of(text)
    assert message == "<stream>:6: z value 'abc' (column 4) is not a number"


def test_crlf_and_cr_line_ends():
    points = read("1;10;20;30\r\n2;11;21;31\r\n")
    assert [p.text.z for p in points.points] == ["30", "31"]
    points = read("1;10;20;30\r2;11;21;31\r")
    assert [p.source for p in points.points] == ["<stream>:1", "<stream>:2"]


def test_form_feed_does_not_shift_line_numbers():
    # str.splitlines() would treat \x0c as a line end and report line 3
    assert error_of("a\x0cb;1;2;3\n1;2;3\n") == ("<stream>:2: expected 4 columns (label x y z), "
                                                 "got 3")


def test_extra_trailing_columns_ignored():
    (point,) = read("GCP4,650000.00,5000000.00,100.00,CP,0.012,0.020\n").points
    assert (point.label, point.text.z, point.marker_id) == ("GCP4", "100.00", 4)


def test_inline_comment_after_values_is_an_ignored_extra_column():
    (point,) = read("8 1 2 3 # base station\n").points
    assert point.label == "8" and point.text.z == "3"


# ----------------------------------------------------------------------------------- header

@pytest.mark.parametrize("header, line, expected", [
    ("label,x,y,z", "GCP1,10,20,30", ("GCP1", "10", "20", "30")),
    ("Name;Easting;Northing;Elevation", "GCP1;10;20;30", ("GCP1", "10", "20", "30")),
    ("ID\tE\tN\tH", "GCP1\t10\t20\t30", ("GCP1", "10", "20", "30")),
    # columns out of order, units in brackets, case
    ("Northing (m),Point,Easting [m],Height", "20,GCP1,10,30", ("GCP1", "10", "20", "30")),
    ('"pt","lat","lon","alt"', "GCP1,20,10,30", ("GCP1", "10", "20", "30")),
    # unnamed columns ignored; z named "elev"
    ("code,gcp,x,y,elev", "CP,GCP1,10,20,30", ("GCP1", "10", "20", "30")),
    # x y z named but no label: the first column is the label
    ("Nummer,X,Y,Z", "GCP1,10,20,30", ("GCP1", "10", "20", "30")),
    # both "id" (row number) and "name": name is the label
    ("id,name,x,y,z", "17,GCP1,10,20,30", ("GCP1", "10", "20", "30")),
    ("Punkt;Rechtswert;Hochwert;Höhe", "GCP1;10;20;30", ("GCP1", "10", "20", "30")),
])
def test_header_maps_columns(header, line, expected):
    points = read(f"{header}\n{line}\n")
    assert len(points) == 1
    p = points.points[0]
    assert (p.label, p.text.x, p.text.y, p.text.z) == expected
    assert p.source == "<stream>:2"


def test_header_with_marker_column():
    points = read("Label,Marker ID,X,Y,Z\nNorth corner,31,10,20,30\nCHK-2,,11,21,31\n")
    north, check = points.points
    assert (north.label, north.marker_id) == ("North corner", 31)
    assert check.marker_id is None  # empty marker cell: no marker, not the label's 2


def test_header_without_known_names_is_skipped_positional(caplog):
    with caplog.at_level(logging.WARNING, logger="find_gcp.coordinates"):
        points = read("Foo;Bar;Baz;Qux\n3;10;20;30\n")
    assert triples(points.points) == [("3", "10", "20", "30", 3)]
    assert any("<stream>:1" in r.getMessage() and "header" in r.getMessage()
               for r in caplog.records)


def test_header_after_comments():
    points = read("# site A\nname x y z\nGCP1 10 20 30\n")
    assert points.points[0].source == "<stream>:3"


def test_header_missing_z_is_an_error():
    assert error_of("name,x,y\nGCP1,10,20\n").startswith(
        "<stream>:1: the header names no z column")


def test_only_header_is_an_error():
    assert error_of("# c\nname,x,y,z\n") == "<stream>:2: only a header, no control points"


def test_second_non_numeric_line_is_not_a_header():
    message = error_of("name,x,y,z\nGCP1,10,20,30\nname,x,y,z\n")
    assert message.startswith("<stream>:3: x value 'x' (column 2) is not a number")


def test_numeric_field_means_data_not_header():
    assert error_of("GCP1;abc;20;30\n") == "<stream>:1: x value 'abc' (column 2) is not a number"


def test_header_skipped_when_columns_given():
    points = read("a,b,c,d,e\n7,CP,1,2,3\n", columns="label,skip,x,y,z")
    assert triples(points.points) == [("7", "1", "2", "3", 7)]


# ---------------------------------------------------------------------------------- columns

@pytest.mark.parametrize("columns", ["label,y,x,z,marker", ["label", "y", "x", "z", "marker"],
                                     "label y x z marker", "Label;Northing;Easting;H;Aruco"])
def test_columns_mapping(columns):
    (point,) = read("GCP13;5000000.5;650000.25;99.9;42\n", columns=columns).points
    assert (point.text.x, point.text.y, point.text.z) == ("650000.25", "5000000.5", "99.9")
    assert (point.x, point.y) == (650000.25, 5000000.5)
    assert point.marker_id == 42  # the marker column, not the label's 13


def test_columns_with_skip_and_expected_count_in_message():
    message = error_of("1;code;10;20\n", columns="label,skip,x,y,z")
    assert message == "<stream>:1: expected 5 columns (label - x y z), got 4"


@pytest.mark.parametrize("columns, match", [
    ("label,x,y", "names no z column"),
    ("x,y,z", "names no label column"),
    ("label,x,x,y,z", "x is named twice"),
    ("label,x,y,z,colour", "unknown column name 'colour'"),
])
def test_bad_columns(columns, match):
    with pytest.raises(ConfigError, match=match):
        read("1;2;3;4;5\n", columns=columns)


# --------------------------------------------------------------------------- labels and ids

@pytest.mark.parametrize("label, marker_id", [
    ("7", 7), ("007", 7), ("0", 0), ("GCP13", 13), ("CHK-2", 2), ("P1-2", 2), ("GCP13a", 13),
    ("gcp_0042", 42),
])
def test_marker_id_from_label(label, marker_id):
    (point,) = read(f"{label};1;2;3\n").points
    assert point.label == label and point.marker_id == marker_id


def test_label_without_digits_has_no_marker_id_and_warns(caplog):
    with caplog.at_level(logging.WARNING, logger="find_gcp.coordinates"):
        points = read("BASE;1;2;3\nGCP1;4;5;6\n")
    assert [p.marker_id for p in points.points] == [None, 1]
    assert points.by_marker_id().keys() == {1}
    assert any("<stream>:1" in r.getMessage() and "'BASE'" in r.getMessage()
               for r in caplog.records if r.levelno == logging.WARNING)


def test_label_number_beyond_every_dictionary_has_no_marker_id(caplog):
    with caplog.at_level(logging.WARNING, logger="find_gcp.coordinates"):
        (point,) = read(f"{MAX_MARKER_ID + 1};1;2;3\n").points
    assert point.marker_id is None
    assert any("never be matched" in r.getMessage() for r in caplog.records)
    (point,) = read(f"{MAX_MARKER_ID};1;2;3\n").points
    assert point.marker_id == MAX_MARKER_ID


def test_duplicate_label():
    text = "GCP1;1;2;3\nGCP2;1;2;3\nGCP13;1;2;3\n#\nGCP4;1;2;3\n\n\n\nGCP13;5;6;7\n"
    assert error_of(text) == "<stream>:9: duplicate label 'GCP13' (first on line 3)"


def test_duplicate_marker_id_names_both_lines_and_labels():
    message = error_of("GCP13;1;2;3\nCHK-2;1;2;3\nCHK-13;4;5;6\n")
    assert message.startswith("<stream>:3: marker id 13 of 'CHK-13' is already the marker id "
                              "of 'GCP13' on line 1")


def test_duplicate_marker_id_from_marker_column():
    message = error_of("A;1;2;3;5\nB;1;2;3;5\n", columns="label,x,y,z,marker")
    assert "<stream>:2: marker id 5 of 'B'" in message and "'A' on line 1" in message


@pytest.mark.parametrize("marker, match", [
    ("-3", "marker id '-3' (column 5) is negative"),
    ("3.5", "marker id '3.5' (column 5) is not a whole number"),
    ("x", "marker id 'x' (column 5) is not a whole number"),
    (str(MAX_MARKER_ID + 1), f"marker id {MAX_MARKER_ID + 1} (column 5) is larger than any"),
    ("99999999", "marker id 99999999 (column 5) is larger than any ArUco dictionary"),
])
def test_bad_marker_column(marker, match):
    message = error_of(f"A;1;2;3;{marker}\n", columns="label,x,y,z,marker")
    assert message.startswith("<stream>:1: " + match)


def test_empty_label_is_an_error():
    assert error_of(";1;2;3\n") == "<stream>:1: the label (column 1) is empty"


# --------------------------------------------------------------------------------- bad lines

@pytest.mark.parametrize("line, message", [
    ("GCP1;1;2", "expected 4 columns (label x y z), got 3"),         # missing z
    ("GCP1;1;2;", "expected 4 columns (label x y z), got 3"),        # trailing sep, no z
    ("GCP1", "expected 4 columns (label x y z), got 1"),
    ("GCP1;1;;3", "y value (column 3) is empty"),
    ("GCP1;1;abc;3", "y value 'abc' (column 3) is not a number"),
    ("GCP1;nan;2;3", "x value 'nan' (column 2) is not a number"),
    ("GCP1;inf;2;3", "x value 'inf' (column 2) is not a number"),
    ("GCP1;1_000;2;3", "x value '1_000' (column 2) is not a number"),
    ("GCP1;1e999;2;3", "x value '1e999' (column 2) is not a finite number"),
    ("GCP1;1.2.3;2;3", "x value '1.2.3' (column 2) is not a number"),
    ("GCP1;1;2;1,2,3", "z value '1,2,3' (column 4) is not a number"),
])
def test_bad_line_messages(line, message):
    text = "GCP0;0;0;0\n# comment\n" + line + "\n"
    assert error_of(text) == f"<stream>:3: {message}"


def test_accepted_number_spellings_kept_verbatim():
    points = read("1;+1.50;-.5;1e3\n2;1.;0007;-0.0\n").points
    assert [(p.text.x, p.text.y, p.text.z) for p in points] == [("+1.50", "-.5", "1e3"),
                                                                ("1.", "0007", "-0.0")]
    assert (points[0].x, points[0].y, points[0].z) == (1.5, -0.5, 1000.0)


def test_many_errors_reported_together_and_capped():
    bad = [f"P{i};x;2;3" for i in range(1, 15)]
    message = error_of("\n".join(bad) + "\n")
    lines = message.split("\n")
    assert len(lines) == MAX_REPORTED_ERRORS + 1
    assert lines[0] == "<stream>:1: x value 'x' (column 2) is not a number"
    assert lines[MAX_REPORTED_ERRORS - 1].startswith(f"<stream>:{MAX_REPORTED_ERRORS}: ")
    assert lines[-1] == f"<stream>: ... and {14 - MAX_REPORTED_ERRORS} more bad line(s)"


def test_errors_sorted_by_line_across_kinds():
    message = error_of("A1;1;2;3\nA1;1;2;3\nB;x;2;3\n")
    assert message.split("\n") == ["<stream>:2: duplicate label 'A1' (first on line 1)",
                                   "<stream>:3: x value 'x' (column 2) is not a number"]


@pytest.mark.parametrize("text, what", [("", "empty"), ("\n \n", "empty"),
                                        ("# only\n#comments\n", "only comments")])
def test_no_points(text, what):
    message = error_of(text)
    assert message.startswith(f"<stream>: no control points: the file is {what}")


def test_coordinate_file_error_is_a_value_error_and_find_gcp_error():
    with pytest.raises(ValueError):
        read("1;2;3\n")
    with pytest.raises(FindGcpError):
        read("1;2;3\n")


# ------------------------------------------------------------------------ files, encodings

def test_missing_file_names_it(tmp_path):
    path = tmp_path / "nope" / "gcp.txt"
    with pytest.raises(CoordinateFileError, match="no such coordinate file") as info:
        read_control_points(path)
    assert str(info.value).startswith(str(path))


def test_directory_is_an_error(tmp_path):
    with pytest.raises(CoordinateFileError, match="is a folder"):
        read_control_points(tmp_path)


def test_path_names_used_in_source_and_messages(tmp_path):
    path = tmp_path / "coords.csv"
    path.write_text("GCP1,1,2,3\nGCP2,1,2\n", encoding="utf-8")
    with pytest.raises(CoordinateFileError) as info:
        read_control_points(path)
    assert str(info.value) == f"{path}:2: expected 4 columns (label x y z), got 3"
    path.write_text("GCP1,1,2,3\n", encoding="utf-8")
    points = read_control_points(str(path))
    assert points.source == str(path) and points.points[0].source == f"{path}:1"


def test_utf8_bom_and_crlf_file(tmp_path):
    path = tmp_path / "gcp.txt"
    path.write_bytes("\ufeffPunkt;Rechtswert;Hochwert;Höhe\r\nGCPü1;650123.4100;5000000;1\r\n"
                     .encode("utf-8"))
    (point,) = read_control_points(path).points
    assert point.label == "GCPü1" and point.text.x == "650123.4100" and point.text.z == "1"


def test_bom_in_text_stream_and_binary_stream():
    (point,) = read("\ufeff5;1;2;3\n").points
    assert point.label == "5"
    (point,) = read_control_points(io.BytesIO("\ufeff6;1;2;3\n".encode("utf-8"))).points
    assert point.label == "6"


def test_cp1252_fallback_warns_with_file_and_line(tmp_path, caplog):
    path = tmp_path / "old.txt"
    path.write_bytes("1;1;2;3\nPunkt-Süd 2;1;2;3\n".encode("cp1252"))
    with caplog.at_level(logging.WARNING, logger="find_gcp.coordinates"):
        points = read_control_points(path)
    assert points.points[1].label == "Punkt-Süd 2"
    assert any(r.getMessage().startswith(f"{path}:2: not UTF-8") for r in caplog.records)


def test_latin1_fallback_for_bytes_cp1252_lacks(tmp_path):
    path = tmp_path / "odd.txt"
    path.write_bytes(b"A\x81 1;1;2;3\n")  # 0x81 is undefined in cp1252
    (point,) = read_control_points(path).points
    assert point.label == "A\x81 1"


def test_utf16_excel_unicode_text(tmp_path):
    path = tmp_path / "excel.txt"
    path.write_bytes("Name\tX\tY\tZ\r\nGCP7\t1,5\t2\t3\r\n".encode("utf-16"))  # with BOM
    (point,) = read_control_points(path).points
    assert (point.label, point.text.x, point.marker_id) == ("GCP7", "1.5", 7)


def test_open_text_file_uses_its_name(tmp_path):
    path = tmp_path / "g.txt"
    path.write_text("1;2;3\n", encoding="utf-8")
    with open(path, encoding="utf-8") as handle, pytest.raises(CoordinateFileError) as info:
        read_control_points(handle)
    assert str(info.value).startswith(f"{path}:1: ")


# ---------------------------------------------------------------------------------- parse_crs

@pytest.mark.parametrize("value", [32633, "32633", "EPSG:32633", "epsg:32633", " EPSG:32633 ",
                                   "urn:ogc:def:crs:EPSG::32633", "WGS84 UTM 33N",
                                   "wgs 84 utm 33 n",
                                   "+proj=utm +zone=33 +datum=WGS84 +units=m +no_defs",
                                   pyproj.CRS.from_epsg(32633).to_wkt()])
def test_parse_crs_spellings(value):
    crs = parse_crs(value)
    assert isinstance(crs, pyproj.CRS)
    assert crs.equals(pyproj.CRS.from_epsg(32633), ignore_axis_order=True)


def test_parse_crs_passes_crs_and_none_through():
    crs = pyproj.CRS.from_epsg(4326)
    assert parse_crs(crs) is crs
    assert parse_crs(None) is None
    assert parse_crs("WGS84 UTM 33S").to_epsg() == 32733


@pytest.mark.parametrize("value, match", [
    ("EPSG:999999", "EPSG:999999"),
    ("not a crs", "'not a crs'"),
    ("", "empty"),
    (True, "True"),
    (3.5, "3.5"),
    ("WGS84 UTM 32", "no hemisphere"),
    ("WGS84 UTM 61N", "zones are 1 to 60"),
])
def test_parse_crs_errors(value, match):
    with pytest.raises(CrsError, match=match) as info:
        parse_crs(value)
    assert isinstance(info.value, ValueError)


def test_parse_crs_error_carries_pyproj_reason():
    with pytest.raises(CrsError) as info:
        parse_crs("EPSG:999999")
    assert "crs not found" in str(info.value) and "EPSG code" in str(info.value)


# ---------------------------------------------------------------------------- odm_crs_header

@pytest.mark.parametrize("value, header", [
    (32633, "EPSG:32633"),
    ("+proj=utm +zone=33 +datum=WGS84 +units=m +no_defs", "EPSG:32633"),
    ("EPSG:2056", "EPSG:2056"),
    ("EPSG:31256", "EPSG:31256"),
    ("WGS84", "EPSG:4326"),           # never the bare "WGS84" that crashes ODM
    ("+proj=longlat +datum=WGS84", "EPSG:4326"),
    ("EPSG:32633+5773", "EPSG:32633"),  # compound: the horizontal part
    ("EPSG:4326+5773", "EPSG:4326"),
])
def test_odm_header_epsg(value, header):
    assert odm_crs_header(parse_crs(value)) == header


def test_odm_header_custom_tmerc_is_a_proj_string():
    crs = parse_crs("+proj=tmerc +lat_0=0 +lon_0=15.5 +k=0.9999 +x_0=500000 +y_0=0 "
                    "+ellps=GRS80 +units=m")
    header = odm_crs_header(crs)
    assert header.startswith("+proj=tmerc ")
    assert "  " not in header and "\n" not in header
    assert "+lon_0=15.5" in header and "+k=0.9999" in header and "+x_0=500000" in header
    # ODM reads it with CRS.from_proj4: it must come back as the same CRS
    assert pyproj.CRS.from_proj4(header).equals(crs)


def test_odm_header_near_miss_is_not_given_an_epsg_code():
    # no datum: PROJ guesses EPSG:32633 with low confidence, but it is not that CRS
    header = odm_crs_header(parse_crs("+proj=utm +zone=33 +ellps=WGS84 +units=m"))
    assert header.startswith("+proj=utm ") and "+zone=33" in header


def test_odm_header_keeps_towgs84_of_bound_crs():
    header = odm_crs_header(parse_crs(
        "+proj=tmerc +lat_0=0 +lon_0=15 +k=0.9999 +x_0=500000 +y_0=-5000000 +ellps=bessel "
        "+towgs84=577.326,90.129,463.919,5.137,1.474,5.297,2.4232 +units=m"))
    assert header.startswith("+proj=tmerc") and "+towgs84=577.326" in header


def test_odm_header_refuses_local_crs():
    local = pyproj.CRS.from_wkt('LOCAL_CS["site grid",LOCAL_DATUM["site",0],UNIT["metre",1],'
                                'AXIS["X",EAST],AXIS["Y",NORTH]]')
    with pytest.raises(CrsError, match="ODM cannot take the CRS 'site grid'.*EPSG"):
        odm_crs_header(local)


def test_odm_header_needs_a_crs():
    with pytest.raises(CrsError, match="ODM needs"):
        odm_crs_header(None)


# --------------------------------------------------------------------------------- CRS + file

def test_crs_given_as_int_is_kept_on_the_set():
    points = read("1;650000;5000000;100\n", crs=32633)
    assert points.crs.to_epsg() == 32633


def test_bad_crs_raises_crs_error_before_reading():
    with pytest.raises(CrsError):
        read("1;2;3;4\n", crs="EPSG:0")


# ------------------------------------------------------------------------------ CRS line

@pytest.mark.parametrize("line, epsg", [
    ("EPSG:32634", 32634),
    ("epsg:32634;", 32634),  # a spreadsheet's trailing separator
    ("WGS84 UTM 34N", 32634),
    ("WGS84 UTM 34S", 32734),
    ("+proj=utm +zone=34 +datum=WGS84 +units=m +no_defs", 32634),
])
def test_crs_line_gives_the_set_its_crs(line, epsg):
    points = read(f"# exported from the GNSS controller\n{line}\n5 650123.41 5234567.12 101.2\n"
                  "6 650223.41 5234667.12 102.2\n")
    assert points.crs.to_epsg() == epsg
    assert triples(points.points) == [("5", "650123.41", "5234567.12", "101.2", 5),
                                      ("6", "650223.41", "5234667.12", "102.2", 6)]


def test_crs_line_not_warned_about_as_a_header(caplog):
    with caplog.at_level(logging.WARNING, logger="find_gcp.coordinates"):
        read("EPSG:32634\n5;650123.41;5234567.12;101.2\n")
    assert not caplog.records


def test_crs_line_then_header():
    points = read("EPSG:32634\nname,northing,easting,height\nA7,5234567.12,650123.41,101.2\n")
    (point,) = points.points
    assert (point.label, point.text.x, point.text.y, point.marker_id) == ("A7", "650123.41", "5234567.12", 7)
    assert points.crs.to_epsg() == 32634


def test_crs_line_equal_to_the_jobs_is_fine():
    points = read("EPSG:32634\n5 650123.41 5234567.12 101.2\n", crs=32634)
    assert points.crs.to_epsg() == 32634 and len(points) == 1


def test_crs_line_different_from_the_jobs_is_refused_naming_the_line():
    message = error_of("# site 12\n\nEPSG:32634\n5 650123.41 5234567.12 101.2\n", crs="EPSG:32633")
    assert message.startswith("<stream>:3: ")
    assert "UTM zone 34N" in message and "UTM zone 33N" in message and "does not reproject" in message


def test_crs_line_that_names_no_crs_is_an_error_naming_the_line():
    message = error_of("EPSG:99999999\n5 650123.41 5234567.12 101.2\n")
    assert message.startswith("<stream>:1: the CRS line 'EPSG:99999999'")
    assert "hemisphere" in error_of("WGS84 UTM 34\n5 650123.41 5234567.12 101.2\n")


def test_only_a_crs_line_is_an_error():
    assert error_of("EPSG:32634\n\n") == "<stream>:1: only a CRS line, no control points"


def test_geographic_crs_line_decides_the_axis_order():
    # the file says lon, lat (+proj=longlat) while the job's EPSG:4326 says lat, lon: the
    # file's own line describes its columns
    (point,) = read("+proj=longlat +datum=WGS84\nGCP1;14.5;46.0;300\n", crs="EPSG:4326").points
    assert (point.x, point.y) == (14.5, 46.0)
    (point,) = read("EPSG:4326\nGCP1;46.0;14.5;300\n").points
    assert (point.x, point.y) == (14.5, 46.0)


def test_declared_crs_reads_only_the_crs_line(tmp_path):
    path = tmp_path / "gcp.txt"
    path.write_text("WGS84 UTM 33N\n5 650123.41 5234567.12 101.2\n")
    assert declared_crs(path).to_epsg() == 32633
    path.write_text("5 650123.41 5234567.12 101.2\n")
    assert declared_crs(path) is None


def test_projected_columns_never_swapped_even_for_northing_first_grid():
    # EPSG:31256 (MGI / Austria GK East) has northing first in EPSG; files are read as x, y
    (point,) = read("1;-12000.5;340000.25;200\n", crs="EPSG:31256").points
    assert (point.text.x, point.text.y) == ("-12000.5", "340000.25")


def test_geographic_auto_follows_crs_axis_order_lat_lon():
    (point,) = read("GCP1;46.0512345;14.5067890;300.1\n", crs="EPSG:4326").points
    # EPSG:4326 is lat, lon; ControlPoint.x is always the longitude
    assert (point.x, point.y) == (14.506789, 46.0512345)
    assert (point.text.x, point.text.y, point.text.z) == ("14.5067890", "46.0512345", "300.1")


def test_geographic_auto_with_lon_first_crs():
    (point,) = read("GCP1;14.5;46.0;300\n", crs="+proj=longlat +datum=WGS84").points
    assert (point.x, point.y) == (14.5, 46.0)


def test_compound_geographic_uses_horizontal_axis_order():
    (point,) = read("GCP1;46.0;14.5;300\n", crs="EPSG:4326+5773").points
    assert (point.x, point.y) == (14.5, 46.0)


@pytest.mark.parametrize("order", ["lonlat", "xy", "LonLat"])
def test_axis_order_lonlat(order):
    (point,) = read("GCP1;-105.25;40.5;1600\n", crs=4326, axis_order=order).points
    assert (point.x, point.y) == (-105.25, 40.5)
    assert (point.text.x, point.text.y) == ("-105.25", "40.5")


@pytest.mark.parametrize("order", ["latlon", "yx"])
def test_axis_order_latlon_with_lon_first_crs(order):
    (point,) = read("GCP1;40.5;-105.25;1600\n", crs="+proj=longlat +datum=WGS84",
                    axis_order=order).points
    assert (point.x, point.y) == (-105.25, 40.5)


def test_auto_detects_lon_lat_file_and_suggests_lonlat():
    message = error_of("GCP1;40.5;-105.25;1600\nGCP2;-105.26;40.51;1601\n", crs=4326)
    assert message.startswith("<stream>:2: latitude -105.26 is outside -90..90")
    assert "axis_order='lonlat' (CLI --lonlat)" in message
    assert "\n" not in message  # line 1 is fine as lat, lon


def test_explicit_latlon_with_swapped_values_suggests_lonlat():
    message = error_of("GCP1;-105.25;40.5;1600\n", crs=4326, axis_order="latlon")
    assert message.startswith("<stream>:1: latitude -105.25 is outside -90..90")
    assert "axis_order='lonlat'" in message


def test_lon_first_crs_with_lat_lon_file_suggests_latlon():
    message = error_of("GCP1;40.5;-105.25;1600\n", crs="+proj=longlat +datum=WGS84")
    assert "axis_order='latlon' (CLI --latlon)" in message


@pytest.mark.parametrize("line, message", [
    ("GCP1;95;100;1", "latitude 95 is outside -90..90"),  # no order makes this valid
    ("GCP1;45;180.5;1", "longitude 180.5 is outside -180..180"),
    ("GCP1;-90.0001;100;1", "latitude -90.0001 is outside -90..90"),
])
def test_geographic_range_checks(line, message):
    assert error_of(line + "\n", crs=4326) == f"<stream>:1: {message}"


def test_geographic_range_limits_accepted():
    points = read("1;90;180;0\n2;-90;-180;0\n", crs=4326).points
    assert [(p.x, p.y) for p in points] == [(180.0, 90.0), (-180.0, -90.0)]


def test_geographic_messages_use_lat_lon_words():
    assert error_of("GCP1;46.0\n", crs=4326) == ("<stream>:1: expected 4 columns "
                                                 "(label lat lon z), got 2")
    assert error_of("GCP1;46.0;abc;3\n", crs=4326) == ("<stream>:1: lon value 'abc' (column 3) "
                                                       "is not a number")


def test_geographic_header_names_decide_over_crs_axis_order():
    (point,) = read("name,lon,lat,h\nGCP1,-105.25,40.5,1600\n", crs=4326).points
    assert (point.x, point.y) == (-105.25, 40.5)


def test_header_names_with_wrong_values_hint_at_header():
    message = error_of("name,lat,lon,h\nGCP1,-105.25,40.5,1600\n", crs=4326)
    assert message.startswith("<stream>:2: latitude -105.25 is outside")
    assert "header or columns=" in message


def test_header_contradicting_explicit_axis_order():
    with pytest.raises(CoordinateFileError,
                       match=r"^<stream>:1: the header puts y .* axis_order='lonlat'"):
        read("name,lat,lon,h\nGCP1,40.5,-105.25,1600\n", crs=4326, axis_order="lonlat")


def test_columns_contradicting_explicit_axis_order():
    with pytest.raises(ConfigError, match="axis_order='latlon'"):
        read("GCP1;1;2;3\n", columns="label,x,y,z", axis_order="latlon")


def test_columns_agreeing_with_axis_order_are_fine():
    (point,) = read("GCP1;40.5;-105.25;1600\n", crs=4326, columns="label,lat,lon,z",
                    axis_order="latlon").points
    assert (point.x, point.y) == (-105.25, 40.5)


def test_axis_order_latlon_without_crs_swaps_columns():
    (point,) = read("GCP1;5000000;650000;1\n", axis_order="yx").points
    assert (point.text.x, point.text.y) == ("650000", "5000000")


def test_unknown_axis_order():
    with pytest.raises(ConfigError, match="unknown axis_order 'enu'"):
        read("1;2;3;4\n", axis_order="enu")


def test_no_range_check_for_projected_crs():
    (point,) = read("1;650000;5000000;100\n", crs=32633).points
    assert point.y == 5000000.0
