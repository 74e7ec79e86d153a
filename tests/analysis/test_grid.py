"""The bit-identity grid (analysis/grid.py): the code gives the digests committed in analysis/grid.json."""

import json

import pytest

from analysis import grid


def committed() -> dict:
    return json.loads(grid.GRID.read_text())


def test_the_grid_file_covers_every_cell_and_trajectory():
    ids = {f"run:{grid.cell_id(c)}" for c in grid.cells()} | {
        f"trajectory:{grid.cell_id(t)}" for t in grid.trajectories()
    }
    assert set(committed()) == ids


def test_every_twelfth_cell_is_bit_identical_to_the_committed_grid():
    found = grid.digests(every=12)
    assert len(found) >= 12 and grid.compare(found, committed()) == []


def test_compare_names_a_changed_or_missing_digest():
    assert grid.compare({"a": "1", "b": "2", "c": "3"}, {"a": "1", "b": "x"}) == ["b", "c"]


@pytest.mark.slow
def test_the_whole_grid_is_bit_identical_to_the_committed_grid():
    assert grid.compare(grid.digests(), committed()) == []


@pytest.mark.parametrize(
    "text, message",
    [
        (None, "cannot be read as digests"),
        ("garbage{", "cannot be read as digests"),
        ('["run:x"]', "is not a grid of digests"),
        ('{"cells": 189}', "is not a grid of digests"),
        ("{}", "is not a grid of digests"),
    ],
)
def test_a_grid_file_that_is_missing_garbage_or_of_another_shape_stops_before_any_cell(
    tmp_path, capsys, monkeypatch, text, message
):
    """It was read only after every cell had run (minutes), and a JSON of another shape read as
    "0 cells bit-identical"; now one line, exit 2, and no cell computed."""
    path = tmp_path / "grid.json"
    if text is not None:
        path.write_text(text)
    monkeypatch.setattr(grid, "digests", lambda *a, **k: pytest.fail("a cell ran before the file was read"))
    assert grid.main(["--grid", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
