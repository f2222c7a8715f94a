"""FEM interface (thesis §5.3.4): a CalculiX/Abaqus beam model of the lattice, solved with ``ccx``.

``lattice_beams.inp`` holds one beam per strut with a circular section of
that strut's radius. The elements are quadratic B32R (a mid-node per strut,
expanded by CalculiX into C3D20R bricks, the beam its manual recommends):
CalculiX rejects linear B31 beams with circular sections ("Please use
quadratic elements for beams with circular cross section"). The file also has a linear-elastic material, node sets of the inner
(surface) and outer (offset) nodes, and a static step that moves every
outer node by ``displacement`` towards the surface along its local normal,
free to slide across it: a compression test of the layer. The inner nodes
are either clamped (``support="clamped"``, a layer bonded to its part) or
held only along their normal (``"sliding"``, frictionless platens; one node
is pinned and one more held sideways against rigid motion), which lets the
layer expand sideways as a free lattice does. ``cells.inp`` holds
the hex/prism cells as C3D8/C3D6 for users who mesh the volume themselves.

Units follow the model: with lengths in mm, E is in MPa and forces in N.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .cells import Cells
from .errors import InputError
from .surface.distance import closest_points
from .surface.topology import Surface
from .truss.graph import LatticeGraph

#: E (MPa) and Poisson's ratio of common additive-manufacturing materials.
MATERIALS: dict[str, tuple[float, float]] = {
    "ti6al4v": (113_800.0, 0.342),
    "316l": (193_000.0, 0.30),
    "alsi10mg": (70_000.0, 0.33),
    "in718": (200_000.0, 0.29),
    "pa12": (1_700.0, 0.39),
    "resin": (2_500.0, 0.35),
}


@dataclass(frozen=True)
class Material:
    name: str
    E: float
    nu: float


def material(name: str | None = None, E: float | None = None, nu: float | None = None) -> Material:
    """A material from the table, or from explicit E and nu."""
    if E is not None:
        if not E > 0 or not (nu is not None and -1 < nu < 0.5):
            raise InputError("give --youngs-modulus > 0 and --poisson between -1 and 0.5")
        return Material("user", float(E), float(nu))
    key = (name or "ti6al4v").lower()
    if key not in MATERIALS:
        raise InputError(f"unknown material '{name}'; choose one of {', '.join(MATERIALS)} or give E and nu")
    return Material(key, *MATERIALS[key])


def _surface_normals(surface: Surface, points: np.ndarray) -> np.ndarray:
    """(k, 3) unit normals of the triangles nearest to points on the surface (the offset side)."""
    _, tri, _ = closest_points(surface, points)
    return surface.normals[tri]


def _outer_normals(surface: Surface, points: np.ndarray) -> np.ndarray:
    """(k, 3) unit vectors from the nearest surface point to each point."""
    _, _, c = closest_points(surface, points)
    d = points - c
    return d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)


def _equation(node: int, vector, extra: list[str] | None = None, skip: tuple[int, ...] = ()) -> list[str]:
    """``*EQUATION`` lines for sum_k vector[k] u_k(node) (+ extra terms) = 0; the largest coefficient's dof is dependent."""
    order = [k for k in np.argsort(-np.abs(vector)) if k not in skip]
    terms = [f"{node + 1}, {k + 1}, {vector[k]:.12g}" for k in order if abs(vector[k]) > 1e-12]
    terms += extra or []
    return [str(len(terms)), ", ".join(terms)]


