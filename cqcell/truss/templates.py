"""Unit-cell templates: load TOML files from ``templates/`` and validate them (thesis §3.9, §5.3.3).

A template holds a hex cell in the unit cube [0, 1]^3 (z runs from the
surface to the offset) and its prism counterpart in (xi, eta, zeta):
barycentric (xi, eta) in the triangle with corners (0, 0), (1, 0), (0, 1),
zeta across the layer. Both list nodes, struts as node pairs and optional
relative radii.

Validation makes the lattice continuous wherever cells meet: every hex side
face carries the same struts and face nodes (corners aside), mirror-symmetric along the face (two
neighbours may run along their shared edge in opposite directions); the top
and bottom faces carry the same pattern (layers stack); and each of the
prism's three quad faces carries the hex's side pattern, so triangles and
quads join (thesis figure 3.28b).
"""

from __future__ import annotations

import os
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..errors import TemplateError

_ROUND = 9


@dataclass(frozen=True, eq=False)
class CellPattern:
    """Struts of one reference cell.

    Attributes
    ----------
    nodes : (k, 3) float
        Parametric coordinates.
    struts : (m, 2) int
    radii : (m,) float
        Relative radius of each strut (1 for the nominal diameter).
    """

    nodes: np.ndarray
    struts: np.ndarray
    radii: np.ndarray


@dataclass(frozen=True, eq=False)
class Template:
    name: str
    description: str
    hex: CellPattern
    prism: CellPattern
    path: Path


def builtin_dirs() -> list[Path]:
    """Folders searched for the built-in templates, first match wins."""
    here = Path(__file__).resolve().parents[2] / "templates"
    return [p for p in (here, Path(sys.prefix) / "share" / "cqcell" / "templates") if p.is_dir()]


def _pattern(path: Path, data: dict, kind: str) -> CellPattern:
    if kind not in data:
        raise TemplateError(f"{path}: no [{kind}] table; every cell needs a hex and a prism section")
    sec = data[kind]
    try:
        nodes = np.array(sec["nodes"], dtype=np.float64)
        struts = np.array(sec["struts"], dtype=np.int64)
    except KeyError as exc:
        raise TemplateError(f"{path}: [{kind}] lacks '{exc.args[0]}'") from None
    except (ValueError, TypeError):
        raise TemplateError(f"{path}: [{kind}] nodes must be [x, y, z] triples and struts [i, j] pairs") from None
    if nodes.ndim != 2 or nodes.shape[1] != 3 or len(nodes) == 0:
        raise TemplateError(f"{path}: [{kind}] nodes must be a non-empty list of [x, y, z] triples")
    if struts.ndim != 2 or struts.shape[1] != 2 or len(struts) == 0:
        raise TemplateError(f"{path}: [{kind}] struts must be a non-empty list of [i, j] pairs")
    radii = np.array(sec.get("radii", np.ones(len(struts))), dtype=np.float64)
    if radii.shape != (len(struts),) or np.any(~(radii > 0)):
        raise TemplateError(f"{path}: [{kind}] radii must hold one positive value per strut ({len(struts)})")
    return CellPattern(nodes, struts, radii)


def _validate_pattern(path: Path, kind: str, p: CellPattern) -> None:
    n = p.nodes
    tol = 1e-9
    if kind == "hex":
        bad = np.flatnonzero(np.any((n < -tol) | (n > 1 + tol), axis=1))
        where = "outside the unit cube [0, 1]^3"
    else:
        bad = np.flatnonzero((n[:, 0] < -tol) | (n[:, 1] < -tol) | (n[:, 0] + n[:, 1] > 1 + tol) | (n[:, 2] < -tol) | (n[:, 2] > 1 + tol))
        where = "outside the prism (xi, eta >= 0, xi + eta <= 1, 0 <= zeta <= 1)"
    if bad.size:
        raise TemplateError(f"{path}: [{kind}] node {bad[0]} {n[bad[0]].tolist()} lies {where}")
    s = p.struts
    if np.any((s < 0) | (s >= len(n))):
        k = int(np.flatnonzero(np.any((s < 0) | (s >= len(n)), axis=1))[0])
        raise TemplateError(f"{path}: [{kind}] strut {k} {s[k].tolist()} names a node that does not exist ({len(n)} nodes)")
    length = np.linalg.norm(n[s[:, 0]] - n[s[:, 1]], axis=1)
    if np.any(length < 1e-9):
        k = int(np.flatnonzero(length < 1e-9)[0])
        raise TemplateError(f"{path}: [{kind}] strut {k} {s[k].tolist()} has zero length")
    key = np.sort(s, axis=1)
    uniq, first, counts = np.unique(key, axis=0, return_index=True, return_counts=True)
    if np.any(counts > 1):
        raise TemplateError(f"{path}: [{kind}] strut {uniq[counts > 1][0].tolist()} is listed twice")
    used = np.unique(s)
    if len(used) != len(n):
        missing = sorted(set(range(len(n))) - set(used.tolist()))
        raise TemplateError(f"{path}: [{kind}] node {missing[0]} is used by no strut")
    g = coo_matrix((np.ones(len(s)), (s[:, 0], s[:, 1])), shape=(len(n), len(n)))
    nc, _ = connected_components(g, directed=False)
    if nc > 1:
        raise TemplateError(f"{path}: [{kind}] the cell falls into {nc} disconnected pieces; join them with struts")


