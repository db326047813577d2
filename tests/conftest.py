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


_OPTIMISED: dict = {}


def _optimised(problem, **kw):
    """``optimize_design(problem, **kw)``, computed once per test process for each part and
    set of options (options equal to the defaults dropped from the key)."""
    import inspect
    import json

    import gripalign_opt

    real = gripalign_opt.optimize_design   # the package's name is never patched
    defaults = {k: v.default for k, v in inspect.signature(real).parameters.items()}
    kw = {k: v for k, v in kw.items() if v != defaults.get(k, object())}
    key = (json.dumps(problem.to_dict(), sort_keys=True), tuple(sorted(kw.items())))
    if key not in _OPTIMISED:
        _OPTIMISED[key] = real(problem, **kw)
    return _OPTIMISED[key]


@pytest.fixture(scope="session")
def fig11_optimum():
    """The fig11 optimum, shared with :func:`reuse_optimize`'s memo in this process."""
    from gripalign_opt import load_problem
    return _optimised(load_problem("fig11"))


@pytest.fixture
def reuse_optimize(monkeypatch):
    """``optimize_design`` memoised on (part, options) for the tests of what the CLI and
    the plots print around its result (the optimiser itself is tested in test_optimize.py):
    a second call with the same part returns the first call's result."""
    import importlib

    # the package re-exports functions named like some modules: fetch the modules
    optimize_mod, compare_mod, tradeoffs_mod = (importlib.import_module(f"gripalign_opt.{m}")
                                                for m in ("optimize", "compare", "tradeoffs"))
    for mod in (optimize_mod, compare_mod, tradeoffs_mod):
        monkeypatch.setattr(mod, "optimize_design", _optimised)


def pytest_collection_modifyitems(items):
    """Heavy tests first (stable otherwise): the two xdist workers then finish together
    instead of one running a long test alone at the end."""
    items.sort(key=lambda item: item.get_closest_marker("heavy") is None)
