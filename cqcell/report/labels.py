"""Readable labels, units and verdicts for the values of ``report.json``.

The report page shows no raw key: each value gets a label and its unit here.
A key without an entry is shown with its underscores as spaces, so that a new
figure still appears, if less politely.
"""

from __future__ import annotations

#: Unit kinds: L length, A area, V volume, s seconds, deg degrees, pct a fraction shown in %, MB, N newtons, N/L stiffness.
_KINDS = {"L": "{u}", "A": "{u}²", "V": "{u}³", "s": "s", "deg": "°", "MB": "MB", "N": "N", "N/L": "N/{u}", "MPa": "MPa", "g": "g"}

LABELS: dict[str, tuple[str, str | None]] = {
    # config
    "config.cell_size": ("cell size", "L"),
    "config.offset": ("layer thickness (offset)", "L"),
    "config.layers": ("cell layers", None),
    "config.cell": ("unit cell", None),
    "config.strut_diameter": ("strut diameter", "L"),
    "config.sample_length": ("sample length", "L"),
    "config.angle_criterion": ("partition angle criterion (cosine)", None),
    "config.weld_tolerance": ("weld tolerance", "L"),
    "config.node_scale": ("node sphere scale", None),
    "config.segments": ("mesh segments per strut", None),
    "config.skin": ("skin", "L"),
    "config.inner_skin": ("inner skin", "L"),
    "config.drain_holes": ("drain hole diameter", "L"),
    "config.youngs_modulus": ("Young's modulus", "MPa"),
    # input
    "input.triangles": ("input triangles", None),
    "input.vertices": ("input vertices", None),
    "input.area": ("surface area", "A"),
    "input.boundary_loops": ("boundary loops", None),
    "input.convex_edges": ("convex feature edges", None),
    "input.concave_edges": ("concave feature edges", None),
    "input.bodies_skipped": ("bodies left out", None),
    # lattice
    "lattice.cell": ("unit cell", None),
    "lattice.nodes": ("nodes", None),
    "lattice.struts": ("struts", None),
    "lattice.strut_diameter.min": ("strut diameter, smallest", "L"),
    "lattice.strut_diameter.max": ("strut diameter, largest", "L"),
    "lattice.strut_diameter.nominal": ("strut diameter, nominal", "L"),
    "lattice.largest_sensible_diameter": ("largest diameter before struts crowd", "L"),
    "lattice.elements_left_out_crowded": ("cells left out (too crowded for the diameter)", None),
    "lattice.shortest_strut": ("shortest strut", "L"),
    "lattice.struts_shorter_than_diameter": ("struts shorter than their diameter", None),
    "lattice.checks.components": ("connected components", None),
    "lattice.checks.shortest_strut": ("shortest strut", "L"),
    "lattice.checks.dangling_inside": ("dangling nodes inside", None),
    "lattice.checks.dangling_on_boundary": ("dangling nodes on the boundary", None),
    "lattice.checks.crossing_pairs": ("crossing strut pairs", None),
    "lattice.checks.dropped_zero_length": ("zero-length struts dropped", None),
    "lattice.cell_volume": ("volume of the cells", "V"),
    "lattice.strut_volume_estimate": ("strut volume, estimated", "V"),
    "lattice.relative_density_estimate": ("relative density, estimated", "pct"),
    "lattice.relative_density_measured": ("relative density, measured on the mesh", "pct"),
    "lattice.nodes_moved_into_skins": ("nodes moved into the skins", None),
    "lattice.nodes_grown_to_part_holes": ("node spheres grown to part their strut holes", None),
    "lattice.pieces": ("separate pieces", None),
    # brep
    "brep.volume": ("solid volume", "V"),
    "brep.hubs": ("boolean hubs", None),
    "brep.direct_nodes": ("nodes built directly", None),
    "brep.seconds_hubs": ("time in boolean hubs", "s"),
    "brep.seconds_glue": ("time gluing", "s"),
    "brep.seconds_direct": ("time building direct nodes", "s"),
    "brep.hub_task_seconds": ("hub task times", "s"),
    "brep.glue_mode": ("glue mode", None),
    "brep.cavities_filled": ("enclosed voids filled", None),
    "brep.relative_density": ("relative density", "pct"),
    "brep.stl_volume_over_step": ("STL volume / STEP volume", None),
    "brep.step_reimport.solids": ("STEP re-import: solids", None),
    "brep.step_reimport.valid": ("STEP re-import: valid", None),
    "brep.step_reimport.volume": ("STEP re-import: volume", "V"),
    "brep.step_reimport.ok": ("STEP re-import: passed", None),
    "brep.step_reimport.parameter_curves": ("STEP written with parameter curves", None),
    # stl
    "stl.watertight": ("watertight", None),
    "stl.winding_consistent": ("consistent winding", None),
    "stl.bodies": ("shells", None),
    "stl.expected_bodies": ("shells expected", None),
    "stl.volume": ("enclosed volume", "V"),
    "stl.degenerate": ("degenerate triangles", None),
    "stl.open_edges": ("open edges", None),
    "stl.overused_edges": ("edges used by more than two triangles", None),
    "stl.cavities": ("enclosed voids", None),
    "stl.ok": ("all mesh checks passed", None),
    "stl.triangles": ("triangles", None),
    "stl.method": ("how the mesh was built", None),
    "stl.clean_nodes": ("nodes meshed directly", None),
    "stl.union_hubs": ("nodes united with manifold3d", None),
    "stl.side_share": ("share of hulls and unions built by the side process", None),
    "stl.struts_merged_into_hubs": ("struts merged into hubs", None),
    "stl.struts_overlapping_a_neighbour": ("struts overlapping a neighbour along their whole length", None),
    "stl.cavities_filled": ("enclosed voids filled", None),
    "stl.largest_cavity": ("largest void filled", "L"),
    # cells
    "cells.hexes": ("hexahedra", None),
    "cells.wedges": ("prisms", None),
    "cells.non_positive_jacobians": ("cells with a non-positive Jacobian", None),
    # fem
    "fem.reaction_force": ("reaction force", "N"),
    "fem.displacement": ("imposed displacement", "L"),
    "fem.stiffness": ("stiffness", "N/L"),
    "fem.max_von_mises": ("largest von Mises stress", "MPa"),
    "fem.support": ("support", None),
    "fem.inner_nodes": ("supported nodes", None),
    "fem.outer_nodes": ("loaded nodes", None),
}

