"""Command line: ``cqcell run|mesh|sweep|examples|demo|cells``.

Exit status 0 on success, 2 on bad input or usage (one ``error:`` line on
stderr, no traceback), 1 on an internal failure, 130 when interrupted.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import numpy as np

from . import __version__
from .config import BoundaryMatching, Config, Core, Flattening, Mesher, NodeMode, OffsetMethod, Side, Units, load_toml
from .diagnostics import progress_bar
from .errors import CqcellError, InputError

log = logging.getLogger("cqcell")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, as for every bad input
        raise _UsageError(f"{message} (see '{self.prog} --help')")


class _UsageError(Exception):
    pass


def _add_job_args(p: argparse.ArgumentParser, sweep: bool = False) -> None:
    p.add_argument(
        "surface",
        help="input surface or part: STL, OBJ, PLY, OFF, 3MF, GLB/glTF, STEP, IGES or BREP; "
        "closed parts get the layer inside, open surfaces along their normals",
    )
    g = p.add_argument_group("surface mesh")
    if sweep:
        g.add_argument(
            "--cell-size", metavar="L[,L...]", help="cell sizes to sweep, a comma list or start:stop:count, model units (required)"
        )
    else:
        g.add_argument("--cell-size", type=float, metavar="L", help="target element side length, in model units (required)")
    g.add_argument(
        "--angle-criterion",
        type=float,
        metavar="RAD",
        help="largest angle between a face normal and its partition's seed normal, radians (default 0.87)",
    )
    s = g.add_mutually_exclusive_group()
    s.add_argument("--sample-length", type=float, metavar="S", help="sampling increment, model units (default a third of the cell size)")
    s.add_argument("--sampling-criterion", type=float, metavar="N", help="sample at the largest bounding-box extent divided by N instead")
    g.add_argument(
        "--flattening", choices=[e.value for e in Flattening], help="partition flattening: lscm (default), arap or the thesis's unfold"
    )
    g.add_argument(
        "--mesher",
        choices=[e.value for e in Mesher],
        help="fill partitions by grid squares and band triangles (grid), four-sided ones as structured patches (patches), "
        "or both, keeping the better mesh (auto, default)",
    )
    g.add_argument(
        "--boundary-matching",
        choices=[e.value for e in BoundaryMatching],
        help="join partitions by boundary nodes shared by both sides (shared, default) or by the thesis's matching of each side's points (thesis)",
    )
    g.add_argument(
        "--snap-to-samples",
        action="store_true",
        default=None,
        help="move grid nodes to their nearest sample as the thesis does (default off)",
    )
    g.add_argument(
        "--weld-tolerance", type=float, metavar="TOL", help="vertex weld distance relative to the bounding-box diagonal (default 1e-7)"
    )
    o = p.add_argument_group("offset and cells")
    o.add_argument("--offset", type=float, metavar="D", help="layer thickness D, model units (required)")
    o.add_argument("--offset-method", choices=[e.value for e in OffsetMethod], help="fast per-vertex (default) or the point-cloud method")
    o.add_argument("--layers", type=int, metavar="N", help="number of cell layers, each D thick (default 1)")
    o.add_argument(
        "--flip", action="store_true", default=None, help="open surfaces: offset against the file's normals instead of along them"
    )
    o.add_argument(
        "--side",
        choices=[e.value for e in Side],
        help="closed parts: the layer inside the material (auto, the default, and in) or outside it (out)",
    )
    o.add_argument(
        "--strict-offset",
        action="store_true",
        default=None,
        help="stop where the exact offset would fold, instead of thinning the layer there",
    )
    sel = p.add_argument_group("input selection")
    sel.add_argument(
        "--bodies", metavar="WHICH", help="all (default), largest, or body indices such as 0,2 (largest first) of a file with several"
    )
    sel.add_argument(
        "--faces",
        metavar="SELECTOR",
        help="lattice only part of the surface: a CadQuery selector on STEP/IGES/BREP ('>Z', '%%CYLINDER', 'not <Z'), "
        "or normal:X,Y,Z:DEG on a mesh (faces within DEG degrees of that direction)",
    )
    o.add_argument("--max-cells", type=int, metavar="N", help="refuse jobs estimated above N cells (default 100000)")
    lt = p.add_argument_group("lattice")
    if sweep:
        lt.add_argument(
            "--cell", metavar="NAME[,NAME...]", help="unit cells to sweep, a comma list (default thesis; 'cqcell cells' lists them)"
        )
    else:
        lt.add_argument("--cell", metavar="NAME", help="unit cell template (default thesis; 'cqcell cells' lists them)")
    lt.add_argument("--templates", metavar="DIR", help="extra folder of template .toml files")
    if sweep:
        lt.add_argument(
            "--strut-diameter", required=True, metavar="A:B:N", help="diameters to sweep, start:stop:count or a comma list, model units"
        )
    else:
        lt.add_argument("--strut-diameter", type=float, metavar="d", help="strut diameter, model units (default 12%% of the cell size)")
        lt.add_argument(
            "--strut-grading",
            metavar="SPEC",
            help="graded diameter: linear:D_IN:D_OUT, layers:D1,D2,... or an expression of x, y, z, h such as '0.01 + 0.005*h'",
        )
        lt.add_argument("--target-density", type=float, metavar="RHO", help="solve for the diameter giving this relative density (0-1)")
    lt.add_argument("--nodes", choices=[e.value for e in NodeMode], help="spheres at nodes (default sphere) or none")
    lt.add_argument("--node-scale", type=float, metavar="K", help="smallest node sphere radius over the largest strut radius (default 1.3)")
    sk = p.add_argument_group("skins")
    sk.add_argument("--skin", type=float, metavar="T", help="solid skin T thick on the surface side; a closed part's own outer skin")
    sk.add_argument("--inner-skin", type=float, metavar="T", help="skin on the far side of the layer (a sandwich panel)")
    sk.add_argument("--core", choices=[e.value for e in Core], help="closed part with --skin: keep the inside solid (default) or hollow")
    sk.add_argument(
        "--drain-holes", type=float, metavar="D", help="closed part with --skin: drill holes of diameter D at the lowest points"
    )
    sk.add_argument("--drain-count", type=int, metavar="N", help="how many drain holes (default 2)")
    sk.add_argument(
        "--skin-time-limit",
        type=float,
        metavar="S",
        help="seconds the CAD kernel may take to join the lattice with its skins (default 10 times the lattice's B-rep, at least 120)",
    )
    out = p.add_argument_group("output")
    out.add_argument("--out", required=True, metavar="DIR", help="output folder (created; files appear only when the run succeeds)")
    out.add_argument("--units", choices=[e.value for e in Units], help="length unit written to STEP and 3MF (default mm)")
    out.add_argument("--stl-only", action="store_true", default=None, help="skip the B-rep: STL and 3MF only")
    out.add_argument(
        "--trim",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="cut node spheres and strut ends back to the layer (surface, outer offset, open edges) so that nothing "
        "stands out of it (default: on for closed parts and with skins, off on open surfaces)",
    )
    out.add_argument(
        "--3mf-beams",
        dest="beams_3mf",
        action="store_true",
        default=None,
        help="also write lattice_beams.3mf: nodes, beams and radii (3MF Beam Lattice extension, for nTop and Netfabb; not PrusaSlicer)",
    )
    out.add_argument(
        "--figures",
        choices=["png", "none"],
        default="png",
        help="PNG figures in --out (png, default) or none; report.html is written either way",
    )
    out.add_argument("--segments", type=int, metavar="N", help="sides of each strut polygon in the STL (default 24)")
    out.add_argument("--workers", type=int, metavar="N", help="worker processes of the embedded dask cluster (default one per core)")
    out.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run tasks on this dask scheduler, e.g. tcp://host:8786 (default $CQCELL_SCHEDULER, else embedded)",
    )
    fe = p.add_argument_group("finite elements")
    fe.add_argument("--fem", action="store_true", default=None, help="write lattice_beams.inp (beams) and cells.inp (C3D8/C3D6)")
    fe.add_argument("--solve", action="store_true", default=None, help="with --fem: run CalculiX ccx and write fem.json")
    fe.add_argument("--material", metavar="NAME", help="ti6al4v (default), 316l, alsi10mg, in718, pa12 or resin")
    fe.add_argument("--youngs-modulus", type=float, metavar="E", help="Young's modulus in MPa (with --poisson, instead of --material)")
    fe.add_argument("--poisson", type=float, metavar="NU", help="Poisson's ratio")
    fe.add_argument(
        "--fem-support",
        choices=["clamped", "sliding"],
        help="inner nodes clamped (default: a layer bonded to its part) or sliding (frictionless platens, free sideways)",
    )
    p.add_argument("--config", metavar="FILE.toml", help="read parameters from a TOML file; flags override it")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing on success (errors and warnings still go to stderr)")
    p.add_argument("-v", "--verbose", action="store_true", help="log each stage on stderr")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="cqcell", description="Conformal truss lattices on surfaces and parts, as fused STEP solids and a watertight STL.")
    p.add_argument("--version", action="version", version=f"cqcell {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    _add_job_args(sub.add_parser("run", help="the whole pipeline: mesh, offset, cells, lattice, STEP and STL"))
    _add_job_args(sub.add_parser("mesh", help="stop after the surface mesh, offset and cells"))
    _add_job_args(sub.add_parser("sweep", help="one mesh and graph, a STEP and STL per strut diameter"), sweep=True)
    e = sub.add_parser("examples", help="write the eight thesis example surfaces as STL")
    e.add_argument("--out", required=True, metavar="DIR", help="output folder")
    d = sub.add_parser("demo", help="the thesis half cylinder (25.4 mm radius) as a printable lattice into out/demo")
    d.add_argument("--out", default="out/demo", metavar="DIR", help="output folder (default out/demo)")
    d.add_argument(
        "--full", action="store_true", help="the thesis's own inputs (half cylinder: element side 2.16 mm, ~14,000 struts; minutes)"
    )
    d.add_argument(
        "--shape",
        choices=sorted(_DEMOS),
        default="half_cylinder",
        help="the thesis surface: half_cylinder (example 2, default) or hemisphere (example 5), at 25.4 mm radius",
    )
    d.add_argument("--stl-only", action="store_true", help="skip the B-rep")
    d.add_argument("--figures", choices=["png", "none"], default="png", help="PNG figures (png, default) or none")
    r = sub.add_parser("report", help="rebuild report.html (and the figures the saved files allow) in a run's folder")
    r.add_argument("dir", metavar="DIR", help="the --out folder of a cqcell run")
    c = sub.add_parser("cells", help="list the unit-cell templates")
    c.add_argument("--templates", metavar="DIR", help="extra folder of template .toml files")
    return p


_FLAG_TO_FIELD = {
    "cell_size": "cell_size",
    "offset": "offset",
    "angle_criterion": "angle_criterion",
    "sample_length": "sample_length",
    "sampling_criterion": "sampling_criterion",
    "layers": "layers",
    "flip": "flip",
    "side": "side",
    "strict_offset": "strict_offset",
    "bodies": "bodies",
    "faces": "faces",
    "cell": "cell",
    "strut_diameter": "strut_diameter",
    "strut_grading": "strut_grading",
    "target_density": "target_density",
    "offset_method": "offset_method",
    "flattening": "flattening",
    "snap_to_samples": "snap_to_samples",
    "boundary_matching": "boundary_matching",
    "mesher": "mesher",
    "weld_tolerance": "weld_tolerance",
    "nodes": "nodes",
    "node_scale": "node_scale",
    "units": "units",
    "templates": "templates",
    "max_cells": "max_cells",
    "stl_only": "stl_only",
    "beams_3mf": "beams_3mf",
    "trim": "trim",
    "segments": "segments",
    "workers": "workers",
    "scheduler": "scheduler",
    "fem": "fem",
    "solve": "solve",
    "material": "material",
    "youngs_modulus": "youngs_modulus",
    "poisson": "poisson",
    "fem_support": "fem_support",
    "skin": "skin",
    "inner_skin": "inner_skin",
    "core": "core",
    "drain_holes": "drain_holes",
    "drain_count": "drain_count",
    "skin_time_limit": "skin_time_limit",
}


def config_from_args(args: argparse.Namespace, skip: tuple[str, ...] = ()) -> Config:
    values: dict = {}
    if getattr(args, "config", None):
        values.update(load_toml(args.config))
    for flag, fieldname in _FLAG_TO_FIELD.items():
        if flag in skip:
            continue
        v = getattr(args, flag, None)
        if v is not None:
            values[fieldname] = v
    for req, flag in (("cell_size", "--cell-size"), ("offset", "--offset")):
        if req not in values:
            raise InputError(f"{flag} is required (on the command line or in --config)")
    try:
        return Config(**values)
    except TypeError as exc:
        raise InputError(f"bad parameter: {exc}") from None


def parse_sweep(text: str, flag: str = "--strut-diameter") -> list[float]:
    """``a:b:n`` (n values from a to b) or ``v1,v2,...``, every value positive."""
    try:
        if ":" in text:
            a, b, n = text.split(":")
            values = np.linspace(float(a), float(b), int(n)).tolist()
        else:
            values = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"{flag} '{text}': write start:stop:count (e.g. 0.5:1.5:5) or a comma list") from None
    if not values or any(not v > 0 for v in values):
        raise InputError(f"{flag} '{text}': every value must be positive")
    return values


def _setup_logging(verbose: bool) -> None:
    root = logging.getLogger("cqcell")
    root.handlers[:] = []
    h = logging.StreamHandler(sys.stderr)
    h.setFormatter(_Formatter())
    root.addHandler(h)
    root.setLevel(logging.INFO if verbose else logging.WARNING)


class _Formatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        msg = record.getMessage()
        if record.levelno >= logging.WARNING:
            return f"warning: {msg}"
        return f"cqcell: {msg}"


def _progress():
    """A tqdm bar for the B-rep nodes and hubs on a terminal; silent otherwise."""
    return progress_bar(sys.stderr.isatty(), file=sys.stderr)


def _print_summary(res, quiet: bool) -> None:
    if quiet:
        return
    from .report.stats import table_4_4

    for b in res.report.get("bodies", []):
        print(f"body {b['index']}: {b['side_rule']}")
    print(table_4_4(res.report["mesh"], res.config.cell_size))
    off = res.report["offset"]["layers"][0]
    print(
        f"offset D {off['desired']:g}: corner distance mean {off['corner_distance']['mean']:.6g} "
        f"(min {off['corner_distance']['min']:.6g}, max {off['corner_distance']['max']:.6g}); "
        f"nearest to surface {off['surface_distance']['min']:.6g}"
    )
    th = res.report["offset"].get("thinning")
    if th and th["thinned_elements"]:
        print(
            f"layer thinned where the exact offset folds: {th['thinned_elements']} element(s); thickness min "
            f"{th['thickness_min']:.4g}, 5th percentile {th['thickness_p5']:.4g}, median {th['thickness_median']:.4g}"
            + (f"; {th['elements_left_out']} left out" if th["elements_left_out"] else "")
        )
    if "lattice" in res.report:
        lt = res.report["lattice"]
        print(
            f"lattice '{lt['cell']}': {lt['nodes']} nodes, {lt['struts']} struts, relative density "
            f"{lt.get('relative_density_measured', lt['relative_density_estimate']):.4f}"
        )
    for name in sorted(res.files):
        print(f"wrote {res.files[name]}")


def _cmd_job(args, until) -> int:
    from .pipeline import run

    cfg = config_from_args(args)
    res = run(args.surface, cfg, args.out, until=until, progress=_progress(), figures=args.figures == "png")
    _print_summary(res, args.quiet)
    return 0


def _cmd_sweep(args) -> int:
    from .study import grid, sweep_to_folder

    diameters = parse_sweep(args.strut_diameter)
    sizes = parse_sweep(args.cell_size, "--cell-size") if args.cell_size is not None else None
    cells = [c.strip() for c in args.cell.split(",") if c.strip()] if args.cell is not None else None
    if cells == []:
        raise InputError(f"--cell '{args.cell}': give one or more cell names, e.g. bcc,octet")
    args.cell_size = sizes[0] if sizes else None
    args.cell = cells[0] if cells else None
    cfg = config_from_args(args, skip=("strut_diameter",))
    points = grid(sizes or [cfg.cell_size], cells or [cfg.cell], diameters)
    rows = sweep_to_folder(args.surface, cfg, points, args.out, progress=_progress(), plots=args.figures == "png")
    if not args.quiet:
        for r in rows:
            head = f"L={r['cell_size']:.6g} {r['cell']} d={r['strut_diameter']:.6g}"
            if r["error"]:
                print(f"{head}: not built (see sweep.csv)")
                continue
            print(f"{head}: volume {r['volume']:.6g}, relative density {r['relative_density']:.4f}, {r['seconds']:.1f} s -> {r['stl']}")
    return 0


def _cmd_examples(args) -> int:
    from .shapes import write_examples

    for path in write_examples(args.out):
        print(f"wrote {path}")
    return 0


#: Demo inputs in inches (cell side, offset, angle criterion, sample length, strut diameter): the
#: thesis's own (``--full``, struts 12 % of the cell side) and a coarser cell that prints on a
#: desktop machine and runs in about a minute.
_DEMOS = {
    "half_cylinder": {True: (0.085, 0.080, 0.87, 0.025, 0.0102), False: (0.25, 0.2, 0.87, 0.05, 0.03)},
    "hemisphere": {True: (0.11, 0.10, 1.2, 0.04, 0.0132), False: (0.3, 0.25, 1.2, 0.06, 0.036)},
}


def _cmd_demo(args) -> int:
    from .pipeline import run
    from .shapes import half_cylinder, hemisphere

    # The thesis's surfaces (radius 1 in; the half cylinder 2.5 in long) at their real size in millimetres.
    inch = 25.4
    surface = half_cylinder(radius=inch, height=2.5 * inch) if args.shape == "half_cylinder" else hemisphere(radius=inch)
    L, D, crit, s, d = _DEMOS[args.shape][bool(args.full)]
    cfg = Config(
        cell_size=L * inch,
        offset=D * inch,
        angle_criterion=crit,
        sample_length=s * inch,
        strut_diameter=d * inch,
        stl_only=args.stl_only,
    )
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    name = f"the thesis {args.shape.replace('_', ' ')} (cqcell demo{' --full' if args.full else ''})"
    res = run(surface, cfg, args.out, progress=_progress(), figures=args.figures == "png", name=name)
    _print_summary(res, False)
    return 0


def _cmd_cells(args) -> int:
    from .truss.templates import load_library

    lib = load_library(args.templates)
    width = max(len(n) for n in lib)
    for name, t in sorted(lib.items(), key=lambda kv: (kv[0] != "thesis", kv[0])):
        print(f"{name:<{width}}  {len(t.hex.struts):3d} struts (prism {len(t.prism.struts):2d})  {t.description}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status instead of exiting, so tests can call it."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 2
        _setup_logging(getattr(args, "verbose", False))
        if args.command == "run":
            return _cmd_job(args, "lattice")
        if args.command == "mesh":
            return _cmd_job(args, "mesh")
        if args.command == "sweep":
            return _cmd_sweep(args)
        if args.command == "examples":
            return _cmd_examples(args)
        if args.command == "demo":
            return _cmd_demo(args)
        if args.command == "cells":
            return _cmd_cells(args)
        if args.command == "report":
            from .report.html import regenerate

            for path in regenerate(args.dir):
                print(f"wrote {path}")
            return 0
        raise _UsageError(f"unknown command {args.command}")
    except _UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except CqcellError as exc:
        print(f"error: internal failure: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("error: interrupted; no output was written", file=sys.stderr)
        return 130
    except MemoryError:
        print("error: out of memory; use a larger --cell-size or --sample-length", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - last line of defence: one line, exit 1
        if _interrupted(exc):
            print("error: interrupted; no output was written", file=sys.stderr)
            return 130
        print(f"error: internal failure ({type(exc).__name__}: {exc}); please report it with the input", file=sys.stderr)
        return 1


def _interrupted(exc: BaseException) -> bool:
    """Whether a Ctrl-C caused ``exc``: one in the middle of importing an extension module is its "initialization failed"."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


if __name__ == "__main__":
    sys.exit(main())


def main_exit() -> None:
    """Console-script wrapper: exit with :func:`main`'s status."""
    sys.exit(main())
