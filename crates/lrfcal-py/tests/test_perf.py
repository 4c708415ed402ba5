"""A 100-view calibration from Python costs within 10 % of the CLI's (same run, same data).

Min over 5 interleaved runs of each (the minimum is the least disturbed by other load on the
machine); bench/calibrate_100.py prints the full numbers.
"""

import os
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "bench"))

from calibrate_100 import measure  # noqa: E402


def test_python_costs_within_10_percent_of_the_cli(cli):
    t_cli, t_py, t_path = measure(cli.path, int(os.environ.get("LRFCAL_PERF_REPEAT", "5")))
    ratio = min(t_py) / min(t_cli)
    print(f"cli {min(t_cli):.3f} s, python {min(t_py):.3f} s (path {min(t_path):.3f} s): ratio {ratio:.3f}")
    assert ratio < 1.10, (t_cli, t_py)
    assert min(t_path) / min(t_cli) < 1.10, (t_cli, t_path)
