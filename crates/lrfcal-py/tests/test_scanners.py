"""2-D / 3-D scanners and the bootstrap from Python equal the CLI's on the same files."""

import numpy as np
import pytest

import lrfcal
from conftest import load


@pytest.fixture(scope="session")
def sim2d(tmp_path_factory, cli):
    """An 8-view simulated 2-D scanner set (observations.json + scans/) written by the CLI."""
    d = tmp_path_factory.mktemp("sim2d")
    cli("simulate", "--lrf", "2d", "--views", 8, "--seed", 3, "-o", d)
    return d


@pytest.fixture(scope="session")
def sim3d(tmp_path_factory, cli):
    """An 8-view simulated 3-D scanner set written by the CLI."""
    d = tmp_path_factory.mktemp("sim3d")
    cli("simulate", "--lrf", "3d", "--views", 8, "--seed", 4, "-o", d)
    return d


def test_2d_scanner_equals_cli_and_is_found_without_lrf(cli, sim2d, tmp_path):
    obs = sim2d / "observations.json"
    cli("calibrate", "--observations", obs, "--lrf", "2d", "-o", tmp_path / "cli.json")
    want = load(tmp_path / "cli.json")
    cal = lrfcal.calibrate(observations=obs)  # lrf="auto": scans/ beside the file
    assert cal.to_dict() == want
    assert cal.kind == "2d" and cal.laser.kind == "2d"
    assert len(cal.param_names) == 18 and cal.covariance.shape == (18, 18)
    np.testing.assert_array_equal(cal.laser.rotation, want["laser"]["rotation"])
    np.testing.assert_array_equal(cal.laser.translation_std_mm, want["laser"]["translation_std_mm"])
    # the file round trip keeps the kind and the bytes
    cal.save(tmp_path / "py.json")
    assert (tmp_path / "py.json").read_text() == (tmp_path / "cli.json").read_text()
    back = lrfcal.Calibration.load(tmp_path / "cli.json")
    assert back.kind == "2d" and back.to_dict() == want
    assert cal.summary() == back.summary()
    # camera geometry works on a scanner result; a single-beam projection does not exist
    ray = back.pixel_ray(want["camera"]["cx"], want["camera"]["cy"])
    assert ray.shape == (3,) and abs(np.linalg.norm(ray) - 1) < 1e-12
    with pytest.raises(lrfcal.UsageError, match="no single beam"):
        back.project_range(1000.0)
    back.report(tmp_path / "r.html")
    assert "<svg" in (tmp_path / "r.html").read_text()


def test_3d_scanner_from_a_dict_with_scans_folder_equals_cli(cli, sim3d, tmp_path):
    obs = sim3d / "observations.json"
    cli("calibrate", "--observations", obs, "--lrf", "3d", "--fixed-camera", "-o", tmp_path / "cli.json")
    want = load(tmp_path / "cli.json")
    cal = lrfcal.calibrate(observations=load(obs), lrf="3d", scans=sim3d, fixed_camera=True)
    assert cal.to_dict() == want and cal.kind == "3d"


def test_bootstrap_equals_cli_for_a_beam_and_a_scanner(cli, sim15, sim2d, tmp_path):
    obs = sim15 / "observations.json"
    cli("calibrate", "--observations", obs, "--bootstrap", 12, "--bootstrap-seed", 5, "-o", tmp_path / "b.json")
    cal = lrfcal.calibrate(observations=obs, bootstrap=12, bootstrap_seed=5)
    assert cal.bootstrap == load(tmp_path / "b.bootstrap.json")
    assert cal.to_dict() == load(tmp_path / "b.json")  # bootstrap warnings included
    assert lrfcal.calibrate(observations=obs).bootstrap is None

    obs = sim2d / "observations.json"
    cli("calibrate", "--observations", obs, "--lrf", "2d", "--bootstrap", 8, "-o", tmp_path / "s.json")
    cal = lrfcal.calibrate(observations=obs, lrf="2d", bootstrap=8)
    assert cal.bootstrap == load(tmp_path / "s.bootstrap.json")
    assert [p["name"] for p in cal.bootstrap["params"]][:3] == ["drot_x", "drot_y", "drot_z"]


def test_scanner_bad_input_and_usage(sim2d):
    obs = sim2d / "observations.json"
    with pytest.raises(lrfcal.UsageError, match="'lrf'"):
        lrfcal.calibrate(observations=obs, lrf="4d")
    with pytest.raises(lrfcal.UsageError, match="scan_unit"):
        lrfcal.calibrate(observations=obs, scan_unit="inch")
    with pytest.raises(lrfcal.BadInputError, match="scan_sigma=-1"):
        lrfcal.calibrate(observations=obs, scan_sigma=-1.0)
    with pytest.raises(lrfcal.BadInputError, match="at least 2 resamples"):
        lrfcal.calibrate(observations=obs, bootstrap=1)
    with pytest.raises(lrfcal.BadInputError, match="board_region=.*finite"):
        lrfcal.calibrate(observations=obs, board_region=[0.0, 1.0, float("nan"), 1.0])
    with pytest.raises(lrfcal.BadInputError, match="range_sigma=nan"):
        lrfcal.calibrate(observations=obs, range_sigma=float("nan"))
    with pytest.raises(lrfcal.BadInputError, match="board-region"):
        lrfcal.calibrate(observations=obs, board_region=[0.0, 1.0, 2.0])  # neither a box nor a sphere


def test_simulate_scanner_equals_cli_and_calibrates(sim2d, tmp_path):
    py = lrfcal.simulate(lrf="2d", views=8, seed=3, output=tmp_path / "py")
    assert py["truth"] == load(sim2d / "truth.json")
    # the files are the CLI's; the returned views carry their scan points
    assert (tmp_path / "py" / "observations.json").read_text() == (sim2d / "observations.json").read_text()
    for f in sorted((sim2d / "scans").iterdir()):
        assert (tmp_path / "py" / "scans" / f.name).read_bytes() == f.read_bytes()
    assert all(len(v["scan_points"]) > 0 for v in py["observations"]["views"])
    cal = lrfcal.calibrate(observations=py["observations"])  # a scanner: the views have points
    assert cal.kind == "2d"
    # the estimate agrees with the truth within 5 of its own std per component
    t = np.array(py["truth"]["extrinsic"]["translation"])
    assert np.all(np.abs(cal.laser.translation - t) < 5 * cal.laser.translation_std_mm)
    with pytest.raises(lrfcal.UsageError, match="scanner"):
        lrfcal.simulate(lrf="2d", scanner="vlp16")


def test_robust_and_scanner_studies_equal_cli(cli, tmp_path):
    cli("study", "robust", "--rig", "wide", "--trials", 3, "--views", 8, "--seed", 2, "-o", tmp_path)
    py = lrfcal.study("robust", rig="wide", trials=3, views=8, seed=2)
    want = load(tmp_path / "robust.json")
    assert py["summary"] == want["summary"] and py["trials"] == want["trials"]
    assert "good data set aside" in py["markdown"] or "set aside" in py["markdown"]
    cli("study", "--lrf", "2d", "--trials", 3, "--views", 8, "-o", tmp_path)
    py = lrfcal.study(lrf="2d", trials=3, views=8)
    want = load(tmp_path / "scan-study.json")
    assert {k: v for k, v in py.items() if k not in ("markdown", "failed")} == want
    assert len(py["trials"]) + len(py["failed"]) == 3
    with pytest.raises(lrfcal.UsageError, match="no kind"):
        lrfcal.study("noise", lrf="2d")
    with pytest.raises(lrfcal.UsageError, match="'rig'"):
        lrfcal.study("robust", rig="nope")
