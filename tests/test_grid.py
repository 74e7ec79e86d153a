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
