"""Ctrl-C that is not lost while XLA compiles.

A SIGINT that arrives while the main thread is inside a native call (an XLA compile of the
Monte-Carlo kernel takes tens of seconds) raises KeyboardInterrupt at the next Python code the
main thread runs, which may be a callback from native code that swallows it: the run then
carries on as if nothing happened (seen once in the test suite, `test_reliability.py` item 6).
`install` (the CLI does it) records the interrupt before raising, and `check` (the Monte Carlo
calls it after each finished chunk) raises it again, so the interrupt takes effect at the next
chunk boundary at the latest, with that chunk saved.
"""

from __future__ import annotations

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