def beam_model(g: LatticeGraph, surface: Surface, mat: Material, displacement: float, support: str = "clamped") -> tuple[str, dict]:
    """Text of ``lattice_beams.inp`` and the node sets it uses.

    Parameters
    ----------
    g : LatticeGraph
    surface : Surface
        For the outer nodes' normals.
    mat : Material
    displacement : float
        Compression of the layer, in model units.
    support : {"clamped", "sliding"}
        How the inner (surface) nodes are held.
    """
    if support not in ("clamped", "sliding"):
        raise InputError(f"--fem-support must be clamped or sliding, not {support!r}")
    inner = np.flatnonzero(np.isclose(g.height, 0.0))
    outer = np.flatnonzero(np.isclose(g.height, 1.0))
    used = np.zeros(len(g.nodes), bool)
    used[g.struts.ravel()] = True
    inner, outer = inner[used[inner]], outer[used[outer]]
    normals = _outer_normals(surface, g.nodes[outer])
    lines = ["*HEADING", "cqcell lattice: B32R beams, compression of the layer along its local normal", "*NODE"]
    lines += [f"{i + 1}, {x:.12g}, {y:.12g}, {z:.12g}" for i, (x, y, z) in enumerate(g.nodes.tolist())]
    n0 = len(g.nodes)
    mids = 0.5 * (g.nodes[g.struts[:, 0]] + g.nodes[g.struts[:, 1]])
    lines += [f"{n0 + k + 1}, {x:.12g}, {y:.12g}, {z:.12g}" for k, (x, y, z) in enumerate(mids.tolist())]
    # Element sets by radius (binned for graded lattices) and by a section direction not parallel to the strut.
    d = g.nodes[g.struts[:, 1]] - g.nodes[g.struts[:, 0]]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    use_y = np.abs(d[:, 0]) > 0.9
    r = g.radii
    bins = np.unique(np.round(r / r.max(), 3)) * r.max()
    rbin = np.argmin(np.abs(r[:, None] - bins[None, :]), axis=1)
    sets: dict[tuple[int, bool], list[int]] = {}
    for k, key in enumerate(zip(rbin.tolist(), use_y.tolist())):
        sets.setdefault(key, []).append(k)
    for n, (_, members) in enumerate(sorted(sets.items())):
        lines.append(f"*ELEMENT, TYPE=B32R, ELSET=S{n}")
        lines += [f"{k + 1}, {g.struts[k, 0] + 1}, {n0 + k + 1}, {g.struts[k, 1] + 1}" for k in members]
    lines += ["*ELSET, ELSET=EALL"] + [f"S{n}," for n in range(len(sets))]
    lines += [f"*MATERIAL, NAME={mat.name.upper()}", "*ELASTIC", f"{mat.E:.8g}, {mat.nu:.6g}"]
    for n, ((b, y), _) in enumerate(sorted(sets.items())):
        lines += [
            f"*BEAM SECTION, ELSET=S{n}, MATERIAL={mat.name.upper()}, SECTION=CIRC",
            f"{bins[b]:.10g}, {bins[b]:.10g}",
            "0, 1, 0" if y else "1, 0, 0",
        ]
    lines += ["*NSET, NSET=NINNER"] + [f"{i + 1}," for i in inner]
    lines += ["*NSET, NSET=NOUTER"] + [f"{i + 1}," for i in outer]
    # Outer nodes move by -displacement along their normal and slide freely across it:
    # n . u_i - u_dummy = 0 for each, with the dummy node's dof 1 prescribed. The force goes
    # through the layer into the clamped inner nodes, whose total reaction is read back.
    dummy = n0 + len(g.struts) + 1
    lines[lines.index("*NODE") + n0 + len(g.struts)] += f"\n{dummy}, 0, 0, 0"
    lines += ["*NSET, NSET=NDUMMY", f"{dummy},", "*EQUATION"]
    for i, n in zip(outer.tolist(), np.asarray(normals)):
        lines += _equation(i, n, [f"{dummy}, 1, -1."])
    fixed = ["NINNER, 1, 3, 0."]
    if support == "sliding":
        # n . u = 0 at every inner node but the pinned one; a second node is held sideways too.
        n_in = _surface_normals(surface, g.nodes[inner])
        pin = 0
        far = int(np.argmax(np.linalg.norm(g.nodes[inner] - g.nodes[inner[pin]], axis=1)))
        for j, (i, n) in enumerate(zip(inner.tolist(), n_in)):
            if j == pin:
                continue
            lines += _equation(i, n)
            if j == far:
                t = np.cross(n, g.nodes[i] - g.nodes[inner[pin]])
                t /= np.linalg.norm(t)
                lines += _equation(i, t, skip=(int(np.argmax(np.abs(n))),))
        fixed = [f"{inner[pin] + 1}, 1, 3, 0."]
    lines += ["*STEP", "*STATIC", "*BOUNDARY", *fixed, f"{dummy}, 1, 1, {-displacement:.12g}", f"{dummy}, 2, 3, 0."]
    lines += ["*NODE PRINT, NSET=NOUTER", "RF", "*EL PRINT, ELSET=EALL", "S", "*END STEP"]
    return "\n".join(lines) + "\n", {"inner": inner, "outer": outer, "normals": normals, "support": support}


