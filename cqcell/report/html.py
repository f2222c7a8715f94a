"""``report.html``: a summary with every check's verdict, links to the files, a 3-D view, then the details.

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
from ..mesh_out.preview import Preview
from .labels import SECTIONS, check_rows, fmt, labelled_rows, summary_rows

_FIGURES = [
    ("lattice.png", "The lattice"),
    ("cutaway.png", "Section through the part: skin, lattice and core"),
    ("partitions.png", "Surface coloured by partition"),
    ("flattened.png", "One flattened partition with the grid overlaid"),
    ("mesh.png", "Surface mesh, triangles highlighted"),
    ("offset.png", "Surface and offset meshes"),
    ("histograms.png", "Skew, aspect ratio, side length and offset distance"),
]

#: What each file a run writes holds, in the order the report lists them.
_FILES = [
    ("lattice.step", "the fused lattice, one B-rep solid per piece (STEP AP214)"),
    ("lattice.stl", "watertight triangle mesh for slicers (binary STL)"),
    ("lattice.3mf", "the same mesh as 3MF, with its units"),
    ("lattice_beams.3mf", "nodes, beams and radii (3MF Beam Lattice extension)"),
    ("surface_mesh.obj", "quad-dominant surface mesh"),
    ("offset_mesh.obj", "the outermost offset mesh"),
    ("cells.vtu", "hex and prism cells (VTK)"),
    ("lattice.json", "nodes, struts and radii"),
    ("lattice_beams.inp", "beam model for CalculiX"),
    ("cells.inp", "cell model for CalculiX"),
    ("fem.json", "the compression test's result"),
    ("report.json", "every figure of this page, machine-readable"),
]


def _table(rows: list[tuple], head: tuple | None = None) -> str:
    h = "<thead><tr>" + "".join(f"<th>{html.escape(str(c))}</th>" for c in head) + "</tr></thead>" if head else ""
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table>{h}<tbody>{body}</tbody></table>"


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:,.0f} {unit}" if unit == "B" else f"{n:,.1f} {unit}"
        n /= 1000
    return ""


def _skin_rows(sk: dict, units: str) -> list[tuple]:
    """Readable rows, with units, of a run's skins, volumes and mass."""
    vol = f"{units}³"
    rows = [
        (
            f"{s['name']} (depth {fmt(s['from'])} to {fmt(s['to']) if s['to'] is not None else 'the inside'} {units})",
            f"{fmt(s['volume'])} {vol}",
        )
        for s in sk["slabs"]
    ]
    rows += [
        ("skin volume", f"{fmt(sk['skin_volume'])} {vol}"),
        ("lattice volume (outside the skins)", f"{fmt(sk['lattice_volume'])} {vol}"),
        ("total volume", f"{fmt(sk['total_volume'])} {vol}"),
        ("relative density of the lattice's space", fmt(sk["relative_density"])),
    ]
    if sk.get("mass_g") is not None:
        rows.append((f"mass in {sk['material']}", f"{fmt(sk['mass_g'])} g"))
    if sk.get("part_volume"):
        rows += [("solid part volume", f"{fmt(sk['part_volume'])} {vol}"), ("weight saved", f"{100 * sk['weight_saved']:.1f} %")]
    for k, q in enumerate(sk.get("drain_holes", [])):
        rows.append((f"drain hole {k + 1} (starts at, drilled along -Z)", f"({', '.join(fmt(c) for c in q)}) {units}"))
    return rows


def _details(title: str, body: str, open_: bool = False) -> str:
    return f"<details{' open' if open_ else ''}><summary>{html.escape(title)}</summary>{body}</details>"


