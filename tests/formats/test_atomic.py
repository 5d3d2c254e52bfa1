"""Atomic writes: a failure never leaves half a file, never destroys the old one, never litters."""

import io
import os
import stat

import pytest

from find_gcp.errors import OutputError
from find_gcp.formats import atomic, atomic_write_text, register, write_gcp_file
from find_gcp.formats import registry


def test_writes_utf8_lf_without_bom(tmp_path):
    target = tmp_path / "gcp_list.txt"
    with atomic_write_text(target) as out:
        out.write("EPSG:32633\nPünkt\n")
    assert target.read_bytes() == "EPSG:32633\nPünkt\n".encode("utf-8")
    assert os.listdir(tmp_path) == ["gcp_list.txt"]


def test_failure_mid_write_keeps_old_file_and_leaves_no_temp(tmp_path):
    target = tmp_path / "gcp_list.txt"
    target.write_text("old\n")
    with pytest.raises(RuntimeError):
        with atomic_write_text(target) as out:
            out.write("half of the new")
            out.flush()
            raise RuntimeError("disk full")
    assert target.read_text() == "old\n"
    assert os.listdir(tmp_path) == ["gcp_list.txt"]


def test_failed_replace_keeps_old_file(tmp_path, monkeypatch):
    target = tmp_path / "gcp_list.txt"
    target.write_text("old\n")

    def refuse(src, dst):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(atomic.os, "replace", refuse)
    with pytest.raises(PermissionError):
        with atomic_write_text(target) as out:
            out.write("new\n")
    assert target.read_text() == "old\n"
    assert os.listdir(tmp_path) == ["gcp_list.txt"]


@pytest.mark.skipif(os.name != "posix", reason="POSIX permission bits")
def test_permissions_follow_umask_or_the_old_file(tmp_path):
    umask = os.umask(0o022)
    try:
        fresh = tmp_path / "fresh.txt"
        with atomic_write_text(fresh) as out:
            out.write("x")
        # like open(..., "w"): 0o666 minus the umask, not tempfile's private 0o600
        assert stat.S_IMODE(os.stat(fresh).st_mode) == 0o644
        kept = tmp_path / "kept.txt"
        kept.write_text("old")
        os.chmod(kept, 0o640)
        with atomic_write_text(kept) as out:
            out.write("new")
        assert stat.S_IMODE(os.stat(kept).st_mode) == 0o640
    finally:
        os.umask(umask)


def test_write_gcp_file_to_a_path(tmp_path, survey):
    target = tmp_path / "gcp_list.txt"
    write_gcp_file(survey, "odm", target)
    expected = io.StringIO()
    write_gcp_file(survey, "ODM", expected)
    assert target.read_bytes() == expected.getvalue().encode("utf-8")
    assert target.read_bytes().startswith(b"EPSG:32633\n647394.012 ")
    write_gcp_file(survey, "csv", str(tmp_path / "d.csv"))  # str paths too
    assert sorted(os.listdir(tmp_path)) == ["d.csv", "gcp_list.txt"]


def test_writer_error_keeps_old_file(tmp_path, survey, monkeypatch):
    monkeypatch.setattr(registry, "_FORMATS", dict(registry._FORMATS))

    @register("broken")
    def broken(result, out):
        out.write("first line\n")
        raise ValueError("bug in a writer")

    target = tmp_path / "out.txt"
    target.write_text("checked by the surveyor\n")
    stream = io.StringIO()
    with pytest.raises(ValueError, match="bug in a writer"):
        write_gcp_file(survey, "broken", target)
    with pytest.raises(ValueError):
        write_gcp_file(survey, "broken", stream)
    assert target.read_text() == "checked by the surveyor\n"
    assert stream.getvalue() == ""  # rendered first, so not half a file on stdout either
    assert os.listdir(tmp_path) == ["out.txt"]


def test_requirement_error_touches_nothing(tmp_path, make):
    target = tmp_path / "gcp_list.txt"
    target.write_text("old\n")
    with pytest.raises(OutputError):
        write_gcp_file(make.result({make.A: []}), "odm", target)
    assert target.read_text() == "old\n"


def test_missing_folder_is_an_output_error_naming_the_path(tmp_path, survey):
    target = tmp_path / "no" / "such" / "gcp_list.txt"
    with pytest.raises(OutputError, match=r"gcp_list.txt: cannot write the ODM file.*folder exists"):
        write_gcp_file(survey, "ODM", target)
