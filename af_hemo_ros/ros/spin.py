"""Run an executor until Ctrl-C or SIGTERM, and stop cleanly.

A KeyboardInterrupt raised at an arbitrary point inside rclpy can leave the executor's work
tracking unbalanced, so that ``executor.shutdown()`` waits for ever (seen as a rare hang on
Ctrl-C under load). Here the signals only set a flag, which the spin loop checks between
``spin_once`` calls; a second signal during clean-up still aborts at once.
"""
from __future__ import annotations

import signal

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class SignalStop:
    """Context manager: while active, SIGINT/SIGTERM set ``signum`` instead of raising."""

    def __init__(self):
        self.signum = None
        self._previous = {}

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def install(self) -> 'SignalStop':
        self._previous = {s: signal.signal(s, self._handle) for s in STOP_SIGNALS}
        return self

    def restore(self) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
        self._previous = {}

    def __enter__(self) -> 'SignalStop':
        return self.install()

    def __exit__(self, *exc_info) -> None:
        self.restore()

    def _handle(self, signum, _frame) -> None:
        if self.signum is not None:   # a second Ctrl-C while cleaning up: give up at once
            raise KeyboardInterrupt
        self.signum = signum


def spin_until_stopped(executor, context, stop: SignalStop, period_s: float = 0.1) -> None:
    """Spin until a stop signal arrives or the context is shut down."""
    while not stop.requested and context.ok():
        executor.spin_once(timeout_sec=period_s)
