"""``report.html``: parameters, stage timings, Tables 4-4 and 4-5 for this run, and the figures.

``cqcell report DIR`` rebuilds it from the files a run saved (``report.json``,
the OBJ meshes and ``lattice.json``), redrawing the figures those files allow.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..mesh_out.files import atomic_bytes, read_obj

_FIGURES = [
    ("partitions.png", "Surface coloured by partition"),
    ("flattened.png", "One flattened partition with the grid overlaid"),
    ("mesh.png", "Surface mesh, triangles highlighted"),
    ("offset.png", "Surface and offset meshes"),
    ("lattice.png", "The lattice"),
    ("histograms.png", "Skew, aspect ratio, side length and offset distance"),
    ("cutaway.png", "Section through the part: skin, lattice and core"),
]


def _table(rows: list[tuple], head: tuple) -> str:
    h = "".join(f"<th>{html.escape(str(c))}</th>" for c in head)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def _fmt(v, digits=4, noise_is_zero: bool = True) -> str:
    if isinstance(v, float):
        # In statistics, rounding noise (a skew of 3e-14 degrees) reads as zero; parameters are shown as given.
        return "0" if noise_is_zero and abs(v) < 1e-9 else f"{v:.{digits}g}"
    return str(v)


def _skin_rows(sk: dict, units: str) -> list[tuple]:
    """Readable rows, with units, of a run's skins, volumes and mass."""
    vol = f"{units}³"
    rows = [
        (
            f"{s['name']} (depth {_fmt(s['from'])} to {_fmt(s['to']) if s['to'] is not None else 'the inside'} {units})",
            f"{_fmt(s['volume'])} {vol}",
        )
        for s in sk["slabs"]
    ]
    rows += [
        ("skin volume", f"{_fmt(sk['skin_volume'])} {vol}"),
        ("lattice volume (outside the skins)", f"{_fmt(sk['lattice_volume'])} {vol}"),
        ("total volume", f"{_fmt(sk['total_volume'])} {vol}"),
        ("relative density of the lattice's space", _fmt(sk["relative_density"])),
    ]
    if sk.get("mass_g") is not None:
        rows.append((f"mass in {sk['material']}", f"{_fmt(sk['mass_g'])} g"))
    if sk.get("part_volume"):
        rows += [("solid part volume", f"{_fmt(sk['part_volume'])} {vol}"), ("weight saved", f"{100 * sk['weight_saved']:.1f} %")]
    for k, q in enumerate(sk.get("drain_holes", [])):
        rows.append((f"drain hole {k + 1} (starts at, drilled along -Z)", f"({', '.join(_fmt(c) for c in q)}) {units}"))
    return rows


