"""experiments/diagnose_closed_parts.py: a missed part's cause follows from its movable recall and the overlapping
estimated part's precision and coverage."""

from __future__ import annotations


import pytest

from tests.helpers import load_experiment


@pytest.fixture(scope="module")
def diagnose():
    return load_experiment("diagnose_closed_parts")


@pytest.mark.parametrize("row, cause", [
    ({"best_iou": 0.7, "movable_recall": 0.2, "precision": 0.9, "coverage": 0.8}, ""),
    ({"best_iou": 0.1, "movable_recall": 0.3, "precision": 0.9, "coverage": 0.1}, "unmarked"),
    ({"best_iou": 0.4, "movable_recall": 0.9, "precision": 0.4, "coverage": 0.95}, "merged"),
    ({"best_iou": 0.3, "movable_recall": 0.9, "precision": 0.95, "coverage": 0.3}, "fragmented"),
    ({"best_iou": 0.1, "movable_recall": 0.9, "precision": 0.2, "coverage": 0.2}, "merged and fragmented"),
    ({"best_iou": 0.0, "movable_recall": 0.8}, "fragmented"),  # no estimated part at all: its points are lost
])
def test_miss_cause(diagnose, row, cause):
    assert diagnose.miss_cause(row) == cause
