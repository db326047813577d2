"""A call run beside the caller (private): in a helper process, else on a thread.

The optimiser's second start (``optimize._second_start``) is numpy on small arrays, so
it holds the GIL most of the time: on a thread it slows the NLP's polish by about as much
as it runs beside it (fig11: 5.4 s in sequence, 4.4 s on a thread).  A second Python
process runs it truly beside the caller.  The process is started on first use with this
interpreter and this copy of the package, serves one call at a time and ends when its
parent closes its stdin (or dies).  A call that cannot go there (no second core, the
helper busy with another caller's call, it failed to start or died) runs on a thread,
or, if that would not help, in the caller once its result is asked for: the result is the
same in every case, only the time differs.  ``GRIPALIGN_WORKER=0`` turns the process off.

The functions called must take a ``stop`` event last (set: stop early, at the next
block), and take and return picklable data.
"""

from __future__ import annotations

import atexit
import importlib
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from typing import Any, Callable

from ._threads import default_workers

_BOOT = ("import sys; sys.path.insert(0, sys.argv[1]); "
         "from gripalign_opt._worker import _serve; _serve()")


class _Helper:
    """The helper process, seen from the parent: one call in flight at a time."""

    def __init__(self) -> None:
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
        self.proc = subprocess.Popen([sys.executable, "-c", _BOOT, root],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL)
        self.busy = False
        self.owner = os.getpid()    # a forked child shares the pipes: not its helper

    def alive(self) -> bool:
        return self.proc.poll() is None

    def send(self, msg: tuple) -> None:
        pickle.dump(msg, self.proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
        self.proc.stdin.flush()

    def receive(self) -> tuple:
        return pickle.load(self.proc.stdout)

    def close(self) -> None:
        try:
            self.proc.stdin.close()     # the helper's loop ends at EOF
            self.proc.wait(timeout=2)
        except Exception:
            self.proc.kill()
            self.proc.wait()
        self.proc.stdout.close()


_HELPER: _Helper | None = None
_LOCK = threading.Lock()


def _enabled() -> bool:
    return os.environ.get("GRIPALIGN_WORKER", "1") != "0" and default_workers() > 1


def _take_helper() -> _Helper | None:
    """The idle helper (started if need be), marked busy; None if there is none."""
    global _HELPER
    if not _enabled():
        return None
    with _LOCK:
        if _HELPER is not None and (_HELPER.owner != os.getpid() or not _HELPER.alive()):
            _HELPER = None      # dead, or the parent's (this is a forked child): left alone
        if _HELPER is None:
            try:
                _HELPER = _Helper()
            except OSError:
                return None
        if _HELPER.busy:
            return None
        _HELPER.busy = True
        return _HELPER


def _drop_helper(h: _Helper) -> None:
    """A helper whose pipe is in an unknown state: end it (the next call starts another)."""
    global _HELPER
    with _LOCK:
        if _HELPER is h:
            _HELPER = None
    h.proc.kill()
    h.proc.wait()
    h.proc.stdout.close()


@atexit.register
def _close_helper() -> None:
    if _HELPER is not None and _HELPER.owner == os.getpid():
        _HELPER.close()


class Background:
    """``fn(*args, stop)`` started now beside the caller, where it can run truly beside
    it (``eager``): in the helper process, else on a thread; otherwise (or not
    ``eager``) run in the caller by :meth:`result`.  ``fn`` is named by its module and
    name (``"gripalign_opt.optimize._second_start"``).

    :meth:`result` waits for the value (raising what ``fn`` raised); :meth:`cancel` sets
    ``stop`` and waits for the call to end.  One of the two must be called: the helper
    serves no other call until then.  ``elapsed``: the call's own time (s), once it has
    ended; ``where``: "process", "thread" or "caller".  ``start=False``: started by
    :meth:`start` instead (or run by :meth:`result` if never started).
    """

    def __init__(self, fn: str, args: tuple, *, eager: bool, start: bool = True):
        module, name = fn.rsplit(".", 1)
        self._name = fn
        self._fn: Callable[..., Any] = getattr(importlib.import_module(module), name)
        self._args = args
        self._stop = threading.Event()
        self._out: Any = None
        self._err: BaseException | None = None
        self._done = False
        self._thread: threading.Thread | None = None
        self._helper: _Helper | None = None
        self.elapsed = 0.0
        self.where = "caller"
        self._eager, self._started = eager, False
        if start:
            self.start()

    def start(self) -> None:
        """Start the call beside the caller (once; nothing if not ``eager``)."""
        if self._started or self._done or not self._eager:
            return
        self._started = True
        h = _take_helper()
        if h is not None:
            try:
                h.send(("call", self._name, self._args))
                self._helper, self.where = h, "process"
                return
            except (OSError, ValueError, pickle.PicklingError):
                _drop_helper(h)
        if default_workers() > 1:
            self._thread = threading.Thread(target=self._run, daemon=True,
                                            name="gripalign-background")
            self.where = "thread"
            self._thread.start()

    def _run(self) -> None:
        t0 = time.perf_counter()
        try:
            self._out = self._fn(*self._args, self._stop)
        except BaseException as e:     # raised again in the caller, by result()
            self._err = e
        self.elapsed = time.perf_counter() - t0

    def _collect(self, *, rerun: bool = True) -> None:
        """The helper's answer; on any failure of the helper, the call run here (if
        ``rerun``: not for a call being cancelled)."""
        h, self._helper = self._helper, None
        try:
            kind, value, elapsed = h.receive()
        except BaseException as e:
            _drop_helper(h)     # mid-message (e.g. Ctrl-C): the pipe cannot be trusted
            if not isinstance(e, Exception):
                raise
            if rerun:
                self.where = "caller"
                self._run()
            return
        h.busy = False
        self.elapsed = elapsed
        if kind == "ok":
            self._out = value
        else:
            self._err = value

    def result(self) -> Any:
        if not self._done:
            if self._helper is not None:
                self._collect()
            elif self._thread is not None:
                self._thread.join()
            else:
                self._run()
            self._done = True
        if self._err is not None:
            raise self._err
        return self._out

    def cancel(self) -> None:
        if self._done:
            return
        self._stop.set()
        if self._helper is not None:
            h = self._helper
            try:
                h.send(("cancel",))
            except (OSError, ValueError):
                _drop_helper(h)
                self._helper = None
                self._done = True
                return
            try:
                self._collect(rerun=False)
            finally:
                self._done = True
        elif self._thread is not None:
            self._thread.join()
            self._done = True
        else:
            self._done = True


def _serve() -> None:
    """The helper's loop: calls from stdin, answers to stdout, ``("cancel",)`` sets the
    running call's stop event.  Problems that arrive pickled alike are one object here, so
    their caches (rolling tables, keyed by object) carry over between calls."""
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr          # a stray print must not break the pipe
    # Ctrl-C in a terminal reaches the whole process group: the parent cancels its call
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    write = threading.Lock()
    same: dict[bytes, Any] = {}
    running: list[threading.Event] = []

    def run(fn: str, args: tuple, stop: threading.Event) -> None:
        t0 = time.perf_counter()
        try:
            module, name = fn.rsplit(".", 1)
            if module.split(".")[0] != "gripalign_opt":
                raise ValueError(f"not a gripalign_opt function: {fn}")
            value = getattr(importlib.import_module(module), name)(*args, stop)
            msg = ("ok", value, time.perf_counter() - t0)
        except BaseException as e:
            msg = ("err", e, time.perf_counter() - t0)
        with write:
            try:
                pickle.dump(msg, out, protocol=pickle.HIGHEST_PROTOCOL)
            except Exception as e:   # an unpicklable value or error: say so instead
                pickle.dump(("err", RuntimeError(f"helper: {e}"), 0.0), out)
            out.flush()

    while True:
        try:
            msg = pickle.load(inp)
        except EOFError:
            return
        if msg[0] == "call":
            _, fn, args = msg
            args = tuple(_same(a, same) for a in args)
            stop = threading.Event()
            running[:] = [stop]
            threading.Thread(target=run, args=(fn, args, stop), daemon=True).start()
        elif msg[0] == "cancel" and running:
            running[0].set()


def _same(obj: Any, same: dict[bytes, Any]) -> Any:
    """``obj``, or the object pickled alike that came before (problems only)."""
    from .problem import Problem

    if not isinstance(obj, Problem):
        return obj
    key = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    if len(same) > 16:
        same.clear()
    return same.setdefault(key, obj)