def cells_model(cells: Cells) -> str:
    """Text of ``cells.inp``: C3D8 hexahedra and C3D6 wedges (node orders as Abaqus)."""
    lines = ["*HEADING", "cqcell cells", "*NODE"]
    lines += [f"{i + 1}, {x:.12g}, {y:.12g}, {z:.12g}" for i, (x, y, z) in enumerate(cells.points.tolist())]
    k = 0
    if len(cells.hexes):
        lines.append("*ELEMENT, TYPE=C3D8, ELSET=HEXES")
        for h in cells.hexes.tolist():
            k += 1
            lines.append(f"{k}, " + ", ".join(str(v + 1) for v in h))
    if len(cells.wedges):
        # Abaqus wedges turn their first face towards the second, VTK's away: reverse both triangles.
        lines.append("*ELEMENT, TYPE=C3D6, ELSET=WEDGES")
        for w in cells.wedges.tolist():
            k += 1
            lines.append(f"{k}, " + ", ".join(str(v + 1) for v in (w[0], w[2], w[1], w[3], w[5], w[4])))
    return "\n".join(lines) + "\n"


def solve(inp_text: str, sets: dict, displacement: float, workdir: str | Path | None = None, timeout: float = 1800) -> dict:
    """Run ``ccx`` on a beam model and return reaction force, effective stiffness and peak stress."""
    ccx = shutil.which("ccx")
    if ccx is None:
        raise InputError("--solve needs CalculiX 'ccx' on PATH (Debian package calculix-ccx)")
    with tempfile.TemporaryDirectory(prefix="cqcell-fem-", dir=workdir) as tmp:
        job = Path(tmp) / "lattice"
        job.with_suffix(".inp").write_text(inp_text)
        run = subprocess.run([ccx, "-i", str(job)], cwd=tmp, capture_output=True, text=True, timeout=timeout)
        dat = job.with_suffix(".dat")
        if run.returncode != 0 or not dat.exists():
            tail = (run.stdout + run.stderr).strip().splitlines()[-3:]
            raise InputError(f"CalculiX failed: {' / '.join(tail)}")
        text = dat.read_text()
    return parse_dat(text, sets, displacement)


_FLOAT = r"[-+]?\d*\.?\d+(?:[eE][-+]?\d+)?"


def parse_dat(text: str, sets: dict, displacement: float) -> dict:
    """Normal reaction of the layer to its compression and the largest von Mises stress in the struts."""
    # The outer nodes' forces along their normals sum to the force conjugate to the prescribed
    # compression (ccx reports no reaction on the equations' dummy node); positive when resisted.
    m = re.search(r"forces \(fx,fy,fz\) for set NOUTER[^\n]*\n\s*\n((?:\s*\d+(?:\s+" + _FLOAT + r"){3}\s*\n)+)", text)
    if m is None:
        raise InputError("CalculiX wrote no reaction forces; check the model in lattice_beams.inp")
    rows = np.array([[float(x) for x in line.split()] for line in m.group(1).strip().splitlines()])
    normal_of = {int(i) + 1: n for i, n in zip(sets["outer"], np.asarray(sets["normals"]))}
    force = -float(sum(normal_of[int(r[0])] @ r[1:4] for r in rows))
    stresses = []
    block = text.split("stresses (elem, integ.pnt.,sxx,syy,szz,sxy,sxz,syz)")
    for part in block[1:]:
        for line in part.split("\n", 1)[1].strip().splitlines():
            vals = line.split()
            if len(vals) != 8:
                break
            s = np.array([float(v) for v in vals[2:]])
            sxx, syy, szz, sxy, sxz, syz = s
            vm = np.sqrt(0.5 * ((sxx - syy) ** 2 + (syy - szz) ** 2 + (szz - sxx) ** 2) + 3 * (sxy**2 + sxz**2 + syz**2))
            stresses.append(vm)
    return {
        "reaction_force": force,
        "displacement": displacement,
        "stiffness": force / displacement,
        "max_von_mises": float(max(stresses)) if stresses else None,
        "support": sets.get("support", "clamped"),
        "inner_nodes": int(len(sets["inner"])),
        "outer_nodes": int(len(sets["outer"])),
    }
