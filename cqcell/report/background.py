"""The figures drawn in a second process while this one builds the lattice mesh.

Drawing takes about a second (0.5 s of it importing matplotlib), with the
figures' inputs ready as soon as the lattice graph is. A ``--stl-only`` run
spends that time in the STL stage, so a spawned process of its own
(:class:`~cqcell.engine.SideProcess`) draws them on another core and the run
waits only for what is left when its files are written. The process ignores
Ctrl-C: the run that started it stops it, so that an interrupted run prints
no traceback from it.
"""

from __future__ import annotations

from pathlib import Path

from ..engine import SideProcess


def _draw(inputs, out_dir: str) -> list[str]:
    from .figures import draw_figures

    return [str(p) for p in draw_figures(inputs, out_dir)]


class FigureJob:
    """:func:`~cqcell.report.figures.draw_figures` of ``inputs`` into ``out_dir``, running in a spawned process."""

    def __init__(self, inputs, out_dir) -> None:
        self._side = SideProcess()
        self._task = self._side.submit(_draw, inputs, str(out_dir))

    def result(self) -> list[Path]:
        """The figures' paths, once drawn.

        Raises
        ------
        RuntimeError
            When the drawing failed or its process died.
        """
        try:
            return [Path(p) for p in self._task.result()]
        except Exception as exc:  # the drawing's own error, or CadError when its process died
            raise RuntimeError(f"the figures were not drawn ({type(exc).__name__}: {exc})") from None
        finally:
            self._side.close()

    def cancel(self) -> None:
        """Stop the drawing process at once (the run is failing or interrupted)."""
        self._side.close()
