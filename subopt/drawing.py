"""Where a run's figures are drawn: in two processes of their own, beside the one that solves.

matplotlib draws in Python, under one lock: a solve's nine figures took 2.65 s in one process,
2.4 s on two threads and 1.4-1.6 s in two processes; and importing matplotlib takes 0.4 s. So a
command that will write figures starts two drawing processes first (``start``): each imports
matplotlib and draws a figure for nothing while the command simulates and solves, on the core
the solver leaves idle. ``write`` then sends each of them half of the run's drawings
(``plots``: data, no solver) and waits for their PNGs. Without them (the Python API), every
other figure is drawn in a process forked at that moment, which shares the results' memory,
and the rest in this one; in a process that may not fork (``_can_fork``), all in this one. A
drawing process that is lost leaves its figures to this one; one whose drawing fails raises
here, with its traceback. docs/performance.md, *End to end*.
"""
from __future__ import annotations

import dataclasses
import io
import multiprocessing
import pickle
import signal
import threading
import traceback
from pathlib import Path

from .model import Model

#: The drawing processes ``start`` started: (process, this end of its pipe).
_DRAWERS: list = []
#: The processes ``_forked`` started and not yet joined.
_CHILDREN: list = []


def _can_fork() -> bool:
    """Whether this process may fork a drawing process: it can (not Windows; not a daemonic
    process, such as a Dask worker, which may not have children), and it runs one thread
    (a fork copies only the calling thread, and any lock another one held stays held; a
    sweep's client or a notebook's kernel runs several). Spawning instead would import
    everything again, which costs more than it saves."""
    return ("fork" in multiprocessing.get_all_start_methods()
            and not multiprocessing.current_process().daemon
            and threading.active_count() == 1)


def start(processes: int = 2) -> None:
    """Start the drawing processes, once per process; nothing where this one cannot fork."""
    if _DRAWERS or not _can_fork():
        return
    for _ in range(processes):
        ours, theirs = _context().Pipe()
        others = [ours] + [c for _, c in _DRAWERS]   # its copies of them, closed in it
        proc = _fork(_serve, (theirs, others), "subopt-drawing")
        theirs.close()
        _DRAWERS.append((proc, ours))


def stop() -> None:
    """End every drawing process now (a signal stopped the figures): each dies silently on
    SIGTERM, and is waited for, so that none writes a figure after this returns."""
    procs = [p for p, _ in _DRAWERS] + list(_CHILDREN)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5.0)
    for _, conn in _DRAWERS:
        conn.close()
    _DRAWERS.clear()
    _CHILDREN.clear()


def _context():
    return multiprocessing.get_context("fork")


#: The signals a drawing process must not answer as the command does.
_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def _fork(target, args, name: str):
    """A forked daemonic process running target(*args), the signals blocked across the fork
    so that none reaches it before it has its own handlers (``_own_signals``): it would run
    the command's (``interrupt``) and die with a traceback."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        proc = _context().Process(target=target, args=args, name=name, daemon=True)
        proc.start()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
    return proc


def _own_signals() -> None:
    """A Ctrl-C is the command's to answer; a SIGTERM (the command's end) ends this process
    silently."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)


def _serve(conn, others) -> None:
    """A drawing process: matplotlib imported and warmed up, then each batch of drawings
    received drawn and written, its PNGs sent back, until the command's end closes the pipe
    (``others``: the command's ends of the pipes, which the fork copied, closed here so that
    the command's end is the last)."""
    _own_signals()
    for c in others:
        c.close()
    from . import plots
    plots.ready(warm=True)   # while the command works
    while True:
        try:
            batch = conn.recv_bytes()
        except (EOFError, OSError):
            return
        _reply(conn, lambda: _here(*pickle.loads(batch)))


def _reply(conn, drawn) -> None:
    """In a drawing process: ("ok", the PNGs ``drawn()`` returns, having drawn and written
    them) sent back, or ("error", the traceback) for the command to raise."""
    try:
        conn.send(("ok", drawn()))
    except BaseException:   # noqa: BLE001 - the command raises it, with this traceback
        conn.send(("error", traceback.format_exc()))


