"""What the PNG figures cost per run, against the speed issue's target of 1 s in all.

Run from any folder: python benchmarks/figures.py [--only demo,full,hub_heavy] [--models DIR]

Each case runs the pipeline up to the lattice graph in this process, then
draws every figure once into a temporary folder, as a run does (the first
figure of a process pays for matplotlib's fonts and the 3-D toolkit). Each
case runs in its own process, so that no case inherits another's warm
caches. Then each case runs whole with ``--stl-only``, once with its figures
(drawn in a second process beside the STL stage) and once without, and
the difference between the fastest of ``--repeat`` runs each is what the
figures cost that run.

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


def _inputs(name: str, models: str | None):
    """(config, surface) of a case."""
    from cqcell.config import Config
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
    return cfg, surface


def _case(name: str, models: str | None) -> dict:
    import tempfile

    from cqcell.pipeline import Stage, run

    cfg, surface = _inputs(name, models)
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


def _stl_only(name: str, models: str | None, figures: bool) -> dict:
    """One whole ``--stl-only`` run of a case into a temporary folder, with or without its figures."""
    import dataclasses
    import tempfile

    from cqcell.pipeline import run

    cfg, surface = _inputs(name, models)
    cfg = dataclasses.replace(cfg, stl_only=True)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run(surface, cfg, Path(tmp) / "out", figures=figures)
        seconds = time.perf_counter() - t0
    t = res.report["timings_s"]
    return {"seconds": round(seconds, 2), "wait": round(t.get("figures_wait", t.get("figures", 0.0)), 3)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="demo,full,hub_heavy", help="comma-separated cases (demo, full, hub_heavy)")
    ap.add_argument("--models", help="folder with spot.obj (adds the 'spot' case)")
    ap.add_argument("--repeat", type=int, default=3, help="whole runs per case and mode; the fastest counts (default 3)")
    ap.add_argument("--case", help=argparse.SUPPRESS)  # one case, in a child process
    ap.add_argument("--stl-only-run", choices=["png", "none"], help=argparse.SUPPRESS)  # with --case: one whole run
    args = ap.parse_args(argv)
    if args.case and args.stl_only_run:
        print(json.dumps(_stl_only(args.case, args.models, args.stl_only_run == "png")))
        return 0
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
    print()
    print("Whole --stl-only runs, with the figures drawn in a second process beside the STL stage, and without them:")
    print(f"{'case':<10} {'png':>8} {'none':>8} {'cost':>7} {'waited':>7}  target: cost <= {TARGET_S:g} s")
    met = 0
    for case in cases:
        got: dict = {}
        for _ in range(args.repeat):  # alternating, the fastest of each: these machines are noisy
            for mode in ("png", "none"):
                cmd = [sys.executable, str(Path(__file__).resolve()), "--case", case, "--stl-only-run", mode]
                cmd += ["--models", args.models] if args.models else []
                row = json.loads(subprocess.run(cmd, capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1])
                if mode not in got or row["seconds"] < got[mode]["seconds"]:
                    got[mode] = row
        cost = got["png"]["seconds"] - got["none"]["seconds"]
        met += cost <= TARGET_S
        print(
            f"{case:<10} {got['png']['seconds']:>7.2f}s {got['none']['seconds']:>7.2f}s {cost:>6.2f}s {got['png']['wait']:>6.2f}s  "
            f"{'met' if cost <= TARGET_S else 'not met'}"
        )
    print(f"target (#20): figures off the critical path of --stl-only (cost <= {TARGET_S:g} s): {met} of {len(cases)} meet it")
    return 0


if __name__ == "__main__":
    sys.exit(main())
