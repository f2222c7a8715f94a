"""The STEP re-import check, face by face, in parts that workers can share.

OCCT's STEP reader builds each face from the file and heals it (it rebuilds
the parameter curves the file leaves out, checks its wires and seams), then
sews the faces into shells; all of it on one core. On the thesis half
cylinder's 43 MB file that took 48 s, and checking the shape it built 22 s
more, while the lattice's own STL took 7 s: the rest was waited for.

Here every face entity of the file is read by the same reader, with the
same healing, one at a time, so that workers can share the faces. The
check holds when:

* the file has the expected number of solids (manifold solid B-reps, with
  or without voids) and of face entities;
* every face it reads back is valid to ``BRepCheck_Analyzer`` (geometry
  included);
* the faces' volume integrals, taken about one point for all faces, sum to
  the solid's volume within ``rel_tol``. A face the reader rebuilds wrongly
  (a sphere face with a broken seam rebuilt larger) or turns over moves it.

What it leaves to the in-memory solid's own check, which runs before the
file is written, is the shell: that the faces share their edges and close
up, which the file writes as shared edge entities.
"""

from __future__ import annotations

import os

from OCP.Bnd import Bnd_Box
from OCP.BRepBndLib import BRepBndLib
from OCP.BRepCheck import BRepCheck_Analyzer
from OCP.BRepGProp import BRepGProp_Domain, BRepGProp_Face, BRepGProp_Vinert
from OCP.gp import gp_Pnt
from OCP.IFSelect import IFSelect_RetDone
from OCP.STEPControl import STEPControl_Reader
from OCP.TopAbs import TopAbs_FACE
from OCP.TopExp import TopExp
from OCP.TopoDS import TopoDS, TopoDS_Iterator
from OCP.TopTools import TopTools_IndexedMapOfShape

from ..errors import ExportError
from .solids import subshapes

_SOLIDS = ("StepShape_ManifoldSolidBrep", "StepShape_BrepWithVoids")
_FACE = "StepShape_AdvancedFace"


def face_count(shape) -> int:
    """Distinct faces of an in-memory shape, as the writer writes them: to set against the file's face entities."""
    faces = TopTools_IndexedMapOfShape()
    TopExp.MapShapes_s(shape, TopAbs_FACE, faces)
    return faces.Extent()


def _face_volume(face, about: gp_Pnt) -> float:
    """The face's share of its solid's volume, integrated about ``about`` (the same point for every face)."""
    # Over the spans of the edges' parameter curves, as BRepGProp integrates a solid: over each edge's whole range
    # at once, the sphere faces of a lattice, whose holes' curves are B-splines, came out up to 30 % off per face (1.5 % on a whole solid of the two-body export).
    props = BRepGProp_Face(face, True)
    if not TopoDS_Iterator(face).More():  # no wires: the surface's natural bounds
        return BRepGProp_Vinert(props, about).Mass()
    return BRepGProp_Vinert(props, BRepGProp_Domain(face), about).Mass()


def check_part(path: str | os.PathLike, part: int = 0, parts: int = 1) -> dict:
    """Read back every ``parts``-th face entity of a STEP file, from the ``part``-th on.

    Returns
    -------
    dict
        ``solids`` and ``face_entities`` (the whole file's counts), ``faces``
        (faces this part read back: the reader may split one entity),
        ``invalid`` (those of them that fail the check) and ``volume`` (their
        volume integrals about a point every part takes alike: the middle
        of the file's first face).
    """
    reader = STEPControl_Reader()
    if reader.ReadFile(str(path)) != IFSelect_RetDone:
        raise ExportError(f"{path}: the STEP file does not read back")
    model = reader.StepModel()
    kinds = [model.Value(i).DynamicType().Name() for i in range(1, model.NbEntities() + 1)]
    faces = [i + 1 for i, k in enumerate(kinds) if k == _FACE]
    out = {"solids": sum(k in _SOLIDS for k in kinds), "face_entities": len(faces), "faces": 0, "invalid": 0, "volume": 0.0}
    if not faces:
        return out
    # The point the volume integrals are taken about: near the part, so that they do not cancel in large numbers.
    reader.TransferOne(faces[0])
    box = Bnd_Box()
    BRepBndLib.Add_s(reader.Shape(reader.NbShapes()), box)
    about = gp_Pnt((box.CornerMin().XYZ() + box.CornerMax().XYZ()).Divided(2.0))
    for entity in faces[part::parts]:
        if not reader.TransferOne(entity):
            out["invalid"] += 1  # the reader made nothing of it
            continue
        for shape in subshapes(reader.Shape(reader.NbShapes()), TopAbs_FACE):
            face = TopoDS.Face_s(shape)
            out["faces"] += 1
            out["invalid"] += not BRepCheck_Analyzer(face, True).IsValid()
            out["volume"] += _face_volume(face, about)
        reader.ClearShapes()  # each face is checked and dropped: the reader would otherwise hold them all
    return out


def combine(parts: list[dict], expected_volume: float, expected_solids: int, expected_faces: int | None, rel_tol: float = 1e-4) -> dict:
    """The verdict on a file from its :func:`check_part` results: ``solids``, ``faces``, ``valid``, ``volume`` and ``ok``."""
    solids = parts[0]["solids"]
    entities = parts[0]["face_entities"]
    vol = sum(p["volume"] for p in parts)
    valid = all(p["invalid"] == 0 for p in parts) and entities > 0
    ok = (
        solids == expected_solids
        and valid
        and (expected_faces is None or entities == expected_faces)
        and abs(vol - expected_volume) <= rel_tol * abs(expected_volume)
    )
    return {"solids": solids, "faces": entities, "valid": valid, "volume": vol, "ok": bool(ok)}


def check_step(
    path: str | os.PathLike, expected_volume: float, rel_tol: float = 1e-4, expected_solids: int = 1, expected_faces: int | None = None
) -> dict:
    """Re-import a STEP file face by face, here, and check it (see the module's docstring)."""
    return combine([check_part(path)], expected_volume, expected_solids, expected_faces, rel_tol)
