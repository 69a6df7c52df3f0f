"""How a result reaches the code that writes and draws it: ``result.save(folder)`` and
``result.plot()``.

The results (``SimulationResult``, ``OptimalResult``, ``Comparison``) sit below the output
layer, which imports them to write them; they cannot import it back. So the output layer
registers its writer and its figures for each kind of result here, when it is imported (as
``import subopt`` does), and the results' methods look them up.
"""
from __future__ import annotations

from typing import Any, Callable

_SAVE: dict[type, Callable] = {}
_PLOT: dict[type, Callable] = {}


def register(kind: type, save: Callable, figures: Callable) -> None:
    _SAVE[kind], _PLOT[kind] = save, figures


def _lookup(table: dict, result: Any) -> Callable:
    try:   # filled when subopt.output is imported, which importing any of subopt does
        return table[type(result)]
    except KeyError:
        raise TypeError(f"no writer for a {type(result).__name__}") from None


def save(result: Any, folder, **options):
    """Write the result's folder, as its command does (``output.save``)."""
    return _lookup(_SAVE, result)(result, folder, **options)


def figures(result: Any) -> dict:
    """The result's figures, by file name (matplotlib Figures, not saved)."""
    return _lookup(_PLOT, result)(result)


class Saveable:
    """``save()`` and ``plot()`` for a kind of result."""

    def save(self, folder, **options):
        """Write this result's folder, as its command does: ``format``, ``plots``,
        ``replace`` (``output.save``). Returns the folder."""
        return save(self, folder, **options)

    def plot(self) -> dict:
        """This result's figures, by the file names the command gives them (matplotlib
        Figures, not saved)."""
        return figures(self)
