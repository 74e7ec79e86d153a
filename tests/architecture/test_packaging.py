"""The package as a user installs it: a wheel, in a fresh venv, used outside the repository."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import sysconfig
import tomllib
import venv
import zipfile
from pathlib import Path

import pytest

import bqlmj
from tests import ROOT


def test_the_version_has_one_source_and_the_citation_agrees():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert "version" not in project and "version" in project["dynamic"]
    cff = (ROOT / "CITATION.cff").read_text()
    assert re.search(r"^version: (\S+)$", cff, re.M).group(1) == bqlmj.__version__
    assert any(c.startswith("Operating System :: POSIX") for c in project["classifiers"])


@pytest.mark.slow
def test_a_wheel_installed_in_a_fresh_venv_trains_outside_the_repo(tmp_path):
    wheels = tmp_path / "wheels"
    p = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(ROOT)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    (wheel,) = wheels.glob("bqlmj-*.whl")
    assert wheel.name.startswith(f"bqlmj-{bqlmj.__version__}-")
    names = zipfile.ZipFile(wheel).namelist()
    assert "bqlmj/py.typed" in names and "bqlmj/models/cartpole.xml" in names
    assert any(n.startswith("bqlmj/presets/") for n in names)
    # A fresh venv; the dependencies are this interpreter's, on sys.path by a .pth line (their
    # folder only: an editable bqlmj installed there is not picked up), bqlmj from the wheel.
    env = tmp_path / "venv"
    venv.create(env, with_pip=True)
    python = env / "bin" / "python"
    site = subprocess.run(
        [python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], capture_output=True, text=True
    ).stdout.strip()
    p = subprocess.run(  # before the .pth: pip would see this interpreter's bqlmj and skip the wheel
        [python, "-m", "pip", "install", "-q", "--no-deps", str(wheel)], capture_output=True, text=True, timeout=300
    )
    assert p.returncode == 0, p.stderr
    Path(site, "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    work = tmp_path / "elsewhere"
    work.mkdir()
    where = subprocess.run(
        [python, "-c", "import bqlmj; print(bqlmj.__file__)"], capture_output=True, text=True, cwd=work
    )
    assert where.stdout.strip().startswith(site), where  # the installed copy, not the repository's
    p = subprocess.run([env / "bin" / "bqlmj", "--version"], capture_output=True, text=True, cwd=work)
    assert p.returncode == 0 and p.stdout.strip() == f"bqlmj {bqlmj.__version__}"
    p = subprocess.run(
        [python, "-m", "bqlmj.train", "cliffwalk", "--method", "q", "--runs", "1", "--episodes", "5"]
        + ["--no-record", "--out", "run"],
        capture_output=True,
        text=True,
        cwd=work,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    summary = json.loads((work / "run" / "summary.json").read_text())
    assert summary["commit"] is None  # an installed copy has no git checkout: said as null (docs/recordings.md)
    assert summary["versions"]["bqlmj"] == bqlmj.__version__