def render(report: dict, figures: list[str]) -> str:
    cfg = report.get("config", {})
    mesh = report.get("mesh", {})
    parts = ["<h1>cqcell run report</h1>"]
    parts.append("<h2>Parameters</h2>" + _table([(k, _fmt(v, 6, False)) for k, v in cfg.items() if v is not None], ("parameter", "value")))
    bodies = report.get("bodies", [])
    if bodies:
        rows = [
            (
                b["index"],
                "closed part" if b["closed"] else "open surface",
                b["side_rule"],
                b["triangles"],
                _fmt(b["area"]),
                _fmt(b["part_volume"]),
            )
            for b in bodies
        ]
        skipped = report.get("input", {}).get("bodies_skipped", 0)
        note = f"<p>{skipped} more bod{'y' if skipped == 1 else 'ies'} left out by --bodies.</p>" if skipped else ""
        parts.append("<h2>Bodies</h2>" + _table(rows, ("body", "kind", "side rule", "triangles", "area", "part volume")) + note)
    t = report.get("timings_s", {})
    parts.append("<h2>Stage timings</h2>" + _table([(k, f"{v:.3f} s") for k, v in t.items()], ("stage", "time")))
    mem = report.get("memory_peak_mb")
    if mem:
        rows = [("main process", f"{mem['main']:,.0f} MB")] + [(f"worker {a}", f"{v:,.0f} MB") for a, v in mem.get("workers", {}).items()]
        parts.append("<h2>Peak memory</h2>" + _table(rows, ("process", "peak resident memory")))
    if mesh:
        rows = [("Number of Quads", mesh["quads"]), ("Number of Tris", mesh["tris"]), ("Percentage Tris", f"{mesh['percent_tris']:.1f} %")]
        for title, key in (("Quad Skew (degrees)", "skew_deg"), ("Quad Aspect Ratio", "aspect_ratio"), ("Quad Side Length", "side")):
            for stat in ("min", "max", "mean", "std"):
                rows.append((f"{title} {stat}", _fmt(mesh[key][stat])))
        rows.append(("Desired side", _fmt(cfg.get("cell_size"))))
        rows.append(("Coverage (mesh / surface area)", f"{100 * mesh['coverage']:.2f} %"))
        rows.append(("Partitions", mesh["partitions"]))
        rows += [(f"conformity: {k}", v) for k, v in mesh["conformity"].items()]
        parts.append("<h2>Surface mesh quality (Table 4-4)</h2>" + _table(rows, ("output", "value")))
    off = report.get("offset", {})
    if off:
        rows = []
        for layer in off["layers"]:
            cd, sd = layer["corner_distance"], layer["surface_distance"]
            rows += [
                (f"layer {layer['layer']}: desired offset", _fmt(layer["desired"])),
                ("minimum offset (corner to corner)", _fmt(cd["min"], 6)),
                ("maximum offset", _fmt(cd["max"], 6)),
                ("mean offset", _fmt(cd["mean"], 6)),
                ("standard deviation", _fmt(cd["std"], 3)),
                ("nearest node to the surface", _fmt(sd["min"], 6)),
            ]
        rows.append((f"{off.get('method', '')} offset time", f"{off.get('seconds', 0):.3f} s"))
        th = off.get("thinning")
        if th:
            rows += [
                ("layer thickness: min", _fmt(th["thickness_min"])),
                ("layer thickness: 5th percentile", _fmt(th["thickness_p5"])),
                ("layer thickness: median", _fmt(th["thickness_median"])),
                ("elements thinned where the exact offset folds", th["thinned_elements"]),
                ("elements left out (too thin for a cell)", th["elements_left_out"]),
            ]
        parts.append("<h2>Offset quality (Table 4-5)</h2>" + _table(rows, ("output", "value")))
    sk = report.get("skins")
    if sk:
        parts.append("<h2>Skins</h2>" + _table(_skin_rows(sk, cfg.get("units", "mm")), ("quantity", "value")))
    for key, title in (("lattice", "Lattice"), ("brep", "B-rep"), ("stl", "STL"), ("fem", "Finite elements")):
        sec = report.get(key)
        if sec:
            flat = []
            for k, v in sec.items():
                if isinstance(v, dict):
                    flat += [(f"{k}: {kk}", _fmt(vv)) for kk, vv in v.items()]
                elif isinstance(v, list):
                    flat.append((k, f"{len(v)} values, sum {_fmt(float(sum(v)))}" if v else "none"))
                else:
                    flat.append((k, _fmt(v)))
            parts.append(f"<h2>{title}</h2>" + _table(flat, ("quantity", "value")))
    figs = [f for f, _ in _FIGURES if f in figures]
    if figs:
        parts.append("<h2>Figures</h2>")
        for name, caption in _FIGURES:
            if name in figs:
                parts.append(
                    f'<figure><img src="{name}" alt="{html.escape(caption)}"><figcaption>{html.escape(caption)}</figcaption></figure>'
                )
    style = (
        "body{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}"
        "table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #bbb;padding:3px 8px;text-align:left}"
        "th{background:#eee}img{max-width:100%;border:1px solid #ddd}figure{margin:1em 0}"
    )
    return f"<!doctype html><html><head><meta charset='utf-8'><title>cqcell report</title><style>{style}</style></head><body>{''.join(parts)}</body></html>\n"


def write_report(out_dir, report: dict | None = None) -> Path:
    out = Path(out_dir)
    if report is None:
        report = json.loads((out / "report.json").read_text())
    figures = sorted(p.name for p in out.glob("*.png"))
    path = out / "report.html"
    atomic_bytes(path, render(report, figures).encode())
    return path


def regenerate(out_dir) -> list[Path]:
    """Redraw what the saved files allow and rewrite ``report.html``."""
    from types import SimpleNamespace

    from . import figures as fig

    out = Path(out_dir)
    if not (out / "report.json").exists():
        raise InputError(f"{out}: no report.json; give the --out folder of a cqcell run")
    report = json.loads((out / "report.json").read_text())
    written = []
    if (out / "surface_mesh.obj").exists():
        pts, q, t = read_obj(out / "surface_mesh.obj")
        mesh = SimpleNamespace(points=pts, quads=q, tris=t)
        fig.mesh_png(mesh, out / "mesh.png")
        written.append(out / "mesh.png")
        if (out / "offset_mesh.obj").exists():
            off = read_obj(out / "offset_mesh.obj")[0]
            fig.offset_png(mesh, off, out / "offset.png")
            cfg = report["config"]
            layers = int(cfg.get("layers", 1))
            # Histograms need the first layer; a one-layer run saved it as offset_mesh.obj.
            first = out / "offset_mesh_layer1.obj" if layers > 1 else out / "offset_mesh.obj"
            fig.histograms_png(mesh, read_obj(first)[0], cfg["cell_size"], cfg["offset"], out / "histograms.png")
            written += [out / "offset.png", out / "histograms.png"]
    if (out / "lattice.json").exists():
        lat = json.loads((out / "lattice.json").read_text())
        nodes = np.array(lat["nodes"])
        struts = np.array(lat["struts"], dtype=np.int64)
        h = np.zeros(len(nodes))
        g = SimpleNamespace(nodes=nodes, struts=struts, radii=np.array(lat["radii"]), height=h)
        fig.lattice_png(g, out / "lattice.png", f"Lattice '{report.get('lattice', {}).get('cell', '')}'")
        written.append(out / "lattice.png")
    written.append(write_report(out, report))
    return written
