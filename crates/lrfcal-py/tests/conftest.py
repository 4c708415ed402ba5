"""Shared fixtures: the `lrfcal` CLI binary the Python results are compared with.

The binary is $LRFCAL_BIN, else <repo>/target/release/lrfcal (built by `cargo test --release`
or `cargo build --release -p lrfcal-cli`). Without it the CLI comparisons skip, unless
LRFCAL_REQUIRE_CLI=1 (as .ci/run sets), where they fail.
"""

import json
import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[3]


def _cli_path():
    p = os.environ.get("LRFCAL_BIN") or str(REPO / "target" / "release" / "lrfcal")
    return p if os.path.isfile(p) and os.access(p, os.X_OK) else None


@pytest.fixture(scope="session")
def cli():
    """Run the CLI: cli(*args) -> CompletedProcess (text, no check)."""
    path = _cli_path()
    if path is None:
        if os.environ.get("LRFCAL_REQUIRE_CLI") == "1":
            pytest.fail("the lrfcal CLI binary is missing (set LRFCAL_BIN)")
        pytest.skip("no lrfcal CLI binary (build it: cargo build --release -p lrfcal-cli)")

    def run(*args, check=True):
        r = subprocess.run([path, *map(str, args)], capture_output=True, text=True)
        if check and r.returncode != 0:
            raise AssertionError(f"lrfcal {' '.join(map(str, args))} exited {r.returncode}: {r.stderr}")
        return r

    run.path = path
    return run


def load(p):
    with open(p, encoding="utf-8") as f:
        return json.load(f)


@pytest.fixture(scope="session")
def sim15(tmp_path_factory, cli):
    """A 15-view Table-2 simulation written by the CLI: its folder."""
    d = tmp_path_factory.mktemp("sim15")
    cli("simulate", "--views", 15, "--seed", 7, "-o", d)
    return d


@pytest.fixture(scope="session")
def rendered(tmp_path_factory, cli):
    """A rendered 6-view dataset folder (images, ranges.csv, board.toml) written by the CLI."""
    d = tmp_path_factory.mktemp("rendered") / "ds"
    cli("simulate", "--render", "--views", 6, "--seed", 5, "-o", d)
    return d
