"""The eight thesis examples and the two sensitivity studies: our statistics beside the thesis's and a peer's.

Run: python benchmarks/thesis_tables.py [--peers] [--json FILE]
         python benchmarks/thesis_tables.py --compare-flattening
         python benchmarks/thesis_tables.py --compare-matching
         python benchmarks/thesis_tables.py --closed

For every example at the thesis's inputs (element side, angle criterion,
sample length from tests/data/thesis_tables.json) it prints the surface
mesh statistics (Table 4-4 quantities), the offset statistics of both methods
and their times, and the ratio of our whole ``mesh`` stage time (read, sample,
mesh, offset) to the thesis's fast-offset time alone. With ``--peers`` it also
meshes the same surfaces with the peers that are installed: gmsh (Algorithm 8 +
Blossom recombination, and Algorithm 11), Instant Meshes (pyinstantmeshes) and
QuadriFlow (pyQuadriFlow), each call in its own process with a time limit.
Each example's row ends with the pure-quad targets it meets or misses, and a
second table (alone with ``--closed``) meshes a closed sphere, a torus at two
cell sizes and a CadQuery plate with six bolt holes against theirs.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import time
from pathlib import Path

import numpy as np
from corpus import bolt_plate

from cqcell.config import BoundaryMatching, Flattening, OffsetMethod
from cqcell.mesh.build import build_surface_mesh
from cqcell.mesh.quality import mesh_area, quad_skew_aspect, side_lengths
from cqcell.offset.layers import offset_layers
from cqcell.shapes import EXAMPLES
from cqcell.surface.distance import closest_points
from cqcell.surface.load import surface_from_triangles
from cqcell.surface.sampling import sample

# The thesis's inputs and reported figures, as the project keeps them for its tests.
TABLES = Path(__file__).resolve().parents[1] / "tests" / "data" / "thesis_tables.json"
GMSH11_SIZE = 2.4  # gmsh's quasi-structured Algorithm 11 at h = 2.4 L, as the pure-quad issue measured it
# The pure-quad targets on the thesis examples: % triangles (looser on the three hardest), mean skew, mean AR, side, coverage.
LOOSE_TRIS = {"hemisphere", "conic", "saddle_2"}
SKEW_TARGET, AR_TARGET, SIDE_TARGET, COVER_TARGET = 1.5, 1.10, 2.0, 99.0
# Closed surfaces and the CAD plate: at least this share of quads and at most this mean skew.
CLOSED_QUADS, PLATE_QUADS, CLOSED_SKEW = 97.0, 90.0, 2.5


def mesh_example(name, L, crit, ls, flattening=Flattening.LSCM, matching=BoundaryMatching.SHARED):
    t0 = time.perf_counter()
    s, _ = surface_from_triangles(EXAMPLES[name]())
    smp = sample(s, ls)
    m = build_surface_mesh(s, smp, L, crit, flattening, boundary_matching=matching)
    t_mesh = time.perf_counter() - t0
    return s, smp, m, t_mesh, mesh_stats(s, m, L)


def mesh_stats(s, m, L) -> dict:
    """Table 5-1 quantities of our mesh ``m`` of surface ``s`` at element side ``L``."""
    skew, ar = quad_skew_aspect(m.points[m.quads])
    sides = side_lengths(m.points, m.quads).ravel()
    c = m.conformity()
    return {
        "partitions": m.partitions.count,
        "quads": len(m.quads),
        "tris": len(m.tris),
        "pct_tris": 100 * len(m.tris) / max(1, len(m.tris) + len(m.quads)),
        "skew_mean": float(skew.mean()),
        "skew_max": float(skew.max()),
        "ar_mean": float(ar.mean()),
        "ar_max": float(ar.max()),
        "side_pct": float(100 * sides.mean() / L),
        "side_std_pct": float(100 * sides.std() / L),
        "coverage": float(mesh_area(m.points, m.quads, m.tris) / s.area),
        "conforming": all(v == 0 for v in c.values()),
    }


def thesis_targets(name: str, st: dict) -> list[str]:
    """The pure-quad targets an example's statistics miss, each with its measured figure; empty when all hold."""
    tris = 2.0 if name in LOOSE_TRIS else 1.0
    checks = [
        (st["pct_tris"] <= tris, f"% tris {st['pct_tris']:.1f} > {tris:.0f}"),
        (st["skew_mean"] <= SKEW_TARGET, f"skew {st['skew_mean']:.2f} > {SKEW_TARGET}"),
        (st["ar_mean"] <= AR_TARGET, f"AR {st['ar_mean']:.3f} > {AR_TARGET:.2f}"),
        (abs(st["side_pct"] - 100) <= SIDE_TARGET, f"side {st['side_pct']:.1f} % off by more than {SIDE_TARGET:.0f} %"),
        (100 * st["coverage"] >= COVER_TARGET, f"coverage {100 * st['coverage']:.1f} < {COVER_TARGET:.0f}"),
        (st["conforming"], "not conforming"),
    ]
    return [msg for ok, msg in checks if not ok]


