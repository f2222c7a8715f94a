"""Real parts as a user brings them: CAD exports, meshes in several formats, several bodies, a scan.

Run: python benchmarks/real_parts.py [--models DIR] [--only NAME,...] [--out DIR] [--step N]

Every part runs through the command line, as a user would run it, at the
settings a user would pick: a cell size of 1/20 of the bounding-box diagonal
or the part's wall thickness, whichever is smaller, and an offset of half
the cell. It prints, for each part: success, wall time, struts, % triangles
of the surface mesh, thinned and left-out cells, the default strut diameter,
and what ``admesh`` makes of the STL (edges fixed, facets removed / added /
reversed, normals fixed, parts). The N CAD parts with the smallest
lattices (fewest cells, area / L^2; ``--step``, 4 by default) also build the
STEP, and it is re-imported and checked.

The CAD parts are built here with CadQuery. ``--models DIR`` adds
``spot.obj`` and ``rocker-arm.obj`` from DIR when they are there.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from corpus import bolt_plate

DATA = Path(__file__).resolve().parents[1] / "tests" / "data"


def _cad_parts() -> dict:
    """name -> (CadQuery Workplane, wall thickness or None)."""
    import cadquery as cq

    plate = bolt_plate()
    # The same plate with its outline and the top's edges filleted: cut into disks with its fillets, its top stopped
    # the run with an error at the settings below.
    filleted = cq.Workplane().box(80, 60, 6).edges("|Z").fillet(5).faces(">Z").workplane().rect(64, 44, forConstruction=True)
    filleted = filleted.vertices().hole(6.5).faces(">Z").edges().fillet(1)
    bracket = cq.Workplane("XZ").polyline([(0, 0), (50, 0), (50, 5), (5, 5), (5, 40), (0, 40)]).close().extrude(30)
    bracket = bracket.edges("|Y").fillet(2).faces("<Z").workplane().pushPoints([(30, 15)]).hole(6)
    pocket = cq.Workplane().box(60, 40, 20).edges("|Z").fillet(4).faces(">Z").workplane().rect(40, 24).cutBlind(-12)
    pocket = pocket.faces("<Z[-2]").workplane().pushPoints([(-10, 0), (10, 0)]).circle(3).extrude(8)
    vase = cq.Workplane("XZ").polyline([(0, 0), (25, 0), (30, 50), (27, 50), (22, 3), (0, 3)]).close().revolve(360, (0, 0, 0), (0, 1, 0))
    brick = cq.Workplane().box(31.8, 15.8, 9.6).faces("<Z").shell(-1.2).faces(">Z").workplane().rarray(8, 8, 4, 2).circle(2.4).extrude(1.8)
    block = cq.Workplane().box(40, 30, 20).edges().fillet(3)
    rod = cq.Workplane("XY").circle(6).extrude(80).faces(">Z").edges().chamfer(1)
    enclosure = cq.Workplane().box(70, 50, 30).faces(">Z").shell(-2.5).edges("|Z").fillet(1)
    flange = (
        cq.Workplane()
        .circle(40)
        .circle(15)
        .extrude(8)
        .faces(">Z")
        .workplane()
        .polarArray(30, 0, 360, 6)
        .hole(6)
        .faces(">Z")
        .workplane()
        .circle(22)
        .circle(15)
        .extrude(20)
    )
    two = cq.Workplane().add(
        cq.Compound.makeCompound(
            [
                cq.Workplane().box(30, 30, 10).edges("|Z").fillet(3).val(),
                cq.Workplane().center(45, 0).cylinder(12, 10).val(),
            ]
        )
    )
    return {
        "plate with bolt pattern": (plate, 6.0),
        "filleted plate with holes": (filleted, 6.0),
        "filleted L-bracket": (bracket, 5.0),
        "box with pocket and bosses": (pocket, 8.0),
        "revolved vase": (vase, 3.0),
        "lego-like brick": (brick, 1.2),
        "filleted test block": (block, None),
        "chamfered rod": (rod, None),
        "thin-walled enclosure": (enclosure, 2.5),
        "flange with hub": (flange, 8.0),
        "two-body CAD export": (two, 10.0),
    }


def _mesh_parts(tmp: Path) -> dict:
    """name -> (path, wall thickness or None) for mesh inputs in several formats."""
    import trimesh

    out = {}
    fandisk = trimesh.load(DATA / "fandisk.ply", process=False)
    fandisk.export(tmp / "fandisk.obj")
    out["fandisk (OBJ)"] = (tmp / "fandisk.obj", None)
    out["spot (PLY, CC0)"] = (DATA / "spot.ply", None)
    torus = trimesh.creation.torus(major_radius=1.0, minor_radius=0.5, major_sections=100, minor_sections=44)
    torus.export(tmp / "torus.off")
    out["torus (OFF)"] = (tmp / "torus.off", None)
    # A scan: a noisy sphere with an open hole in its base, a fin on a non-manifold edge and loose specks.
    rng = np.random.default_rng(7)
    scan = trimesh.creation.icosphere(subdivisions=4, radius=20.0)
    scan.vertices += rng.normal(scale=0.05, size=scan.vertices.shape)
    keep = scan.triangles_center[:, 2] > -18.0
    tris = scan.triangles[keep]
    fin = np.array([[tris[0, 0], tris[0, 1], tris[0, 0] + [0.0, 0.0, 3.0]]])
    specks = trimesh.creation.box((0.3, 0.3, 0.3)).triangles + [30.0, 0, 0]
    soup = np.concatenate([tris, fin, specks])
    trimesh.Trimesh(**trimesh.triangles.to_kwargs(soup)).export(tmp / "scan.stl")
    out["scan with hole, fin and specks (STL)"] = (tmp / "scan.stl", None)
    scene = trimesh.Scene([trimesh.creation.capsule(height=20, radius=8), trimesh.creation.box((12, 12, 12)).apply_translation([30, 0, 0])])
    (tmp / "two.glb").write_bytes(scene.export(file_type="glb"))
    out["two bodies (GLB)"] = (tmp / "two.glb", None)
    return out


def _settings(path: Path, wall: float | None) -> tuple[float, float, float]:
    """Cell size: 1/20 of the bounding-box diagonal or the wall thickness, whichever is smaller; offset half of it.

    Returns the cell size, the offset and the estimated number of cells (area / L^2).
    """
    from cqcell.config import Config
    from cqcell.inputs import read_input

    tris = read_input(path, Config(cell_size=1.0, offset=0.5)).triangles
    corners = tris.reshape(-1, 3)
    diag = float(np.linalg.norm(np.ptp(corners, axis=0)))
    L = float(f"{(diag / 20 if wall is None else min(diag / 20, wall)):.3g}")
    area = float(np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1).sum() / 2)
    return L, float(f"{L / 2:.3g}"), area / L**2


def _admesh(stl: Path) -> str:
    if shutil.which("admesh") is None:
        return "admesh not installed"
    text = subprocess.run(["admesh", str(stl)], capture_output=True, text=True, errors="replace").stdout
    want = ["Edges fixed", "Facets removed", "Facets added", "Facets reversed", "Normals fixed", "Number of parts"]
    vals = []
    for key in want:
        m = re.search(rf"{key}\s*:\s*(\d+)", text)
        vals.append(m.group(1) if m else "?")
    return "fixed {} / removed {} / added {} / reversed {} / normals {}, parts {}".format(*vals)


def run_part(name: str, path: Path, wall: float | None, out: Path, step: bool, timeout: float) -> dict:
    L, D, _ = _settings(path, wall)
    folder = out / re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
    shutil.rmtree(folder, ignore_errors=True)
    argv = [sys.executable, "-m", "cqcell", "run", str(path), "--cell-size", str(L), "--offset", str(D), "--out", str(folder), "-q"]
    if not step:
        argv.append("--stl-only")
    t0 = time.perf_counter()
    try:
        p = subprocess.run(argv, capture_output=True, text=True, errors="replace", timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"name": name, "L": L, "D": D, "status": -1, "seconds": timeout, "step": step, "error": f"stopped after {timeout:g} s"}
    wall_s = time.perf_counter() - t0
    row = {"name": name, "L": L, "D": D, "status": p.returncode, "seconds": wall_s, "step": step}
    errors = [ln for ln in p.stderr.splitlines() if ln.startswith("error:")]
    row["warnings"] = sum(ln.startswith("warning:") for ln in p.stderr.splitlines())
    if p.returncode != 0:
        row["error"] = errors[-1] if errors else p.stderr.strip().splitlines()[-1:]
        return row
    rep = json.loads((folder / "report.json").read_text())
    th = rep["offset"]["thinning"]
    row.update(
        bodies=len(rep["bodies"]),
        struts=rep["lattice"]["struts"],
        tris=rep["mesh"].get("percent_tris"),
        thinned=th["thinned_elements"],
        left_out=th["elements_left_out"] + rep["lattice"].get("elements_left_out_crowded", 0),
        elements=rep["mesh"]["quads"] + rep["mesh"]["tris"] if "quads" in rep["mesh"] else None,
        diameter=rep["lattice"]["strut_diameter"]["nominal"],
        stl_method=rep["stl"].get("method"),
        admesh=_admesh(folder / "lattice.stl"),
    )
    if step:
        chk = rep["brep"]["step_reimport"]
        row["step_check"] = f"{chk['solids']} solid(s), valid {chk['valid']}, ok {chk['ok']}"
        row["step_curves"] = bool(chk.get("parameter_curves"))
        if row["step_curves"]:
            row["step_check"] += ", rewritten with parameter curves"
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--models", type=Path, help="folder with spot.obj and rocker-arm.obj (optional)")
    ap.add_argument("--only", help="comma list of part names (substrings) to run")
    ap.add_argument("--out", type=Path, help="keep the outputs here (default: a temporary folder)")
    ap.add_argument("--step", type=int, default=4, help="build the STEP for the N CAD parts with the fewest cells (default 4)")
    ap.add_argument("--timeout", type=float, default=600, help="stop a part after this many seconds (default 600)")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="cqcell-real-parts-"))
    try:
        return _run(args, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)  # the exported inputs; the outputs stay in --out


def _run(args: argparse.Namespace, tmp: Path) -> int:
    """Export the corpus into ``tmp``, run every part and print the table; the exit status."""
    import cadquery as cq

    out = args.out or tmp / "out"
    out.mkdir(parents=True, exist_ok=True)
    corpus: list[tuple[str, Path, float | None, bool]] = []
    cad = _cad_parts()
    paths = {}
    for name, (wp, _) in cad.items():
        paths[name] = tmp / (re.sub(r"[^a-z0-9]+", "_", name.lower()) + ".step")
        cq.exporters.export(wp, str(paths[name]))
    cells = {name: _settings(paths[name], cad[name][1])[2] for name in cad}
    smallest = sorted(cad, key=cells.get)[: args.step]
    for name, (_, wall) in cad.items():
        corpus.append((f"{name} (STEP)", paths[name], wall, name in smallest))
    for name, (path, wall) in _mesh_parts(tmp).items():
        corpus.append((name, path, wall, False))
    if args.models:
        for fname, label in (("spot.obj", "spot (OBJ, from --models)"), ("rocker-arm.obj", "rocker arm (OBJ, from --models)")):
            if (args.models / fname).exists():
                corpus.append((label, args.models / fname, None, False))
    if args.only:
        keys = [k.strip().lower() for k in args.only.split(",")]
        corpus = [c for c in corpus if any(k in c[0].lower() for k in keys)]
    rows = []
    print(
        f"{'part':44s} {'L':>6s} {'D':>6s} {'ok':>3s} {'time':>7s} {'bodies':>6s} {'struts':>7s} {'% tris':>6s} "
        f"{'thinned':>7s} {'left out':>8s} {'d':>6s}  admesh / STEP"
    )
    for name, path, wall, step in corpus:
        r = run_part(name, path, wall, out, step, args.timeout)
        rows.append(r)
        if r["status"] != 0:
            print(f"{name:44s} {r['L']:6g} {r['D']:6g} {'no':>3s} {r['seconds']:6.1f}s  exit {r['status']}: {r['error']}", flush=True)
            continue
        extra = r["admesh"] + (f"; STEP {r['step_check']}" if step else "")
        print(
            f"{name:44s} {r['L']:6g} {r['D']:6g} {'yes':>3s} {r['seconds']:6.1f}s {r['bodies']:6d} {r['struts']:7d} "
            f"{r['tris']:6.1f} {r['thinned']:7d} {r['left_out']:8d} {r['diameter']:6.3g}  {extra}",
            flush=True,
        )
    ok = sum(r["status"] == 0 for r in rows)
    print(
        f"\n{ok} of {len(rows)} parts gave a lattice; stitched STL fell back to one batch union on "
        f"{sum(r.get('stl_method') == 'batch union' for r in rows)}; "
        f"{sum(bool(r.get('step_curves')) for r in rows)} of {sum(bool(r.get('step')) and r['status'] == 0 for r in rows)} STEP files "
        "needed their parameter curves to re-import"
    )
    stl_only = [r for r in rows if not r.get("step") and r["status"] == 0]
    slow = [r for r in stl_only if r["seconds"] > 30]
    print(
        f"target (#20): every --stl-only part <= 30 s: {len(stl_only) - len(slow)} of {len(stl_only)} meet it"
        + (f"; slowest {max(r['seconds'] for r in slow):.0f} s" if slow else "")
    )
    (out / "real_parts.json").write_text(json.dumps(rows, indent=1))
    return 0 if ok == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
