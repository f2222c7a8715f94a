"""A light mesh of a lattice for viewers: low-poly struts and node spheres, not united.

A viewer needs neither a watertight shell nor the B-rep: drawing overlapping
primitives looks the same and costs a few milliseconds, where meshing the
fused solid for display costs more than building it. The report's 3-D view,
the notebook display and ``lat.preview`` all draw this mesh.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from .stitch import strut_frames

#: Unit icosahedron, the node sphere of a preview, and the radius of its inscribed sphere.
_ICO = trimesh.creation.icosahedron()
_ICO_V, _ICO_F = np.asarray(_ICO.vertices), np.asarray(_ICO.faces)
_ICO_IN = float(np.abs(np.einsum("ij,ij->i", _ICO.triangles_center, _ICO.face_normals)).min())


@dataclass
class PreviewPart:
    """One coloured piece of a preview.

    Attributes
    ----------
    name : str
    vertices : (n, 3) float32
    faces : (m, 3) uint32
    color : str
        CSS colour.
    opacity : float
        1 opaque; skins are drawn see-through so that the lattice shows.
    """

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    color: str = "#4682b4"
    opacity: float = 1.0


@dataclass
class Preview:
    """The parts of a light lattice mesh, in model units."""

    parts: list[PreviewPart] = field(default_factory=list)
    units: str = "mm"

    @property
    def triangles(self) -> int:
        return int(sum(len(p.faces) for p in self.parts))

    def merged(self) -> tuple[np.ndarray, np.ndarray]:
        """(n, 3) float32 vertices and (m, 3) uint32 faces of every part together."""
        vs, fs, base = [], [], 0
        for p in self.parts:
            vs.append(p.vertices)
            fs.append(p.faces.astype(np.int64) + base)
            base += len(p.vertices)
        if not vs:
            return np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32)
        return np.concatenate(vs).astype(np.float32), np.concatenate(fs).astype(np.uint32)


def strut_mesh(a: np.ndarray, b: np.ndarray, ra: np.ndarray, rb: np.ndarray, sides: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """Open prisms (cones when graded) from ``a`` to ``b``: ``sides`` quads each, split in two triangles.

    Parameters
    ----------
    a, b : (m, 3) float
        Strut ends.
    ra, rb : (m,) float
        Radius at each end.
    sides : int

    Returns
    -------
    vertices : (2 m sides, 3) float32
    faces : (2 m sides, 3) uint32
    """
    m = len(a)
    d = b - a
    F = strut_frames(d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300))
    t = 2 * np.pi * np.arange(sides) / sides
    ring = np.cos(t)[None, :, None] * F[:, None, :, 0] + np.sin(t)[None, :, None] * F[:, None, :, 1]  # (m, sides, 3)
    verts = np.concatenate([a[:, None, :] + ra[:, None, None] * ring, b[:, None, :] + rb[:, None, None] * ring], axis=1)
    k = np.arange(sides)
    k1 = (k + 1) % sides
    quad = np.stack([np.stack([k, k1, sides + k1], 1), np.stack([k, sides + k1, sides + k], 1)], 1).reshape(-1, 3)
    faces = quad[None, :, :] + (2 * sides * np.arange(m))[:, None, None]
    return verts.reshape(-1, 3).astype(np.float32), faces.reshape(-1, 3).astype(np.uint32)


def sphere_mesh(centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Icosahedra around ``centres`` (k, 3), scaled so that their faces' centres lie at ``radii`` (k,): no strut pokes through."""
    scale = radii / _ICO_IN
    verts = centres[:, None, :] + scale[:, None, None] * _ICO_V[None]
    faces = _ICO_F[None] + (12 * np.arange(len(centres)))[:, None, None]
    return verts.reshape(-1, 3).astype(np.float32), faces.reshape(-1, 3).astype(np.uint32)


def lattice_preview(
    nodes: np.ndarray,
    struts: np.ndarray,
    radii_ends: np.ndarray,
    node_radius: np.ndarray | None = None,
    skins: list[tuple[np.ndarray, np.ndarray]] = (),
    units: str = "mm",
    budget: int = 400_000,
) -> Preview:
    """A :class:`Preview` of a lattice graph, with its skins see-through.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
    node_radius : (n,) float or None
        Sphere radius per node; None or zeros draw no spheres.
    skins : list of ((p, 3) float, (q, 3) int)
        Skin meshes, drawn see-through.
    budget : int
        Most triangles of the lattice part; struts get fewer sides (at least 3) to stay within it.
    """
    with_spheres = node_radius is not None and np.any(node_radius > 0)
    spheres = int(np.count_nonzero(node_radius > 0)) if with_spheres else 0
    sides = int(np.clip((budget - 20 * spheres) // max(2 * len(struts), 1), 3, 8))
    v, f = strut_mesh(nodes[struts[:, 0]], nodes[struts[:, 1]], radii_ends[:, 0], radii_ends[:, 1], sides)
    if with_spheres:
        keep = np.flatnonzero(node_radius > 0)
        sv, sf = sphere_mesh(nodes[keep], node_radius[keep])
        f = np.concatenate([f, sf + len(v)])
        v = np.concatenate([v, sv])
    parts = [PreviewPart("lattice", v, f)]
    for k, (sv, sf) in enumerate(skins):
        parts.append(
            PreviewPart(
                f"skin {k + 1}" if len(skins) > 1 else "skin", np.asarray(sv, np.float32), np.asarray(sf, np.uint32), "#c8c8c8", 0.35
            )
        )
    return Preview(parts, units)
