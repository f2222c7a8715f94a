"""The lattice mesh built on a worker while this process builds the B-rep.

The STL needs nothing of the B-rep: both start from the truss graph and its
hub layout. On the demo's 1,715 struts the B-rep kept this process busy for
28 s while the second core had nothing to do, and the STL stage (10 s) then
ran after it, beside the STEP check. Sent ahead as a task, the mesh is ready
by the time the solid is.
"""

from __future__ import annotations

import logging
import time

import numpy as np
import trimesh

from ..errors import CadError
from .stl import lattice_mesh

log = logging.getLogger(__name__)


class _Records(logging.Handler):
    """Every record of cqcell's loggers at INFO or above, kept as (logger, level, message)."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.records: list[tuple[str, int, str]] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append((record.name, record.levelno, record.getMessage()))


def mesh_task(args: tuple, capture: bool) -> tuple[trimesh.Trimesh, dict, float, list[tuple[str, int, str]]]:
    """:func:`~cqcell.mesh_out.stl.lattice_mesh` of ``args``, its seconds, and (with ``capture``) what it logged.

    A worker's log does not reach the user's terminal, so the records go
    back with the mesh and the caller logs them again.
    """
    logger = logging.getLogger("cqcell")
    handler, level = _Records(), logger.level
    if capture:
        logger.addHandler(handler)
        logger.setLevel(logging.INFO)
    try:
        t0 = time.perf_counter()
        mesh, info = lattice_mesh(*args)
        return mesh, info, time.perf_counter() - t0, handler.records
    finally:
        if capture:
            logger.removeHandler(handler)
            logger.setLevel(level)


class MeshJob:
    """:func:`~cqcell.mesh_out.stl.lattice_mesh` as one task of ``engine``, collected by :meth:`result`.

    Parameters
    ----------
    engine : cqcell.engine.Engine
        A serial engine builds the mesh at :meth:`result`, in turn.
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
    layout : cqcell.truss.hubs.HubLayout
    with_nodes : bool
    segments : int
    bodies : int
    """

    def __init__(
        self,
        engine,
        nodes: np.ndarray,
        struts: np.ndarray,
        radii_ends: np.ndarray,
        layout,
        with_nodes: bool,
        segments: int,
        bodies: int,
    ) -> None:
        # No engine inside the task: its hub unions run on its own worker (a task does not start tasks).
        self._args = (nodes, struts, radii_ends, layout, with_nodes, segments, bodies)
        self._pending = engine.submit(mesh_task, self._args, not engine.serial)  # here, its records are logged as they come

    def result(self) -> tuple[trimesh.Trimesh, dict, float]:
        """The mesh, its info (as :func:`lattice_mesh` gives it) and the seconds its task took.

        A worker that dies under the task (:class:`~cqcell.errors.CadError`)
        leaves the mesh to this process.
        """
        try:
            mesh, info, seconds, records = self._pending.result()
        except CadError as exc:
            log.info("the lattice mesh is built here: %s", exc)
            mesh, info, seconds, records = mesh_task(self._args, False)
        for name, level, message in records:
            logging.getLogger(name).log(level, "%s", message)
        return mesh, info, seconds

    def cancel(self) -> None:
        self._pending.cancel()
