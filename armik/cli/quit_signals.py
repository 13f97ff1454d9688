"""Ctrl-C and SIGTERM for the commands that run a window (``armik view``): the window closes at
its next frame, then the command stops as on Ctrl-C (``armik: interrupted``, exit 130)."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

from armik.viewer.extension import BaseExtension, ViewerContext


class SignalQuit(BaseExtension):
    """A viewer extension that ends the window loop at the next frame once :attr:`signals`
    holds a signal number (appended by :func:`quit_on_signals`' handler)."""

    def __init__(self) -> None:
        self.signals: list[int] = []

    def update(self, dt: float, ctx: ViewerContext) -> None:
        """Ask the loop to stop (``ctx.quit_requested``) once a signal has arrived."""
        if self.signals:
            ctx.quit_requested = True


@contextlib.contextmanager
def quit_on_signals() -> Iterator[SignalQuit]:
    """SIGINT and SIGTERM append to the yielded extension's :attr:`~SignalQuit.signals`: the
    window closes at its next frame, so no signal lands inside a GL call (and SDL, started
    later, leaves handlers that are not the default alone). A second signal raises
    KeyboardInterrupt at once. On leaving, the old handlers come back, and if a signal came,
    KeyboardInterrupt is raised: ``armik: interrupted``, exit 130."""
    ext = SignalQuit()

    def on_signal(signum: int, frame: object) -> None:
        if ext.signals:
            raise KeyboardInterrupt
        ext.signals.append(signum)

    main = threading.current_thread() is threading.main_thread()
    old = [(sig, signal.signal(sig, on_signal)) for sig in (signal.SIGINT, signal.SIGTERM)] \
        if main else []
    try:
        yield ext
    finally:
        for sig, handler in old:
            signal.signal(sig, handler)
    if ext.signals:
        raise KeyboardInterrupt
