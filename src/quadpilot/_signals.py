"""Ctrl-C held off where being cut short would leave processes or files behind."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


@contextlib.contextmanager
def sigint_ignored() -> Iterator[None]:
    """Ignore Ctrl-C in the block (workers or drawing processes being stopped), so that a second
    one cannot cut it short.  Only the main thread can set a handler: elsewhere nothing is
    changed."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
