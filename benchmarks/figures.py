"""What the PNG figures cost per run, against the speed issue's target of 1 s in all.

Run from any folder: python benchmarks/figures.py [--only demo,full,hub_heavy] [--models DIR]

Each case runs the pipeline up to the lattice graph in this process, then
draws every figure once into a temporary folder, as a run does (the first
figure of a process pays for matplotlib's fonts and the 3-D toolkit). Each
case runs in its own process, so that no case inherits another's warm
caches.

* ``demo``: ``cqcell demo`` (the thesis half cylinder, 25.4 mm radius).
* ``full``: ``cqcell demo --full`` (the thesis's own inputs, about 14,000 struts).
* ``hub_heavy``: cell 0.1 on the unit half cylinder, offset 0.08, struts
  0.012 (about 10,800 struts), the speed issue's ``--stl-only`` case.
* with ``--models DIR``: ``spot.obj`` from DIR at L = diagonal / 20, a
  scan's mesh with thousands of input triangles.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

TARGET_S = 1.0
INCH = 25.4


def _case(name: str, models: str | None) -> dict:
    import tempfile

    from cqcell.config import Config
    from cqcell.pipeline import Stage, run
    from cqcell.shapes import half_cylinder

    if name in ("demo", "full"):
        from cqcell.cli import _DEMOS

        L, D, crit, s, d = _DEMOS["half_cylinder"][name == "full"]
        cfg = Config(cell_size=L * INCH, offset=D * INCH, angle_criterion=crit, sample_length=s * INCH, strut_diameter=d * INCH)
        surface = half_cylinder(radius=INCH, height=2.5 * INCH)
    elif name == "hub_heavy":
        cfg = Config(cell_size=0.1, offset=0.08, strut_diameter=0.012)
        surface = half_cylinder()
    else:
        import numpy as np
        import trimesh

        path = Path(models) / "spot.obj"
        corners = trimesh.load(path, force="mesh").vertices
        L = float(f"{float(np.linalg.norm(np.ptp(corners, axis=0))) / 20:.3g}")
        cfg, surface = Config(cell_size=L, offset=L / 2), str(path)
    res = run(surface, cfg, None, until=Stage.GRAPH, figures=False)
    t0 = time.perf_counter()
    from cqcell.report.figures import write_figures

    with tempfile.TemporaryDirectory() as tmp:
        paths = write_figures(res, tmp)
    seconds = time.perf_counter() - t0
    return {
        "case": name,
        "struts": int(len(res.graph.struts)),
        "elements": int(len(res.mesh.quads) + len(res.mesh.tris)),
        "input_triangles": int(len(res.surface.faces)),
        "figures": len(paths),
        "seconds": round(seconds, 3),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="demo,full,hub_heavy", help="comma-separated cases (demo, full, hub_heavy)")
    ap.add_argument("--models", help="folder with spot.obj (adds the 'spot' case)")
    ap.add_argument("--case", help=argparse.SUPPRESS)  # one case, in a child process
    args = ap.parse_args(argv)
    if args.case:
        print(json.dumps(_case(args.case, args.models)))
        return 0
    cases = [c for c in args.only.split(",") if c] + (["spot"] if args.models else [])
    print(f"{'case':<10} {'struts':>7} {'elements':>9} {'input tris':>10} {'figures':>7} {'seconds':>8}  target <= {TARGET_S:g} s")
    met = 0
    for case in cases:
        cmd = [sys.executable, str(Path(__file__).resolve()), "--case", case] + (["--models", args.models] if args.models else [])
        out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1]
        row = json.loads(out)
        ok = row["seconds"] <= TARGET_S
        met += ok
        print(
            f"{row['case']:<10} {row['struts']:>7,} {row['elements']:>9,} {row['input_triangles']:>10,} {row['figures']:>7} "
            f"{row['seconds']:>7.2f}s  {'met' if ok else 'not met'}"
        )
    print(f"target (#20): figures <= {TARGET_S:g} s per run: {met} of {len(cases)} meet it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