def closed_surfaces() -> list[tuple[str, object, float, float]]:
    """(name, triangles or STEP path, L, quad target %) of the closed surfaces and the CAD plate the pure-quad issue names."""
    import tempfile

    import cadquery as cq
    import trimesh

    sphere = np.asarray(trimesh.creation.icosphere(subdivisions=5, radius=1.0).triangles)
    torus = np.asarray(trimesh.creation.torus(major_radius=1.0, minor_radius=0.5, major_sections=100, minor_sections=44).triangles)
    plate = bolt_plate()
    step = Path(tempfile.mkdtemp()) / "plate.step"
    cq.exporters.export(plate, str(step))
    diagonal = float(np.linalg.norm(np.ptp(torus.reshape(-1, 3), axis=0)))
    return [
        ("sphere, d 2, L = d / 20", sphere, 0.1, CLOSED_QUADS),
        ("torus R 1 r 0.5, L = 2 pi r / 20", torus, 2 * np.pi * 0.5 / 20, CLOSED_QUADS),
        ("torus R 1 r 0.5, L = diagonal / 20", torus, diagonal / 20, CLOSED_QUADS),
        ("plate, 6 holes of 6.5, L = 5", step, 5.0, PLATE_QUADS),
        ("plate, 6 holes of 6.5, L = 6.5", step, 6.5, PLATE_QUADS),
    ]


def closed_table() -> None:
    """The closed surfaces and the CAD plate: % quads and mean skew against their targets."""
    from cqcell.config import Config
    from cqcell.inputs import prepare

    print("\nClosed surfaces and a CAD plate with a bolt pattern (default mesher): % quads, mean skew, mean AR, side % L, conforming")
    for name, source, L, quads_target in closed_surfaces():
        cfg = Config(cell_size=L, offset=L / 2)
        s = prepare(source, cfg).surface
        t0 = time.perf_counter()
        m = build_surface_mesh(s, None, L, cfg.angle_criterion)
        dt = time.perf_counter() - t0
        st = mesh_stats(s, m, L)
        pct = 100 - st["pct_tris"]
        missed = [f"quads {pct:.1f} < {quads_target:.0f}"] if pct < quads_target else []
        missed += [f"skew {st['skew_mean']:.2f} > {CLOSED_SKEW}"] if st["skew_mean"] > CLOSED_SKEW else []
        missed += [] if st["conforming"] else ["not conforming"]
        verdict = "targets met" if not missed else "missed: " + "; ".join(missed)
        print(
            f"{name:36s} L {L:6.3f} {st['partitions']:3d} parts {pct:6.1f} % quads {st['skew_mean']:5.2f} deg {st['ar_mean']:6.3f} "
            f"{st['side_pct']:6.1f} {'yes' if st['conforming'] else 'NO':>3s} {dt:5.1f} s  {verdict}"
        )


def offset_example(s, smp, m, D, method):
    off = offset_layers(s, smp, m.points, m.kind, m.ref, [m.quads, m.tris], D, method=method)
    p = off.layers[0]
    corner = np.linalg.norm(p - m.points, axis=1)
    true, _, _ = closest_points(s, p)
    return off.seconds, {
        "min": corner.min() / D,
        "max": corner.max() / D,
        "mean": corner.mean() / D,
        "std": corner.std() / D,
        "true_min": true.min() / D,
    }


