"""Python results equal the CLI's on the same data (same options, same files)."""

import json

import numpy as np
import pytest

import lrfcal
from conftest import load


def test_simulate_equals_cli(sim15):
    py = lrfcal.simulate(views=15, seed=7)
    assert py["observations"] == load(sim15 / "observations.json")
    assert py["truth"] == load(sim15 / "truth.json")


@pytest.mark.parametrize(
    "flags,kw",
    [
        ([], {}),
        (["--model", "brown", "--cost", "paper", "--range-model", "scale"],
         {"model": "brown", "cost": "paper", "range_model": "scale"}),
        (["--range-sigma", "2", "--center", "tied", "--keep-outliers", "--linear-only"],
         {"range_sigma": 2.0, "center": "tied", "keep_outliers": True, "linear_only": True}),
    ],
)
def test_calibrate_equals_cli(cli, sim15, tmp_path, flags, kw):
    obs = sim15 / "observations.json"
    cli("calibrate", "--observations", obs, "-o", tmp_path / "cli.json", *flags)
    want = load(tmp_path / "cli.json")
    from_file = lrfcal.calibrate(observations=obs, **kw)
    from_dict = lrfcal.calibrate(observations=load(obs), **kw)
    assert from_file.to_dict() == want
    assert from_dict.to_dict() == want
    # save writes the CLI's bytes; load reads them back to the same result
    from_dict.save(tmp_path / "py.json")
    assert (tmp_path / "py.json").read_text() == (tmp_path / "cli.json").read_text()
    assert lrfcal.Calibration.load(tmp_path / "cli.json").to_dict() == want


def test_attributes_are_the_result_file(cli, sim15, tmp_path):
    cli("calibrate", "--observations", sim15 / "observations.json", "-o", tmp_path / "r.json")
    want = load(tmp_path / "r.json")
    cal = lrfcal.Calibration.load(tmp_path / "r.json")
    c = want["camera"]
    np.testing.assert_array_equal(
        cal.camera.matrix, [[c["fx"], c["skew"], c["cx"]], [0, c["fy"], c["cy"]], [0, 0, 1]]
    )
    np.testing.assert_array_equal(cal.camera.distortion_center, c["distortion_center"])
    np.testing.assert_array_equal(cal.camera.lambda_, c["lambda"])
    for k in ("origin", "direction", "rotation", "translation"):
        np.testing.assert_array_equal(getattr(cal.laser, k), want["laser"][k])
    np.testing.assert_array_equal(cal.covariance, want["covariance"])


def test_project_equals_cli(cli, sim15, tmp_path):
    res = tmp_path / "r.json"
    cli("calibrate", "--observations", sim15 / "observations.json", "-o", res)
    out = json.loads(cli("project", "--calib", res, "--range", 500, "--range", 812.5,
                         "--pixel", "100,200", "--json").stdout)
    cal = lrfcal.Calibration.load(res)
    px, pt = cal.project_range([500.0, 812.5])
    ranges = [e for e in out if "range_mm" in e]
    assert [e["range_mm"] for e in ranges] == [500.0, 812.5]
    for e, p, q in zip(ranges, px, pt):
        np.testing.assert_array_equal(e["spot_px"], p)
        np.testing.assert_array_equal(e["point_mm"], q)
    (e,) = [e for e in out if "pixel" in e]
    np.testing.assert_array_equal(e["ray"], cal.pixel_ray(100.0, 200.0))
    np.testing.assert_array_equal(e["ideal_px"], cal.undistort_points([100.0, 200.0]))


def test_detect_equals_cli(cli, rendered, tmp_path):
    cli("detect", rendered, "-o", tmp_path / "obs.json")
    want = load(tmp_path / "obs.json")
    got = lrfcal.detect(rendered)
    got.pop("warnings")
    assert got == want


def test_detect_image_equals_cli(cli, rendered, tmp_path):
    cli("detect", rendered, "-o", tmp_path / "obs.json")
    want = load(tmp_path / "obs.json")
    b = want["board"]
    board = (b["cols"], b["rows"], b["square_mm"])
    for v in want["views"]:
        img = lrfcal.read_image(rendered / "images" / v["name"])
        assert img.shape == (want["image_size"][1], want["image_size"][0], 3) and img.dtype == np.uint8
        d = lrfcal.detect_image(img, board)
        assert d["corners"].shape == (b["cols"] * b["rows"], 2) and d["corners"].dtype == np.float64
        np.testing.assert_array_equal(d["corners"], np.array(v["corners"], dtype=np.float64))
        np.testing.assert_array_equal(d["spot"], v["laser_px"])
        np.testing.assert_array_equal(d["spot_cov"], v["laser_px_cov"])
        # 16 bits: v * 257 reduces to v exactly, as a 16-bit PNG would
        d16 = lrfcal.detect_image(img.astype(np.uint16) * 257, board)
        np.testing.assert_array_equal(d16["corners"], d["corners"])
        np.testing.assert_array_equal(d16["spot"], d["spot"])
    # the laser not searched: no spot, same corners
    d = lrfcal.detect_image(img, board, laser="invisible")
    assert d["spot"] is None and d["corners"] is not None


def test_detect_image_gray_and_no_board(rendered):
    img = lrfcal.read_image(rendered / "images" / "0001.png")
    gray = img[:, :, 1].copy()
    d = lrfcal.detect_image(gray, (9, 6, 25.0), laser="invisible")
    assert d["corners"] is None and "found" in d["error"]
    blank = np.full((480, 640), 128, np.uint8)
    d = lrfcal.detect_image(blank, (9, 6, 25.0))
    assert d["corners"] is None and d["spot"] is None and d["error"]


def test_calibrate_dataset_equals_cli(cli, rendered, tmp_path):
    cli("calibrate", rendered, "-o", tmp_path / "cli.json")
    cal = lrfcal.calibrate(rendered)
    assert cal.to_dict() == load(tmp_path / "cli.json")
    assert any("board found in 6 of 6 images" in n for n in cal.notes)
    cal.report(tmp_path / "r.html")
    assert (tmp_path / "r.html").read_text().startswith("<!DOCTYPE html>")


def test_study_equals_cli(cli, tmp_path):
    cli("study", "noise", "--trials", 3, "--levels", "0.5", "--quiet", "-o", tmp_path / "cli")
    res = lrfcal.study("noise", trials=3, levels=[0.5], output=tmp_path / "py")
    for f in ("summary.csv", "trials.csv", "noise.md"):
        assert (tmp_path / "py" / f).read_text() == (tmp_path / "cli" / f).read_text(), f
    assert res["errors"].shape == (1, 3, 3, 6) and res["errors"].dtype == np.float64
    assert np.isfinite(res["errors"]).all()
    assert res["levels"].tolist() == [0.5]
    assert res["markdown"] == (tmp_path / "cli" / "noise.md").read_text()
