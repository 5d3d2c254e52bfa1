import os
import sys

import cv2
import numpy as np
import pytest

from find_gcp.errors import ImageReadError
from find_gcp.images import decode_gray, discover_images, read_gray


def _jpeg(path, shape=(40, 60), value=128):
    img = np.full(shape, value, np.uint8)
    img[5:15, 5:25] = 20
    ok, buf = cv2.imencode(".jpg", img)
    assert ok
    path.write_bytes(buf.tobytes())
    return img


def test_discovery_walks_sorted_case_insensitive_skips_hidden(tmp_path):
    (tmp_path / "b").mkdir()
    (tmp_path / "a" / "deep").mkdir(parents=True)
    (tmp_path / ".thumbs").mkdir()
    for rel in ["b/DJI_0002.JPG", "a/deep/x.jpeg", "a/DJI_0001.jpg", "a/scan.TIF", "a/map.png",
                ".thumbs/t.jpg", "a/.hidden.jpg", "a/notes.txt", "a/raw.DNG"]:
        (tmp_path / rel).write_bytes(b"x")
    found = discover_images([tmp_path]).images
    rel = [os.path.relpath(p, tmp_path) for p in found]
    assert rel == sorted(rel)
    assert set(rel) == {"b/DJI_0002.JPG", "a/deep/x.jpeg", "a/DJI_0001.jpg", "a/scan.TIF", "a/map.png"}


def test_discovery_non_recursive_and_explicit_files(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "top.jpg").write_bytes(b"x")
    (tmp_path / "sub" / "low.jpg").write_bytes(b"x")
    (tmp_path / "photo.webp").write_bytes(b"x")
    assert [os.path.basename(p) for p in discover_images([tmp_path], recursive=False).images] == ["top.jpg"]
    # a file named explicitly is taken whatever its ending, and only once
    d = discover_images([tmp_path / "photo.webp", tmp_path / "top.jpg", tmp_path / "top.jpg"])
    assert [os.path.basename(p) for p in d.images] == ["photo.webp", "top.jpg"]


def test_discovery_reports_missing_paths(tmp_path):
    d = discover_images([tmp_path / "nope"])
    assert d.images == ()
    assert d.problems[0].kind == "missing" and "nope" in d.problems[0].source


@pytest.mark.skipif(sys.platform == "win32", reason="symlinks")
def test_discovery_survives_symlink_loops(tmp_path):
    (tmp_path / "f").mkdir()
    (tmp_path / "f" / "a.jpg").write_bytes(b"x")
    os.symlink(tmp_path / "f", tmp_path / "f" / "loop")
    d = discover_images([tmp_path])
    assert [os.path.basename(p) for p in d.images] == ["a.jpg"]
    assert any(p.kind == "symlink-loop" for p in d.problems)


def test_read_gray_ignores_exif_orientation(tmp_path):
    # A JPEG whose EXIF says "rotate 90": pixels must come back in the stored frame.
    from PIL import Image

    arr = np.zeros((30, 50, 3), np.uint8)
    arr[:, :25] = 255
    img = Image.fromarray(arr)
    exif = img.getexif()
    exif[0x0112] = 6  # Orientation: rotate 90 CW to display
    path = tmp_path / "rot.jpg"
    img.save(path, exif=exif.tobytes(), quality=95)
    gray = read_gray(path)
    assert gray.shape == (30, 50)
    assert gray[:, :20].mean() > 200 and gray[:, 30:].mean() < 50


def test_read_gray_of_a_good_jpeg(tmp_path):
    original = _jpeg(tmp_path / "ok.jpg")
    gray = read_gray(tmp_path / "ok.jpg")
    assert gray.dtype == np.uint8 and gray.shape == original.shape
    assert abs(int(gray[10, 10]) - 20) < 10


@pytest.mark.parametrize(
    "content, reason",
    [(b"", "empty"), (b"hello world, not an image", "not a JPEG"), (b"\xff\xd8\xff\xe0" + b"\x00" * 100, "truncated"),
     (b"\x89PNG\r\n\x1a\n" + b"garbage" * 10, "corrupt")],
)
def test_bad_files_raise_with_reason(tmp_path, content, reason):
    path = tmp_path / "bad.jpg"
    path.write_bytes(content)
    with pytest.raises(ImageReadError, match=reason) as info:
        read_gray(path)
    assert str(path) in str(info.value)


def test_truncated_jpeg_is_refused(tmp_path):
    _jpeg(tmp_path / "full.jpg", shape=(200, 300))
    data = (tmp_path / "full.jpg").read_bytes()
    with pytest.raises(ImageReadError, match="truncated"):
        decode_gray(data[: len(data) // 2], "half.jpg")


def test_a_jpeg_with_a_trailer_after_its_end_marker_is_read(tmp_path):
    # Samsung phones append "SEFH ... SEFT" after the image (Find-GCP's sample photos have it);
    # such photos were refused as truncated
    original = _jpeg(tmp_path / "phone.jpg", shape=(200, 300))
    data = (tmp_path / "phone.jpg").read_bytes()
    trailer = b"\x00\x00\x01\x0a\x0e\x00\x00\x00Image_UTC_Data1572343469601SEFHj\x00\x00\x00" + b"\x01" * 40 + b"SEFT"
    gray = decode_gray(data + trailer, "phone.jpg")
    assert gray.shape == original.shape and np.array_equal(gray, decode_gray(data, "phone.jpg"))
    with pytest.raises(ImageReadError, match="truncated"):
        decode_gray(data[: len(data) // 2] + trailer, "cut.jpg")


def test_progressive_jpegs_are_read_and_cut_ones_refused(tmp_path):
    from PIL import Image

    rng = np.random.default_rng(2)
    Image.fromarray((rng.random((120, 160)) * 255).astype(np.uint8)).save(tmp_path / "p.jpg", progressive=True,
                                                                         quality=90)
    data = (tmp_path / "p.jpg").read_bytes()
    assert data.count(b"\xff\xda") > 1, "several scans"
    assert decode_gray(data, "p.jpg").shape == (120, 160)
    for cut in (len(data) // 3, 2 * len(data) // 3, len(data) - 2):
        with pytest.raises(ImageReadError, match="truncated"):
            decode_gray(data[:cut], "p.jpg")


def test_missing_file(tmp_path):
    with pytest.raises(ImageReadError, match="vanished"):
        read_gray(tmp_path / "gone.jpg")
