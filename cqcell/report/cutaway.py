"""A section through the finished part: skin, lattice and core told apart by their depth below the surface."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import trimesh  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402

from ..surface.distance import closest_points  # noqa: E402

_COLOURS = {"skin": (0.20, 0.33, 0.55), "lattice": (0.93, 0.60, 0.15), "core": (0.45, 0.55, 0.45)}


def section_loops(mesh: trimesh.Trimesh, axis: int, at: float) -> list[np.ndarray]:
    """Closed loops (k, 2) of the mesh's section by the plane ``x[axis] = at``, in the other two coordinates."""
    normal = np.eye(3)[axis]
    origin = normal * at
    seg = trimesh.intersections.mesh_plane(mesh, normal, origin)
    keep = [i for i in range(3) if i != axis]
    if not len(seg):
        return []
    pts = seg[:, :, keep].reshape(-1, 2)
    scale = float(np.ptp(pts, axis=0).max()) or 1.0
    key = np.round(pts / (1e-7 * scale)).astype(np.int64)
    _, ids = np.unique(key, axis=0, return_inverse=True)
    ids = ids.ravel().reshape(-1, 2)
    where = {i: pts[2 * k + j] for k, row in enumerate(ids.tolist()) for j, i in enumerate(row)}
    nbrs: dict[int, list[int]] = {}
    for a, b in ids.tolist():
        if a != b:
            nbrs.setdefault(a, []).append(b)
            nbrs.setdefault(b, []).append(a)
    loops, seen = [], set()
    for start in nbrs:
        if start in seen:
            continue
        loop, prev, cur = [start], None, start
        seen.add(start)
        while True:
            nxt = [n for n in nbrs[cur] if n != prev and (n not in seen or n == start)]
            if not nxt or nxt[0] == start:
                break
            prev, cur = cur, nxt[0]
            seen.add(cur)
            loop.append(cur)
        if len(loop) >= 3:
            loops.append(np.array([where[i] for i in loop]))
    return loops


def cutaway_png(mesh: trimesh.Trimesh, surface, skin: float, far_from: float | None, core: bool, path, pixels: int = 900) -> Path:
    """Draw the section through the middle of the part's longest extent.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The finished part (lattice and skins).
    surface : Surface
        The input: material within ``skin`` of it is skin.
    skin : float
        Outer skin thickness (0: none).
    far_from : float or None
        Depth beyond which material is the far skin (or the core).
    core : bool
        Label the far material as a core rather than a skin.
    """
    lo, hi = mesh.bounds
    axis = int(np.argmax(hi - lo))
    at = float(0.5 * (lo[axis] + hi[axis]))
    loops = section_loops(mesh, axis, at)
    keep = [i for i in range(3) if i != axis]
    a0, b0 = lo[keep]
    a1, b1 = hi[keep]
    pad = 0.04 * max(a1 - a0, b1 - b0)
    a0, b0, a1, b1 = a0 - pad, b0 - pad, a1 + pad, b1 + pad
    nx = pixels
    ny = max(int(pixels * (b1 - b0) / (a1 - a0)), 60)
    u, v = np.meshgrid(np.linspace(a0, a1, nx), np.linspace(b0, b1, ny))
    uv = np.column_stack([u.ravel(), v.ravel()])
    inside = np.zeros(len(uv), dtype=bool)
    for lp in loops:
        box = (uv[:, 0] >= lp[:, 0].min()) & (uv[:, 0] <= lp[:, 0].max()) & (uv[:, 1] >= lp[:, 1].min()) & (uv[:, 1] <= lp[:, 1].max())
        idx = np.flatnonzero(box)
        inside[idx[MplPath(lp).contains_points(uv[idx])]] ^= True  # even-odd: holes cancel
    img = np.ones((len(uv), 3))
    if inside.any():
        p3 = np.zeros((int(inside.sum()), 3))
        p3[:, axis] = at
        p3[:, keep] = uv[inside]
        depth = closest_points(surface, p3)[0]
        colour = np.tile(_COLOURS["lattice"], (len(p3), 1))
        if skin > 0:
            colour[depth <= skin] = _COLOURS["skin"]
        if far_from is not None:
            colour[depth >= far_from] = _COLOURS["core" if core else "skin"]
        img[inside] = colour
    fig, ax = plt.subplots(figsize=(9, max(2.5, 9 * ny / nx + 0.8)), dpi=110)
    ax.imshow(img.reshape(ny, nx, 3), origin="lower", extent=(a0, a1, b0, b1), interpolation="nearest")
    for lp in loops:
        ax.plot(*np.vstack([lp, lp[:1]]).T, color="k", lw=0.4)
    names = "xyz"
    ax.set_xlabel(names[keep[0]])
    ax.set_ylabel(names[keep[1]])
    ax.set_title(f"Section at {names[axis]} = {at:.4g}")
    labels = [("skin", "skin")] + [("lattice", "lattice")] + ([("core", "core")] if core else [])
    ax.legend(handles=[Patch(color=_COLOURS[k], label=t) for k, t in labels], loc="upper right", fontsize=8)
    ax.set_aspect("equal")
    fig.tight_layout()  # the section's aspect varies; one figure's layout costs little
    fig.savefig(path, pil_kwargs={"compress_level": 1})
    plt.close(fig)
    return Path(path)
