"""Read binary and ASCII STL files and weld their vertices explicitly (thesis §3.1).

STL stores every triangle on its own; :func:`weld` consolidates coincident
corners into shared vertices with a stated tolerance and returns the index map,
so that nothing is merged silently.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ..errors import ReadError
from ..geometry import cluster_points

_BINARY_RECORD = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attr", "<u2")])
_FLOAT = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|[-+]?(?:nan|inf|infinity)"
_VERTEX_RE = re.compile(rf"vertex\s+({_FLOAT})\s+({_FLOAT})\s+({_FLOAT})", re.IGNORECASE)


def read_stl(path: str | os.PathLike) -> np.ndarray:
    """Read the triangles of an STL file.

    Binary files are recognised by their size (84 + 50 n bytes), so a binary
    file whose 80-byte header starts with ``solid`` is still read as binary.

    Parameters
    ----------
    path : path-like
        The STL file.

    Returns
    -------
    triangles : (f, 3, 3) float
        Corner coordinates of every triangle, in file order and winding.

    Raises
    ------
    ReadError
        Missing, empty, truncated or non-STL files, and non-finite coordinates.
    """
    path = Path(path)
    if not path.exists():
        raise ReadError(f"{path}: no such file; give the path of an STL surface")
    if path.is_dir():
        raise ReadError(f"{path}: is a folder; give the path of an STL surface")
    data = path.read_bytes()
    if len(data) == 0:
        raise ReadError(f"{path}: the file is empty; export the surface as STL again")
    tris = _parse(data, path)
    if tris.shape[0] == 0:
        raise ReadError(f"{path}: the STL holds no triangles; export the surface again")
    if not np.all(np.isfinite(tris)):
        bad = int(np.count_nonzero(~np.isfinite(tris).all(axis=(1, 2))))
        raise ReadError(f"{path}: {bad} triangle(s) have NaN or infinite coordinates; fix or re-export the surface")
    return tris


def _parse(data: bytes, path: Path) -> np.ndarray:
    if len(data) >= 84:
        count = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
        if len(data) == 84 + 50 * count:
            rec = np.frombuffer(data, dtype=_BINARY_RECORD, count=count, offset=84)
            return rec["vertices"].astype(np.float64)
    head = data[:1024].lstrip()
    if head[:5].lower() == b"solid" and _looks_like_text(data):
        return _parse_ascii(data.decode("ascii", errors="replace"), path)
    if _looks_like_text(data):
        raise ReadError(f"{path}: not an STL file (text that does not start with 'solid'); give an STL surface")
    if len(data) < 84:
        raise ReadError(f"{path}: truncated binary STL ({len(data)} bytes, a header needs 84); export the surface again")
    count = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
    body = len(data) - 84
    if body % 50 != 0:
        raise ReadError(
            f"{path}: truncated binary STL ({body} bytes of records is not a multiple "
            f"of 50; the header announces {count} triangles); export the surface again"
        )
    raise ReadError(f"{path}: the header announces {count} triangles but the file holds {body // 50}; export the surface again")


def _looks_like_text(data: bytes) -> bool:
    sample = data[:4096]
    if b"\x00" in sample:
        return False
    printable = sum(32 <= b < 127 or b in (9, 10, 13) for b in sample)
    return printable >= 0.95 * len(sample)


def _parse_ascii(text: str, path: Path) -> np.ndarray:
    lowered = text.lower()
    n_facets = lowered.count("facet normal")
    if "endsolid" not in lowered:
        raise ReadError(f"{path}: ASCII STL without 'endsolid' (truncated); export it again")
    coords = _VERTEX_RE.findall(text)
    if len(coords) != 3 * n_facets:
        raise ReadError(
            f"{path}: ASCII STL with {n_facets} facets but {len(coords)} vertices (expected 3 per facet); export the surface again"
        )
    if n_facets == 0:
        raise ReadError(f"{path}: the STL holds no triangles; export the surface again")
    arr = np.array(coords, dtype=np.float64)
    return arr.reshape(-1, 3, 3)


def weld(triangles: np.ndarray, tolerance: float = 1e-7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Consolidate triangle corners closer than a tolerance into shared vertices.

    Parameters
    ----------
    triangles : (f, 3, 3) float
        Corner coordinates per triangle.
    tolerance : float
        Weld distance relative to the bounding-box diagonal.

    Returns
    -------
    vertices : (v, 3) float
        Unique vertices, each the first corner of its cluster in file order.
    faces : (f, 3) int
        Vertex indices per triangle, winding kept.
    index_map : (3 f,) int
        ``index_map[3 * i + k]`` is the vertex of corner ``k`` of triangle ``i``.
    """
    triangles = np.asarray(triangles, dtype=np.float64)
    if triangles.ndim != 3 or triangles.shape[1:] != (3, 3):
        raise ValueError(f"triangles must be (f, 3, 3), got {triangles.shape}")
    corners = triangles.reshape(-1, 3)
    diag = float(np.linalg.norm(np.ptp(corners, axis=0))) or 1.0
    first, index_map = cluster_points(corners, tolerance * diag)
    vertices = corners[first]
    return vertices, index_map.reshape(-1, 3), index_map
