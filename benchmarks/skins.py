"""What skins cost: a sandwich panel on the thesis half cylinder beside the same lattice without skins.

Run from any folder: python benchmarks/skins.py [--scale demo,thesis] [--out FILE.json]

Both runs are whole ``cqcell run`` calls in this process, one after the
other, so the ratio holds on a shared machine. ``demo`` is the demo's
lattice (25.4 mm radius, 6.35 mm cells, 5.08 mm layer) with 1 mm skins on
both sides. ``thesis`` is the thesis's cell size; its layer is 2.03 mm, so
1 mm skins on both sides would leave no room, and it uses 0.4 mm skins.
The target is at most 30 % more time with the skins (issue "Skins").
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", default="demo", help="comma list of: " + ", ".join(SCALES))
    ap.add_argument("--out", help="write the rows as JSON here")
    args = ap.parse_args()
    rows = []
    print(
        f"{'scale':>7s} {'struts':>7s} {'skin mm':>8s} {'lattice s':>10s} {'sandwich s':>11s} {'ratio':>6s} {'target':>7s} {'skin B-rep s':>13s} {'skin STL s':>11s} {'skin faces':>11s} {'STEP ok':>8s}"
    )
    for scale in args.scale.split(","):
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
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
