"""How cqcell scales on dask: a sweep on 1 and 2 local workers, one lattice's serial share, projections, and a large STL.

Run from any folder: python benchmarks/scale.py [--parts sweep,lattice,large] [--struts 100000] [--out FILE.json]

* ``sweep``: 12 points (3 cells x 4 strut diameters, each a full STEP
  build) on the thesis half cylinder, on an embedded cluster of 1 and of 2
  workers, in this process one after the other. The mesh and graphs are
  built once in the main process (serial); each point is a task (parallel).
* ``lattice``: the demo's lattice on 2 workers, split into what ran as
  tasks (hub chunks, the STEP check) and what ran in the main process.
* Projections to 8, 32 and 128 workers come from the task times measured
  on 2 workers: the serial part as measured, plus the longest-first
  schedule of the tasks on n workers. They are projections, not
  measurements: they leave out the network and the scheduler's overhead
  per task.
* ``large``: one ``--stl-only`` run of about ``--struts`` struts: its time
  and the peak memory of each process.
"""

from __future__ import annotations

import argparse
import heapq
import json
import tempfile
import time

INCH = 25.4
WORKERS = (8, 32, 128)


def _schedule(tasks: list[float], n: int) -> float:
    """Makespan of ``tasks`` (seconds) on ``n`` workers, longest first onto the least loaded."""
    loads = [0.0] * n
    for t in sorted(tasks, reverse=True):
        heapq.heapreplace(loads, loads[0] + t)
    return max(loads)


def _sweep(workers: int) -> dict:
    from cqcell import study
    from cqcell.config import Config
    from cqcell.engine import Engine
    from cqcell.mesh_out.stl import write_mesh
    from cqcell.shapes import half_cylinder

    cfg = Config(cell_size=0.5, offset=0.4, angle_criterion=1.0, sample_length=0.1, workers=workers)
    points = study.grid([0.5], ["thesis", "bcc", "octet"], [0.03, 0.04, 0.05, 0.06])
    t0 = time.perf_counter()
    groups = study._groups(half_cylinder(), cfg, points)
    t1 = time.perf_counter()
    with Engine(None, workers) as engine, tempfile.TemporaryDirectory() as tmp:
        if not engine.serial:
            engine.client()
        t2 = time.perf_counter()
        results = list(study._run(groups, points, engine, files=True))
        t3 = time.perf_counter()
        for r in results:
            write_mesh(r.stl_mesh, f"{tmp}/{r.row['cell']}_{r.row['strut_diameter']}.stl", "mm", r.stl_check)
            with open(f"{tmp}/{r.row['cell']}_{r.row['strut_diameter']}.step", "wb") as fh:
                fh.write(r.step)
        t4 = time.perf_counter()
    return {
        "workers": workers,
        "points": len(points),
        "seconds": t4 - t0,
        "serial_mesh_graph": t1 - t0,
        "cluster_start": t2 - t1,
        "tasks_phase": t3 - t2,
        "serial_write": t4 - t3,
        "task_seconds": [r.row["seconds"] for r in results],
        "volumes": [r.row["volume"] for r in results],
        "struts": [r.row["struts"] for r in results],
    }


def _lattice() -> dict:
    from cqcell.config import Config
    from cqcell.pipeline import run
    from cqcell.shapes import half_cylinder

    cfg = Config(
        cell_size=0.25 * INCH, offset=0.2 * INCH, angle_criterion=0.87, sample_length=0.05 * INCH, strut_diameter=0.03 * INCH, workers=2
    )
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run(half_cylinder(radius=INCH, height=2.5 * INCH), cfg, tmp, figures=False)
        wall = time.perf_counter() - t0
    b, t = res.report["brep"], res.report["timings_s"]
    tasks = list(b["hub_task_seconds"])
    # Hub tasks overlap the face-by-face nodes built here; the rest of the run is serial in the main process.
    hub_span = b["seconds_hubs"]
    serial = wall - hub_span
    return {
        "struts": len(res.graph.struts),
        "seconds": wall,
        "hubs": b["hubs"],
        "hub_tasks": len(tasks),
        "hub_span": hub_span,
        "seconds_direct": b["seconds_direct"],
        "task_seconds": tasks,
        "serial": serial,
        "glue": b["seconds_glue"],
        "timings": t,
        "memory_peak_mb": res.report.get("memory_peak_mb"),
    }