def _face_pattern(p: CellPattern, on_face, coords) -> tuple[frozenset, frozenset]:
    """Nodes and struts of a face in face coordinates, rounded for comparison.

    Face corners are left out of the nodes: they are cell corners, which
    neighbouring cells share anyway, and a cell may leave some unused (diamond).
    """
    on = on_face(p.nodes)
    fc = np.round(coords(p.nodes), _ROUND) + 0.0
    corner = np.all(np.isin(fc, (0.0, 1.0)), axis=1)
    nodes = frozenset(map(tuple, fc[on & ~corner].tolist()))
    struts = frozenset(frozenset((tuple(fc[a].tolist()), tuple(fc[b].tolist()))) for a, b in p.struts.tolist() if on[a] and on[b])
    return nodes, struts


def _mirror(pattern):
    nodes, struts = pattern
    m = lambda q: (round(1.0 - q[0], _ROUND) + 0.0, q[1])
    return frozenset(m(q) for q in nodes), frozenset(frozenset(m(q) for q in s) for s in struts)


def _hex_faces(p: CellPattern) -> dict:
    t = 1e-9
    n = lambda axis, v: lambda x: np.abs(x[:, axis] - v) < t
    return {
        "y=0": _face_pattern(p, n(1, 0), lambda x: np.stack([x[:, 0], x[:, 2]], 1)),
        "x=1": _face_pattern(p, n(0, 1), lambda x: np.stack([x[:, 1], x[:, 2]], 1)),
        "y=1": _face_pattern(p, n(1, 1), lambda x: np.stack([1 - x[:, 0], x[:, 2]], 1)),
        "x=0": _face_pattern(p, n(0, 0), lambda x: np.stack([1 - x[:, 1], x[:, 2]], 1)),
        "z=0": _face_pattern(p, n(2, 0), lambda x: x[:, :2]),
        "z=1": _face_pattern(p, n(2, 1), lambda x: x[:, :2]),
    }


def _prism_faces(p: CellPattern) -> dict:
    t = 1e-9
    return {
        "eta=0": _face_pattern(p, lambda x: np.abs(x[:, 1]) < t, lambda x: np.stack([x[:, 0], x[:, 2]], 1)),
        "xi+eta=1": _face_pattern(p, lambda x: np.abs(x[:, 0] + x[:, 1] - 1) < t, lambda x: np.stack([x[:, 1], x[:, 2]], 1)),
        "xi=0": _face_pattern(p, lambda x: np.abs(x[:, 0]) < t, lambda x: np.stack([x[:, 1], x[:, 2]], 1)),
        "zeta=0": _face_pattern(p, lambda x: np.abs(x[:, 2]) < t, lambda x: x[:, :2]),
        "zeta=1": _face_pattern(p, lambda x: np.abs(x[:, 2] - 1) < t, lambda x: x[:, :2]),
    }


def _same(a, b) -> bool:
    return a[0] == b[0] and a[1] == b[1]


def validate(t: Template) -> None:
    """Raise :class:`TemplateError` naming the file and the problem."""
    for kind in ("hex", "prism"):
        _validate_pattern(t.path, kind, getattr(t, kind))
    hf = _hex_faces(t.hex)
    ref = hf["y=0"]
    for face in ("x=1", "y=1", "x=0"):
        if not _same(hf[face], ref):
            raise TemplateError(f"{t.path}: hex face {face} differs from face y=0; all four side faces must match so neighbours join")
    if not _same(_mirror(ref), ref):
        raise TemplateError(f"{t.path}: the hex side-face pattern is not mirror-symmetric along the face; neighbours may meet reversed")
    if not _same(hf["z=0"], hf["z=1"]):
        raise TemplateError(f"{t.path}: hex faces z=0 and z=1 differ; stacked layers would not join")
    pf = _prism_faces(t.prism)
    for face in ("eta=0", "xi+eta=1", "xi=0"):
        if not _same(pf[face], ref):
            raise TemplateError(f"{t.path}: prism face {face} does not carry the hex side-face pattern; prisms and hexes would not join")
    if not _same(pf["zeta=0"], pf["zeta=1"]):
        raise TemplateError(f"{t.path}: prism faces zeta=0 and zeta=1 differ; stacked layers would not join")


def load_template(path: str | os.PathLike) -> Template:
    """Read and validate one template file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise TemplateError(f"{path}: not valid TOML ({exc})") from None
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not name:
        raise TemplateError(f"{path}: 'name' must be a non-empty string")
    t = Template(
        name=name,
        description=str(data.get("description", "")),
        hex=_pattern(path, data, "hex"),
        prism=_pattern(path, data, "prism"),
        path=path,
    )
    validate(t)
    return t


def load_library(extra: str | os.PathLike | None = None) -> dict[str, Template]:
    """All templates: the built-in ones, then those of ``extra`` (which win on a name clash)."""
    out: dict[str, Template] = {}
    dirs = builtin_dirs()[:1]
    if extra is not None:
        extra = Path(extra)
        if not extra.is_dir():
            raise TemplateError(f"--templates {extra}: no such folder")
        dirs.append(extra)
    for d in dirs:
        for f in sorted(d.glob("*.toml")):
            t = load_template(f)
            out[t.name] = t
    return out


def get_template(name: str, extra: str | os.PathLike | None = None) -> Template:
    """The template called ``name``; an unknown name lists the known ones."""
    lib = load_library(extra)
    if name not in lib:
        raise TemplateError(f"unknown cell '{name}'; choose one of: {', '.join(sorted(lib))} (see 'cqcell cells')")
    return lib[name]
