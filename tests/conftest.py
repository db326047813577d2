"""Shared test setup: a headless matplotlib backend and small helpers."""

import matplotlib

matplotlib.use("Agg")

import pytest  # noqa: E402


@pytest.fixture(scope="module")
def fig11():
    """The paper's Fig. 11 task."""
    from gripalign_opt import load_problem
    return load_problem("fig11")


@pytest.fixture(scope="module")
def fig12():
    """The paper's Fig. 12 design (snapped onto the part)."""
    from gripalign_opt import example_design
    return example_design("fig12")
