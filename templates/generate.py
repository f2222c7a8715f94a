"""Write the built-in unit-cell templates as TOML (run: python templates/generate.py).

The TOML files are the library; this script only makes them reproducible.
Each hex cell is listed below by its struts in the unit cube. Its prism
counterpart is derived by the degenerate-hex map (x, y, z) -> (xi, eta, zeta)
= (x (1 - y), y, z), which sends hex corner 3 onto prism corner 2 and the
hex faces y = 0, x = 1, x = 0 onto the prism's three quad faces with the same
face coordinates; struts and nodes of the collapsed face y = 1 are dropped.
So a prism's quad faces carry exactly the hex's side-face pattern, and the
lattice continues where triangles meet quads (thesis figure 3.28b).
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

HERE = Path(__file__).parent

CORNERS = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
H = 0.5
FACE_CENTRES = {
    "x0": (0, H, H),
    "x1": (1, H, H),
    "y0": (H, 0, H),
    "y1": (H, 1, H),
    "z0": (H, H, 0),
    "z1": (H, H, 1),
}
SIDES = ("x0", "x1", "y0", "y1")
CAPS = ("z0", "z1")
CENTRE = (H, H, H)


def edges():
    out = []
    for a, b in itertools.combinations(CORNERS, 2):
        if sum(x != y for x, y in zip(a, b)) == 1:
            out.append((a, b))
    return out


def vertical_edges():
    return [(a, b) for a, b in edges() if a[0] == b[0] and a[1] == b[1]]


def face_corners(face):
    axis = "xyz".index(face[0])
    value = int(face[1])
    return [c for c in CORNERS if c[axis] == value]


def face_stars(faces):
    """X diagonals of a face as a face-centre node joined to the four face corners."""
    return [(FACE_CENTRES[f], c) for f in faces for c in face_corners(f)]


def body_to_corners():
    return [(CENTRE, c) for c in CORNERS]


def body_to_faces():
    return [(CENTRE, FACE_CENTRES[f]) for f in FACE_CENTRES]


def octahedron_ring():
    out = []
    for f, g in itertools.combinations(FACE_CENTRES, 2):
        if f[0] != g[0]:
            out.append((FACE_CENTRES[f], FACE_CENTRES[g]))
    return out


def diamond():
    q = 0.25
    sites = {(q, q, q): (0, 0, 0), (3 * q, 3 * q, q): (1, 1, 0), (3 * q, q, 3 * q): (1, 0, 1), (q, 3 * q, 3 * q): (0, 1, 1)}
    out = []
    for s, corner in sites.items():
        out.append((s, corner))
        for fc in FACE_CENTRES.values():
            if np.isclose(np.linalg.norm(np.subtract(s, fc)), np.sqrt(3) * q):
                out.append((s, fc))
    return out


def kelvin():
    """Truncated octahedron: permutations of (0, +-1/4, +-1/2) about the centre; edges of length sqrt(2)/4."""
    verts = set()
    for perm in itertools.permutations((0.0, 0.25, 0.5)):
        for signs in itertools.product((1, -1), repeat=3):
            verts.add(tuple(H + s * p for s, p in zip(signs, perm)))
    verts = sorted(verts)
    out = []
    for a, b in itertools.combinations(verts, 2):
        if np.isclose(np.linalg.norm(np.subtract(a, b)), np.sqrt(2) / 4):
            out.append((a, b))
    return out


CELLS = {
    "thesis": (
        "Thesis figure 3.28a as read here: cube edges plus X diagonals on the four side faces (surface to offset)",
        edges() + face_stars(SIDES),
    ),
    "simple_cubic": ("Simple cubic: the 12 cube edges", edges()),
    "bcc": ("Body-centred cubic: the centre joined to the 8 corners", body_to_corners()),
    "bccz": ("BCC plus the 4 struts normal to the surface", body_to_corners() + vertical_edges()),
    "fcc": ("Face-centred cubic: X diagonals on all 6 faces", face_stars(SIDES + CAPS)),
    "fccz": ("FCC plus the 4 struts normal to the surface", face_stars(SIDES + CAPS) + vertical_edges()),
    "fbcc": ("FCC and BCC together", face_stars(SIDES + CAPS) + body_to_corners()),
    "octet": (
        "Octet truss: face diagonals plus the octahedron joining neighbouring face centres",
        face_stars(SIDES + CAPS) + octahedron_ring(),
    ),
    "diamond": ("Diamond: four tetrahedral sites, each joined to a corner and three face centres", diamond()),
    "kelvin": ("Kelvin cell (tetrakaidecahedron, truncated octahedron) with its square faces on the cube faces", kelvin()),
    "iso_truss": (
        "Iso-truss: simple cubic edges plus BCC diagonals, edges thinner for near-isotropic stiffness",
        edges() + body_to_corners(),
    ),
    "star": ("Star: the centre joined to the 8 corners and the 6 face centres", body_to_corners() + body_to_faces()),
    "face_diagonal": ("X / face-diagonal: cube edges plus X diagonals on all 6 faces", edges() + face_stars(SIDES + CAPS)),
    "octahedron": ("Octahedron: the 12 struts joining neighbouring face centres", octahedron_ring()),
}
#: Relative radius of struts that are cube edges, per cell (others 1.0).
EDGE_RADIUS = {"iso_truss": 0.75}


def _index(struts):
    nodes: list[tuple[float, float, float]] = []
    idx = {}
    pairs = []
    for a, b in struts:
        ids = []
        for p in (a, b):
            key = tuple(round(float(x), 12) for x in p)
            if key not in idx:
                idx[key] = len(nodes)
                nodes.append(key)
            ids.append(idx[key])
        pairs.append(tuple(ids))
    return nodes, pairs


def _is_edge(a, b):
    return all(x in (0, 1) for x in a + b) and sum(x != y for x, y in zip(a, b)) == 1


def to_prism(struts):
    out = []
    for a, b in struts:
        on_side_edge = all(np.isclose(p[0], 0) for p in (a, b)) or all(np.isclose(p[0], 1) for p in (a, b))
        if np.isclose(a[1], 1) and np.isclose(b[1], 1) and not on_side_edge:
            continue  # strut inside the collapsed face y = 1 (its side edges survive)
        if any(np.isclose(p[1], 1) and not (np.isclose(p[0], 0) or np.isclose(p[0], 1)) for p in (a, b)):
            continue  # ends inside the collapsed face
        pa = (a[0] * (1 - a[1]), a[1], a[2])
        pb = (b[0] * (1 - b[1]), b[1], b[2])
        if np.allclose(pa, pb):
            continue
        out.append((pa, pb, _is_edge(a, b)))
    seen, uniq = set(), []
    for pa, pb, e in out:
        key = tuple(sorted([tuple(round(x, 12) for x in pa), tuple(round(x, 12) for x in pb)]))
        if key not in seen:
            seen.add(key)
            uniq.append((pa, pb, e))
    return uniq


def _fmt(v):
    return "[" + ", ".join(f"{x:.12g}" for x in v) + "]"


def write(name, description, struts):
    hex_nodes, hex_pairs = _index(struts)
    hr = EDGE_RADIUS.get(name)
    prism = to_prism(struts)
    p_nodes, p_pairs = _index([(a, b) for a, b, _ in prism])
    lines = [f'name = "{name}"', f'description = "{description}"', "", "[hex]", "nodes = ["]
    lines += [f"  {_fmt(n)}," for n in hex_nodes] + ["]", "struts = ["]
    lines += [f"  [{a}, {b}]," for a, b in hex_pairs] + ["]"]
    if hr:
        rel = [hr if _is_edge(hex_nodes[a], hex_nodes[b]) else 1.0 for a, b in hex_pairs]
        lines.append("radii = " + _fmt(rel))
    lines += ["", "[prism]", "# nodes are (xi, eta, zeta): barycentric (xi, eta) in the triangle, zeta across the layer", "nodes = ["]
    lines += [f"  {_fmt(n)}," for n in p_nodes] + ["]", "struts = ["]
    lines += [f"  [{a}, {b}]," for a, b in p_pairs] + ["]"]
    if hr:
        lines.append("radii = " + _fmt([hr if e else 1.0 for _, _, e in prism]))
    (HERE / f"{name}.toml").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    for name, (desc, struts) in CELLS.items():
        write(name, desc, struts)
        print(name, len(struts))
