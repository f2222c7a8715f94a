"""The figures drawn in a second process while this one builds the lattice mesh.

Drawing takes about a second (0.5 s of it importing matplotlib), with the
figures' inputs ready as soon as the lattice graph is. A ``--stl-only`` run
spends that time in the single-process STL stage, so one spawned process
draws them on the other core and the run waits only for what is left when
its files are written. The process ignores Ctrl-C: the run that started it
stops it, so that an interrupted run prints no traceback from it.
"""

from __future__ import annotations

import multiprocessing
import signal
from pathlib import Path

from ..engine import main_hidden


def _draw(inputs, out_dir: str, answer) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        from .figures import draw_figures

        answer.send(("ok", [str(p) for p in draw_figures(inputs, out_dir)]))
    except BaseException as exc:  # sent back to the run, which raises it
        answer.send(("error", f"{type(exc).__name__}: {exc}"))


class FigureJob:
    """:func:`~cqcell.report.figures.draw_figures` of ``inputs`` into ``out_dir``, running in a spawned process."""

    def __init__(self, inputs, out_dir) -> None:
        ctx = multiprocessing.get_context("spawn")
        self._answer, sender = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_draw, args=(inputs, str(out_dir), sender), daemon=True)
        with main_hidden():  # a caller's script without a __main__ guard is not run again
            self._proc.start()
        sender.close()  # the child holds its own end: reading ours then fails if it dies without answering

    def result(self) -> list[Path]:
        """The figures' paths, once drawn.

        Raises
        ------
        RuntimeError
            When the drawing failed or its process died.
        """
        try:
            status, value = self._answer.recv()
        except EOFError:
            status, value = "error", f"its process ended with status {self._proc.exitcode}"
        self._proc.join()
        if status != "ok":
            raise RuntimeError(f"the figures were not drawn ({value})")
        return [Path(p) for p in value]

    def cancel(self) -> None:
        """Stop the drawing process at once (the run is failing or interrupted)."""
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join()