def run_peer(name: str, surface, L: float, timeout: float = 120.0, **kw) -> dict:
    """Run one peer mesher in its own process (a crash or a hang is reported, not fatal)."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_peer_child, args=(child, name, surface.vertices, surface.faces, L, kw))
    proc.start()
    child.close()
    if parent.poll(timeout):
        try:
            result = parent.recv()
        except EOFError:
            result = {"error": f"{name} crashed (status {proc.exitcode})"}
        proc.join(30)
    else:
        result = {"error": f"{name} took over {timeout:.0f} s"}
    if proc.is_alive():
        proc.terminate()
        proc.join(5)
    return result


def gmsh_peer(surface, L, algorithm, timeout: float = 120.0):
    return run_peer("gmsh", surface, L, timeout, algorithm=algorithm)


def _peer_child(conn, name, vertices, faces, L, kw):
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)  # the C++ meshers print progress on stdout
    fn = {"gmsh": _gmsh_peer, "instant_meshes": _instant_meshes_peer, "quadriflow": _quadriflow_peer}[name]
    try:
        conn.send(fn(vertices, faces, L, **kw))
    except Exception as exc:  # a peer that fails on a surface is reported, not fatal
        conn.send({"error": str(exc).splitlines()[0][:60]})
    conn.close()


def _peer_stats(pts: np.ndarray, polys: list, L: float, area: float, seconds: float) -> dict:
    """Table 5-1 quantities of a peer's polygons; faces of five or more sides are counted, not measured."""
    quads = np.array([p for p in polys if len(set(p)) == 4 and len(p) == 4], dtype=np.int64).reshape(-1, 4)
    tris = np.array([[x for k, x in enumerate(p) if x != p[k - 1]] for p in polys if len(set(p)) == 3], dtype=np.int64).reshape(-1, 3)
    other = sum(1 for p in polys if len(set(p)) > 4)
    if len(quads) == 0:
        return {"error": f"no quads ({len(tris)} triangles)"}
    skew, ar = quad_skew_aspect(pts[quads])
    return {
        "quads": len(quads),
        "tris": len(tris),
        "other": other,
        "pct_tris": 100 * len(tris) / max(1, len(tris) + len(quads)),
        "skew_mean": float(skew.mean()),
        "ar_mean": float(ar.mean()),
        "side_pct": float(100 * side_lengths(pts, quads).mean() / L),
        "coverage": float(mesh_area(pts, quads, tris) / area),
        "seconds": seconds,
    }


def _fine_input(vertices, faces, L):
    """The STL triangles split to at most L/4: field-aligned meshers need an input finer than their target."""
    import trimesh

    return trimesh.remesh.subdivide_to_size(vertices, faces, L / 4)


def _instant_meshes_peer(vertices, faces, L):
    """Instant Meshes (pyinstantmeshes), quad-dominant, aligned to boundaries, creases over 30 degrees kept."""
    import tempfile

    import pyinstantmeshes
    import trimesh

    from cqcell.surface.topology import Surface

    v, f = _fine_input(vertices, faces, L)
    with tempfile.TemporaryDirectory() as tmp:
        trimesh.Trimesh(v, f, process=False).export(f"{tmp}/in.obj")
        t0 = time.perf_counter()
        pyinstantmeshes.remesh_file(
            f"{tmp}/in.obj", f"{tmp}/out.obj", target_edge_length=L, align_to_boundaries=True, crease_angle=30.0, deterministic=True
        )
        dt = time.perf_counter() - t0
        pts, polys = [], []
        with open(f"{tmp}/out.obj") as fh:  # read ourselves: the binding's arrays are triangulated
            for line in fh:
                if line.startswith("v "):
                    pts.append([float(x) for x in line.split()[1:4]])
                elif line.startswith("f "):
                    polys.append([int(x.split("/")[0]) - 1 for x in line.split()[1:]])
    return _peer_stats(np.array(pts), polys, L, Surface(vertices, faces).area, dt)


def _quadriflow_peer(vertices, faces, L):
    """QuadriFlow (pyQuadriFlow), pure quads, face count area / L^2, sharp features and boundary kept."""
    from pyQuadriFlow.pyQuadriFlow import pyquadriflow

    from cqcell.surface.topology import Surface

    area = Surface(vertices, faces).area
    v, f = _fine_input(vertices, faces, L)
    t0 = time.perf_counter()
    out = pyquadriflow(int(round(area / L**2)), 0, v.tolist(), f.tolist(), True, True, False, False, False)
    dt = time.perf_counter() - t0
    return _peer_stats(np.array(out["vertices"], dtype=float), out["faces"], L, area, dt)


