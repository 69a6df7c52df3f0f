"""The largest recoverable size at one axis point: a bisection on the size, started from the
neighbouring point's answer.

It assumes what the envelope is about: at one point a smaller casualty is no harder to recover
from than a larger one (a smaller breach lets in less water, a smaller jam pushes less), so the
sizes that recover are an interval from the range's low end. The bracket it ends with holds a
size that recovered and one that did not, at most ``tolerance`` apart; both were run.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable


@dataclass(frozen=True)
class Found:
    """What the search found at one point."""

    largest: float | None
    """The largest size that recovered; None: not even the range's low end did."""
    smallest_lost: float | None
    """The smallest size that did not; None: the range's high end recovered."""
    tried: dict = field(default_factory=dict)
    """Every size run, in order, and whether it recovered."""

    @property
    def where(self) -> str:
        """``within`` the range, or the boundary ``below`` or ``above`` it."""
        return "below" if self.largest is None else "above" if self.smallest_lost is None \
            else "within"


def largest_recoverable(recovers: Callable[[float], bool], lo: float, hi: float,
                        tolerance: float, guess: float | None = None) -> Found:
    """The boundary on [lo, hi] to ``tolerance``. ``recovers(size)`` runs one size. Without a
    ``guess`` the range's ends are tried first; with one (the neighbour's answer) it is tried
    first, then steps of the tolerance, doubling, away from it until the boundary is
    bracketed: a neighbour close to this point's boundary costs two or three runs."""
    tried: dict[float, bool] = {}

    def test(x: float) -> bool:
        x = min(max(x, lo), hi)
        if x not in tried:
            tried[x] = bool(recovers(x))
        return tried[x]

    if guess is None:
        if test(hi):
            return Found(hi, None, tried)
        if not test(lo):
            return Found(None, lo, tried)
        ok, lost = lo, hi
    else:
        ok, lost = _bracket(test, min(max(guess, lo), hi), lo, hi, tolerance)
        if ok is None or lost is None:
            return Found(ok, lost, tried)
    while lost - ok > tolerance * (1 + 1e-9):
        mid = 0.5 * (ok + lost)
        ok, lost = (mid, lost) if test(mid) else (ok, mid)
    return Found(ok, lost, tried)


def _bracket(test, g: float, lo: float, hi: float, tolerance: float):
    """(recovered, lost) around ``g``, stepping away from it; None where the range ends first."""
    step = tolerance
    if test(g):
        ok = g
        while True:
            x = min(ok + step, hi)
            if not test(x):
                return ok, x
            ok, step = x, 2 * step
            if x >= hi:
                return hi, None
    lost = g
    while True:
        x = max(lost - step, lo)
        if test(x):
            return x, lost
        lost, step = x, 2 * step
        if x <= lo:
            return None, lo
