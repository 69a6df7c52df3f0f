"""What a long run tells the person waiting for it, in three modes.

* ``quiet``: nothing (the caller prints the final summary);
* ``normal`` (the default): a notice before a long one-off step (compiling the model), and one
  live line per solver pass or simulation: which grid and pass, the iteration, the objective,
  the constraint violation and the time so far. On a terminal the line is rewritten in place;
  elsewhere (a log file, CI) only its last state is written, once per pass;
* ``verbose``: every step of the solve as a line of its own, and the solver's own log.

Nothing here reads as a failure when nothing failed: the solver that is started and stopped at
its first point to build it says nothing (``Nlp.build_solver``).
"""
from __future__ import annotations

import sys
import time
from typing import Callable, TextIO

MODES = ("quiet", "normal", "verbose")

#: Live lines are rewritten at most this often [s].
REFRESH_S = 0.1


class Reporter:
    """The progress of one run, in one of ``MODES``."""

    def __init__(self, mode: str = "normal", log: Callable[[str], None] = print,
                 stream: TextIO | None = None):
        if mode not in MODES:
            raise ValueError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
        self.mode, self.log = mode, log
        self.stream = stream if stream is not None else sys.stderr
        self._live = False
        self._shown = 0.0
        self._label, self._t0 = "", 0.0

    @staticmethod
    def of(quiet: bool = False, verbose: bool = False, log: Callable[[str], None] = print):
        return Reporter("quiet" if quiet else "verbose" if verbose else "normal", log)

    @property
    def verbose(self) -> bool:
        return self.mode == "verbose"

    @property
    def quiet(self) -> bool:
        return self.mode == "quiet"

    # -- lines of their own ---------------------------------------------------------------
    def step(self, text: str) -> None:
        """A step of the solve (which grid, which stage): verbose only."""
        if self.verbose:
            self.log(text)

    def notice(self, text: str) -> None:
        """A step the user should know of before it (a compile of 10-25 s): normal and
        verbose."""
        if self.quiet:
            return
        if self.verbose:
            self.log(text)
            return
        self._clear()
        print(text, file=self.stream, flush=True)

    # -- live lines -------------------------------------------------------------------------
    def start(self, label: str) -> None:
        """A solver pass or a simulation begins."""
        self._label, self._t0, self._shown = label, time.perf_counter(), 0.0
        if self.verbose:
            self.log(f"-- {label}")

    def update(self, text: str, force: bool = False) -> None:
        """The live line's state (``iteration 12, objective 0.36, ...``)."""
        if self.mode != "normal" or not self._tty():
            return
        now = time.perf_counter()
        if not force and now - self._shown < REFRESH_S:
            return
        self._shown = now
        line = f"  {self._label}: {text}, {now - self._t0:.1f} s"
        self.stream.write("\r" + line[:159].ljust(80))
        self.stream.flush()
        self._live = True

    def end(self, text: str) -> None:
        """The pass or simulation ended: its last line, kept."""
        if self.mode != "normal":
            return
        self._clear()
        print(f"  {self._label}: {text}, {time.perf_counter() - self._t0:.1f} s",
              file=self.stream, flush=True)

    def _tty(self) -> bool:
        return bool(getattr(self.stream, "isatty", lambda: False)())

    def _clear(self) -> None:
        if self._live:
            self.stream.write("\r" + " " * 80 + "\r")
            self._live = False


#: The reporter that says nothing.
QUIET = Reporter("quiet")
