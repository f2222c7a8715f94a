"""Triangle meshes from files: STL by our own reader, other mesh formats through trimesh.

Every reader returns a :class:`MeshInput`: a triangle soup with, where the
format knows them, the CAD face and the body each triangle came from. Welding
and repair happen afterwards, explicitly (:mod:`cqcell.surface.bodies`).
B-rep files (STEP, IGES, BREP) are tessellated by :mod:`cqcell.cad.tessellate`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ReadError
from .read import read_stl

#: Mesh formats read through trimesh's loaders (STL has its own reader).
MESH_SUFFIXES = (".obj", ".ply", ".off", ".3mf", ".glb", ".gltf")
#: B-rep formats, tessellated through OCP with their face ids kept.
BREP_SUFFIXES = (".step", ".stp", ".iges", ".igs", ".brep", ".brp")


@dataclass(eq=False)
class MeshInput:
    """A triangle soup and what the file said about where each triangle came from.

    Attributes
    ----------
    triangles : (f, 3, 3) float
        Corners of every triangle, wound to the file's normal side.
    face_ids : (f,) int or None
        The CAD face of each triangle (B-rep inputs), else None.
    body_ids : (f,) int or None
        The solid or shell of each triangle when the file names them (B-rep
        solids), else None: bodies are then the connected pieces.
    source : str
        ``"mesh"`` or ``"brep"``.
    faces : list or None
        The CAD faces themselves (``cq.Face``) of a B-rep input, indexed by ``face_ids``.
    selected : (k,) bool or None
        Which CAD faces a ``--faces`` selector chose (B-rep inputs), else None.
    solids : list or None
        The CAD shape of each body id (``cq.Solid`` or shell) of a B-rep input, else None.
    deflection : float or None
        The tessellation's linear deflection: every triangle lies within it of its CAD face.
    """

    triangles: np.ndarray
    face_ids: np.ndarray | None = None
    body_ids: np.ndarray | None = None
    source: str = "mesh"
    faces: list | None = None
    selected: np.ndarray | None = None
    solids: list | None = None
    deflection: float | None = None


def _check_path(path: Path) -> None:
    if not path.exists():
        raise ReadError(f"{path}: no such file; give the path of a surface or part (STL, OBJ, PLY, OFF, 3MF, GLB, STEP, IGES)")
    if path.is_dir():
        raise ReadError(f"{path}: is a folder; give the path of a surface or part file")
    if path.stat().st_size == 0:
        raise ReadError(f"{path}: the file is empty; export the surface again")


def read_mesh_file(path: str | os.PathLike) -> MeshInput:
    """Read the triangles of a mesh file (STL, OBJ, PLY, OFF, 3MF, GLB/glTF).

    Parameters
    ----------
    path : path-like

    Returns
    -------
    MeshInput
        Triangles in file order; scenes are flattened with their transforms.

    Raises
    ------
    ReadError
        Missing, empty, unreadable files, files without triangles, and
        non-finite coordinates.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".stl" or suffix not in MESH_SUFFIXES:
        _check_path(path)
        try:
            return MeshInput(read_stl(path))
        except ReadError:
            if suffix == ".stl":
                raise
            raise ReadError(
                f"{path}: unknown file type '{suffix}'; give an STL, OBJ, PLY, OFF, 3MF, GLB, STEP, IGES or BREP file"
            ) from None
    _check_path(path)
    import trimesh

    try:
        scene = trimesh.load_scene(path, file_type=suffix.lstrip("."))
    except Exception as exc:  # noqa: BLE001 - trimesh raises many kinds on a bad file
        raise ReadError(f"{path}: cannot be read as {suffix[1:].upper()} ({type(exc).__name__}: {exc}); export it again") from None
    tris = [np.asarray(g.triangles) for g in _meshes(scene)]
    tris = [t for t in tris if len(t)]
    if not tris:
        raise ReadError(f"{path}: the file holds no triangles (points or lines only); export the surface as a mesh")
    triangles = np.concatenate(tris).astype(np.float64)
    if not np.all(np.isfinite(triangles)):
        bad = int(np.count_nonzero(~np.isfinite(triangles).all(axis=(1, 2))))
        raise ReadError(f"{path}: {bad} triangle(s) have NaN or infinite coordinates; fix or re-export the surface")
    return MeshInput(triangles)


def _meshes(scene) -> list:
    """The scene's triangle meshes, each moved by its node transform."""
    out = []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        geom = scene.geometry[name]
        if hasattr(geom, "faces") and len(getattr(geom, "faces", ())):
            out.append(geom.copy().apply_transform(transform))
    return out
