"""The benchmarks' page, docs/speed.md, is written by the bench: one generated block per mode."""

import re
import subprocess
import sys
from tests import ROOT

MODES = ("loops", "vector", "live", "rows", "mujoco")


def bench(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "analysis.bench", *args], capture_output=True, text=True, cwd=cwd)


def blocks(text: str) -> dict[str, str]:
    return dict(re.findall(r"<!-- bench:(\w+):start -->\n(.*?)\n<!-- bench:\1:end -->", text, re.S))


def test_write_replaces_only_its_modes_block_with_the_report_its_date_and_load(tmp_path):
    page = tmp_path / "speed.md"
    before = (ROOT / "docs" / "speed.md").read_text()
    page.write_text(before)
    r = bench("--mujoco", "--seconds", "0.02", "--write", str(page))
    assert r.returncode == 0, r.stderr
    after = page.read_text()
    old, new = blocks(before), blocks(after)
    assert {m: new[m] for m in MODES if m != "mujoco"} == {m: old[m] for m in MODES if m != "mujoco"}
    mujoco = re.compile(r"<!-- bench:mujoco:start -->.*?<!-- bench:mujoco:end -->", re.S)
    assert mujoco.sub("", after) == mujoco.sub("", before)  # nothing outside it moved
    head = new["mujoco"].splitlines()[0]
    assert head.startswith(f"Written by `python -m analysis.bench --mujoco --seconds 0.02 --write {page}`")
    assert re.search(r"\d{4}-\d\d-\d\d \d\d:\d\d UTC, on \d+ CPUs \(load average [\d.]+ at the start", head)
    report = new["mujoco"].split("```text\n", 1)[1]
    assert report.rstrip("`\n") in r.stdout  # what it printed, as it printed it
    assert re.search(r"bqlmj q, physics=mujoco-native +\d+ k +[\d.]+x", report)


def test_write_refuses_a_page_without_the_block_and_leaves_it_as_it_was(tmp_path):
    page = tmp_path / "speed.md"
    page.write_text("# Speed\n\n<!-- bench:loops:start -->\nx\n<!-- bench:loops:end -->\n")
    r = bench("--rows", "--write", str(page))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "bench:rows:start" in r.stderr
    assert "Traceback" not in r.stderr and page.read_text().endswith("x\n<!-- bench:loops:end -->\n")
    r = bench("--seconds", "-1")
    assert r.returncode == 2 and "--seconds must be a positive number" in r.stderr


def test_the_speed_page_holds_one_generated_block_per_mode_each_dated_with_its_load():
    text = (ROOT / "docs" / "speed.md").read_text()
    found = blocks(text)
    assert sorted(found) == sorted(MODES)
    for mode, body in found.items():
        assert text.count(f"<!-- bench:{mode}:start -->") == 1
        assert re.match(r"Written by `python -m analysis\.bench[^`]*--write[^`]*`, \d{4}-\d\d-\d\d \d\d:\d\d UTC", body)
        assert "load average" in body and "```text\n" in body, mode
