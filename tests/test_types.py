"""Types a user's checker accepts: mypy on the package, and --strict on a user's script."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def mypy(*args):
    return subprocess.run(
        [sys.executable, "-m", "mypy", "--no-incremental", *args], cwd=ROOT, capture_output=True, text=True, timeout=600
    )


def test_mypy_passes_on_the_package():
    """pyproject's [tool.mypy]: the whole package, its untyped libraries (MuJoCo, pandas, tqdm) as Any."""
    p = mypy()
    assert p.returncode == 0, p.stdout[-3000:]


def test_mypy_strict_accepts_the_readmes_snippets():
    """tests/user_script.py calls what the README shows (gym.make, the discretizers, results.load,
    load_curves, train.run) as a user's script would; --follow-imports=silent reads bqlmj as an
    installed package is read (its own errors are not the user's). It failed with 4 untyped calls."""
    p = mypy("--strict", "--follow-imports=silent", "tests/user_script.py")
    assert p.returncode == 0, p.stdout[-3000:]