def _gmsh_peer(vertices, faces, L, algorithm):
    """Mesh the triangles with gmsh (classify + reparametrise) and recombine into quads."""
    import gmsh

    from cqcell.surface.topology import Surface

    surface = Surface(vertices, faces)

    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    try:
        gmsh.model.add("peer")
        v = surface.vertices
        tags = np.arange(1, len(v) + 1)
        gmsh.model.addDiscreteEntity(2, 1)
        gmsh.model.mesh.addNodes(2, 1, tags.tolist(), v.ravel().tolist())
        gmsh.model.mesh.addElementsByType(1, 2, [], (surface.faces + 1).ravel().tolist())
        gmsh.model.mesh.classifySurfaces(np.pi / 4, True, True, np.pi)
        gmsh.model.mesh.createGeometry()
        gmsh.option.setNumber("Mesh.MeshSizeMin", L)
        gmsh.option.setNumber("Mesh.MeshSizeMax", L)
        gmsh.option.setNumber("Mesh.Algorithm", algorithm)
        gmsh.option.setNumber("Mesh.RecombineAll", 1)
        gmsh.option.setNumber("Mesh.RecombinationAlgorithm", 1)
        if algorithm == 11:
            # At h = 2 L its sides came out near 0.83 L on the hemisphere; 2.4 L brings them near L.
            gmsh.option.setNumber("Mesh.MeshSizeMin", GMSH11_SIZE * L)
            gmsh.option.setNumber("Mesh.MeshSizeMax", GMSH11_SIZE * L)
        t0 = time.perf_counter()
        gmsh.model.mesh.generate(2)
        dt = time.perf_counter() - t0
        nt, coords, _ = gmsh.model.mesh.getNodes()
        pts = np.zeros((int(nt.max()) + 1, 3))
        pts[nt.astype(int)] = coords.reshape(-1, 3)
        types, _, conn = gmsh.model.mesh.getElements(2)
        polys: list = []
        for t, c in zip(types, conn):
            if t in (2, 3):
                polys += c.astype(int).reshape(-1, 4 if t == 3 else 3).tolist()
        return _peer_stats(pts, polys, L, surface.area, dt)
    except Exception as exc:  # a peer that fails on a surface is reported, not fatal
        return {"error": str(exc).splitlines()[0][:60]}
    finally:
        gmsh.finalize()


PEERS = [
    ("gmsh8", "gmsh", lambda s, L: gmsh_peer(s, L, 8)),
    ("gmsh11", "gmsh", lambda s, L: gmsh_peer(s, L, 11)),
    ("instant_meshes", "pyinstantmeshes", lambda s, L: run_peer("instant_meshes", s, L)),
    ("quadriflow", "pyQuadriFlow", lambda s, L: run_peer("quadriflow", s, L)),
]


def compare_flattening(tables: dict) -> None:
    """Mean skew, mean AR, % triangles and mean side per flattening method, at the thesis's inputs."""
    methods = list(Flattening)
    print("Flattening methods: mean skew / mean AR / % tris / mean side % L")
    print(f"{'example':14s} " + " ".join(f"{m.value:>28s}" for m in methods))
    totals = {m: [] for m in methods}
    for ex in tables["examples"]:
        inp = ex["inputs"]
        cells = []
        for m in methods:
            st = mesh_example(ex["name"], inp["element_side"], inp["angle_criterion_rad"], inp["sample_length"], m)[-1]
            totals[m].append(st)
            cells.append(f"{st['skew_mean']:6.2f} {st['ar_mean']:6.3f} {st['pct_tris']:5.1f} {st['side_pct']:6.1f}")
        print(f"{ex['name']:14s} " + " ".join(f"{c:>28s}" for c in cells))
    means = [
        f"{np.mean([t['skew_mean'] for t in totals[m]]):6.2f} {np.mean([t['ar_mean'] for t in totals[m]]):6.3f} "
        f"{np.mean([t['pct_tris'] for t in totals[m]]):5.1f} {np.mean([abs(t['side_pct'] - 100) for t in totals[m]]):6.1f}"
        for m in methods
    ]
    print(f"{'mean (|side-100|)':14s} " + " ".join(f"{c:>28s}" for c in means))


