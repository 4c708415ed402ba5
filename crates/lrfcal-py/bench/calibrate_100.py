"""Time a 100-view calibration from Python against the CLI on the same observation file.

    python bench/calibrate_100.py [--repeat N] [--cli PATH]

Interleaves N runs of each: `lrfcal calibrate --observations obs.json -o r.json` (wall clock of
the process) and `lrfcal.calibrate(observations=dict)` (+ `.save`), and prints min and median.
The target is a ratio below 1.10 (min over runs); it is a measurement, not a test.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

import lrfcal


def measure(cli, repeat, views=100, seed=4):
    with tempfile.TemporaryDirectory() as d:
        d = pathlib.Path(d)
        sim = lrfcal.simulate(views=views, seed=seed, output=d)
        obs_path = d / "observations.json"
        obs = sim["observations"]
        t_cli, t_py, t_path = [], [], []
        for _ in range(repeat):
            t = time.perf_counter()
            subprocess.run([cli, "--quiet", "calibrate", "--observations", str(obs_path), "-o", str(d / "cli.json")],
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            t_cli.append(time.perf_counter() - t)
            t = time.perf_counter()
            cal = lrfcal.calibrate(observations=obs)
            cal.save(d / "py.json")
            t_py.append(time.perf_counter() - t)
            t = time.perf_counter()
            lrfcal.calibrate(observations=obs_path).save(d / "py2.json")
            t_path.append(time.perf_counter() - t)
        assert json.loads((d / "cli.json").read_text()) == cal.to_dict()
        return t_cli, t_py, t_path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--cli", default=os.environ.get("LRFCAL_BIN") or str(pathlib.Path(__file__).resolve().parents[3] / "target" / "release" / "lrfcal"))
    a = ap.parse_args()
    t_cli, t_py, t_path = measure(a.cli, a.repeat)
    for name, t in [("cli", t_cli), ("python (dict)", t_py), ("python (path)", t_path)]:
        print(f"{name:<14} min {min(t):.3f} s  median {statistics.median(t):.3f} s  (n={len(t)})")
    print(f"ratio python/cli: min {min(t_py) / min(t_cli):.3f}, median {statistics.median(t_py) / statistics.median(t_cli):.3f}")


if __name__ == "__main__":
    sys.exit(main())