def render(report: dict, figures: list[str], files: dict[str, int] | None = None, preview: Preview | None = None) -> str:
    """The page for ``report``.

    Parameters
    ----------
    report : dict
        A run's ``report.json``.
    figures : list of str
        PNG names beside the page.
    files : dict of str to int
        Output files beside the page and their sizes in bytes.
    preview : Preview or None
        The mesh the 3-D view draws; None leaves the view out.
    """
    from .viewer import view_html

    cfg = report.get("config", {})
    units = cfg.get("units", "mm")
    run = report.get("run", {})
    title = f"Lattice on {run['input']}" if run.get("input") else "cqcell lattice"
    meta = " · ".join(x for x in (f"cqcell {run.get('cqcell', '')}".strip(), run.get("date", ""), f"units: {units}") if x)
    parts = [f"<header><h1>{html.escape(title)}</h1><p class='meta'>{html.escape(meta)}</p></header>"]

    checks = check_rows(report)
    failed = [c for c in checks if not c[1]]
    verdict = "every check passed" if checks and not failed else f"{len(failed)} of {len(checks)} checks failed"
    items = "".join(
        f"<li class='{'pass' if ok else 'fail'}'><span class='mark'>{'✓' if ok else '✗'}</span> {html.escape(name)}"
        f"<span class='why'>{html.escape(why)}</span></li>"
        for name, ok, why in checks
    )
    cards = "".join(
        f"<div class='card'><div class='k'>{html.escape(k)}</div><div class='v'>{html.escape(v)}</div></div>"
        for k, v in summary_rows(report)
    )
    parts.append(
        f"<section class='summary'><div class='cards'>{cards}</div>"
        f"<h2 class='{'pass' if not failed else 'fail'}'>Checks: {verdict}</h2><ul class='checks'>{items}</ul></section>"
    )
    if files:
        rows = "".join(
            f"<li><a href='{html.escape(name)}' download>{html.escape(name)}</a> <span class='size'>{_size(size)}</span>"
            f"<span class='why'>{html.escape(what)}</span></li>"
            for name, what in _FILES + [(n, "") for n in sorted(files) if n not in dict(_FILES)]
            for size in [files.get(name)]
            if size is not None
        )
        parts.append(f"<section><h2>Files</h2><ul class='files'>{rows}</ul></section>")
    if preview is not None and preview.triangles:
        parts.append(f"<section><h2>3-D view</h2>{view_html(preview)}</section>")
    figs = [(n, c) for n, c in _FIGURES if n in figures]
    if figs:
        tiles = "".join(
            f'<figure><a href="{n}"><img src="{n}" alt="{html.escape(c)}" loading="lazy"></a><figcaption>{html.escape(c)}</figcaption></figure>'
            for n, c in figs
        )
        parts.append(f"<section><h2>Figures</h2><div class='figures'>{tiles}</div></section>")
    sk = report.get("skins")
    if sk:
        parts.append(_details("Skins, volumes and mass", _table(_skin_rows(sk, units), ("quantity", "value")), True))
    for key, title_ in SECTIONS:
        rows = labelled_rows(report, key)
        if rows:
            parts.append(_details(title_, _table(rows, ("quantity", "value"))))
    style = (
        "body{font-family:system-ui,sans-serif;max-width:1100px;margin:0 auto;padding:1em;color:#222;line-height:1.4}"
        "header h1{margin:0.2em 0}.meta{color:#666;margin:0}"
        ".cards{display:grid;grid-template-columns:repeat(auto-fill,minmax(160px,1fr));gap:8px;margin:1em 0}"
        ".card{background:#f4f5f7;border-radius:6px;padding:8px 10px}.card .k{color:#666;font-size:0.85em}.card .v{font-size:1.2em;font-weight:600}"
        "h2.pass{color:#1a7f37}h2.fail{color:#b42318}ul.checks,ul.files{list-style:none;padding:0}"
        "ul.checks li,ul.files li{padding:2px 0}.mark{display:inline-block;width:1.2em;font-weight:700}"
        "li.pass .mark{color:#1a7f37}li.fail .mark{color:#b42318}.why,.size{color:#666;margin-left:0.6em;font-size:0.9em}"
        ".figures{display:grid;grid-template-columns:repeat(auto-fill,minmax(320px,1fr));gap:10px}"
        "figure{margin:0}img{max-width:100%;border:1px solid #ddd}figcaption{color:#555;font-size:0.9em}"
        ".caption{color:#666;font-size:0.85em;margin:2px 0}"
        "details{border-top:1px solid #ddd;padding:6px 0}summary{cursor:pointer;font-weight:600;font-size:1.1em}"
        "table{border-collapse:collapse;margin:0.5em 0 1em}td,th{border:1px solid #ccc;padding:3px 8px;text-align:left}"
        "th{background:#eee}td:last-child{font-variant-numeric:tabular-nums}"
    )
    return (
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>{html.escape(title)} · cqcell report</title><style>{style}</style></head><body>{''.join(parts)}</body></html>\n"
    )


def write_report(out_dir, report: dict | None = None, preview: Preview | None = None) -> Path:
    """Write ``report.html`` into ``out_dir``, linking the files and figures found there."""
    out = Path(out_dir)
    if report is None:
        report = json.loads((out / "report.json").read_text())
    figures = sorted(p.name for p in out.glob("*.png"))
    files = {
        p.name: p.stat().st_size for p in out.iterdir() if p.is_file() and not p.name.startswith(".") and p.suffix not in (".png", ".html")
    }
    path = out / "report.html"
    atomic_bytes(path, render(report, figures, files, preview).encode())
    return path


def saved_preview(out: Path, report: dict) -> Preview | None:
    """The 3-D view's mesh rebuilt from a run's ``lattice.json`` (skins are not saved there)."""
    from ..mesh_out.preview import lattice_preview
    from ..truss.layout import lattice_layout

    if not (out / "lattice.json").exists():
        return None
    lat = json.loads((out / "lattice.json").read_text())
    nodes = np.array(lat["nodes"], float).reshape(-1, 3)
    struts = np.array(lat["struts"], np.int64).reshape(-1, 2)
    if not len(struts):
        return None
    ends = np.array(lat["radii_ends"], float).reshape(-1, 2)
    cfg = report.get("config", {})
    radius = (
        lattice_layout(nodes, struts, ends, True, float(cfg.get("node_scale", 1.0))).R if cfg.get("nodes", "sphere") == "sphere" else None
    )
    return lattice_preview(nodes, struts, ends, radius, units=cfg.get("units", "mm"))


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
    written.append(write_report(out, report, saved_preview(out, report)))
    return written
