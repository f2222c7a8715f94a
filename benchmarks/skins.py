"""What skins cost: a sandwich panel on the thesis half cylinder beside the same lattice without skins.

Run from any folder: python benchmarks/skins.py [--scale demo,thesis] [--part] [--out FILE.json]

Both runs are whole ``cqcell run`` calls in this process, one after the
other, so the ratio holds on a shared machine. ``demo`` is the demo's
lattice (25.4 mm radius, 6.35 mm cells, 5.08 mm layer) with 1 mm skins on
both sides. ``thesis`` is the thesis's cell size; its layer is 2.03 mm, so
1 mm skins on both sides would leave no room, and it uses 0.4 mm skins.
The target is at most 30 % more time with the skins (issue "Skins").

``--part`` adds a closed part lightened inside its skin: a filleted
40 x 30 x 20 mm box (fillets 5), 1 mm skin, hollow core, two 2 mm drain
holes, read once as STEP (the skin is the CAD faces and their offset) and
once as an STL of the same box (a faceted skin), one after the other.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

INCH = 25.4
#: cell side, layer, sampling increment, strut diameter (inches), skin (mm)
SCALES = {"demo": (0.25, 0.2, 0.05, 0.03, 1.0), "thesis": (0.085, 0.080, 0.025, 0.0102, 0.4)}
TARGET = 1.30


def _run(scale: str, skin: float | None) -> dict:
    from cqcell.config import Config
    from cqcell.pipeline import run
    from cqcell.shapes import half_cylinder

    L, D, s, d, _ = SCALES[scale]
    cfg = Config(
        cell_size=L * INCH,
        offset=D * INCH,
        sample_length=s * INCH,
        strut_diameter=d * INCH,
        skin=skin,
        inner_skin=skin,
    )
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run(half_cylinder(radius=INCH, height=2.5 * INCH), cfg, tmp, figures=False)
        wall = time.perf_counter() - t0
    rep = res.report
    t = rep["timings_s"]
    out = {
        "struts": len(res.graph.struts),
        "seconds": wall,
        "brep": t.get("brep", 0.0),
        "brep_skins": t.get("brep_skins", 0.0),
        "stl": t.get("stl", 0.0),
        "stl_skins": t.get("stl_skins", 0.0),
        "skins_prepare": t.get("skins", 0.0),
        "step_ok": rep["brep"]["step_reimport"]["ok"],
        "stl_ok": rep["stl"]["ok"],
        "volume": rep["brep"]["volume"],
    }
    if "skins" in rep:
        out["skin_faces"] = rep["skins"]["skin_faces"]
        out["skin_volume"] = rep["skins"]["skin_volume"]
        out["relative_density"] = rep["skins"]["relative_density"]
    return out


def _lightened(path: str) -> dict:
    from cqcell.config import Config
    from cqcell.pipeline import run

    cfg = Config(cell_size=8, offset=4, skin=1.0, core="hollow", drain_holes=2.0, strut_diameter=0.6)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = run(path, cfg, tmp, figures=False)
        wall = time.perf_counter() - t0
    rep, sk = res.report, res.report["skins"]
    step = rep["brep"]["step_reimport"]
    return {
        "seconds": wall,
        "brep": rep["timings_s"].get("brep", 0.0),
        "brep_skins": rep["timings_s"].get("brep_skins", 0.0),
        "skin_faces": sk["skin_faces"],
        "outer_faces": sk["outer_faces"],
        "inner_faces": sk["inner_faces"],
        "step_ok": step["ok"],
        "step_volume": step["volume"],
        "stl_over_step": float(res.stl_mesh.volume) / step["volume"],
        "weight_saved": 1.0 - step["volume"] / sk["part_volume"],
    }


def _part_rows() -> list[dict]:
    import cadquery as cq

    box = cq.Workplane("XY").box(40, 30, 20).edges().fillet(5)
    rows = []
    print(
        f"{'lightened box':>14s} {'whole s':>8s} {'lattice B-rep s':>16s} {'skin B-rep s':>13s} {'skin faces':>11s} "
        f"{'STEP mm3':>9s} {'STL/STEP':>9s} {'saved':>6s} {'STEP ok':>8s}  skin faces are"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for kind in ("step", "stl"):
            path = f"{tmp}/box.{kind}"
            cq.exporters.export(box, path, **({"tolerance": 0.05} if kind == "stl" else {}))
            r = _lightened(path)
            rows.append({"input": kind} | r)
            print(
                f"{kind.upper():>14s} {r['seconds']:8.1f} {r['brep']:16.1f} {r['brep_skins']:13.1f} {r['skin_faces']:11d} "
                f"{r['step_volume']:9.1f} {r['stl_over_step']:9.4f} {r['weight_saved']:6.1%} {str(r['step_ok']):>8s}  "
                f"outer {r['outer_faces']}; inner {r['inner_faces']}",
                flush=True,
            )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", default="demo", help="comma list of: " + ", ".join(SCALES) + " (empty for none)")
    ap.add_argument("--part", action="store_true", help="also a closed box lightened inside its skin, from STEP and from STL")
    ap.add_argument("--out", help="write the rows as JSON here")
    args = ap.parse_args()
    rows = []
    scales = [x for x in args.scale.split(",") if x]
    if scales:
        print(
            f"{'scale':>7s} {'struts':>7s} {'skin mm':>8s} {'lattice s':>10s} {'sandwich s':>11s} {'ratio':>6s} {'target':>7s} {'skin B-rep s':>13s} {'skin STL s':>11s} {'skin faces':>11s} {'STEP ok':>8s}"
        )
    for scale in scales:
        bare = _run(scale, None)
        skin = SCALES[scale][4]
        sand = _run(scale, skin)
        ratio = sand["seconds"] / bare["seconds"]
        rows.append({"scale": scale, "skin": skin, "lattice": bare, "sandwich": sand, "ratio": ratio})
        print(
            f"{scale:>7s} {sand['struts']:7d} {skin:8.2f} {bare['seconds']:10.1f} {sand['seconds']:11.1f} {ratio:6.2f} {TARGET:7.2f} "
            f"{sand['brep_skins']:13.1f} {sand['stl_skins']:11.1f} {sand.get('skin_faces', 0):11d} {str(sand['step_ok']):>8s}",
            flush=True,
        )
    if args.part:
        rows.append({"lightened": _part_rows()})
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
