"""Ctrl-C that is not lost while XLA compiles.

A SIGINT that arrives while the main thread is inside a native call (an XLA compile of the
Monte-Carlo kernel takes tens of seconds) raises KeyboardInterrupt at the next Python code the
main thread runs, which may be a callback from native code that swallows it: the run then
carries on as if nothing happened (seen once in the test suite, `test_reliability.py` item 6).
`install` (the CLI does it) records the interrupt before raising, and `check` (the Monte Carlo
calls it after each finished chunk) raises it again, so the interrupt takes effect at the next
chunk boundary at the latest, with that chunk saved. `deferred` holds a SIGINT back for a few
statements that must run whole (taking the run lock, `railjax._checkpoint.RunLock`).
"""

from __future__ import annotations

import contextlib
import signal
import threading

_pending = False


def _handler(signum, frame):
    global _pending
    _pending = True
    raise KeyboardInterrupt


def install() -> None:
    """Route SIGINT through the recording handler (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _handler)


def check() -> None:
    """Raise KeyboardInterrupt if a SIGINT was recorded since `install`."""
    if _pending:
        raise KeyboardInterrupt


@contextlib.contextmanager
def deferred():
    """Hold a Ctrl-C (SIGINT) back for the block: a SIGINT that arrives inside it is recorded and
    handed to the previous handler when the block ends (main thread; elsewhere a no-op). A
    Python-level handler, not a signal mask: the kernel hands a process's signal to any thread
    that does not block it, and XLA's threads do not."""
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGINT) is None:
        yield  # not the main thread, or a handler installed outside Python (which could not be restored)
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(frame))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            if callable(previous):
                previous(signal.SIGINT, caught[0])
            elif previous == signal.SIG_DFL:
                raise KeyboardInterrupt
