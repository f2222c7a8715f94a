"""OBJ, VTU and JSON writers for the intermediate results, all atomic."""

from __future__ import annotations

import json
import os
from pathlib import Path

import meshio
import numpy as np


def atomic_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write to a hidden temporary name beside ``path``, then rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def write_obj(path: str | os.PathLike, points: np.ndarray, quads: np.ndarray, tris: np.ndarray, comment: str = "") -> None:
    """Quads and triangles as OBJ faces (1-based), quads first; fixed 9-digit precision for reproducible bytes."""
    lines = [f"# {comment}"] if comment else []
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in points.tolist()]
    lines += ["f " + " ".join(str(i + 1) for i in f) for f in quads.tolist()]
    lines += ["f " + " ".join(str(i + 1) for i in f) for f in tris.tolist()]
    atomic_bytes(path, ("\n".join(lines) + "\n").encode())


def read_obj(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read back what :func:`write_obj` wrote: points (n, 3), quads (q, 4), tris (t, 3)."""
    pts, quads, tris = [], [], []
    for line in Path(path).read_text().splitlines():
        if line.startswith("v "):
            pts.append([float(v) for v in line.split()[1:4]])
        elif line.startswith("f "):
            f = [int(v.split("/")[0]) - 1 for v in line.split()[1:]]
            (quads if len(f) == 4 else tris).append(f)
    return np.array(pts).reshape(-1, 3), np.array(quads, dtype=np.int64).reshape(-1, 4), np.array(tris, dtype=np.int64).reshape(-1, 3)


def write_vtu(
    path: str | os.PathLike, points: np.ndarray, hexes: np.ndarray, wedges: np.ndarray, cell_data: dict[str, tuple[np.ndarray, np.ndarray]]
) -> None:
    """Hexahedra and wedges with cell data given as (hex values, wedge values)."""
    blocks, data = [], {k: [] for k in cell_data}
    if len(hexes):
        blocks.append(("hexahedron", hexes))
        for k, (h, _) in cell_data.items():
            data[k].append(np.asarray(h))
    if len(wedges):
        blocks.append(("wedge", wedges))
        for k, (_, w) in cell_data.items():
            data[k].append(np.asarray(w))
    path = Path(path)
    tmp = path.with_name(f".tmp.{path.name}")
    meshio.write(tmp, meshio.Mesh(points, blocks, cell_data=data), file_format="vtu")
    os.replace(tmp, path)


def write_json(path: str | os.PathLike, obj) -> None:
    atomic_bytes(path, (json.dumps(obj, indent=1, sort_keys=False, default=_default) + "\n").encode())


def _default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if hasattr(o, "value"):
        return o.value
    raise TypeError(f"cannot write {type(o).__name__} to JSON")


def lattice_json(nodes: np.ndarray, struts: np.ndarray, radii: np.ndarray, radii_ends: np.ndarray, units: str) -> dict:
    """The lattice graph as written to ``lattice.json`` (rounded to 12 digits for reproducible bytes)."""
    return {
        "units": units,
        "nodes": np.round(nodes, 12).tolist(),
        "struts": struts.tolist(),
        "radii": np.round(radii, 12).tolist(),
        "radii_ends": np.round(radii_ends, 12).tolist(),
    }
