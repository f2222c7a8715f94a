"""Tasks that workers run on shapes: shapes come back as BRep bytes."""

from __future__ import annotations

import io
import os
import tempfile
import time

from OCP.BinTools import BinTools
from OCP.TopAbs import TopAbs_SOLID
from OCP.TopoDS import TopoDS_Shape

from . import fuse
from .solids import compound, subshapes
from .step_check import check_part


def to_bytes(shape: TopoDS_Shape) -> bytes:
    """``shape`` in OCCT's binary BRep format."""
    buf = io.BytesIO()
    BinTools.Write_s(shape, buf)
    return buf.getvalue()


def from_bytes(data: bytes) -> TopoDS_Shape:
    """The shape :func:`to_bytes` wrote."""
    shape = TopoDS_Shape()
    BinTools.Read_s(shape, io.BytesIO(data))
    return shape


def hub_chunk(jobs: list, fuzzy: float) -> tuple[bytes, float]:
    """Build ``jobs`` (spheres, stubs) as hubs, one after another: one compound's bytes, and the seconds it took.

    OCCT's own threads stay off: the workers are the parallelism.
    """
    t0 = time.perf_counter()
    fuse.serial_kernel()
    data = to_bytes(compound([fuse.build_hub(sp, st, fuzzy) for sp, st in jobs]))
    return data, time.perf_counter() - t0


def hubs_from_bytes(data: bytes) -> list[TopoDS_Shape]:
    """The hub solids of one :func:`hub_chunk`, in build order."""
    return subshapes(from_bytes(data), TopAbs_SOLID)


def step_check_part(part: int, source: str | bytes, parts: int) -> dict:
    """:func:`~cqcell.cad.step_check.check_part` of a STEP file's path, or of its bytes (a worker on another machine)."""
    if isinstance(source, str):
        return check_part(source, part, parts)
    fd, path = tempfile.mkstemp(suffix=".step", prefix="cqcell-check-")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(source)
        return check_part(path, part, parts)
    finally:
        os.unlink(path)
