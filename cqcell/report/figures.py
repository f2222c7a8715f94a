"""PNG figures in the spirit of the thesis's: partitions, flattened grid, mesh, offset, lattice, histograms."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection  # noqa: E402

from ..mesh.quality import quad_skew_aspect, side_lengths  # noqa: E402

_CMAP = "cividis"  # reads in greyscale
_DPI = 110  # 770 x 660 pixels for the 3-D views; 130 took a fifth longer to draw and encode


# Fixed margins: tight_layout measured every tick label first, 0.6 s of the demo's 1.3 s of figures (2026-12-20).
_MARGINS_3D = {"left": 0.0, "right": 1.0, "bottom": 0.02, "top": 0.95}
_MARGINS_2D = {"left": 0.1, "right": 0.97, "bottom": 0.09, "top": 0.93}


def _save(fig, path, margins: dict | None = None) -> None:
    """Write ``fig`` to ``path`` as a PNG and close it.

    zlib's fastest level: the default (6) took 0.3 s of the demo's figures,
    for files about a third smaller.
    """
    fig.subplots_adjust(**(margins or _MARGINS_3D))
    fig.savefig(path, pil_kwargs={"compress_level": 1})
    plt.close(fig)


def _axes3d(fig, pos=111, title=""):
    ax = fig.add_subplot(pos, projection="3d")
    ax.set_title(title, fontsize=11)
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    return ax


def _equal(ax, pts: np.ndarray) -> None:
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c = 0.5 * (lo + hi)
    r = 0.5 * max(float((hi - lo).max()), 1e-12)
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1))


def _view(ax, normal_hint: np.ndarray | None) -> None:
    if normal_hint is None:
        ax.view_init(elev=28, azim=-60)
        return
    n = normal_hint / (np.linalg.norm(normal_hint) or 1.0)
    ax.view_init(elev=float(np.degrees(np.arcsin(np.clip(n[2], -1, 1)))) * 0.6 + 20, azim=float(np.degrees(np.arctan2(n[1], n[0]))) - 40)


def _polygons(points: np.ndarray, mesh) -> list[np.ndarray]:
    """Corner coordinates of every quad, then every triangle, of a surface mesh's connectivity."""
    return [points[q] for q in mesh.quads] + [points[t] for t in mesh.tris]


def partitions_png(surface, labels: np.ndarray, path) -> None:
    fig = plt.figure(figsize=(7, 6), dpi=_DPI)
    ax = _axes3d(fig, title=f"Partitions ({labels.max() + 1})")
    cmap = plt.get_cmap("tab20")
    colors = cmap(labels % 20)
    pc = Poly3DCollection(surface.vertices[surface.faces], facecolors=colors, edgecolors=(0, 0, 0, 0.15), linewidths=0.2)
    ax.add_collection3d(pc)
    _equal(ax, surface.vertices)
    _view(ax, surface.offset_normals.mean(axis=0))
    _save(fig, path)


def mesh_png(mesh, path, title="Surface mesh (triangles highlighted)") -> None:
    fig = plt.figure(figsize=(7, 6), dpi=_DPI)
    ax = _axes3d(fig, title=f"{title}: {len(mesh.quads)} quads, {len(mesh.tris)} triangles")
    polys = _polygons(mesh.points, mesh)
    colors = ["#d9d9d9"] * len(mesh.quads) + ["#e6550d"] * len(mesh.tris)
    ax.add_collection3d(Poly3DCollection(polys, facecolors=colors, edgecolors="#252525", linewidths=0.3))
    _equal(ax, mesh.points)
    _view(ax, None)
    _save(fig, path)


def offset_png(mesh, offset_points: np.ndarray, path, scale: np.ndarray | None = None) -> None:
    """Surface and offset mesh; with ``scale`` (n,), offset elements of a thinned layer are coloured by the fraction kept."""
    fig = plt.figure(figsize=(7, 6), dpi=_DPI)
    polys = _polygons(mesh.points, mesh)
    opolys = _polygons(offset_points, mesh)
    kept = None if scale is None else np.array([scale[e].mean() for e in list(mesh.quads) + list(mesh.tris)])
    thinned = 0 if kept is None else int(np.count_nonzero(kept < 0.999))
    title = "Surface mesh (grey) and offset mesh (blue)"
    if thinned:
        title = f"Surface mesh (grey) and offset mesh: {thinned} of {len(kept)} elements thinned"
    ax = _axes3d(fig, title=title)
    # A thinned layer is often inside a part: draw its surface faint so the layer shows through.
    alpha = 0.25 if thinned else 0.9
    ax.add_collection3d(Poly3DCollection(polys, facecolors="#bdbdbd", edgecolors=(0.3, 0.3, 0.3, 0.3), linewidths=0.2, alpha=alpha))
    if thinned:
        colors = plt.get_cmap("plasma")(np.clip(kept, 0, 1))
        colors[:, 3] = np.where(kept < 0.999, 0.85, 0.2)
        ax.add_collection3d(Poly3DCollection(opolys, facecolors=colors, edgecolors=(0.1, 0.2, 0.6, 0.4), linewidths=0.2))
        sm = plt.cm.ScalarMappable(cmap="plasma", norm=plt.Normalize(0, 1))
        fig.colorbar(sm, ax=ax, shrink=0.6, label="layer thickness kept (fraction of D)")
    else:
        ax.add_collection3d(Poly3DCollection(opolys, facecolors=(0.2, 0.4, 0.8, 0.25), edgecolors=(0.1, 0.2, 0.6, 0.6), linewidths=0.2))
    _equal(ax, np.vstack([mesh.points, offset_points]))
    _view(ax, None)
    _save(fig, path)


