"""``python -m bqlmj.train`` as a user runs it, in a subprocess: the runner the end-to-end tests
share (``from tests.cli import train``)."""

import subprocess
import sys

TRAIN = [sys.executable, "-m", "bqlmj.train"]


def train(*args: str, timeout: float = 600, **kw) -> subprocess.CompletedProcess:
    """Run train to its end: its exit status, stdout and stderr (text)."""
    return subprocess.run([*TRAIN, *args], capture_output=True, text=True, timeout=timeout, **kw)


def train_ok(*args: str, **kw) -> subprocess.CompletedProcess:
    """Run train and assert that it succeeded, showing the end of its stderr if not."""
    p = train(*args, **kw)
    assert p.returncode == 0, p.stderr[-2000:]
    return p


def start(*args: str, **kw) -> subprocess.Popen:
    """Start train in the background, its stdout and stderr piped (text) unless ``kw`` redirects them."""
    return subprocess.Popen(
        [*TRAIN, *args], **{"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, "text": True, **kw}
    )
