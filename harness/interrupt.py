"""SIGINT, SIGTERM and SIGHUP end a run the same way: as ``KeyboardInterrupt`` in the main thread,
which ``harness.run.run_scenario`` turns into status "interrupted" with the rows so far flushed,
metrics.json and run.json written.

While a run writes its end status (:func:`deferred`), a further signal is held back and raised
when the block ends, so a second Ctrl-C cannot leave run.json at "running". Inside
:func:`ending_once` (a run) only the first signal is raised: from the moment it is raised, later
ones are held back until the block ends, so the run's own handling of the first (keeping its rows,
writing its end status) cannot itself be cut short, wherever the first one landed.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading

HANDLED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
_state = {"defer": 0, "pending": None, "received": None, "once": 0, "raised": False}


class Interrupted(KeyboardInterrupt):
    """A handled signal; ``str()`` names it (e.g. "SIGTERM")."""


def _handler(signum, frame):
    name = signal.Signals(signum).name
    _state["received"] = name
    if _state["defer"] or (_state["raised"] and _state["once"]):
        _state["pending"] = _state["pending"] or name
        return
    _raise(name)


def _raise(name: str):
    if _state["once"]:
        _state["raised"] = True  # set before the raise: no later signal can interrupt what handles this one
    raise Interrupted(name)


def _unraisable(unraisable) -> None:
    """A handled signal that landed in a callback Python cannot raise from (e.g. the import system's
    weakref callback) would be printed as "Exception ignored" and lost: deliver it again from a
    helper thread, so the main thread raises it at its next safe point. Anything else: Python's hook."""
    if isinstance(unraisable.exc_value, Interrupted):
        _state["raised"] = False  # it never reached the run: the one delivered again is the first
        sig = signal.Signals[str(unraisable.exc_value)]
        timer = threading.Timer(0.01, os.kill, (os.getpid(), sig))
        timer.daemon = True  # a command that ends first has nothing left to interrupt
        timer.start()
        return
    sys.__unraisablehook__(unraisable)


def install() -> None:
    """Route the handled signals to KeyboardInterrupt (main thread only; a no-op elsewhere)."""
    sys.unraisablehook = _unraisable
    for sig in HANDLED:
        try:
            if signal.getsignal(sig) is signal.SIG_IGN and sig != signal.SIGINT:
                continue  # e.g. SIGHUP ignored under nohup: keep it ignored
            signal.signal(sig, _handler)
        except ValueError:  # not the main thread
            return


@contextlib.contextmanager
def deferred():
    """Hold back handled signals for the duration of the block; raise the first one after it (unless
    the block ends with a KeyboardInterrupt already: that one stands for it)."""
    _state["defer"] += 1
    try:
        yield
    except KeyboardInterrupt:
        _state["pending"] = None
        raise
    finally:
        _state["defer"] -= 1
    if not _state["defer"] and not (_state["raised"] and _state["once"]) and _state["pending"]:
        name, _state["pending"] = _state["pending"], None
        _raise(name)


@contextlib.contextmanager
def ending_once():
    """A run: the first handled signal is raised where it lands (or when the :func:`deferred` block it
    landed in ends); from then on until this block ends, further signals are held back (and dropped at
    its end: the first one's KeyboardInterrupt is on its way). Python's own SIGINT handler, if it is the
    one in place (an API call: no :func:`install`), is replaced by vvroll's for the block, so a Ctrl-C
    is held back where a run must not be cut (main thread only; restored after). Not nested."""
    previous = None
    if threading.current_thread() is threading.main_thread() \
            and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous = signal.signal(signal.SIGINT, _handler)
    _state["raised"], _state["pending"] = False, None
    _state["once"] = 1
    try:
        yield
    finally:  # each store in a finally of its own: a signal raised before one (at most one: it latches) skips none
        try:
            _state["once"] = 0
        finally:
            try:
                if previous is not None:
                    signal.signal(signal.SIGINT, previous)
            finally:
                _state["raised"], _state["pending"] = False, None


def in_chain(exc: BaseException) -> KeyboardInterrupt | None:
    """The signal behind ``exc``, if any: a signal raised inside a call that turns it into another
    exception (a compiled function returning with it set gives "SystemError: ... returned a result
    with an exception set"; Python 3.11 wraps one raised in a class body's ``__set_name__`` in a
    RuntimeError), the signal as its cause or context, is that signal, not a crash. Python's own
    KeyboardInterrupt (a Ctrl-C before :func:`install`) counts as well as ours (str() "" for it)."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return exc
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return None


def received() -> str | None:
    """The name of the last handled signal, or None: an ImportError raised while a module was being
    imported when the signal came (numpy turns the KeyboardInterrupt into one) is that signal."""
    return _state["received"]
