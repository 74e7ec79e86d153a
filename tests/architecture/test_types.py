"""Types a user's checker accepts: mypy on the package, --strict on a user's script, pyright's verifytypes."""

import json
import os
import subprocess
import sys

import pytest
from tests import ROOT


def mypy(*args):
    return subprocess.run(
        [sys.executable, "-m", "mypy", "--no-incremental", *args], cwd=ROOT, capture_output=True, text=True, timeout=600
    )


def test_mypy_passes_on_the_package():
    """pyproject's [tool.mypy]: the whole package, its untyped libraries (MuJoCo, pandas, tqdm) as Any."""
    p = mypy()
    assert p.returncode == 0, p.stdout[-3000:]


def test_mypy_strict_accepts_the_readmes_snippets():
    """tests/architecture/user_script.py calls what the README shows (gym.make, the discretizers, results.load,
    load_curves, train.run) as a user's script would; --follow-imports=silent reads bqlmj as an
    installed package is read (its own errors are not the user's). It failed with 4 untyped calls."""
    p = mypy("--strict", "--follow-imports=silent", "tests/architecture/user_script.py")
    assert p.returncode == 0, p.stdout[-3000:]


@pytest.mark.slow  # a pip install of the package (~7 s)
def test_pyright_finds_at_least_90_percent_of_the_public_api_typed(tmp_path):
    """``pyright --verifytypes bqlmj``, as a user's pyright reads the installed package (a wheel's
    copy, not the editable source): at least 90% of the exported symbols have known types. It
    was 60.8% (373 of 1,114 unknown) before the tasks, envs, methods and recorder were annotated."""
    installed = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", installed, ROOT],
        check=True,
        timeout=300,
        capture_output=True,
    )
    p = subprocess.run(
        [sys.executable, "-m", "pyright", "--pythonpath", sys.executable, "--verifytypes", "bqlmj", "--ignoreexternal"]
        + ["--outputjson"],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(installed)},  # before site-packages, where the suite's editable bqlmj is
    )
    report = json.loads(p.stdout)["typeCompleteness"]
    assert report["packageRootDirectory"].startswith(str(installed)), report["packageRootDirectory"]
    assert report["completenessScore"] >= 0.90, report["exportedSymbolCounts"]
