"""Shared test setup: a headless matplotlib backend and small helpers."""

import matplotlib

matplotlib.use("Agg")
