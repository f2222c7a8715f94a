"""The eight example surfaces of thesis chapter 4, triangulated as a CAD exporter would.

Dimensions come from ``thesis_tables.json`` (inches, unitless here). Ruled
surfaces are long strips of two triangles spanning the full height, planes are
two triangles, doubly curved surfaces a latitude/longitude or square grid.
Normals (right-hand rule) point to the side the thesis offsets to.

Choices the thesis text leaves open, and the reading taken here:

* ``two_planes``: the planes meet along their 3-unit height at 120 degrees
  (normals 60 degrees apart, above the 1.0 rad criterion), normals on the
  concave side, as the fast-offset maximum of 1.147 D implies.
* ``plane_concave`` / ``plane_convex``: the plane's far edge is a crease at
  which a quarter cylinder (a 90 degree arc of radius 5) starts with its
  tangent turned 30 degrees from the plane, towards the normal side for the
  concave case and away from it for the convex one. The crease exceeds the
  0.5 rad criterion, so the plane is a partition of its own.
* ``hemisphere``: radius 1 (the table leaves it blank; 1 fits the sample length).
* ``conic``: a straight open frustum, closed around its axis, radii 0.740 and
  0.323 over a height of 1.368; normals outward.
* ``saddle_1`` / ``saddle_2``: z = c (x^2 - y^2) with c = 0.0025 over a
  104 x 128 rectangle; the thesis's rounded corners are left square.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

# Segments per full turn for ruled and revolved surfaces, like a CAD exporter's
# angular deflection of about 5.6 degrees.
_TURN = 64


def _grid_faces(nu: int, nv: int, closed_u: bool = False) -> np.ndarray:
    """Two triangles per cell of a (nu+1) x (nv+1) vertex grid, indexed u-major."""
    cols = nu if closed_u else nu + 1
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    i, j = i.ravel(), j.ravel()
    a = i * (nv + 1) + j
    b = ((i + 1) % cols) * (nv + 1) + j
    c = b + 1
    d = a + 1
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def _triangles(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    return vertices[faces]


def _orient(tris: np.ndarray, wanted: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
    """Re-wind triangles whose normal disagrees with ``wanted(centroids)``."""
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    flip = np.einsum("ij,ij->i", n, wanted(tris.mean(axis=1))) < 0
    tris = tris.copy()
    tris[flip] = tris[flip][:, ::-1]
    return tris


def two_planes(h1: float = 3, w1: float = 2, h2: float = 3, w2: float = 2.5, bend_deg: float = 60) -> np.ndarray:
    """Example 1: two rectangles meeting along the y axis, concave side up."""
    b = math.radians(bend_deg)
    p = np.array(
        [
            [-w1, 0, 0],
            [0, 0, 0],
            [0, h1, 0],
            [-w1, h1, 0],
            [w2 * math.cos(b), 0, w2 * math.sin(b)],
            [w2 * math.cos(b), h2, w2 * math.sin(b)],
        ]
    )
    f = np.array([[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]])
    tris = _triangles(p, f)
    n2 = np.array([-math.sin(b), 0, math.cos(b)])
    return _orient(tris, lambda c: np.where(c[:, :1] < 0, [[0, 0, 1]], n2[None, :]))


def half_cylinder(radius: float = 1, height: float = 2.5) -> np.ndarray:
    """Example 2: half of an open cylinder about the y axis, normals outward."""
    nu = _TURN // 2
    t = np.linspace(0, math.pi, nu + 1)
    u, y = np.meshgrid(t, [0.0, height], indexing="ij")
    p = np.stack([radius * np.cos(u), y, radius * np.sin(u)], -1).reshape(-1, 3)
    tris = _triangles(p, _grid_faces(nu, 1))
    return _orient(tris, lambda c: c * [1, 0, 1])


def _plane_with_arc(plane_w: float, height: float, radius: float, turn_deg: float, start_deg: float) -> np.ndarray:
    """A plane in z = 0 (x in [-plane_w, 0]) followed by a circular arc in the xz plane.

    The arc's tangent starts at ``start_deg`` and turns by ``turn_deg``
    (positive turns towards +z, the normal side: concave).
    """
    n_arc = max(4, round(abs(turn_deg) / 360 * _TURN))
    psi = np.radians(start_deg + np.linspace(0, turn_deg, n_arc + 1))
    s = math.copysign(1.0, turn_deg)
    x = s * radius * (np.sin(psi) - math.sin(psi[0]))
    z = -s * radius * (np.cos(psi) - math.cos(psi[0]))
    xs = np.concatenate([[-plane_w], x])
    zs = np.concatenate([[0.0], z])
    u, y = np.meshgrid(np.arange(len(xs)), [0.0, height], indexing="ij")
    p = np.stack([xs[u], y, zs[u]], -1).reshape(-1, 3)
    tris = _triangles(p, _grid_faces(len(xs) - 1, 1))
    # Wanted normal: the profile tangent turned +90 degrees in xz (towards +z on the plane).
    seg_t = np.stack([np.diff(xs), np.diff(zs)], 1)

    def wanted(c: np.ndarray) -> np.ndarray:
        # The profile is not monotone in x: take the nearest segment midpoint.
        mid = np.stack([(xs[:-1] + xs[1:]) / 2, (zs[:-1] + zs[1:]) / 2], 1)
        k = np.argmin(np.linalg.norm(c[:, None, [0, 2]] - mid[None], axis=2), axis=1)
        t = seg_t[k]
        return np.stack([-t[:, 1], np.zeros(len(t)), t[:, 0]], 1)

    return _orient(tris, wanted)


def plane_concave(plane_h: float = 5, plane_w: float = 9, radius: float = 5) -> np.ndarray:
    """Example 3: plane meeting a concave quarter cylinder at a 30 degree crease."""
    return _plane_with_arc(plane_w, plane_h, radius, 90.0, 30.0)


def plane_convex(plane_h: float = 5, plane_w: float = 8.5, radius: float = 5) -> np.ndarray:
    """Example 4: plane meeting a convex quarter cylinder at a 30 degree crease."""
    return _plane_with_arc(plane_w, plane_h, radius, -90.0, -30.0)


def hemisphere(radius: float = 1) -> np.ndarray:
    """Example 5: upper hemisphere, latitude/longitude triangles, normals outward."""
    n_lon, n_lat = _TURN, _TURN // 4
    lon = np.linspace(0, 2 * math.pi, n_lon, endpoint=False)
    lat = np.linspace(0, math.pi / 2, n_lat + 1)[:-1]  # equator up to the last ring
    lo, la = np.meshgrid(lon, lat, indexing="ij")
    p = np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], -1).reshape(-1, 3)
    p = np.vstack([p * radius, [[0, 0, radius]]])
    faces = _grid_faces(n_lon, n_lat - 1, closed_u=True)
    pole = len(p) - 1
    top = np.arange(n_lon) * n_lat + (n_lat - 1)
    cap = np.stack([top, np.roll(top, -1), np.full(n_lon, pole)], 1)
    tris = _triangles(p, np.vstack([faces, cap]))
    return _orient(tris, lambda c: c)


def conic(max_radius: float = 0.740, min_radius: float = 0.323, height: float = 1.368) -> np.ndarray:
    """Example 6: open frustum about the z axis, normals outward."""
    t = np.linspace(0, 2 * math.pi, _TURN, endpoint=False)
    u, k = np.meshgrid(t, [0, 1], indexing="ij")
    r = np.where(k == 0, max_radius, min_radius)
    p = np.stack([r * np.cos(u), r * np.sin(u), k * height], -1).reshape(-1, 3)
    tris = _triangles(p, _grid_faces(_TURN, 1, closed_u=True))
    slope = (max_radius - min_radius) / height
    return _orient(tris, lambda c: np.stack([c[:, 0], c[:, 1], slope * np.hypot(c[:, 0], c[:, 1])], 1))


def saddle(height: float = 128, width: float = 104, c: float = 0.0025, cells: int = 32) -> np.ndarray:
    """Examples 7 and 8: z = c (x^2 - y^2) over width (x) by height (y), normals up."""
    nx = max(2, round(cells * width / max(width, height)))
    ny = max(2, round(cells * height / max(width, height)))
    x, y = np.meshgrid(np.linspace(-width / 2, width / 2, nx + 1), np.linspace(-height / 2, height / 2, ny + 1), indexing="ij")
    p = np.stack([x, y, c * (x**2 - y**2)], -1).reshape(-1, 3)
    tris = _triangles(p, _grid_faces(nx, ny))
    return _orient(tris, lambda q: np.stack([-2 * c * q[:, 0], 2 * c * q[:, 1], np.ones(len(q))], 1))


#: Generator per thesis example name, in the order of chapter 4.
EXAMPLES: dict[str, Callable[[], np.ndarray]] = {
    "two_planes": two_planes,
    "half_cylinder": half_cylinder,
    "plane_concave": plane_concave,
    "plane_convex": plane_convex,
    "hemisphere": hemisphere,
    "conic": conic,
    "saddle_1": saddle,
    "saddle_2": saddle,
}


def write_examples(out_dir) -> list:
    """Write the eight surfaces as binary STL into ``out_dir``; returns the paths."""
    from pathlib import Path

    import trimesh

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, (name, make) in enumerate(EXAMPLES.items(), start=1):
        tris = make()
        mesh = trimesh.Trimesh(tris.reshape(-1, 3), np.arange(3 * len(tris)).reshape(-1, 3), process=False)
        path = out / f"{k}_{name}.stl"
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_bytes(mesh.export(file_type="stl"))
        tmp.replace(path)
        paths.append(path)
    return paths
