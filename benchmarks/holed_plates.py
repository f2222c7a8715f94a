"""Plates with holes: the patch mesher (a ring of quads per hole) against the default choice.

Run from any folder: python benchmarks/holed_plates.py [--cells 3,4,5,6.5]

Four CadQuery plates, each exported to STEP and meshed at every cell size:

* the pure-quad issue's 80 x 60 x 6 mm plate with six 6.5 mm holes, four of
  them 8 mm from two edges;
* a 100 x 100 x 8 mm plate with eight 8 mm holes on a 76 mm bolt circle;
* a 120 x 20 x 5 mm strip with six 6 mm holes in a row, 7 mm from its long edges;
* a 60 x 40 x 6 mm plate with four 4 mm holes 5 mm from two edges.

Each row prints, for ``--mesher patches`` and ``--mesher auto`` (which
weighs the patch meshes against the grid's), the share of quads, the mean
skew and the mean aspect ratio of the whole part's surface mesh, and
whether it conforms. The pure-quad issue asks for at least 90 % quads
where L is near the hole diameter, at a mean skew of at most 2.5 degrees.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from corpus import bolt_plate

QUADS_TARGET, SKEW_TARGET = 90.0, 2.5


def plates() -> dict:
    """name -> CadQuery Workplane."""
    import cadquery as cq

    issue = bolt_plate()
    corners = cq.Workplane().box(60, 40, 6).faces(">Z").workplane().rect(50, 30, forConstruction=True).vertices().hole(4)
    return {
        "80 x 60, six 6.5 mm holes": issue,
        "100 x 100, bolt circle of 8": cq.Workplane().box(100, 100, 8).faces(">Z").workplane().polarArray(38, 0, 360, 8).hole(8),
        "120 x 20 strip, six 6 mm": cq.Workplane().box(120, 20, 5).faces(">Z").workplane().rarray(20, 1, 6, 1).hole(6),
        "60 x 40, four 4 mm near edges": corners,
    }


def mesh_row(step: Path, L: float) -> list[str]:
    """One cell per mesher: % quads, mean skew, mean AR, conforming, seconds."""
    from cqcell.config import Config, Mesher
    from cqcell.inputs import prepare
    from cqcell.mesh.build import build_surface_mesh
    from cqcell.mesh.quality import quad_skew_aspect

    cfg = Config(cell_size=L, offset=L / 2)
    s = prepare(step, cfg).surface
    cells = []
    for mesher in (Mesher.PATCHES, Mesher.AUTO):
        t0 = time.perf_counter()
        m = build_surface_mesh(s, None, L, cfg.angle_criterion, mesher=mesher)
        dt = time.perf_counter() - t0
        skew, ar = quad_skew_aspect(m.points[m.quads])
        quads = 100.0 * len(m.quads) / m.n_elements
        conforming = not any(m.conformity().values())
        cells.append(f"{quads:5.1f} % {skew.mean():5.2f} deg {ar.mean():5.3f} {'yes' if conforming else 'NO':>3s} {dt:4.1f} s")
    return cells


def main(argv: list[str] | None = None) -> int:
    import cadquery as cq

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", default="3,4,5,6.5", help="comma list of cell sizes in mm (default 3,4,5,6.5)")
    args = ap.parse_args(argv)
    sizes = [float(x) for x in args.cells.split(",")]
    print(f"{'plate':32s} {'L':>4s}   {'--mesher patches: quads, skew, AR, conforming':44s}   --mesher auto")
    with tempfile.TemporaryDirectory() as tmp:
        for name, wp in plates().items():
            step = Path(tmp) / "plate.step"
            cq.exporters.export(wp, str(step))
            for L in sizes:
                patches, auto = mesh_row(step, L)
                print(f"{name:32s} {L:4.1f}   {patches:44s}   {auto}", flush=True)
    print(f"targets (pure-quad issue, L near the hole diameter): >= {QUADS_TARGET:.0f} % quads, mean skew <= {SKEW_TARGET} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
