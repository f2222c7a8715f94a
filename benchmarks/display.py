"""Displaying a lattice against building it: CQ-editor, a notebook and OCP CAD Viewer.

Run: python benchmarks/display.py [--script examples/cq_editor_lattice.py] [--skip-cadquery-repr]

The CQ-editor example is built as CQ-editor builds it (``cadquery.cqgi``).
Each viewer is then timed on what it does with the shown object, for the
light preview (``lattice.preview``) and for the full fused solid:

* CQ-editor: ``StdPrs_ToolTriangulatedShape.Tessellate`` at CQ-editor's
  default deviation (1e-5) and angle (0.1), which is what its ``AIS_Shape``
  runs before the first frame;
* notebook: the object's HTML repr (ours) and CadQuery's own
  ``_repr_javascript_`` of the solid (the peer, what a cell ending in the
  solid costs), with their sizes;
* OCP CAD Viewer: ``ocp_vscode``'s tessellation of the object, when
  ``ocp_vscode`` is importable (it is not a cqcell dependency).

Targets (#19): each display of the preview takes at most as long as the build.
Times are wall-clock on a shared machine: read the ratios.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def _cq_editor_tessellation(obj) -> float:
    """Seconds CQ-editor's viewer spends meshing ``obj`` for display (its make_AIS, then the shaded presentation)."""
    import cadquery as cq
    from OCP.Prs3d import Prs3d_Drawer
    from OCP.StdPrs import StdPrs_ToolTriangulatedShape

    vals = obj.vals() if isinstance(obj, cq.Workplane) else [obj]
    shape = cq.Compound.makeCompound(vals).wrapped
    drawer = Prs3d_Drawer()
    drawer.SetDeviationCoefficient(1e-5)
    drawer.SetDeviationAngle(0.1)
    return _timed(lambda: StdPrs_ToolTriangulatedShape.Tessellate_s(shape, drawer))[0]


def _ocp_vscode(obj):
    try:
        from ocp_vscode.show import viewer
    except ImportError:
        return None
    import contextlib
    import io

    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        dt, (instances, *_) = _timed(lambda: viewer._tessellate(obj))
    return dt, sum(len(i["triangles"]) for i in instances) // 3


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--script", type=Path, default=ROOT / "examples" / "cq_editor_lattice.py")
    ap.add_argument("--skip-cadquery-repr", action="store_true", help="leave out CadQuery's notebook repr of the solid (about a minute)")
    args = ap.parse_args(argv)

    import cadquery as cq
    from cadquery import cqgi

    import cqcell.api  # noqa: F401

    source = args.script.read_text()
    build_s, built = _timed(lambda: cqgi.parse(source).build())
    if not built.success:
        raise SystemExit(f"error: {args.script} did not build: {built.exception}")
    shown = built.results[0].shape  # the lattice's preview, as the example shows it
    full = shown.solid
    print(f"{args.script.name}: built through cqgi in {build_s:.2f} s; preview {shown.mesh.triangles:,} triangles")
    print(f"{'viewer':<34}{'preview':>10}{'full solid':>12}{'build':>8}   preview/build")

    def row(name, ours, peer):
        ratio = f"{ours / build_s:.3f}" if ours is not None else "-"
        verdict = "" if ours is None else ("meets <= build" if ours <= build_s else "MISSES <= build")
        o = f"{ours:.2f} s" if ours is not None else "-"
        p = f"{peer:.2f} s" if peer is not None else "-"
        print(f"{name:<34}{o:>10}{p:>12}{build_s:>7.2f}s   {ratio} {verdict}")

    row("CQ-editor display tessellation", _cq_editor_tessellation(shown), _cq_editor_tessellation(full))
    html_s, page = _timed(shown._repr_html_)
    peer_s, peer_page = (None, None) if args.skip_cadquery_repr else _timed(lambda: cq.Shape._repr_javascript_(full))
    row("notebook repr", html_s, peer_s)
    print(f"{'':<34}{len(page) / 1e6:>8.1f} MB{'' if peer_page is None else f'{len(peer_page) / 1e6:>10.1f} MB'}  (page size)")
    ours, peer = _ocp_vscode(shown), _ocp_vscode(cq.Workplane(obj=full))
    if ours is None:
        print(f"{'OCP CAD Viewer tessellation':<34}ocp_vscode is not installed")
    else:
        row("OCP CAD Viewer tessellation", ours[0], peer[0])
        print(f"{'':<34}{ours[1]:>8,} tri{peer[1]:>10,} tri  (triangles sent)")


if __name__ == "__main__":
    main()
