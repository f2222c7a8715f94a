"""Strut diameters: constant, graded across the layer, by expression or per layer; relative density.

Grading specifications (``--strut-grading``):

* ``linear:D_INNER:D_OUTER``: linear across the layers, inner surface to outer offset;
* ``layers:D1,D2,...``: one diameter per cell layer;
* any other text is a numpy expression of the node position ``x, y, z`` and
  ``h`` (0 on the surface, 1 on the outer offset), e.g. ``0.01 + 0.005*z``.

Diameters are evaluated at the two ends of each strut, so graded struts become cones.
"""

from __future__ import annotations

import ast
from collections.abc import Callable

import numpy as np

from ..cells import Cells
from ..errors import InputError
from .graph import LatticeGraph

_ALLOWED_NAMES = {"x", "y", "z", "h", "pi", "e"}
_ALLOWED_FUNCS = {"sin", "cos", "tan", "exp", "log", "sqrt", "abs", "minimum", "maximum", "clip", "where", "arctan2", "hypot"}
_ALLOWED_NODES = (
    ast.Expression,
    ast.BinOp,
    ast.UnaryOp,
    ast.Call,
    ast.Name,
    ast.Load,
    ast.Constant,
    ast.Compare,
    ast.Add,
    ast.Sub,
    ast.Mult,
    ast.Div,
    ast.Pow,
    ast.USub,
    ast.UAdd,
    ast.Mod,
    ast.Lt,
    ast.Gt,
    ast.LtE,
    ast.GtE,
    ast.IfExp,
)


def expression(text: str) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Compile a diameter expression into f(points (n, 3), h (n,)) -> (n,).

    Only arithmetic, comparisons and the numpy functions in ``_ALLOWED_FUNCS`` are accepted.
    """
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError:
        raise InputError(f"--strut-grading '{text}' is not a valid expression; e.g. '0.01 + 0.005*z'") from None
    for node in ast.walk(tree):
        if not isinstance(node, _ALLOWED_NODES):
            raise InputError(f"--strut-grading '{text}': '{type(node).__name__}' is not allowed; use arithmetic on x, y, z, h")
        if isinstance(node, ast.Name) and node.id not in _ALLOWED_NAMES | _ALLOWED_FUNCS:
            raise InputError(f"--strut-grading '{text}': unknown name '{node.id}'; use x, y, z, h and numpy functions")
        if isinstance(node, ast.Call) and not (isinstance(node.func, ast.Name) and node.func.id in _ALLOWED_FUNCS):
            raise InputError(f"--strut-grading '{text}': only these functions are allowed: {', '.join(sorted(_ALLOWED_FUNCS))}")
    code = compile(tree, "<strut-grading>", "eval")
    env = {name: getattr(np, name) for name in _ALLOWED_FUNCS}
    env.update(pi=np.pi, e=np.e)

    def f(points: np.ndarray, h: np.ndarray) -> np.ndarray:
        scope = dict(env, x=points[:, 0], y=points[:, 1], z=points[:, 2], h=h)
        value = eval(code, {"__builtins__": {}}, scope)  # noqa: S307 - names and nodes checked above
        return np.broadcast_to(np.asarray(value, dtype=np.float64), (len(points),)).copy()

    return f


def grading_function(spec: str | Callable | None, diameter: float, n_layers: int) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """A function of node position and height that gives the diameter there."""
    if spec is None:
        return lambda p, h: np.full(len(p), float(diameter))
    if callable(spec):
        return spec
    spec = spec.strip()
    if spec.startswith("linear:"):
        try:
            d0, d1 = (float(v) for v in spec.split(":")[1:3])
        except ValueError:
            raise InputError(f"--strut-grading '{spec}': write linear:D_INNER:D_OUTER, e.g. linear:0.008:0.012") from None
        return lambda p, h: d0 + (d1 - d0) * h
    if spec.startswith("layers:"):
        try:
            values = np.array([float(v) for v in spec[len("layers:") :].split(",")])
        except ValueError:
            raise InputError(f"--strut-grading '{spec}': write layers:D1,D2,... with one diameter per layer") from None
        if len(values) != n_layers:
            raise InputError(f"--strut-grading '{spec}' gives {len(values)} diameters for {n_layers} layer(s); give one per layer")
        # A node on the shared face of two layers takes the thinner layer's diameter.
        return lambda p, h: values[np.clip(np.floor(h * n_layers - 1e-9).astype(int), 0, n_layers - 1)]
    return expression(spec)


def assign_radii(g: LatticeGraph, spec: str | Callable | None, diameter: float, n_layers: int) -> None:
    """Fill ``g.radii_ends`` (m, 2) and ``g.radii`` (m,) from a constant or graded diameter."""
    f = grading_function(spec, diameter, n_layers)
    d_nodes = f(g.nodes, g.height)
    if not np.all(np.isfinite(d_nodes)) or np.any(d_nodes <= 0):
        bad = float(np.nanmin(d_nodes)) if np.any(np.isfinite(d_nodes)) else float("nan")
        raise InputError(f"the strut diameter must be positive everywhere (the grading gives {bad:g}); change --strut-grading")
    ends = 0.5 * d_nodes[g.struts] * g.relative_radii[:, None]
    g.radii_ends = ends
    g.radii = ends.mean(axis=1)


def cell_volume(cells: Cells) -> float:
    """Total volume of the hex and wedge cells (each split into tetrahedra)."""
    p = cells.points
    total = 0.0
    hex_tets = np.array([[0, 1, 3, 4], [1, 2, 3, 6], [1, 4, 5, 6], [3, 4, 6, 7], [1, 3, 4, 6]])
    wedge_tets = np.array([[0, 1, 2, 3], [1, 2, 3, 4], [2, 3, 4, 5]])
    for conn, tets in ((cells.hexes, hex_tets), (cells.wedges, wedge_tets)):
        if len(conn) == 0:
            continue
        t = p[conn[:, tets]]  # (k, n_tets, 4, 3)
        v = (
            np.einsum("...i,...i->...", t[..., 1, :] - t[..., 0, :], np.cross(t[..., 2, :] - t[..., 0, :], t[..., 3, :] - t[..., 0, :]))
            / 6.0
        )
        total += float(np.abs(v).sum())
    return total


def strut_volume(g: LatticeGraph) -> float:
    """Analytic estimate: the struts as cones (or cylinders) end to end, overlaps not removed."""
    r0, r1 = g.radii_ends[:, 0], g.radii_ends[:, 1]
    return float(np.sum(np.pi * g.lengths * (r0 * r0 + r0 * r1 + r1 * r1) / 3.0))


def diameter_for_density(g: LatticeGraph, cells_volume: float, rho: float) -> float:
    """Constant diameter whose analytic strut volume gives relative density ``rho``."""
    weight = float(np.sum(g.lengths * g.relative_radii**2))
    return float(np.sqrt(4.0 * rho * cells_volume / (np.pi * weight)))
