"""What the user hands in, as bodies ready for the mesh stage.

A path (mesh or B-rep file), an (f, 3, 3) array, a trimesh, or CadQuery
shapes become one :class:`~cqcell.surface.topology.Surface` that holds every
chosen body, each wound towards the side its layer grows. Mesh formats are
read by :mod:`cqcell.surface.formats`; B-rep files and CadQuery shapes are
tessellated by :mod:`cqcell.cad.tessellate` with their face ids.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import Config
from .errors import InputError
from .surface.bodies import Body, normal_cone, split_bodies
from .surface.formats import BREP_SUFFIXES, MeshInput, read_mesh_file
from .surface.repair import RepairReport
from .surface.topology import Surface

log = logging.getLogger(__name__)


@dataclass(eq=False)
class Prepared:
    """The chosen bodies, joined into one surface for the pipeline.

    Attributes
    ----------
    surface : Surface
        Every chosen body; faces of body k are ``body_of_face == k``.
    bodies : list of Body
    body_of_face : (f,) int
    repairs : RepairReport
    skipped : int
        Bodies left out by ``bodies`` (``largest`` or an index list).
    deflection : float or None
        A B-rep input's tessellation deflection (:class:`MeshInput`), else None.
    """

    surface: Surface
    bodies: list[Body]
    body_of_face: np.ndarray
    repairs: RepairReport
    skipped: int = 0
    deflection: float | None = None


def _tolerance(extent: float, cfg: Config) -> float:
    """Tessellation deflection of a B-rep input: fine against the cell and the part."""
    return min(2e-3 * extent, cfg.cell_size / 20) if cfg.cell_size > 0 else 2e-3 * extent


def read_input(surface_input, cfg: Config) -> MeshInput:
    """The input as triangles with what its format knows (faces, bodies)."""
    if isinstance(surface_input, MeshInput):
        return surface_input
    if isinstance(surface_input, (str, os.PathLike)):
        path = Path(surface_input)
        if path.suffix.lower() in BREP_SUFFIXES:
            from .cad.tessellate import read_brep

            shape = read_brep(path)
            return _tessellate([shape], cfg)
        if cfg.faces and not cfg.faces.lower().startswith("normal:"):
            raise InputError(
                f"--faces {cfg.faces!r}: CadQuery selectors need a STEP, IGES or BREP input; on a mesh, write normal:X,Y,Z:DEG"
            )
        return read_mesh_file(path)
    if hasattr(surface_input, "vertices") and hasattr(surface_input, "faces") and not callable(surface_input.faces):
        return MeshInput(np.asarray(surface_input.vertices, dtype=np.float64)[np.asarray(surface_input.faces)])
    if isinstance(surface_input, np.ndarray) or (isinstance(surface_input, (list, tuple)) and _is_numeric(surface_input)):
        tris = np.asarray(surface_input, dtype=np.float64)
        if tris.ndim != 3 or tris.shape[1:] != (3, 3):
            raise InputError(f"a triangle array must have shape (f, 3, 3), not {tris.shape}")
        return MeshInput(tris)
    from .cad.tessellate import PartFaces

    if isinstance(surface_input, PartFaces):
        return _tessellate([surface_input.part], cfg, surface_input.faces)
    vals = surface_input.vals() if hasattr(surface_input, "vals") else surface_input
    vals = list(vals) if isinstance(vals, (list, tuple)) else [vals]
    return _tessellate(vals, cfg)


def _is_numeric(seq) -> bool:
    try:
        np.asarray(seq, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return True


def _tessellate(shapes: list, cfg: Config, faces: list | None = None) -> MeshInput:
    from .cad.tessellate import tessellate

    boxes = [s.BoundingBox() for s in shapes if hasattr(s, "BoundingBox")]
    extent = max((b.DiagonalLength for b in boxes), default=1.0)
    selector = cfg.faces if cfg.faces and not cfg.faces.lower().startswith("normal:") else faces
    return tessellate(shapes, _tolerance(extent, cfg), selector=selector)


def _chosen(bodies: list[Body], spec: str) -> list[Body]:
    spec = str(spec).strip().lower()
    if spec == "all":
        return bodies
    if spec == "largest":
        return bodies[:1]
    try:
        wanted = sorted({int(x) for x in spec.split(",")})
    except ValueError:
        raise InputError(f"--bodies {spec!r}: write all, largest, or body indices such as 0,2 (largest body first)") from None
    bad = [k for k in wanted if not 0 <= k < len(bodies)]
    if bad:
        raise InputError(
            f"--bodies {spec!r}: the input has {len(bodies)} bodies (0 to {len(bodies) - 1}, largest first); {bad[0]} is not one"
        )
    return [bodies[k] for k in wanted]


def prepare(surface_input, cfg: Config) -> Prepared:
    """Read, repair, split and orient the input; warn with every count of what was fixed or left out."""
    inp = read_input(surface_input, cfg)
    select = normal_cone(cfg.faces) if cfg.faces and cfg.faces.lower().startswith("normal:") else None
    if inp.selected is not None:
        chosen_faces = inp.selected
        select = lambda _normals, face_ids: chosen_faces[face_ids]
    try:
        bodies, repairs = split_bodies(inp, cfg.weld_tolerance, cfg.side, cfg.flip, cfg.cell_size**2, select)
    except InputError as exc:
        raise InputError(f"{surface_input}: {exc}" if isinstance(surface_input, (str, os.PathLike)) else str(exc)) from None
    if repairs.welded_vertices:
        log.warning(
            "welded %d nearly coincident corner(s) within %.3g of the bounding-box diagonal", repairs.welded_vertices, cfg.weld_tolerance
        )
    if repairs.total:
        log.warning("repaired the input: %s", repairs.message())
    chosen = _chosen(bodies, cfg.bodies)
    vertices, faces, owner, offset = [], [], [], 0
    for k, b in enumerate(chosen):
        vertices.append(b.surface.vertices)
        faces.append(b.surface.faces + offset)
        owner.append(np.full(len(b.surface.faces), k))
        offset += len(b.surface.vertices)
    surface = Surface(np.concatenate(vertices), np.concatenate(faces))
    for b in chosen:
        log.info("body %d: %s", b.index, b.rule)
    return Prepared(surface, chosen, np.concatenate(owner), repairs, len(bodies) - len(chosen), inp.deflection)
