"""Shared fixtures: the `guro` binary the Python results are compared against."""

import os
import shutil
import subprocess
import json

import pytest


@pytest.fixture(scope="session")
def guro_bin():
    """The CLI built from the same tree (scripts/test-python sets GURO_BIN)."""
    path = os.environ.get("GURO_BIN") or shutil.which("guro")
    if not path or not os.path.exists(path):
        pytest.fail("the guro binary is needed to compare against: set GURO_BIN (scripts/test-python does)")
    return path


@pytest.fixture(scope="session")
def run_guro(guro_bin):
    """Runs `guro ARGS --json` and returns the JSON object it prints last."""

    def run(*args, cwd=None):
        out = subprocess.run([guro_bin, *args, "--json"], capture_output=True, text=True, cwd=cwd)
        if out.returncode != 0:
            pytest.fail(f"guro {' '.join(args)} failed ({out.returncode}):\n{out.stderr}")
        return json.loads(out.stdout.strip().splitlines()[-1])

    return run


@pytest.fixture(scope="session")
def repo_root():
    return os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