#: Timing keys of ``timings_s`` and their labels.
STAGES = {
    "read": "read the input",
    "sample": "sample the surface",
    "mesh": "mesh the surface",
    "offset": "offset",
    "cells": "build cells",
    "graph": "build the truss graph",
    "skins": "plan the skins",
    "brep": "B-rep solid",
    "brep_skins": "B-rep skins",
    "write_step": "write STEP",
    "stl": "STL mesh",
    "stl_wait": "wait for the STL mesh",
    "stl_skins": "STL skins",
    "stl_trim_attempt": "trimmed STL, given up",
    "trim": "plan the trim cuts",
    "write_stl": "write STL",
    "write_3mf": "write 3MF",
    "write_beams": "write beam 3MF",
    "fem": "finite elements",
    "figures": "figures",
    "check_step_wait": "wait for the STEP check",
    "check_step": "STEP check",
}

#: Sections shown under the summary, in order.
SECTIONS = [
    ("mesh", "Surface mesh quality (thesis Table 4-4)"),
    ("offset", "Offset quality (thesis Table 4-5)"),
    ("lattice", "Lattice"),
    ("brep", "B-rep solid"),
    ("stl", "STL mesh"),
    ("cells", "Cells"),
    ("fem", "Finite elements"),
    ("bodies", "Bodies"),
    ("input", "Input"),
    ("timings_s", "Stage timings"),
    ("memory_peak_mb", "Peak memory"),
    ("config", "Parameters"),
]


