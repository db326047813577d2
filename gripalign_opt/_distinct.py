"""Distinct rows of stacked columns, exactly and fast (private)."""

from __future__ import annotations

import numpy as np

#: A combined key of at most this many values (or 4 per row) is made dense by a table,
#: O(n), instead of by a sort
_TABLE_MAX = 1 << 24


def sorted_unique(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(x, return_inverse=True)`` for a 1-D array, the inverse flat (int64).

    With few distinct values among many, the values are found by hashing
    (``np.unique_values``, numpy >= 2.3) and placed by a binary search, about twice as
    fast as the sort of all of them; NaNs go the sorting way.
    """
    x = np.asarray(x).reshape(-1)
    uv = getattr(np, "unique_values", None)
    if uv is not None and x.size > 1000:
        u = np.sort(uv(x))
        if not (u.dtype.kind == "f" and np.isnan(u).any()) and 8 * u.size < x.size:
            return u, np.searchsorted(u, x).astype(np.int64)
    u, inv = np.unique(x, return_inverse=True)
    return u, inv.reshape(-1).astype(np.int64)


def _codes(c: np.ndarray) -> tuple[np.ndarray, int]:
    """Strictly increasing int64 codes of a column's values, and their range."""
    if c.dtype.kind in "iub":
        if not c.size:
            return np.zeros(0, dtype=np.int64), 1
        lo = int(c.min())
        return c.astype(np.int64) - lo, int(c.max()) - lo + 1
    u, v = sorted_unique(c)
    return v, max(u.size, 1)


def _dense(key: np.ndarray, span: int, table_max: int = _TABLE_MAX) -> tuple[np.ndarray, int]:
    """Ranks of ``key`` (values in [0, span)) among its distinct values, and their count."""
    if span <= max(table_max, 4 * key.size):
        seen = np.zeros(span, dtype=bool)
        seen[key] = True
        rank = np.cumsum(seen, dtype=np.int64) - 1
        return rank[key], int(rank[-1]) + 1
    u, inv = np.unique(key, return_inverse=True)
    return inv.reshape(-1).astype(np.int64), u.size


def distinct_rows(*cols: np.ndarray, table_max: int = _TABLE_MAX
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Ids of the distinct rows of the stacked columns: (a row of each id, inverse).

    The ids follow the rows' lexicographic order, the order of
    ``np.unique(np.column_stack(cols), axis=0)``.  Each column is replaced by increasing
    integer codes of its values (integers as they are, floats by their rank among the
    column's values) and the codes are combined into one integer key, made dense by a
    table where its range is small, else by one sort: no sort of records, and no float
    is ever rounded.  ``table_max``: the largest table used whatever the number of rows
    (a caller that asks often about few rows passes 0: tables up to 4 entries per row).

    Examples
    --------
    >>> a, b = np.array([2.0, 1.0, 2.0]), np.array([5, 7, 5])
    >>> first, inv = distinct_rows(a, b)
    >>> inv.tolist(), a[first].tolist(), b[first].tolist()
    ([1, 0, 1], [1.0, 2.0], [7, 5])
    """
    n = cols[0].size
    key = np.zeros(n, dtype=np.int64)
    span = 1
    for c in cols:
        v, r = _codes(np.asarray(c).reshape(-1))
        if span * r >= 1 << 62:
            key, span = _dense(key, span, table_max)
        key = key * r + v
        span *= r
    inv, m = _dense(key, span, table_max) if n else (key, 0)
    first = np.empty(m, dtype=np.int64)
    first[inv] = np.arange(n)   # a row of each id (its rows are equal)
    return first, inv


def unique_rows(*cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(np.column_stack(cols), axis=0, return_inverse=True)`` by
    :func:`distinct_rows`: the distinct rows in lexicographic order, and the inverse."""
    first, inv = distinct_rows(*cols)
    return np.column_stack(cols)[first], inv