class _Pickler(pickle.Pickler):
    """Pickles drawings: a model goes without its CasADi expressions (a figure reads its
    names only; SX does not pickle)."""

    def reducer_override(self, obj):
        if isinstance(obj, Model) and obj.x is not None:
            light = dataclasses.replace(obj, x=None, u=None, w=None, ode=None, outputs={},
                                        events={})
            return _same, (light,)
        return NotImplemented


def _same(obj):
    return obj


def _pickled(items, out_dir: Path, fmt: str) -> bytes | None:
    buf = io.BytesIO()
    try:
        _Pickler(buf, protocol=pickle.HIGHEST_PROTOCOL).dump((items, Path(out_dir), fmt))
    except (pickle.PicklingError, TypeError, AttributeError):
        return None   # something in a drawing is not data: drawn here instead
    return buf.getvalue()


def _answer(conn):
    try:
        return conn.recv()
    except (EOFError, OSError):
        return "lost", None


def _checked(kind: str, value, where: str):
    if kind == "error":
        raise RuntimeError(f"drawing the figures failed in {where}:\n{value}")
    return value if kind == "ok" else None


def _with_drawers(shares, out_dir: Path, fmt: str) -> dict[str, bytes] | None:
    """Each share drawn by a drawing process, those beyond their number here; None if there
    is none or a share is not data. A lost process's share is drawn here, and it is
    forgotten."""
    _DRAWERS[:] = [(p, c) for p, c in _DRAWERS if p.is_alive()]
    if not _DRAWERS:
        return None
    batches = [_pickled(items, out_dir, fmt) for items in shares]
    if any(b is None for b in batches):
        return None
    sent = []   # (drawer, its share) for each share sent
    for drawer, items, batch in zip(list(_DRAWERS), shares, batches):
        try:
            drawer[1].send_bytes(batch)
            sent.append((drawer, items))
        except OSError:   # a broken pipe: the process is gone
            pass
    pngs = {}
    for drawer, items in sent:
        got = _checked(*_answer(drawer[1]), "a drawing process")
        if got is None:
            _DRAWERS.remove(drawer)
        else:
            pngs.update(got)
    rest = [(n, d) for items in shares for n, d in items if n not in pngs]
    pngs.update(_here(rest, out_dir, fmt) if rest else {})
    return pngs


def _here(items, out_dir: Path, fmt: str) -> dict[str, bytes]:
    from . import plots
    return plots.draw(items, out_dir, fmt)


def _forked(items, out_dir: Path, fmt: str):
    """Draw ``items`` in a process forked now (it shares the results' memory, so nothing is
    pickled but the PNGs coming back); returns a function that waits for them, or None where
    this process cannot fork."""
    if not items or not _can_fork():
        return None
    from . import plots
    plots.ready()   # matplotlib imported once, before the fork, not in each process
    recv, send = _context().Pipe(duplex=False)

    def child():
        _own_signals()
        _reply(send, lambda: _here(items, out_dir, fmt))

    proc = _fork(child, (), "subopt-figures")
    _CHILDREN.append(proc)
    send.close()

    def wait() -> dict[str, bytes]:
        try:
            kind, value = _answer(recv)
        finally:
            proc.join()
            recv.close()
            if proc in _CHILDREN:
                _CHILDREN.remove(proc)
        got = _checked(kind, value, "their process")
        return _here(items, out_dir, fmt) if got is None else got
    return wait


def write(drawings: dict, out_dir: Path, fmt: str = "png") -> dict[str, bytes]:
    """Each drawing (``plots``: a name and what makes its figure, or a figure) to
    ``out_dir/NAME.fmt``; returns each one's PNG (the same bytes when the format is png), for
    the report, in the order given."""
    items = list(drawings.items())
    if not items:
        return {}
    pngs = _with_drawers([items[0::2], items[1::2]], out_dir, fmt) if len(items) > 1 else None
    if pngs is None:
        wait = _forked(items[1::2], out_dir, fmt)
        pngs = _here(items[0::2] if wait else items, out_dir, fmt)
        if wait:
            pngs.update(wait())
    return {name: pngs[name] for name, _ in items}
