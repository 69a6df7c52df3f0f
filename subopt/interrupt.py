"""Ctrl-C and SIGTERM: stop cleanly and keep what there is.

While ``handle_signals()`` is active, SIGINT and SIGTERM record the request; with
``raising=True`` they also raise ``Interrupted`` in the code that is running. Long loops run
with the recording handler and ask ``requested()`` between steps (an exception at an arbitrary
line could leave their arrays half-appended); the solver call runs with the raising one, which
is how a solver written in C hears of it. The result is then labelled ``interrupted``:

* the simulation loop stops after the segment it is in and returns the trajectory so far;
* IPOPT checks for signals every iteration: CasADi stops it (return status
  ``NonIpopt_Exception_Thrown``) and the solve keeps its last iterate;
* FATROP does not poll for signals: it finishes its pass, then the solve stops there. A second
  signal before the first was acted on ends the process at once (exit 130, nothing more saved;
  results already swapped in stay whole).

The results are written to a temporary folder that replaces the old one only when complete
(``results.results_dir``), so an interrupted write leaves the previous results as they were.
"""
from __future__ import annotations

import os
import signal
import threading
from contextlib import contextmanager

_state = {"signal": None, "depth": 0}


class Interrupted(KeyboardInterrupt):
    """A SIGINT or SIGTERM arrived (a KeyboardInterrupt, so ``except Exception`` lets it by)."""


def _record(signum, frame):
    if _state["signal"] is not None:
        # a second signal before the first was acted on (FATROP does not poll): stop now
        os.write(2, b"interrupted again: stopping at once, nothing more is saved\n")
        os._exit(130)
    _state["signal"] = signal.Signals(signum).name


def _raise(signum, frame):
    _record(signum, frame)
    raise Interrupted(_state["signal"])


def requested() -> str | None:
    """The name of the signal that asked to stop, or None."""
    return _state["signal"]


def reset() -> None:
    _state["signal"] = None


@contextmanager
def handle_signals(raising: bool = False):
    """Install the handler for SIGINT and SIGTERM (main thread only; elsewhere a no-op). The
    outermost use starts with no request recorded; inner ones keep what it recorded."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if _state["depth"] == 0:
        reset()
    old = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for s in old:
        signal.signal(s, _raise if raising else _record)
    _state["depth"] += 1
    try:
        yield
    finally:
        _state["depth"] -= 1
        for s, h in old.items():
            signal.signal(s, h)