def _large(struts: int) -> dict:
    from cqcell.config import Config
    from cqcell.pipeline import run
    from cqcell.shapes import half_cylinder

    # The thesis half cylinder gives 14,412 struts at cell 0.085; struts grow as 1 / cell^2.
    L = 0.085 * (14412 / struts) ** 0.5
    cfg = Config(cell_size=L, offset=0.94 * L, sample_length=L / 3.4, strut_diameter=0.12 * L, stl_only=True)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run(half_cylinder(), cfg, tmp, figures=False)
        wall = time.perf_counter() - t0
    return {
        "struts": len(res.graph.struts),
        "cell_size": L,
        "seconds": wall,
        "triangles": res.report["stl"]["triangles"],
        "stl_method": res.report["stl"]["method"],
        "timings": res.report["timings_s"],
        "memory_peak_mb": res.report.get("memory_peak_mb"),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--parts", default="sweep,lattice,large")
    ap.add_argument("--struts", type=int, default=100_000)
    ap.add_argument("--out", help="write the figures as JSON here")
    args = ap.parse_args()
    parts = args.parts.split(",")
    out: dict = {"date": time.strftime("%Y-%m-%d")}
    if "sweep" in parts:
        runs = [_sweep(1), _sweep(2)]
        out["sweep"] = runs
        one, two = runs
        same = one["volumes"] == two["volumes"]
        print(f"sweep of {one['points']} STEP points (struts {min(one['struts'])}-{max(one['struts'])}), embedded cluster:")
        for r in runs:
            par = r["tasks_phase"]
            ser = r["seconds"] - par
            print(
                f"  {r['workers']} worker(s): {r['seconds']:.1f} s = serial {ser:.1f} s (mesh and graphs {r['serial_mesh_graph']:.1f}, "
                f"cluster start {r['cluster_start']:.1f}, writing {r['serial_write']:.1f}) + tasks {par:.1f} s "
                f"({100 * par / r['seconds']:.0f} % parallel)"
            )
        print(f"  speed-up 1 -> 2 workers: {one['seconds'] / two['seconds']:.2f}x; same volumes on both: {same}")
        # Task times from the 2-worker run, where each task had one core: the serial run lends OCCT's
        # parallel glue and checks the second core, which a worker of a full cluster does not have.
        tasks = two["task_seconds"]
        serial = two["seconds"] - two["tasks_phase"]
        print(f"  model check: 2 workers projected {serial + _schedule(tasks, 2):.1f} s, measured {two['seconds']:.1f} s")
        for n in WORKERS:
            proj = serial + _schedule(tasks, n)
            bound = " (bounded by the longest point)" if n >= len(tasks) else ""
            print(f"  PROJECTED on {n} workers: {proj:.1f} s, {two['seconds'] / proj:.1f}x the 2-worker run{bound}")
    if "lattice" in parts:
        r = _lattice()
        out["lattice"] = r
        work = sum(r["task_seconds"])
        print(
            f"one lattice (demo, {r['struts']} struts, 2 workers): {r['seconds']:.1f} s; boolean hubs {r['hubs']} in {r['hub_tasks']} tasks "
            f"({work:.1f} s of task time over {r['hub_span']:.1f} s, while {r['seconds_direct']:.1f} s of face-by-face nodes ran in the main process)"
        )
        print(
            f"  serial in the main process: {r['serial']:.1f} s ({100 * r['serial'] / r['seconds']:.0f} %): glue {r['glue']:.1f} s, timings {r['timings']}"
        )
        for n in WORKERS:
            proj = r["serial"] + max(r["seconds_direct"], _schedule(r["task_seconds"], n) if r["task_seconds"] else 0.0)
            print(f"  PROJECTED on {n} workers: {proj:.1f} s (the main process's serial part stays)")
    if "large" in parts:
        r = _large(args.struts)
        out["large"] = r
        mem = r["memory_peak_mb"] or {}
        workers = mem.get("workers", {})
        print(
            f"--stl-only at {r['struts']:,} struts (cell {r['cell_size']:.4f}): {r['seconds']:.1f} s, {r['triangles']:,} triangles "
            f"({r['stl_method']}); peak memory: main {mem.get('main', 0):.0f} MB"
            + (", workers " + ", ".join(f"{v:.0f}" for v in workers.values()) + " MB" if workers else ", no workers started")
        )
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
