"""Where a boolean hub's time goes: one hub after another, each split into the steps of its build.

Run: python benchmarks/hubs.py [PART] [--cell-size L] [--offset D] [--sample N] [--no-trim]

PART is any input cqcell reads; without it, the real-parts corpus's CadQuery
plate with a bolt pattern (80 x 60 x 6 mm, four 6.5 mm holes) is built here,
at that benchmark's settings (cell 6, layer 3). The lattice is built up to
its graph as ``cqcell run`` builds it (trimmed on closed parts, as by
default), then a sample of its boolean hubs is built here, one at a time, as
a worker builds them. Each hub's seconds are split into:

* parts: the sphere and half-strut primitives, with their trim cuts;
* fuse: OCCT's fuse of them (again, incrementally or fuzzy, when the first
  result is not sound);
* validity: ``BRepCheck_Analyzer`` of each result;
* rings: the check that every half-strut's middle circle is still an edge;
* seams: the seam test, and the in-memory STEP read-back of hubs whose
  seams or trimmed neighbour circles put them at risk;
* other: the rest (frames, bookkeeping).

The peer, in the same process, is manifold3d's union of the same spheres and
half-struts (untrimmed, 24 segments round), as the STL path unites a hub.
Times are wall-clock on a shared machine: read the shares and the ratio.
"""

from __future__ import annotations

import argparse
import collections
import sys
import time

import numpy as np

_STEPS = {
    "_hub_parts": "parts",
    "fuse_shapes": "fuse",
    "is_valid": "validity",
    "_keeps_rings": "rings",
    "seam_broken": "seams",
    "reads_back": "seams",
}


def _graph(part, cell: float, offset: float, trim: bool):
    """The run's graph, its boolean hub jobs, their fuzzy value and the count of nodes built face by face, as a run makes them."""
    from cqcell.cad import fuse as F
    from cqcell.config import Config
    from cqcell.inputs import prepare
    from cqcell.pipeline import _trim_plan, graph_stage, hub_layout_of, mesh_stage

    cfg = Config(cell_size=cell, offset=offset, trim=trim)
    cfg.validate()
    res = mesh_stage(prepare(part, cfg), cfg, {})
    graph_stage(res)
    g = res.graph
    layout = hub_layout_of(res)
    plan = _trim_plan(res, layout)
    lay, frames, _, _ = F.build_plan(g.nodes, g.struts, g.radii_ends, layout=layout, trim=plan)
    clean = np.zeros(len(g.nodes), dtype=bool)
    clean[list(frames)] = True
    jobs = F.hub_jobs(g.nodes, g.struts, g.radii_ends, True, lay, clean, None, plan)
    return g, jobs, 1e-6 * float(np.median(lay.length)), len(frames)


def _timed_steps(acc: collections.Counter):
    """Wrap the hub build's steps in :mod:`cqcell.cad.fuse` so that their seconds add up in ``acc``."""
    from cqcell.cad import fuse as F

    for name, step in _STEPS.items():
        fn = getattr(F, name)

        def timed(*a, _fn=fn, _step=step, **k):
            t0 = time.perf_counter()
            try:
                return _fn(*a, **k)
            finally:
                acc[_step] += time.perf_counter() - t0

        setattr(F, name, timed)


def _manifold_hub(spheres, stubs, segments: int = 24) -> float:
    """Seconds for manifold3d's union of a hub's spheres and half-struts (the STL path's hub)."""
    import manifold3d as m3d

    t0 = time.perf_counter()
    parts = [m3d.Manifold.sphere(float(sp[1]), segments).translate(tuple(map(float, sp[0]))) for sp in spheres]
    for st in stubs:
        a, b, ra, rb = np.asarray(st[0], float), np.asarray(st[1], float), float(st[2]), float(st[3])
        d = b - a
        h = float(np.linalg.norm(d))
        if h <= 0:
            continue
        z = d / h
        x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        mat = [[float(x[i]), float(y[i]), float(z[i]), float(a[i])] for i in range(3)]  # 3 x 4: columns x, y, z, then a
        parts.append(m3d.Manifold.cylinder(h, ra, rb, segments).transform(mat))
    m3d.Manifold.batch_boolean(parts, m3d.OpType.Add).volume()
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part", nargs="?", help="input file (default: the corpus's CadQuery plate with a bolt pattern)")
    ap.add_argument("--cell-size", type=float, default=6.0)
    ap.add_argument("--offset", type=float, default=3.0)
    ap.add_argument("--sample", type=int, default=60, help="hubs to build, drawn at random (seed 0)")
    ap.add_argument("--no-trim", action="store_true", help="leave the lattice untrimmed (as on open surfaces)")
    args = ap.parse_args(argv)

    if args.part is None:
        from corpus import bolt_plate

        part = bolt_plate()
        name = "CadQuery plate with a bolt pattern"
    else:
        part, name = args.part, args.part
    from cqcell.cad import fuse as F

    g, jobs, fuzzy, direct = _graph(part, args.cell_size, args.offset, not args.no_trim)
    pick = np.random.default_rng(0).choice(len(jobs), min(args.sample, len(jobs)), replace=False)
    acc: collections.Counter = collections.Counter()
    _timed_steps(acc)
    rows, peer = [], 0.0
    for i in pick:
        spheres, stubs = jobs[i]
        before = sum(acc.values())
        t0 = time.perf_counter()
        F.build_hub(spheres, stubs, fuzzy)
        rows.append((len(spheres), len(stubs), time.perf_counter() - t0, sum(acc.values()) - before))
        peer += _manifold_hub(spheres, stubs)
    rows = np.array(rows)
    total = float(rows[:, 2].sum())
    acc["other"] = total - float(rows[:, 3].sum())
    print(f"{name}: cell {args.cell_size:g}, layer {args.offset:g}, {'untrimmed' if args.no_trim else 'trimmed'}")
    print(f"{len(g.struts)} struts, {direct} nodes face by face, {len(jobs)} boolean hubs; {len(rows)} of them built here")
    print(f"ours (OCCT, one hub at a time): {total:.1f} s, {total / len(rows):.3f} s a hub")
    for step in ("parts", "fuse", "validity", "rings", "seams", "other"):
        print(f"  {step:9s} {acc[step]:7.2f} s  {acc[step] / total:6.1%}")
    for k in sorted(set(rows[:, 0].astype(int))):
        sel = rows[:, 0] == k
        print(f"  hubs of {k} sphere(s): {int(sel.sum()):3d}, {rows[sel, 1].mean():5.1f} half-struts, {rows[sel, 2].mean():.3f} s a hub")
    print("thesis: no per-hub figure (it fuses all struts and spheres at once)")
    print(
        f"peer (manifold3d union of the same primitives, untrimmed, as the STL path): {peer:.2f} s, {peer / len(rows) * 1e3:.1f} ms a hub"
    )
    print(f"ratio ours / peer: {total / peer:.0f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
