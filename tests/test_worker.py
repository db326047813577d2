"""The optimiser's second start runs beside the NLP: in a helper process, on a thread, or
in the caller (gripalign_opt._worker).  Wherever it runs, the result must be the same."""

import math
import os

import pytest

from gripalign_opt import _worker as W
from gripalign_opt import load_problem
from gripalign_opt.errors import GripAlignError

FN = "gripalign_opt.optimize._second_start"
# every call below is collected (result or cancel): one left running keeps the helper busy

pytestmark = pytest.mark.skipif(not W._enabled(), reason="one core: no helper process")


@pytest.fixture(scope="module")
def fig11():
    return load_problem("fig11")


@pytest.fixture(scope="module")
def in_caller(fig11):
    bg = W.Background(FN, (fig11, 10, math.inf), eager=False)
    assert bg.where == "caller"
    return bg.result()


def test_the_second_start_is_the_same_in_a_process_on_a_thread_and_in_the_caller(
        fig11, in_caller, monkeypatch):
    assert in_caller is not None
    bg = W.Background(FN, (fig11, 10, math.inf), eager=True)
    assert bg.where == "process"
    assert bg.result() == in_caller and bg.elapsed > 0
    monkeypatch.setenv("GRIPALIGN_WORKER", "0")
    bg = W.Background(FN, (fig11, 10, math.inf), eager=True)
    assert bg.where == "thread"
    assert bg.result() == in_caller


def test_an_error_in_the_helper_is_raised_in_the_caller(fig11):
    bg = W.Background(FN, (fig11, 0, math.inf), eager=True)    # k = 0: the sampler refuses
    assert bg.where == "process"
    with pytest.raises(GripAlignError, match="k"):
        bg.result()
    # and the helper serves the next call
    bg = W.Background(FN, (fig11, 3, math.inf), eager=True)
    assert bg.where == "process" and bg.result() is not None


def test_a_cancelled_call_stops_and_the_helper_serves_the_next(fig11, in_caller):
    bg = W.Background(FN, (fig11, 10, math.inf), eager=True)
    assert bg.where == "process"
    bg.cancel()
    bg = W.Background(FN, (fig11, 10, math.inf), eager=True)
    assert bg.where == "process" and bg.result() == in_caller


def test_a_busy_helper_sends_the_next_call_to_a_thread(fig11, in_caller):
    first = W.Background(FN, (fig11, 10, math.inf), eager=True)
    second = W.Background(FN, (fig11, 10, math.inf), eager=True)
    assert (first.where, second.where) == ("process", "thread")
    assert first.result() == in_caller and second.result() == in_caller


def test_a_helper_that_dies_is_replaced_and_the_call_still_answered(fig11, in_caller):
    bg = W.Background(FN, (fig11, 10, math.inf), eager=True)
    assert bg.where == "process"
    helper = W._HELPER
    helper.proc.kill()
    assert bg.result() == in_caller and bg.where == "caller"
    bg = W.Background(FN, (fig11, 10, math.inf), eager=True)
    assert bg.where == "process" and W._HELPER is not helper
    assert bg.result() == in_caller


def test_only_package_functions_run_in_the_helper(fig11):
    bg = W.Background("os.getcwd", (), eager=True)
    with pytest.raises(ValueError, match="not a gripalign_opt function"):
        bg.result()


def test_a_forked_child_does_not_use_its_parents_helper(fig11, monkeypatch):
    """A fork shares the parent's pipes: a child (another pid) starts a helper of its own
    and leaves the parent's alone (no fork here: a forked pytest worker can hang)."""
    assert W.Background(FN, (fig11, 3, math.inf), eager=True).result() is not None
    parent = W._HELPER
    assert parent is not None and parent.alive()
    pid = os.getpid()
    monkeypatch.setattr(W, "_HELPER", parent)   # undo() restores it: the parent's memory
    monkeypatch.setattr(W.os, "getpid", lambda: pid + 1)
    bg = W.Background(FN, (fig11, 3, math.inf), eager=True)
    child = W._HELPER
    assert bg.where == "process" and child is not parent and bg.result() is not None
    W._close_helper()                       # the child's exit closes its own helper only
    assert parent.alive() and not child.alive()
    monkeypatch.undo()
    bg = W.Background(FN, (fig11, 3, math.inf), eager=True)
    assert bg.where == "process" and W._HELPER is parent
    bg.result()


def test_a_deferred_call_starts_only_when_told(fig11, in_caller):
    """start=False: nothing runs until start(); a cancelled one never ran; one never
    started runs in the caller when its result is asked for."""
    bg = W.Background(FN, (fig11, 10, math.inf), eager=True, start=False)
    assert bg.where == "caller"
    bg.start()
    assert bg.where == "process"
    bg.start()      # once only
    assert bg.result() == in_caller
    bg = W.Background(FN, (fig11, 10, math.inf), eager=True, start=False)
    bg.cancel()
    bg.start()      # cancelled: stays put
    assert bg.where == "caller"
    bg = W.Background(FN, (fig11, 10, math.inf), eager=True, start=False)
    assert bg.result() == in_caller and bg.where == "caller"
    # and the helper is free for the next call
    bg = W.Background(FN, (fig11, 3, math.inf), eager=True)
    assert bg.where == "process" and bg.result() is not None


def test_a_problem_pickles_alike_whatever_was_asked_of_it():
    """The helper knows a problem again by its pickle (``_worker._same``), so derived values
    computed in the caller between two calls must not change it; unpickled, they are
    computed again, to the same numbers."""
    import pickle

    p = load_problem("fig11")
    before = pickle.dumps(p)
    derived = (p.theta_C, p.char_length, p.rho, tuple(p.lengths))
    assert pickle.dumps(p) == before
    q = pickle.loads(before)
    assert (q.theta_C, q.char_length, q.rho, tuple(q.lengths)) == derived
    same: dict = {}
    assert W._same(pickle.loads(before), same) is W._same(pickle.loads(pickle.dumps(p)), same)