def flattened_png(patch, path, title="Flattened partition with the grid") -> None:
    fig, ax = plt.subplots(figsize=(7, 6), dpi=_DPI)
    uv = patch.uv_vertices
    ax.triplot(uv[:, 0], uv[:, 1], patch.uv_faces, color="#969696", linewidth=0.4)
    if len(patch.grid_uv):
        ax.plot(patch.grid_uv[:, 0], patch.grid_uv[:, 1], "o", ms=2.2, color="#d62728", label="grid vertices kept")
    if len(patch.node_uv):
        ax.plot(patch.node_uv[:, 0], patch.node_uv[:, 1], "s", ms=3, color="#1f77b4", label="boundary nodes")
    ax.set_aspect("equal")
    ax.set_xlabel("u")
    ax.set_ylabel("v")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    _save(fig, path, _MARGINS_2D)


def lattice_png(graph, path, title="Lattice") -> None:
    fig = plt.figure(figsize=(8, 7), dpi=_DPI)
    ax = _axes3d(fig, title=f"{title}: {len(graph.nodes)} nodes, {len(graph.struts)} struts")
    seg = graph.nodes[graph.struts]
    h = graph.height[graph.struts].mean(axis=1)
    lw = 0.4 + 2.0 * graph.radii / max(float(graph.radii.max()), 1e-12)
    lc = Line3DCollection(seg, colors=plt.get_cmap(_CMAP)(0.15 + 0.7 * h), linewidths=lw)
    ax.add_collection3d(lc)
    _equal(ax, graph.nodes)
    _view(ax, None)
    _save(fig, path)


def histograms_png(mesh, offset_points: np.ndarray, cell_size: float, distance: float, path) -> None:
    skew, ar = quad_skew_aspect(mesh.points[mesh.quads])
    sides = side_lengths(mesh.points, mesh.quads).ravel() / cell_size
    dist = np.linalg.norm(offset_points - mesh.points, axis=1) / distance
    fig, axs = plt.subplots(2, 2, figsize=(9, 7), dpi=_DPI)
    for ax, data, label in (
        (axs[0, 0], skew, "quad skew (degrees, eq 4-1)"),
        (axs[0, 1], ar, "quad aspect ratio (eq 4-6)"),
        (axs[1, 0], sides, "side length / L"),
        (axs[1, 1], dist, "corner-to-corner offset / D"),
    ):
        data = np.asarray(data, dtype=np.float64)
        data = data[np.isfinite(data)]
        lo, hi = (float(data.min()), float(data.max())) if data.size else (0.0, 1.0)
        # Constant data (an exact offset) gets a readable +-0.1 % window instead of a 1e-9 one.
        pad = 1e-3 * max(abs(lo), 1e-12) if hi - lo < 1e-6 * max(abs(lo), 1e-12) else 0.0
        # One filled step patch per panel: ax.hist draws a patch per bin.
        counts, edges = np.histogram(data, bins=40, range=(lo - pad, hi + pad))
        ax.stairs(counts, edges, fill=True, color="#4d4d4d")
        ax.ticklabel_format(axis="x", useOffset=False)
        ax.set_xlabel(label)
        ax.set_ylabel("count")
    _save(fig, path, {**_MARGINS_2D, "hspace": 0.3, "wspace": 0.25})


_SWEEP_AXES = {"cell_size": "cell size", "cell": "cell", "strut_diameter": "strut diameter"}