def fmt(v, digits: int = 4, noise_is_zero: bool = True) -> str:
    """A number as the report shows it: ``digits`` significant digits, rounding noise as 0."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        # In statistics, rounding noise (a skew of 3e-14 degrees) reads as zero; parameters are shown as given.
        return "0" if noise_is_zero and abs(v) < 1e-9 else f"{v:.{digits}g}"
    if isinstance(v, int):
        return f"{v:,}"
    return "none" if v is None else str(v)


def _value(v, kind: str | None, units: str) -> str:
    if kind == "pct" and isinstance(v, float):
        return f"{100 * v:.2f} %"
    if isinstance(v, list):
        return f"{len(v)} values, sum {fmt(float(sum(v)))} {_KINDS.get(kind, '').format(u=units)}".rstrip() if v else "none"
    unit = _KINDS.get(kind, "").format(u=units) if kind else ""
    text = fmt(v)
    return f"{text} {unit}" if unit and isinstance(v, (int, float)) and not isinstance(v, bool) else text


def _flat(prefix: str, d: dict):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _flat(f"{prefix}.{k}", v)
        else:
            yield f"{prefix}.{k}", v


def _label(key: str) -> tuple[str, str | None]:
    if key in LABELS:
        return LABELS[key]
    return key.rsplit(".", 1)[-1].replace("_", " "), None


def _mesh_rows(mesh: dict, cfg: dict, u: str) -> list[tuple[str, str]]:
    rows = [("quads", fmt(mesh["quads"])), ("triangles", fmt(mesh["tris"])), ("triangles, share", f"{mesh['percent_tris']:.1f} %")]
    for title, key, unit in (("quad skew", "skew_deg", "°"), ("quad aspect ratio", "aspect_ratio", ""), ("quad side", "side", u)):
        for stat in ("min", "max", "mean", "std"):
            rows.append((f"{title}, {stat}", f"{fmt(mesh[key][stat])} {unit}".rstrip()))
    rows.append(("desired side", f"{fmt(cfg.get('cell_size'))} {u}"))
    rows.append(("coverage (mesh / surface area)", f"{100 * mesh['coverage']:.2f} %"))
    rows.append(("partitions", fmt(mesh["partitions"])))
    if "max_surface_to_mesh" in mesh:
        rows.append(("largest distance from the surface to the mesh", f"{fmt(mesh['max_surface_to_mesh'])} {u}"))
    rows += [(f"conformity: {k.replace('_', ' ')}", fmt(v)) for k, v in mesh["conformity"].items()]
    return rows


def _offset_rows(off: dict, u: str) -> list[tuple[str, str]]:
    rows = []
    for layer in off["layers"]:
        cd, sd = layer["corner_distance"], layer["surface_distance"]
        rows += [
            (f"layer {layer['layer'] + 1}: desired offset", f"{fmt(layer['desired'])} {u}"),
            ("offset, smallest (corner to corner)", f"{fmt(cd['min'], 6)} {u}"),
            ("offset, largest", f"{fmt(cd['max'], 6)} {u}"),
            ("offset, mean", f"{fmt(cd['mean'], 6)} {u}"),
            ("offset, standard deviation", f"{fmt(cd['std'], 3)} {u}"),
            ("nearest node to the surface", f"{fmt(sd['min'], 6)} {u}"),
        ]
    rows.append((f"offset time ({off.get('method', '')})", f"{off.get('seconds', 0):.3f} s"))
    th = off.get("thinning")
    if th:
        rows += [
            ("layer thickness, smallest", f"{fmt(th['thickness_min'])} {u}"),
            ("layer thickness, 5th percentile", f"{fmt(th['thickness_p5'])} {u}"),
            ("layer thickness, median", f"{fmt(th['thickness_median'])} {u}"),
            ("elements thinned where the exact offset folds", fmt(th["thinned_elements"])),
            ("elements left out (too thin for a cell)", fmt(th["elements_left_out"])),
        ]
    return rows


def labelled_rows(report: dict, key: str) -> list[tuple[str, str]]:
    """(label, value with unit) rows of one section of ``report``; [] when the run has none."""
    sec = report.get(key)
    cfg = report.get("config", {})
    u = cfg.get("units", "mm")
    if not sec:
        return []
    if key == "mesh":
        return _mesh_rows(sec, cfg, u)
    if key == "offset":
        return _offset_rows(sec, u)
    if key == "timings_s":
        return [(STAGES.get(k, k.replace("_", " ")), f"{v:.2f} s") for k, v in sec.items()]
    if key == "memory_peak_mb":
        return [("main process", f"{sec['main']:,.0f} MB")] + [(f"worker {a}", f"{v:,.0f} MB") for a, v in sec.get("workers", {}).items()]
    if key == "bodies":
        out = []
        for b in sec:
            kind = "closed part" if b["closed"] else "open surface"
            out += [
                (f"body {b['index'] + 1}", f"{kind}; {b['side_rule']}"),
                (f"body {b['index'] + 1}: triangles", fmt(b["triangles"])),
                (f"body {b['index'] + 1}: area", f"{fmt(b['area'])} {u}²"),
            ]
            if b["closed"]:
                out.append((f"body {b['index'] + 1}: part volume", f"{fmt(b['part_volume'])} {u}³"))
        return out
    rows = []
    for k, v in _flat(key, sec):
        if k == "input.bbox" or k.startswith("input.repairs.") and not v:
            continue
        label, kind = _label(k)
        rows.append(
            (
                label,
                _value(v, kind, u)
                if not (k.startswith("config.") and isinstance(v, float))
                else f"{fmt(v, 6, False)} {_KINDS.get(kind, '').format(u=u)}".rstrip(),
            )
        )
    return rows


def check_rows(report: dict) -> list[tuple[str, bool, str]]:
    """(check, passed, the figure behind it) for every check the run made."""
    out = []
    mesh = report.get("mesh")
    if mesh:
        bad = sum(int(v) for v in mesh["conformity"].values())
        out.append(("surface mesh is conforming", bad == 0, f"{bad} non-conforming edges or elements"))
    cells = report.get("cells")
    if cells:
        n = cells.get("non_positive_jacobians", 0)
        out.append(("every cell is valid (positive Jacobian)", n == 0, f"{n} inverted"))
    lat = report.get("lattice", {}).get("checks")
    if lat:
        want = report["lattice"].get("pieces", 1)
        out.append(("lattice has no stray pieces", lat["components"] <= want, f"{lat['components']} component(s), {want} expected"))
        out.append(("no struts cross", lat["crossing_pairs"] == 0, f"{lat['crossing_pairs']} crossing pair(s)"))
    brep = report.get("brep", {})
    chk = brep.get("step_reimport")
    if chk:
        out.append(
            (
                "STEP re-imports as valid solid(s) of the same volume",
                bool(chk["ok"]),
                f"{chk['solids']} solid(s), valid: {fmt(chk['valid'])}, volume {fmt(chk['volume'])}",
            )
        )
    stl = report.get("stl")
    if stl:
        out.append(
            (
                "STL is watertight, consistently wound, with no degenerate triangles",
                bool(stl["watertight"] and stl["winding_consistent"] and not stl["degenerate"]),
                f"{stl['open_edges']} open and {stl['overused_edges']} over-used edges",
            )
        )
        out.append(("STL has the expected shells", stl["bodies"] == stl["expected_bodies"], f"{stl['bodies']} of {stl['expected_bodies']}"))
        out.append(("no trapped voids (powder or resin escapes)", stl["cavities"] == 0, f"{stl['cavities']} enclosed void(s)"))
    beams = report.get("beams_3mf")
    if beams:
        out.append(
            (
                "beam 3MF reads back with every beam and radius (lib3mf)",
                bool(beams["reads_back"]),
                f"{beams['beams']:,} beams, {beams['balls']:,} balls",
            )
        )
    if "stl_volume_over_step" in brep:
        r = brep["stl_volume_over_step"]
        out.append(("STL and STEP volumes agree within 1 %", abs(r - 1) <= 0.01, f"ratio {r:.4f}"))
    return out


def summary_rows(report: dict) -> list[tuple[str, str]]:
    """The summary's headline figures: cell, sizes, counts, density, mass."""
    cfg = report.get("config", {})
    u = cfg.get("units", "mm")
    lat = report.get("lattice", {})
    rows = [("unit cell", str(cfg.get("cell", ""))), ("cell size", f"{fmt(cfg.get('cell_size'))} {u}")]
    layers = int(cfg.get("layers") or 1)
    rows.append(("layer", f"{fmt(cfg.get('offset'))} {u}" + (f" × {layers}" if layers > 1 else "")))
    d = lat.get("strut_diameter", {})
    if d:
        rows.append(("strut diameter", f"{fmt(d['min'])} {u}" if d["min"] == d["max"] else f"{fmt(d['min'])}–{fmt(d['max'])} {u}"))
    for key, label in (("struts", "struts"), ("nodes", "nodes")):
        if key in lat:
            rows.append((label, fmt(lat[key])))
    sk = report.get("skins")
    density = sk["relative_density"] if sk else report.get("brep", {}).get("relative_density", lat.get("relative_density_measured"))
    if density is not None:
        rows.append(("relative density", f"{100 * density:.1f} %"))
    volume = sk["total_volume"] if sk else report.get("brep", {}).get("volume", report.get("stl", {}).get("volume"))
    if volume is not None:
        rows.append(("volume", f"{fmt(volume)} {u}³"))
    mass = report.get("mass_g")
    if mass is not None:
        rows.append((f"mass in {cfg.get('material', '')}", f"{fmt(mass)} g"))
    if sk and sk.get("weight_saved") is not None:
        rows.append(("weight saved", f"{100 * sk['weight_saved']:.1f} %"))
    seconds = report.get("run", {}).get("seconds")
    if seconds is not None:
        rows.append(("run time", f"{seconds:.1f} s"))
    return rows
