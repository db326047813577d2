"""The project's exception type."""

from __future__ import annotations


class GripAlignError(ValueError):
    """Invalid input: a one-line message naming the field and what is wrong."""