def compare_matching(tables: dict) -> None:
    """Shared boundary nodes against the thesis's own boundary points and matching (§3.5-3.6)."""
    print("Boundary matching: % tris / mean skew / mean AR / coverage / conforming (thesis Table 5-1 in the last column)")
    print(f"{'example':14s} {'shared (default)':>32s} {'thesis method':>32s} {'thesis':>20s}")
    for ex in tables["examples"]:
        inp, th = ex["inputs"], ex["mesh"]
        cells = []
        for m in BoundaryMatching:
            _, _, mesh, _, st = mesh_example(ex["name"], inp["element_side"], inp["angle_criterion_rad"], inp["sample_length"], matching=m)
            bad = sum(mesh.conformity().values())
            cells.append(
                f"{st['pct_tris']:5.1f} {st['skew_mean']:5.2f} {st['ar_mean']:5.3f} {100 * st['coverage']:5.1f} {'yes' if not bad else f'{bad} bad':>6s}"
            )
        pct = 100 * th["tris"] / (th["tris"] + th["quads"])
        ref = f"{pct:5.1f} {th['skew']['mean']:5.2f} {th['aspect_ratio']['mean']:5.3f}"
        print(f"{ex['name']:14s} {cells[0]:>32s} {cells[1]:>32s} {ref:>20s}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--peers", action="store_true", help="also run gmsh where installed")
    ap.add_argument("--json", metavar="FILE", help="write all figures to a JSON file")
    ap.add_argument("--compare-flattening", action="store_true", help="only compare the three flattening methods")
    ap.add_argument("--compare-matching", action="store_true", help="only compare shared boundary nodes with the thesis's matching")
    ap.add_argument("--closed", action="store_true", help="only mesh the closed surfaces and the CAD plate")
    args = ap.parse_args()
    if args.closed:
        closed_table()
        return
    tables = json.loads(TABLES.read_text())
    if args.compare_flattening:
        compare_flattening(tables)
        return
    if args.compare_matching:
        compare_matching(tables)
        return
    results = []
    print("Surface mesh: cqcell / thesis (Table 5-1 quantities)")
    print(
        f"{'example':14s} {'parts':>7s} {'quads':>11s} {'% tris':>11s} {'mean skew':>13s} {'mean AR':>15s} {'side %L':>13s} {'cover':>6s} {'conf':>5s}"
    )
    rows_off = []
    for ex in tables["examples"]:
        inp, th = ex["inputs"], ex["mesh"]
        s, smp, m, t_mesh, st = mesh_example(ex["name"], inp["element_side"], inp["angle_criterion_rad"], inp["sample_length"])
        th_pct = 100 * th["tris"] / (th["tris"] + th["quads"])
        th_side = th["side"]["mean"] / inp["element_side"] * 100 if "side" in th else th["side_percent_of_desired"]["mean"]
        print(
            f"{ex['name']:14s} {st['partitions']:>3d}/{ex['partitions']:<3d} {st['quads']:>5d}/{th['quads']:<5d} "
            f"{st['pct_tris']:>5.1f}/{th_pct:<5.1f} {st['skew_mean']:>6.2f}/{th['skew']['mean']:<6.2f} "
            f"{st['ar_mean']:>7.3f}/{th['aspect_ratio']['mean']:<7.3f} {st['side_pct']:>6.1f}/{th_side:<6.1f} {100 * st['coverage']:>5.1f} {'yes' if st['conforming'] else 'NO':>5s}"
            f"  {'targets met' if not thesis_targets(ex['name'], st) else 'missed: ' + '; '.join(thesis_targets(ex['name'], st))}"
        )
        fast_s, fast = offset_example(s, smp, m, inp["offset"], OffsetMethod.FAST)
        pc_s, pc = offset_example(s, smp, m, inp["offset"], OffsetMethod.POINTCLOUD)
        rows_off.append((ex, t_mesh + fast_s, fast_s, fast, pc_s, pc))
        rec = {
            "name": ex["name"],
            "mesh": st,
            "mesh_seconds": t_mesh,
            "fast": fast,
            "fast_seconds": fast_s,
            "pointcloud": pc,
            "pointcloud_seconds": pc_s,
        }
        if args.peers:
            for key, module, run in PEERS:
                if importlib.util.find_spec(module) is not None:
                    rec[key] = run(s, inp["element_side"])
        results.append(rec)

    closed_table()

    print(
        "\nOffset (corner-to-corner distance / D) and times; ratio = thesis fast-offset time / our whole mesh stage (target: at least 100)"
    )
    print(
        f"{'example':14s} {'fast mean':>10s} {'fast max':>9s} {'true min':>9s} {'thesis mean':>12s} {'thesis max':>11s} {'ours s':>7s} {'thesis s':>9s} {'ratio':>8s} {'pc mean':>8s} {'pc s':>6s} {'thesis pc s':>12s}"
    )
    for ex, t_all, _fast_s, fast, pc_s, pc in rows_off:
        D = ex["inputs"]["offset"]
        tf = ex["offset_fast"]
        print(
            f"{ex['name']:14s} {fast['mean']:>10.5f} {fast['max']:>9.4f} {fast['true_min']:>9.5f} {tf['mean'] / D:>12.5f} {tf['max'] / D:>11.4f} "
            f"{t_all:>7.2f} {tf['time_s']:>9.0f} {tf['time_s'] / t_all:>8.0f} {pc['mean']:>8.5f} {pc_s:>6.2f} {ex['offset_original']['time_s']:>12.0f}"
        )

    if args.peers and any(key in r for r in results for key, _, _ in PEERS):
        print(
            "\nPeer quad meshers on the same STL triangles (same run): % tris, mean skew, mean AR, side %L, coverage %, faces of 5+ sides"
        )
        for r in results:
            m = r["mesh"]
            print(
                f"{r['name']:14s} {'cqcell':15s} {m['pct_tris']:6.1f} {m['skew_mean']:7.2f} {m['ar_mean']:7.3f} {m['side_pct']:7.1f} {100 * m['coverage']:6.1f}"
            )
            for key, _, _ in PEERS:
                g = r.get(key, {})
                if "error" in g:
                    print(f"{'':14s} {key:15s} failed: {g['error']}")
                elif g:
                    print(
                        f"{'':14s} {key:15s} {g['pct_tris']:6.1f} {g['skew_mean']:7.2f} {g['ar_mean']:7.3f} {g['side_pct']:7.1f} {100 * g['coverage']:6.1f} {g['other']:4d}"
                    )

    # Sensitivity studies on example 3 (Tables 4-29 and 4-30).
    ex3 = next(e for e in tables["examples"] if e["name"] == "plane_concave")
    sm = tables["sensitivity_mesh_size"]
    print("\nTable 4-29 (example 3, sampling criterion 40): element side -> quads, tris, mean skew, mean AR (cqcell / thesis)")
    for k, L in enumerate(sm["element_side"]):
        _, _, _, _, st = mesh_example("plane_concave", L, ex3["inputs"]["angle_criterion_rad"], 9 / 40)
        print(
            f"  L={L:.2f}: {st['quads']:5d}/{sm['quads'][k]:<5d} {st['tris']:4d}/{sm['tris'][k]:<4d} {st['skew_mean']:6.2f}/{sm['skew_mean'][k]:<6.2f} {st['ar_mean']:6.3f}/{sm['aspect_ratio_mean'][k]:<6.3f}"
        )
    ss = tables["sensitivity_sampling"]
    print("Table 4-30 (example 3, element side 0.425): sampling criterion -> quads, tris, mean skew, mean AR (cqcell / thesis)")
    for k, n in enumerate(ss["sampling_criterion"]):
        _, _, _, _, st = mesh_example("plane_concave", 0.425, ex3["inputs"]["angle_criterion_rad"], 9 / n)
        print(
            f"  N={n:2d}: {st['quads']:5d}/{ss['quads'][k]:<5d} {st['tris']:4d}/{ss['tris'][k]:<4d} {st['skew_mean']:6.2f}/{ss['skew_mean'][k]:<6.2f} {st['ar_mean']:6.3f}/{ss['aspect_ratio_mean'][k]:<6.3f}"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float))


if __name__ == "__main__":
    main()
