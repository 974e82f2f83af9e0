"""SIGINT / SIGTERM as a request to stop cleanly (a run then still writes its whole record).

Within ``with StopOnSignal() as stop:`` the first SIGINT or SIGTERM only sets ``stop.signum``;
the run loop asks ``stop()`` after every sim step and ends with reason ``interrupted``, the
run folder is finished as usual, and the command exits ``stop.exit_status`` (128 + the
signal: 130 for SIGINT, 143 for SIGTERM). A second signal of the same kind acts as usual
(KeyboardInterrupt for SIGINT, termination for SIGTERM), for a user who will not wait.
Handlers can only be set from the main thread; elsewhere this is a no-op. mission.cli sets
one up before anything else, so that a signal while the CLI is still starting is not lost.
"""
from __future__ import annotations

import signal
import threading
from typing import Optional

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopOnSignal:
    """Context manager: SIGINT / SIGTERM set :attr:`signum` instead of ending the process."""

    def __init__(self, signals=STOP_SIGNALS):
        self.signals = tuple(signals)
        self.signum: Optional[int] = None
        self._previous: dict[int, object] = {}

    def __call__(self) -> bool:
        """Whether a stop was asked for."""
        return self.signum is not None

    @property
    def exit_status(self) -> Optional[int]:
        """128 + the signal's number once one arrived (130 SIGINT, 143 SIGTERM), else None."""
        return None if self.signum is None else 128 + int(self.signum)

    def _handle(self, signum, frame) -> None:
        if self.signum is None:
            self.signum = signum
        previous = self._previous.get(signum, signal.SIG_DFL)
        signal.signal(signum, previous if previous is not None else signal.SIG_DFL)

    def __enter__(self) -> "StopOnSignal":
        if threading.current_thread() is threading.main_thread():
            for sig in self.signals:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def restore(self) -> None:
        """Put the previous handlers back (idempotent); ``signum`` keeps what arrived."""
        for sig, previous in self._previous.items():
            signal.signal(sig, previous if previous is not None else signal.SIG_DFL)
        self._previous.clear()

    def __exit__(self, *exc) -> None:
        self.restore()
