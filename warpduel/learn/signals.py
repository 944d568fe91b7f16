"""Stop training between iterations on Ctrl-C or SIGTERM (what a cluster scheduler sends), so the
checkpoint written on the way out holds a whole iteration and ``--resume`` continues exactly."""

from __future__ import annotations

import contextlib
import signal
import sys
import threading


class StopRequest:
    def __init__(self):
        self.requested = False
        self.signal_name = ""


@contextlib.contextmanager
def deferred_stop():
    """Yields a :class:`StopRequest`. The first Ctrl-C or SIGTERM sets it (the caller finishes the
    iteration, saves and stops); a second Ctrl-C raises KeyboardInterrupt at once."""
    stop = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield stop  # signals reach only the main thread; nothing to install
        return

    def on_signal(signum, frame):
        if stop.requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        stop.requested, stop.signal_name = True, signal.Signals(signum).name
        print(f"\n{stop.signal_name}: stopping after this iteration, with a checkpoint"
              + (" (Ctrl-C again to stop now, without one)" if signum == signal.SIGINT else ""),
              file=sys.stderr, flush=True)

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield stop
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