def sweep_plots(rows: list[dict], parameters: list[str], out_dir) -> list[Path]:
    """``sweep_<parameter>.png`` per swept parameter: relative density (and stiffness, when solved) against it.

    One line per combination of the other parameters; ``cell`` is categorical.
    """
    paths = []
    for name in parameters:
        others = [k for k in _SWEEP_AXES if k != name]
        series: dict[tuple, list[dict]] = {}
        for r in rows:
            series.setdefault(tuple(r[k] for k in others), []).append(r)
        values = list(dict.fromkeys(r[name] for r in rows))
        x_of = (lambda v: values.index(v)) if name == "cell" else float
        stiff = any(r.get("stiffness") not in (None, "") for r in rows)
        fig, axes = plt.subplots(1, 2 if stiff else 1, figsize=(11 if stiff else 6.5, 4.5), dpi=_DPI, squeeze=False)
        for key, rs in series.items():
            label = ", ".join(f"{_SWEEP_AXES[k]} {v:g}" if isinstance(v, float) else str(v) for k, v in zip(others, key)) or None
            xs = [x_of(r[name]) for r in rs]
            axes[0][0].plot(xs, [r["relative_density"] for r in rs], "o-", label=label)
            if stiff:
                axes[0][1].plot(xs, [r["stiffness"] for r in rs], "s-", label=label)
        for ax, ylabel in zip(axes[0], ["relative density", "stiffness (force / length)"]):
            ax.set_xlabel(_SWEEP_AXES[name])
            ax.set_ylabel(ylabel)
            if name == "cell":
                ax.set_xticks(range(len(values)), values)
            ax.grid(alpha=0.3)
        if len(series) > 1:
            axes[0][0].legend(fontsize=7)
        fig.tight_layout()
        p = Path(out_dir) / f"sweep_{name}.png"
        fig.savefig(p)
        plt.close(fig)
        paths.append(p)
    return paths


def figure_inputs(res) -> SimpleNamespace:
    """The arrays the figures of a run draw, and nothing else: small enough to send to another process.

    The cutaway is not among them: it needs the finished lattice mesh.
    """
    mesh = res.mesh
    largest = max(range(len(mesh.patches)), key=lambda k: len(mesh.patches[k].grid_uv))
    patch = mesh.patches[largest]
    graph = res.graph if res.graph is not None and len(res.graph.radii) else None
    return SimpleNamespace(
        surface=SimpleNamespace(vertices=res.surface.vertices, faces=res.surface.faces, offset_normals=res.surface.offset_normals),
        labels=mesh.partitions.labels,
        largest=largest,
        patch=SimpleNamespace(uv_vertices=patch.uv_vertices, uv_faces=patch.uv_faces, grid_uv=patch.grid_uv, node_uv=patch.node_uv),
        mesh=SimpleNamespace(points=mesh.points, quads=mesh.quads, tris=mesh.tris),
        first_layer=res.offsets.layers[0],
        last_layer=res.offsets.layers[-1],
        scale=res.offsets.scale,
        cell_size=res.config.cell_size,
        offset=res.config.offset,
        graph=None if graph is None else SimpleNamespace(nodes=graph.nodes, struts=graph.struts, height=graph.height, radii=graph.radii),
        cell=None if res.template is None else res.template.name,
    )


def draw_figures(inputs: SimpleNamespace, out_dir) -> list[Path]:
    """The figures of :func:`figure_inputs` into ``out_dir``; every one but the cutaway."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    p = out / "partitions.png"
    partitions_png(inputs.surface, inputs.labels, p)
    paths.append(p)
    p = out / "flattened.png"
    flattened_png(inputs.patch, p, f"Partition {inputs.largest} flattened, grid side {inputs.cell_size:g}")
    paths.append(p)
    p = out / "mesh.png"
    mesh_png(inputs.mesh, p)
    paths.append(p)
    p = out / "offset.png"
    offset_png(inputs.mesh, inputs.last_layer, p, inputs.scale)
    paths.append(p)
    p = out / "histograms.png"
    histograms_png(inputs.mesh, inputs.first_layer, inputs.cell_size, inputs.offset, p)
    paths.append(p)
    if inputs.graph is not None:
        p = out / "lattice.png"
        lattice_png(inputs.graph, p, f"Lattice '{inputs.cell}'")
        paths.append(p)
    return paths


def cutaway_figure(res, out_dir) -> Path | None:
    """The section through skin, lattice and core of a skinned run (None without skins or without the lattice mesh)."""
    sk = getattr(res, "skins", None)
    if sk is None or not sk.any or res.stl_mesh is None:
        return None
    from .cutaway import cutaway_png

    far = sk.height - sk.inner if sk.inner > 0 else None
    return cutaway_png(
        res.stl_mesh, res.surface, sk.outer, far, sk.core is not None and sk.core.value == "solid", Path(out_dir) / "cutaway.png"
    )


def write_figures(res, out_dir) -> list[Path]:
    """All figures of a finished run into ``out_dir``."""
    paths = draw_figures(figure_inputs(res), out_dir)
    cut = cutaway_figure(res, out_dir)
    return paths + ([cut] if cut is not None else [])
