"""numpy shapes and dtypes, exceptions (classes and the CLI's messages), GIL, Ctrl-C."""

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import lrfcal
from conftest import load


@pytest.fixture(scope="module")
def cal():
    return lrfcal.calibrate(observations=lrfcal.simulate(views=15, seed=11)["observations"])


def test_shapes_and_dtypes(cal):
    f64 = np.float64
    for a, shape in [
        (cal.camera.matrix, (3, 3)),
        (cal.camera.distortion_center, (2,)),
        (cal.camera.lambda_, (2,)),
        (cal.laser.origin, (3,)),
        (cal.laser.direction, (3,)),
        (cal.laser.rotation, (3, 3)),
        (cal.laser.translation, (3,)),
        (cal.covariance, (17, 17)),
    ]:
        assert a.shape == shape and a.dtype == f64
    assert cal.camera.matrix[2].tolist() == [0.0, 0.0, 1.0]
    assert np.isfinite(cal.covariance).all() and len(cal.param_names) == 17
    # the rotation is a rotation, the direction its third column
    np.testing.assert_allclose(cal.laser.rotation @ cal.laser.rotation.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(cal.laser.rotation[:, 2], cal.laser.direction, atol=1e-12)


def test_projection_shapes_and_consistency(cal):
    px, pt = cal.project_range(500.0)
    assert px.shape == (2,) and pt.shape == (3,) and px.dtype == np.float64
    pxs, pts = cal.project_range(np.array([300.0, 500.0, 700.0]))
    assert pxs.shape == (3, 2) and pts.shape == (3, 3)
    np.testing.assert_array_equal(pxs[1], px)
    # the point of a range lies on the beam, at that distance from the origin (range model none)
    np.testing.assert_allclose(np.linalg.norm(pts - cal.laser.origin, axis=1) * cal.laser.range_scale
                               + cal.laser.range_offset_mm, [300, 500, 700], atol=1e-9)
    # the spot pixel's ray points at the 3-D point
    ray = cal.pixel_ray(px[0], px[1])
    assert ray.shape == (3,)
    np.testing.assert_allclose(ray, pt / np.linalg.norm(pt), atol=1e-9)
    grid = np.stack(np.meshgrid(np.linspace(0, 1023, 7), np.linspace(0, 767, 5)), -1).reshape(-1, 2)
    rays = cal.pixel_ray(grid)
    assert rays.shape == (35, 3)
    np.testing.assert_allclose(np.linalg.norm(rays, axis=1), 1.0, atol=1e-12)
    ideal = cal.undistort_points(grid)
    assert ideal.shape == (35, 2) and ideal.dtype == np.float64
    assert np.abs(ideal - grid).max() > 1.0  # the lens distorts (the test would not see a no-op)
    np.testing.assert_allclose(cal.distort_points(ideal), grid, atol=1e-6)
    assert cal.undistort_points([10.0, 20.0]).shape == (2,)


def test_dict_round_trip(cal, tmp_path):
    d = cal.to_dict()
    assert d["format_version"] == 1 and d["camera"]["fx"] == cal.camera.matrix[0, 0]
    again = lrfcal.Calibration.from_dict(d)
    assert again.to_dict() == d
    cal.save(tmp_path / "r.json")
    assert lrfcal.Calibration.load(tmp_path / "r.json").to_dict() == d
    s = cal.summary()
    assert s.startswith("camera (Division model") and "laser" in s


def test_exception_classes():
    assert issubclass(lrfcal.BadInputError, lrfcal.Error)
    assert issubclass(lrfcal.UsageError, lrfcal.Error)
    assert issubclass(lrfcal.CalibrationError, lrfcal.Error)
    assert issubclass(lrfcal.UndeterminedError, lrfcal.CalibrationError)
    assert (lrfcal.BadInputError.exit_code, lrfcal.UsageError.exit_code, lrfcal.CalibrationError.exit_code) == (1, 2, 3)


def _cli_error(r, code):
    assert r.returncode == code, r.stderr
    line = [x for x in r.stderr.splitlines() if x.startswith("error: ")][-1]
    return line[len("error: "):]


def test_errors_carry_the_cli_message(cli, sim15, tmp_path):
    obs = load(sim15 / "observations.json")
    # calibration failed (exit 3): too few views
    few = dict(obs, views=obs["views"][:2])
    p = tmp_path / "few.json"
    p.write_text(__import__("json").dumps(few))
    msg = _cli_error(cli("calibrate", "--observations", p, check=False), 3)
    with pytest.raises(lrfcal.CalibrationError) as e:
        lrfcal.calibrate(observations=p)
    assert str(e.value) == msg and "too few usable views" in msg
    with pytest.raises(lrfcal.CalibrationError) as e:
        lrfcal.calibrate(observations=few)
    assert str(e.value) == msg
    # bad input (exit 1): a result file given as observations, a missing file
    cli("calibrate", "--observations", sim15 / "observations.json", "-o", tmp_path / "r.json")
    for path in (tmp_path / "r.json", tmp_path / "missing.json"):
        msg = _cli_error(cli("calibrate", "--observations", path, check=False), 1)
        with pytest.raises(lrfcal.BadInputError) as e:
            lrfcal.calibrate(observations=path)
        assert str(e.value) == msg
    # an observation file given as a result
    msg = _cli_error(cli("project", "--calib", sim15 / "observations.json", "--range", 500, check=False), 1)
    with pytest.raises(lrfcal.BadInputError) as e:
        lrfcal.Calibration.load(sim15 / "observations.json")
    assert str(e.value) == msg


def test_bad_input_and_usage():
    obs = lrfcal.simulate(views=6, seed=2)["observations"]
    with pytest.raises(lrfcal.UsageError, match="possible values: division, brown"):
        lrfcal.calibrate(observations=obs, model="fisheye")
    with pytest.raises(lrfcal.UsageError):
        lrfcal.calibrate()
    with pytest.raises(lrfcal.UsageError):
        lrfcal.calibrate("some/folder", observations=obs)
    with pytest.raises(lrfcal.BadInputError, match="range_sigma=-1 must be a positive"):
        lrfcal.calibrate(observations=obs, range_sigma=-1)
    with pytest.raises(lrfcal.BadInputError, match="missing field"):
        lrfcal.calibrate(observations={"views": []})
    bad = dict(obs, image_size=[10, 10])
    with pytest.raises(lrfcal.BadInputError, match="lies outside the 10x10 image"):
        lrfcal.calibrate(observations=bad)
    with pytest.raises(lrfcal.BadInputError, match="cannot open dataset"):
        lrfcal.calibrate("/nonexistent/dataset")
    with pytest.raises(lrfcal.BadInputError, match="dtype float64"):
        lrfcal.detect_image(np.zeros((64, 64)), (9, 6, 25.0))
    with pytest.raises(lrfcal.BadInputError, match="shape"):
        lrfcal.detect_image(np.zeros((64, 64, 4), np.uint8), (9, 6, 25.0))
    with pytest.raises(lrfcal.BadInputError, match="too small"):
        lrfcal.detect_image(np.zeros((8, 8), np.uint8), (9, 6, 25.0))
    with pytest.raises(lrfcal.BadInputError, match="INNER corners"):
        lrfcal.detect_image(np.zeros((64, 64), np.uint8), (9.5, 6, 25.0))
    with pytest.raises(lrfcal.UsageError, match="possible values"):
        lrfcal.detect_image(np.zeros((64, 64), np.uint8), (9, 6, 25.0), laser="maybe")
    with pytest.raises(lrfcal.BadInputError, match="views=0"):
        lrfcal.simulate(views=0)
    with pytest.raises(lrfcal.UsageError):
        lrfcal.study("noise", model="pinhole")
    with pytest.raises(TypeError):
        lrfcal.calibrate(observations=obs, not_an_option=1)


def test_gil_released_during_calibration():
    obs = lrfcal.simulate(views=100, seed=4)["observations"]
    done = threading.Event()
    spins = []

    def work():
        lrfcal.calibrate(observations=obs)
        done.set()

    t = threading.Thread(target=work)
    t.start()
    n = 0
    while not done.is_set():  # this thread runs only while the calibration holds no GIL
        n += 1
    t.join()
    spins.append(n)
    assert n > 10_000, n


@pytest.mark.parametrize(
    "call",
    ['lrfcal.study("noise", trials=100000)', 'lrfcal.study("robust", rig="wide", trials=100000)',
     'lrfcal.study(lrf="2d", trials=100000)'],
)
def test_ctrl_c_interrupts_a_study(tmp_path, call):
    code = textwrap.dedent("""
        import signal, sys, time, lrfcal
        # as in a terminal (a background job inherits SIGINT ignored, and Python keeps that)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        print("start", flush=True)
        t = time.time()
        try:
            CALL""").replace("CALL", call) + textwrap.dedent("""
        except KeyboardInterrupt:
            print("interrupted after %.2f s" % (time.time() - t), flush=True)
            sys.exit(7)
    """)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "start"
    time.sleep(1.5)
    t0 = time.time()
    p.send_signal(signal.SIGINT)
    try:
        out, _ = p.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill()
        raise AssertionError("the study did not stop within 30 s of Ctrl-C")
    dt = time.time() - t0
    assert p.returncode == 7, out
    assert "interrupted" in out
    print(f"stopped {dt:.2f} s after SIGINT")
    assert dt < 10


def test_undetermined_is_its_own_error_with_the_cli_message(cli, sim15, tmp_path):
    """A parameter the run set out to estimate and cannot: exit 3 in the CLI, UndeterminedError here."""
    import json

    obs = load(sim15 / "observations.json")
    no_range = dict(obs, views=[dict(v, range_mm=None) for v in obs["views"]])
    same = dict(obs, views=[dict(obs["views"][0], name=f"v{i}") for i in range(len(obs["views"]))])
    for case, want in ((no_range, "no view has a range"), (same, "fx (std")):
        p = tmp_path / "case.json"
        p.write_text(json.dumps(case))
        msg = _cli_error(cli("calibrate", "--observations", p, "-o", tmp_path / "never.json", check=False), 3)
        assert not (tmp_path / "never.json").exists()
        with pytest.raises(lrfcal.UndeterminedError) as e:
            lrfcal.calibrate(observations=case)
        assert str(e.value) == msg and want in msg
    # on purpose, the camera alone is a calibration
    cal = lrfcal.calibrate(observations=no_range, camera_only=True)
    assert cal.camera.matrix.shape == (3, 3)
