"""B-rep and STL at lattice sizes of about 100, 1,000, 5,000 and 10,000 struts, beside a plain one-shot fuse.

Run: python benchmarks/fuse.py [--sizes 100,1000,5000,10000] [--peer-timeout 300]
                               [--peer-memory-mb 18000] [--lattice thesis|hub_heavy]

The issue's table stops the one-shot fuse at 5 minutes. A longer
``--peer-timeout`` lets it run on until it finishes, or until its resident
memory passes ``--peer-memory-mb`` (it is then stopped before the machine
swaps): either way the printed ratio is measured, a lower bound when the peer
did not finish.

Lattices are the thesis cell on the thesis's half cylinder (strut diameter 12 %
of the cell side), with the cell side chosen to give each strut count. Every
case runs in its own subprocess so that peak memory (``ru_maxrss`` of the case
and its worker children) is its own. ``--lattice hub_heavy`` runs the speed
issue's hub-heavy lattice instead, whatever ``--sizes`` says: cell 0.1 on the
unit half cylinder, offset 0.08, struts 0.012 (about 10,800 struts, whose
struts cross outside their spheres at most nodes):

* ours: the whole ``cqcell run`` (mesh, offset, cells, graph, fused STEP with
  re-import check, watertight STL and 3MF); its JSON line also gives how
  many nodes were built face by face and how many hubs by boolean;
* peer: one ``BRepAlgoAPI_Fuse`` of the same cylinders and node spheres,
  parallel and with oriented boxes, up to the size at which it no longer
  finishes within the timeout;
* stl-only: the whole ``cqcell run --stl-only`` (everything but the B-rep);
* manifold3d: a plain batch union of the same primitives (our STL minus the
  float32 clean-up and checks).

Times are wall-clock on a shared 2-core machine: read the ratios.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def _graph_for(target: int, lattice: str = "thesis"):
    from cqcell.config import Config
    from cqcell.pipeline import graph_stage, mesh_stage, prepare
    from cqcell.shapes import half_cylinder

    if lattice == "hub_heavy":
        cfg = Config(cell_size=0.1, offset=0.08, strut_diameter=0.012)
        res = mesh_stage(prepare(half_cylinder(), cfg), cfg, {})
        graph_stage(res)
        return cfg, res

    def build(L):
        cfg = Config(
            cell_size=L, offset=0.94 * L, angle_criterion=0.87, sample_length=min(0.025, L / 3), strut_diameter=0.12 * L, cell="thesis"
        )
        res = mesh_stage(prepare(half_cylinder(), cfg), cfg, {})
        graph_stage(res)
        return cfg, res

    lo, hi = 0.05, 1.2  # cell sides bracketing 10^5 .. 10^2 struts
    best = None
    for _ in range(14):
        mid = np.sqrt(lo * hi)
        cfg, res = build(mid)
        n = len(res.graph.struts)
        if best is None or abs(np.log(n / target)) < abs(np.log(len(best[1].graph.struts) / target)):
            best = (cfg, res)
        if abs(n / target - 1) < 0.08:
            break
        if n > target:
            lo = mid
        else:
            hi = mid
    return best


def case_ours(target: int, lattice: str = "thesis") -> dict:
    from cqcell.pipeline import run
    from cqcell.shapes import half_cylinder

    cfg, res = _graph_for(target, lattice)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        out = run(half_cylinder(), cfg, tmp, figures=False)
        wall = time.perf_counter() - t0
    rep = out.report
    return {
        "struts": len(out.graph.struts),
        "cell_size": cfg.cell_size,
        "seconds": wall,
        "brep_seconds": rep["timings_s"]["brep"],
        "boolean_hubs": rep["brep"]["hubs"],
        "direct_nodes": rep["brep"]["direct_nodes"],
        "stl_seconds": rep["timings_s"]["stl"],
        "step_ok": rep["brep"]["step_reimport"]["ok"],
        "stl_ok": rep["stl"]["ok"],
        "stl_over_step_volume": rep["brep"]["stl_volume_over_step"],
    }


def case_stlonly(target: int, lattice: str = "thesis") -> dict:
    """The whole ``cqcell run --stl-only``: everything but the B-rep."""
    import dataclasses

    from cqcell.pipeline import run
    from cqcell.shapes import half_cylinder

    cfg, _ = _graph_for(target, lattice)
    cfg = dataclasses.replace(cfg, stl_only=True)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        out = run(half_cylinder(), cfg, tmp, figures=False)
        wall = time.perf_counter() - t0
    return {"struts": len(out.graph.struts), "seconds": wall, "stl_ok": out.report["stl"]["ok"], "method": out.report["stl"]["method"]}


def case_peer(target: int, lattice: str = "thesis") -> dict:
    """One BRepAlgoAPI_Fuse of full cylinders and node spheres."""
    from OCP.TopAbs import TopAbs_SOLID

    from cqcell.cad.fuse import fuse_shapes
    from cqcell.cad.solids import count, is_valid, node_solid, strut_solid, volume
    from cqcell.errors import CadError
    from cqcell.truss.nodes import node_radii

    _, res = _graph_for(target, lattice)
    g = res.graph
    R = node_radii(g.nodes, g.struts, g.radii_ends, 1.3, max_node_scale=1.3)
    shapes = [strut_solid(g.nodes[a], g.nodes[b], r0, r1) for (a, b), (r0, r1) in zip(g.struts, g.radii_ends)]
    shapes += [node_solid(g.nodes[v], R[v]) for v in np.unique(g.struts)]
    print("START", flush=True)  # the watcher times a stopped fuse from here
    t0 = time.perf_counter()
    try:
        shape = fuse_shapes(shapes)  # the kernel call our hubs use, here on everything at once
    except CadError:  # OCCT reported an error: no shape, but the time spent counts
        return {"struts": len(g.struts), "seconds": time.perf_counter() - t0, "solids": 0, "valid": False, "volume": 0.0}
    wall = time.perf_counter() - t0
    return {
        "struts": len(g.struts),
        "seconds": wall,
        "solids": count(shape, TopAbs_SOLID),
        "valid": bool(is_valid(shape)),
        "volume": volume(shape),
    }


def case_manifold(target: int, lattice: str = "thesis") -> dict:
    from cqcell.mesh_out.stl import lattice_manifold, to_trimesh
    from cqcell.truss.nodes import node_radii

    _, res = _graph_for(target, lattice)
    g = res.graph
    R = node_radii(g.nodes, g.struts, g.radii_ends, 1.3)
    t0 = time.perf_counter()
    mesh = to_trimesh(lattice_manifold(g.nodes, g.struts, g.radii_ends, R, 24))
    return {"struts": len(g.struts), "seconds": time.perf_counter() - t0, "watertight": bool(mesh.is_watertight)}


CASES = {"ours": case_ours, "stlonly": case_stlonly, "peer": case_peer, "manifold": case_manifold}


def _tree_rss_mb(pid: int) -> float:
    """Resident memory of a process and its children, from /proc."""
    total = 0.0
    try:
        out = subprocess.run(["ps", "-o", "rss=", "--ppid", str(pid), "-p", str(pid)], capture_output=True, text=True).stdout
        total = sum(float(x) for x in out.split()) / 1024
    except (OSError, ValueError):
        pass
    return total


def _run_case(kind: str, target: int, timeout: float, memory_mb: float = float("inf"), lattice: str = "thesis") -> dict:
    code = (
        f"import json, resource, sys; sys.path.insert(0, {str(Path(__file__).resolve().parent)!r}); import fuse; "
        f"r = fuse.CASES[{kind!r}]({target}, {lattice!r}); "
        "r['peak_mb'] = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024; "
        "print('RESULT ' + json.dumps(r))"
    )
    t0 = time.perf_counter()
    peak = 0.0
    with tempfile.NamedTemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        p = subprocess.Popen([sys.executable, "-c", code], stdout=out, stderr=err, text=True)
        started = None  # when the case printed START, if it does
        while p.poll() is None:
            time.sleep(1.0)
            if started is None and "START" in open(out.name).read():
                started = time.perf_counter()
            rss = _tree_rss_mb(p.pid)
            peak = max(peak, rss)
            wall = time.perf_counter() - (started or t0)
            if wall > timeout or rss > memory_mb:
                p.kill()
                p.wait()
                why = {"timeout": True} if wall > timeout else {"out_of_memory": True}
                return {**why, "seconds": wall, "peak_mb": peak}
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    for line in stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    return {"error": (stderr.strip().splitlines() or ["no output"])[-1][:100]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="100,1000,5000,10000")
    ap.add_argument("--peer-timeout", type=float, default=300.0)
    ap.add_argument("--peer-memory-mb", type=float, default=18000.0)
    ap.add_argument("--only", default="ours,peer,manifold,stlonly", help="comma-separated cases to run")
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument(
        "--lattice", choices=["thesis", "hub_heavy"], default="thesis", help="thesis cells sized per strut count, or the hub-heavy lattice"
    )
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")] if args.lattice == "thesis" else [10000]
    lat = args.lattice
    rows = []
    peer_done = True
    only = set(args.only.split(","))
    for n in sizes:
        ours = _run_case("ours", n, 3600, lattice=lat) if "ours" in only else {}
        peer = _run_case("peer", n, args.peer_timeout, args.peer_memory_mb, lat) if peer_done and "peer" in only else {"skipped": True}
        if peer.get("timeout") or peer.get("out_of_memory"):
            peer_done = False
        man = _run_case("manifold", n, 3600, lattice=lat) if "manifold" in only else {}
        stl_only = _run_case("stlonly", n, 3600, lattice=lat) if "stlonly" in only else {}
        rows.append({"target": n, "ours": ours, "peer": peer, "manifold": man, "stlonly": stl_only})
        print(json.dumps(rows[-1]), flush=True)
    print()
    print(
        f"{'struts':>7s} {'ours run s':>10s} {'ours MB':>8s} {'B-rep s':>8s} {'STL s':>6s} {'one-shot fuse s':>16s} {'fuse MB':>8s} {'result':>14s} {'speed-up':>9s} {'manifold union s':>17s} {'stl-only run s':>15s}"
    )
    for r in rows:
        o, p, m, so = r["ours"], r["peer"], r["manifold"], r.get("stlonly", {})
        if "seconds" not in o or "struts" not in o:
            o = {"struts": so.get("struts", r["target"]), "seconds": float("nan"), "peak_mb": float("nan"), "brep_seconds": float("nan")}
            o |= {"stl_seconds": float("nan"), "step_ok": True, "stl_ok": True}
        if "struts" in p:
            ps, pm = f"{p['seconds']:.1f}", f"{p['peak_mb']:.0f}"
            res = (
                "kernel error"
                if not p["solids"]
                else f"{p['solids']} solid{'s' if p['solids'] != 1 else ''}{'' if p['valid'] else ', invalid'}"
            )
            speed = f"{p['seconds'] / o['seconds']:.1f}x"
        elif p.get("timeout") or p.get("out_of_memory"):
            ps, pm = f">{p['seconds']:.0f}", f">{p['peak_mb']:.0f}" if p.get("out_of_memory") else f"{p['peak_mb']:.0f}"
            res = "out of memory" if p.get("out_of_memory") else "timed out"
            speed = f">{p['seconds'] / o['seconds']:.1f}x"
        else:
            ps, pm, res, speed = "-", "-", "not run", "-"
        ok = "" if o["step_ok"] and o["stl_ok"] else " (CHECK FAILED)"
        print(
            f"{o['struts']:>7d} {o['seconds']:>10.1f} {o['peak_mb']:>8.0f} {o['brep_seconds']:>8.1f} {o['stl_seconds']:>6.1f} {ps:>16s} {pm:>8s} {res:>14s} {speed:>9s} {m.get('seconds', float('nan')):>17.1f} {so.get('seconds', float('nan')):>15.1f}{ok}"
        )
    _print_targets(rows)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


def _print_targets(rows: list[dict]) -> None:
    """Each speed target beside the figure this run measured."""

    def verdict(ok: bool) -> str:
        return "met" if ok else "NOT met"

    print()
    print("targets, measured in this run:")
    for r in rows:
        o, p, m, so = r["ours"], r["peer"], r["manifold"], r.get("stlonly", {})
        n = o.get("struts") or so.get("struts") or r["target"]
        if 500 <= n <= 2000 and "seconds" in o and "seconds" in p and "struts" in p:
            ratio = p["seconds"] / o["seconds"]
            print(f"  whole run at least 10x a one-shot fuse near 1,000 struts: {n:,} struts, {ratio:.1f}x  [{verdict(ratio >= 10)}]")
        if n >= 8000 and "seconds" in so:
            print(
                f"  --stl-only whole run at 10,000 struts within 5 s: {n:,} struts, {so['seconds']:.1f} s  [{verdict(so['seconds'] <= 5)}]"
            )
        if "seconds" in so and "seconds" in m:
            ratio = m["seconds"] / so["seconds"]
            print(f"  --stl-only at least 10x a manifold3d batch union: {n:,} struts, {ratio:.1f}x  [{verdict(ratio >= 10)}]")


if __name__ == "__main__":
    main()
