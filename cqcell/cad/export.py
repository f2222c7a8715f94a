"""STEP export with units and atomic writes, checked by re-import."""

from __future__ import annotations

import os
from pathlib import Path

from OCP.IFSelect import IFSelect_RetDone
from OCP.Interface import Interface_Static
from OCP.STEPControl import STEPControl_AsIs, STEPControl_Controller, STEPControl_Reader, STEPControl_Writer
from OCP.TopoDS import TopoDS_Shape

from ..errors import ExportError
from .step_check import check_step, face_count

_UNIT = {"mm": "MM", "inch": "INCH"}


def write_step(
    shape: TopoDS_Shape, path: str | os.PathLike, units: str = "mm", name: str = "cqcell lattice", pcurves: bool = False
) -> None:
    """Write one shape to STEP (AP214) with its length unit in the header, atomically.

    Edges are written with their 3-D curves only, not with their curves in
    each face's parameter space (pcurves), which readers rebuild. The
    pcurves of strut holes on spheres are B-splines of some 40 poles each:
    on the demo's lattice they made the file 2.7 times larger (75 MB
    against 28 MB) and its writing twice as slow (6.0 s against 2.8 s). The
    file then reads back 40 % slower, with volumes within a few 1e-6 of the
    solid's, and sphere faces whose seam holes cut survive the round trip
    more often (two of the three such hubs in the test data). Some lattices
    read back invalid without them (a bcc lattice of 280 struts on the half
    cylinder): :func:`write_checked_step` writes those with ``pcurves``.
    """
    path = Path(path)
    STEPControl_Controller.Init_s()  # defines the write statics once; setting them before would be undone
    Interface_Static.SetIVal_s("write.surfacecurve.mode", int(pcurves))
    Interface_Static.SetCVal_s("write.step.unit", _UNIT[str(units)])
    Interface_Static.SetCVal_s("write.step.schema", "AP214IS")
    Interface_Static.SetCVal_s("write.step.product.name", name)
    w = STEPControl_Writer()
    if w.Transfer(shape, STEPControl_AsIs) != IFSelect_RetDone:
        raise ExportError("the STEP writer could not take the solid")
    tmp = path.with_name(f".{path.name}.tmp")
    if w.Write(str(tmp)) != IFSelect_RetDone:
        tmp.unlink(missing_ok=True)
        raise ExportError(f"could not write {path}")
    os.replace(tmp, path)


def read_step(path: str | os.PathLike) -> TopoDS_Shape:
    r = STEPControl_Reader()
    if r.ReadFile(str(path)) != IFSelect_RetDone:
        raise ExportError(f"{path}: the STEP file does not read back")
    r.TransferRoots()
    return r.OneShape()


def write_checked_step(
    shape: TopoDS_Shape,
    path: str | os.PathLike,
    expected_volume: float,
    units: str = "mm",
    expected_solids: int = 1,
    first: dict | None = None,
) -> dict:
    """Write ``shape`` without parameter curves and check its re-import; where that fails, write and check it with them.

    ``first``: the check of a file already written without them. The
    result is :func:`~cqcell.cad.step_check.check_step`'s, with
    ``parameter_curves`` saying which file was kept.
    """
    faces = face_count(shape)
    if first is None:
        write_step(shape, path, units)
        first = check_step(path, expected_volume, expected_solids=expected_solids, expected_faces=faces)
    if first["ok"]:
        return first | {"parameter_curves": False}
    write_step(shape, path, units, pcurves=True)
    again = check_step(path, expected_volume, expected_solids=expected_solids, expected_faces=faces)
    return again | {"parameter_curves": True, "without_them": first}
