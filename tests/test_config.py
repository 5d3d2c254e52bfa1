"""Job files: layout, precedence, strict validation with messages that say where, sample configs."""

import os
import shutil
import textwrap
from pathlib import Path

import pytest

from find_gcp.cli import main
from find_gcp.config import job_from_dict, load_job
from find_gcp.errors import ConfigError

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture
def site(tmp_path):
    """A job folder with a photo folder and a coordinate file (contents irrelevant here)."""
    (tmp_path / "photos" / "day1").mkdir(parents=True)
    (tmp_path / "gcp.txt").write_text("3 350000.0 5260000.0 112.0\n")
    return tmp_path


def write_job(folder, text, name="job.toml"):
    path = Path(folder) / name
    path.write_text(textwrap.dedent(text))
    return path


BASE = """
[inputs]
paths = ["photos"]
[coordinates]
path = "gcp.txt"
crs = "EPSG:32634"
[[outputs]]
format = "ODM"
path = "out/gcp_list.txt"
"""


def test_relative_paths_are_relative_to_the_job_file(site, monkeypatch, tmp_path_factory):
    job_path = write_job(site, BASE)
    monkeypatch.chdir(tmp_path_factory.mktemp("elsewhere"))
    job = load_job(job_path)
    assert job.inputs == (str(site / "photos"),)
    assert job.coordinates.path == str(site / "gcp.txt")
    assert job.outputs[0].path == str(site / "out" / "gcp_list.txt")
    assert job.summary_path == str(site / "summary.json")
    assert job.cache_path == str(site / ".find-gcp-cache.jsonl")
    assert job.detector.preset == "drone" and job.workers == 0 and job.strict is False


def test_precedence_defaults_preset_job_file_flags(site):
    # drone preset sets minMarkerPerimeterRate 0.01 and leaves adaptiveThreshConstant at OpenCV's
    job = load_job(write_job(site, BASE))
    assert job.detector.min_marker_perimeter_rate == 0.01
    assert job.detector.adaptive_thresh_constant is None
    text = BASE + '[detector]\npreset = "drone"\n[detector.params]\nminMarkerPerimeterRate = 0.02\n' \
                  'adaptive_thresh_constant = 9\n'
    job = load_job(write_job(site, text))
    assert job.detector.min_marker_perimeter_rate == 0.02, "job file over preset"
    assert job.detector.adaptive_thresh_constant == 9.0
    assert job.detector.perspective_remove_ignored_margin_per_cell == 0.33, "preset value kept"
    job = load_job(write_job(site, text), {"detector": {"minMarkerPerimeterRate": 0.03}, "workers": 1,
                                           "limit": 2, "preset": "opencv"})
    assert job.detector.min_marker_perimeter_rate == 0.03, "flags over job file"
    assert job.detector.adaptive_thresh_constant == 9.0, "job file over the flags' preset"
    assert job.detector.perspective_remove_ignored_margin_per_cell is None, "--preset opencv replaced drone"
    assert (job.workers, job.limit) == (1, 2)


@pytest.mark.parametrize("text, words", [
    ("[inputs]\nrecursiv = true\n", ["job.toml", "inputs.recursiv", "did you mean 'recursive'"]),
    ("[input]\npaths = ['photos']\n", ["job.toml", "input", "did you mean 'inputs'"]),
    ("[run]\nworkers = 'two'\n", ["job.toml", "run.workers", "whole number", "'two'"]),
    ("[run]\nstrict = 1\n", ["run.strict", "true or false"]),
    ("[detector.params]\nminMarkerPerimiterRate = 0.01\n", ["job.toml", "minMarkerPerimiterRate",
                                                             "did you mean 'minMarkerPerimeterRate'"]),
    ("[detector.params]\ncornerRefinementMethod = 'sharp'\n", ["cornerRefinementMethod", "subpix"]),
    ("[detector]\ndictionary = 42\n", ["job.toml", "dictionary"]),
    ("[[outputs]]\nformat = 'ODMM'\n", ["outputs[1].format", "did you mean 'ODM'"]),
    ("[run]\nlimit = 0\n", ["run.limit", "at least 1"]),
])
def test_bad_keys_and_types_name_file_key_and_expectation(site, text, words):
    with pytest.raises(ConfigError) as info:
        load_job(write_job(site, BASE + text if not text.startswith("[inputs]") else
                           BASE.replace('[inputs]\npaths = ["photos"]\n', '[inputs]\npaths = ["photos"]\n'
                                        + text.split("\n", 1)[1])))
    for w in words:
        assert w in str(info.value)


def test_toml_syntax_error_names_the_line(site):
    with pytest.raises(ConfigError, match=r"job.toml: not valid TOML: .*line 3"):
        load_job(write_job(site, '[inputs]\npaths = ["photos"]\nworkers = = 2\n'))


def test_missing_files_and_unwritable_outputs(site):
    with pytest.raises(ConfigError, match=r"inputs.paths: no such file or folder: .*fotos"):
        load_job(write_job(site, BASE.replace('"photos"', '"fotos"')))
    with pytest.raises(ConfigError, match=r"inputs.paths: the pattern .* matches no"):
        load_job(write_job(site, BASE.replace('"photos"', '"flight_*"')))
    with pytest.raises(ConfigError, match=r"coordinates.path: no such file: .*gcps.txt"):
        load_job(write_job(site, BASE.replace('"gcp.txt"', '"gcps.txt"')))
    with pytest.raises(ConfigError, match=r"outputs\[0\].path: cannot create the folder .* is a file"):
        load_job(write_job(site, BASE.replace('"out/gcp_list.txt"', '"gcp.txt/gcp_list.txt"')))
    with pytest.raises(ConfigError, match=r"outputs\[0\].path: .* is a folder"):
        load_job(write_job(site, BASE.replace('"out/gcp_list.txt"', '"photos"')))
    with pytest.raises(ConfigError, match=r"inputs.paths: missing"):
        load_job(write_job(site, BASE.replace('[inputs]\npaths = ["photos"]\n', "")))
    with pytest.raises(ConfigError, match=r"outputs: missing"):
        load_job(write_job(site, BASE.split("[[outputs]]")[0]))


