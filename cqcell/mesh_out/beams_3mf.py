"""``lattice_beams.3mf``: the lattice as nodes, beams and radii (3MF Beam Lattice extension), written and read by lib3mf.

Lattice-native tools (nTop, Netfabb) build the solid from beams themselves;
the file is a few hundred kilobytes where the triangle mesh is tens of
megabytes. Slicers without the extension (PrusaSlicer) cannot read it, so the
extension is marked required: such a reader refuses the file instead of
printing nothing.
"""

from __future__ import annotations

import locale
import os
import zipfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

_UNITS = {"mm": "MilliMeter", "inch": "Inch"}
#: Namespace of the beam lattice extension, which the model must list as required.
BEAM_NS = "http://schemas.microsoft.com/3dmanufacturing/beamlattice/2017/02"


@contextmanager
def _kept_locale():
    """lib3mf's writer sets the C locale for its number format; the caller's (and Python's file encoding) is put back."""
    saved = locale.setlocale(locale.LC_ALL)
    try:
        yield
    finally:
        locale.setlocale(locale.LC_ALL, saved)


def write_beams_3mf(
    path: str | os.PathLike,
    nodes: np.ndarray,
    struts: np.ndarray,
    radii_ends: np.ndarray,
    ball_radius: np.ndarray | None,
    units: str = "mm",
) -> None:
    """Write the beam lattice atomically.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
        Radius at each end of each strut.
    ball_radius : (n,) float or None
        Sphere radius per node (ball mode "mixed", one ball per node with a
        radius); None writes no balls. Beam ends are butt caps, as in the STL.
    """
    import lib3mf

    w = lib3mf.get_wrapper()
    model = w.CreateModel()
    model.SetUnit(getattr(lib3mf.ModelUnit, _UNITS[units]))
    obj = model.AddMeshObject()
    obj.SetName("cqcell lattice")
    used = np.unique(struts)  # a beam lattice lists only vertices its beams use
    index = np.full(len(nodes), -1, np.int64)
    index[used] = np.arange(len(used))
    pos = [lib3mf.Position(tuple(p)) for p in nodes[used].tolist()]
    obj.SetGeometry(pos, [])
    lat = obj.BeamLattice()
    lat.SetMinLength(1e-6)
    butt = int(lib3mf.BeamLatticeCapMode.Butt)
    ab = index[struts]
    beams = [lib3mf.Beam((a, b), (ra, rb), (butt, butt)) for (a, b), (ra, rb) in zip(ab.tolist(), radii_ends.tolist())]
    lat.SetBeams(beams)
    if ball_radius is not None and np.any(ball_radius > 0):
        lat.SetBallOptions(lib3mf.BeamLatticeBallMode.Mixed, float(np.max(ball_radius)))
        r = ball_radius[used]
        keep = np.flatnonzero(r > 0)
        lat.SetBalls([lib3mf.Ball(int(k), float(r[k])) for k in keep])
    model.AddBuildItem(obj, w.GetIdentityTransform())
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    writer = model.QueryWriter("3mf")
    # lib3mf writes 6 decimals by default, which leaves a 0.0027 radius 2e-4 off; keep 7 significant digits of the thinnest.
    writer.SetDecimalPrecision(int(np.clip(6 - np.floor(np.log10(float(radii_ends.min()))), 6, 12)))
    with _kept_locale():
        writer.WriteToFile(str(tmp))
    os.replace(tmp, path)


@dataclass
class BeamFile:
    """What a beam-lattice 3MF holds, as read back by lib3mf.

    Attributes
    ----------
    nodes : (n, 3) float
    beams : (m, 2) int
    radii : (m, 2) float
    balls : (k,) int
        Node index of each ball.
    ball_radii : (k,) float
    ball_mode : str
    units : str
    required : list of str
        Namespaces the model marks required.
    """

    nodes: np.ndarray
    beams: np.ndarray
    radii: np.ndarray
    balls: np.ndarray
    ball_radii: np.ndarray
    ball_mode: str
    units: str
    required: list[str]


def read_beams_3mf(path: str | os.PathLike) -> BeamFile:
    """Read every mesh object's beam lattice of a 3MF file with lib3mf (one object, as cqcell writes)."""
    import re

    import lib3mf

    w = lib3mf.get_wrapper()
    model = w.CreateModel()
    with _kept_locale():
        model.QueryReader("3mf").ReadFromFile(str(path))
    it = model.GetMeshObjects()
    it.MoveNext()
    obj = it.GetCurrentMeshObject()
    lat = obj.BeamLattice()
    nodes = np.array([list(v.Coordinates) for v in obj.GetVertices()], float)
    beams = lat.GetBeams()
    balls = lat.GetBalls() if lat.GetBallCount() else []
    mode, _ = lat.GetBallOptions()
    with zipfile.ZipFile(path) as z:
        xml = z.read("3D/3dmodel.model").decode()
    head = re.search(r"<model[^>]*>", xml).group(0)
    prefixes = (re.search(r'requiredextensions="([^"]*)"', head) or [None, ""])[1].split()
    spaces = dict(re.findall(r'xmlns:(\w+)="([^"]+)"', head))
    return BeamFile(
        nodes,
        np.array([list(b.Indices) for b in beams], np.int64).reshape(-1, 2),
        np.array([list(b.Radii) for b in beams], float).reshape(-1, 2),
        np.array([b.Index for b in balls], np.int64),
        np.array([b.Radius for b in balls], float),
        lib3mf.BeamLatticeBallMode(mode).name,
        lib3mf.ModelUnit(model.GetUnit()).name,
        [spaces.get(p, p) for p in prefixes],
    )
