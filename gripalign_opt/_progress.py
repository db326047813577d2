"""The progress bars of long runs (private): one place decides when and how they show."""

from __future__ import annotations

import sys


def progress_bar(progress: bool | None, total: int, desc: str, unit: str = "stage"):
    """A tqdm bar of ``total`` steps, or None when ``progress`` is false; ``progress``
    None: shown when stderr is a terminal.  The bar is left off the screen when closed."""
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm.auto import tqdm   # a widget in a notebook, text on a terminal

    return tqdm(total=total, desc=desc, unit=unit, leave=False)