def test_outputs_need_what_they_write_and_no_silent_reprojection(site):
    no_coords = '[inputs]\npaths = ["photos"]\n[[outputs]]\nformat = "ODM"\n'
    with pytest.raises(ConfigError, match=r"outputs\[0\]: ODM output needs the GCP coordinates"):
        load_job(write_job(site, no_coords))
    with pytest.raises(ConfigError, match=r"outputs\[0\]: ODM output needs the coordinates' CRS"):
        load_job(write_job(site, BASE.replace('crs = "EPSG:32634"\n', "")))
    with pytest.raises(ConfigError, match=r"outputs\[0\].crs: 'EPSG:4326' differs .* does not reproject"):
        load_job(write_job(site, BASE + 'crs = "EPSG:4326"\n'))
    (site / "gcp.txt").write_text("EPSG:32634\n3 350000.0 5260000.0 112.0\n")  # the file says its CRS
    load_job(write_job(site, BASE.replace('crs = "EPSG:32634"\n', "")))
    with pytest.raises(ConfigError, match=r"outputs\[0\].crs: 'EPSG:4326' differs from the coordinates' CRS "
                                          r"\(WGS 84 / UTM zone 34N, from .*gcp.txt\)"):
        load_job(write_job(site, BASE.replace('crs = "EPSG:32634"\n', "") + 'crs = "EPSG:4326"\n'))
    job = load_job(write_job(site, BASE + "crs = 32634\n"))  # the same CRS, spelled otherwise
    assert job.outputs[0].crs == "32634"
    job = load_job(write_job(site, BASE + '[[outputs]]\nformat = "csv"\n[run]\noutput_dir = "o"\n'))
    assert job.outputs[1].path == str(site / "o" / "detections.csv"), "the format's usual name in output_dir"
    assert job.summary_path == str(site / "o" / "summary.json")


def test_globs_include_exclude(site):
    for name in ("day1/A_1.JPG", "day1/A_2.JPG", "day1/thumb_1.JPG", "B_1.jpg"):
        (site / "photos" / name).write_bytes(b"\xff\xd8\xff")
    from find_gcp.pipeline import select_images

    job = job_from_dict({"inputs": {"paths": ["photos/**/*.JPG"]}, "outputs": [{"format": "CSV"}]}, base=site)
    assert [Path(p).name for p in job.inputs] == ["A_1.JPG", "A_2.JPG", "thumb_1.JPG"]
    job = job_from_dict({"inputs": {"paths": ["photos"], "exclude": ["thumb_*"], "include": ["*.JPG", "B_*"]},
                         "outputs": [{"format": "CSV"}]}, base=site)
    assert [Path(p).name for p in select_images(job)[0]] == ["B_1.jpg", "A_1.JPG", "A_2.JPG"]
    job = job_from_dict({"inputs": {"paths": ["photos"], "include": ["day1/*"]}, "outputs": [{"format": "CSV"}]},
                        base=site)
    assert len(select_images(job)[0]) == 3


def test_a_job_over_raw_photos_only_says_what_it_skipped(site, capsys):
    for name in ("DJI_0001.DNG", "DJI_0002.DNG"):
        (site / "photos" / "day1" / name).write_bytes(b"x")
    job = write_job(site, BASE)
    assert main(["run", str(job), "--dry-run"]) == 0  # a dry run lists what it found: nothing, and why
    _, err = capsys.readouterr()
    assert "0 photo(s)" in err and "skipped 2 .dng files, which find-gcp cannot decode" in err
    assert main(["run", str(job), "-q"]) == 1
    _, err = capsys.readouterr()
    assert "no photos found in" in err and "skipped 2 .dng files" in err
    assert not (site / "out").exists()


def test_cli_errors_exit_1_with_the_message(site, capsys):
    job = write_job(site, BASE.replace('"photos"', '"fotos"'))
    assert main(["run", str(job)]) == 1
    assert "fotos" in capsys.readouterr().err


# ------------------------------------------------------------------------- sample configs

SAMPLES = sorted((REPO / "sample_configs").glob("*.toml"))


@pytest.fixture(scope="module")
def sample_site(tmp_path_factory):
    """The sample configs beside a link to samples/, so their outputs land in a temp folder."""
    if not (REPO / "samples" / "flight_3x3").is_dir():
        pytest.skip("samples/ not generated (python bench/make_samples.py)")
    root = tmp_path_factory.mktemp("samples")
    shutil.copytree(REPO / "sample_configs", root / "sample_configs")
    os.symlink(REPO / "samples", root / "samples")
    return root


def test_there_are_sample_configs():
    assert len(SAMPLES) >= 4


@pytest.mark.slow
@pytest.mark.parametrize("sample", [p.name for p in SAMPLES])
def test_every_sample_config_runs(sample_site, sample, capsys):
    job = sample_site / "sample_configs" / sample
    assert main(["run", str(job), "--dry-run"]) == 0
    out, err = capsys.readouterr()
    assert "dry run" in err and out.count(".JPG") >= 6
    code = main(["run", str(job), "-q", "-j", "1"])
    assert code == 0
    loaded = load_job(job)
    for o in loaded.outputs:
        assert os.path.getsize(o.path) > 0
    assert os.path.isfile(loaded.summary_path)
