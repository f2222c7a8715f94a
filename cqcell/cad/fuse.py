"""Fuse a lattice graph into one valid B-rep solid, at thesis scale.

One boolean of every cylinder and sphere grows faster than linearly and, in
our measurements, fails outright (an empty or multi-solid result) past a few
hundred struts. The overlaps are only at nodes, so the work is made local:

1. Each node gets a sphere large enough to contain the region where its
   struts overlap each other (R >= r / sin(theta_min / 2), capped at
   ``max_node_scale`` r), so its struts meet the sphere in exact circles.
2. Where a node's strut holes are disjoint (most nodes), no boolean is
   needed: the sphere with its holes and the struts' side faces are built
   face by face, sharing their circle edges (:mod:`cqcell.cad.direct`).
3. Every other node gets a *hub*: its sphere fused with the half-struts that
   start there, each strut cut at the middle of its free length. That is a
   small boolean, checked for validity on its own. Hubs are built in worker
   processes on every core while the direct part is built here.
4. The pieces touch only at the coincident discs where struts were cut, so
   they are joined by one fuse in glue mode (BOPAlgo_GlueFull), which skips
   face-face intersection; the result is checked again.

Nodes whose spheres would overlap (short struts) share one hub. If the
directly built part does not fuse, every node is built as a hub instead.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from OCP.BOPAlgo import BOPAlgo_GlueFull, BOPAlgo_GlueShift
from OCP.BRepAlgoAPI import BRepAlgoAPI_Fuse
from OCP.TopAbs import TopAbs_SOLID
from OCP.TopoDS import TopoDS_Shape
from OCP.TopTools import TopTools_ListOfShape

from ..errors import CadError, InputError
from ..truss.clear_cuts import cleared_layout
from ..truss.crossings import crossing_pairs
from ..truss.hubs import HOLE_MARGIN, HubLayout, clean_nodes, end_rings, merged
from ..truss.layout import lattice_layout
from ..truss.trim import TrimPlan, crosses
from .direct import direct_solids, hidden_seam_frames, sphere_frames
from .seams import cut_seam_frame, kept_sphere_cuts, material_seam_frame, reads_back, seam_broken
from .solids import (
    circle_edges,
    count,
    is_valid,
    node_solid,
    pole_on_strut_frames,
    seam_clearance,
    sphere_frame,
    strut_solid,
    subshapes,
    trimmed,
    vertex_points,
    volume,
    without_cavities,
)

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FuseResult:
    shape: TopoDS_Shape
    volume: float
    seconds_hubs: float
    seconds_glue: float
    hubs: int
    glue_mode: str
    direct_nodes: int = 0
    cavities_filled: int = 0
    seconds_direct: float = 0.0  # the face-by-face nodes, built here while the hub tasks run
    task_seconds: tuple[float, ...] = ()  # each hub task's own duration, on its worker


_PARALLEL = True  # OCCT's own threads; off inside hub workers, which are the parallelism


def fuse_shapes(shapes: list[TopoDS_Shape], glue=None, fuzzy: float = 0.0) -> TopoDS_Shape:
    """One BRepAlgoAPI_Fuse of all shapes (parallel unless in a worker, oriented boxes, optional glue/fuzzy)."""
    if len(shapes) == 1:
        return shapes[0]
    args, tools = TopTools_ListOfShape(), TopTools_ListOfShape()
    args.Append(shapes[0])
    for s in shapes[1:]:
        tools.Append(s)
    f = BRepAlgoAPI_Fuse()
    f.SetArguments(args)
    f.SetTools(tools)
    f.SetRunParallel(_PARALLEL)
    f.SetUseOBB(True)
    if glue is not None:
        f.SetGlue(glue)
    if fuzzy > 0:
        f.SetFuzzyValue(fuzzy)
    f.Build()
    if not f.IsDone():
        raise CadError("the OCCT fuse did not finish")
    return f.Shape()


def _try_fuse(shapes: list[TopoDS_Shape], fuzzy: float, glue=None) -> TopoDS_Shape | None:
    """:func:`fuse_shapes`, or None when OCCT reports an error: the caller tries its next strategy."""
    try:
        return fuse_shapes(shapes, glue, fuzzy)
    except CadError:
        return None


def _sound_hub(shape: TopoDS_Shape, discs: list | None, rings: np.ndarray | None = None) -> bool:
    """One valid solid; or, for a trimmed hub (``discs`` given), valid solids that each hold part of a middle disc.

    A cut can part a strut from its node: a plane at the strut's far end that
    its axis runs just outside leaves a wedge that thins out before the
    sphere. That wedge is still joined to the lattice, through the middle
    disc it shares with the strut's other half, and the whole lattice's count
    of solids checks that later. A crumb that touches no disc fails here.

    ``rings`` (k, 8) are the middle circles of the uncut half-struts
    (:func:`_rings`), which the hub must keep as edges: OCCT's fuse has
    returned one valid solid without one of its half-struts (a node with a
    strut of the sphere's own radius beside it), which no neighbour could
    then join.
    """
    solids = subshapes(shape, TopAbs_SOLID)
    if len(solids) != 1 and not (discs and solids and all(_touches_disc(s, discs) for s in solids)):
        return False
    if not _keeps_rings(shape, rings):
        return False
    return is_valid(shape)


def _keeps_rings(shape: TopoDS_Shape, rings: np.ndarray | None) -> bool:
    """Whether ``shape`` has a circle edge on each of ``rings`` (k, 8) (:func:`_rings`); True without rings.

    A half-strut that the fuse dropped takes its middle disc, and that disc's
    circle, with it. Looking the circles up costs a few milliseconds a hub,
    where classifying a point inside each disc against the solid took 76 ms.
    """
    if rings is None or not len(rings):
        return True
    circles = circle_edges(shape)
    if not len(circles):
        return False
    for ring in rings:
        near = np.linalg.norm(circles[:, :3] - ring[:3], axis=1) <= ring[7]
        near &= np.abs(circles[:, 6] - ring[6]) <= ring[7]
        near &= np.abs(circles[:, 3:6] @ ring[3:6]) >= 1.0 - 1e-9
        if not near.any():
            return False
    return True


def _rings(balls, stubs) -> np.ndarray:
    """(k, 8): the middle circle of each uncut half-strut that leaves the hub: centre ``m`` (3), unit axis (3), radius, tolerance.

    ``balls`` are the hub's spheres as (centre (3,), radius). A strut wholly
    inside the hub starts at a sphere's centre, where its disc is covered;
    so is one whose circle reaches into a sphere.
    """
    out = []
    for st in stubs:
        if len(st) > 4 and st[4]:
            continue  # a cut half-strut may lose its circle; the middle discs check it (:func:`_touches_disc`)
        m, e, rm = np.asarray(st[0], float), np.asarray(st[1], float), float(st[2])
        length = float(np.linalg.norm(e - m))
        if length > 0 and all(np.linalg.norm(m - c) > r + rm for c, r in balls):
            # Ten times the fuzzy value a retry fuses with (a millionth of the median strut), in the hub's own size.
            out.append((*m, *((e - m) / length), rm, 1e-5 * (length + rm)))
    return np.array(out, dtype=float).reshape(-1, 8)


def _touches_disc(solid: TopoDS_Shape, discs: list) -> bool:
    """Whether a vertex of ``solid`` lies on one of ``discs`` (a cut disc's rim meets its cut line in vertices)."""
    x = vertex_points(solid)
    for m, u, r in discs:
        d = x - m
        along = d @ u
        tol = 1e-6 * max(r, 1e-12)
        if np.any((np.abs(along) <= tol) & (np.linalg.norm(d - along[:, None] * u, axis=1) <= r * (1 + 1e-6))):
            return True
    return False


def _middle_discs(spheres, stubs) -> list | None:
    """Centre, unit axis and radius of each half-strut's middle disc, for a hub with cuts (None without).

    The half-struts are those that start away from every sphere centre of the hub.
    """
    if not any(len(sp) > 3 and sp[3] for sp in spheres) and not any(len(st) > 4 and st[4] for st in stubs):
        return None
    centres = np.array([sp[0] for sp in spheres]).reshape(-1, 3)
    out = []
    for st in stubs:
        m, e, rm = st[0], st[1], st[2]
        if len(centres) and np.min(np.linalg.norm(centres - m, axis=1)) <= 1e-9 * max(rm, 1e-12):
            continue  # a strut inside the hub: it starts at a node
        u = (e - m) / np.linalg.norm(e - m)
        out.append((np.asarray(m, float), u, float(rm)))
    return out


def _hub_parts(spheres, stubs, alternative: int) -> list[TopoDS_Shape] | None:
    """Spheres and half-struts of a hub.

    ``alternative`` -1 keeps poles and seams away from the struts, -2 runs
    each seam through material in one piece (:func:`material_seam_frame`,
    for merged hubs), and k >= 0 puts each sphere's pole in its k-th best
    strut hole. None when that alternative does not exist for this hub.
    """
    if alternative == -2 and len(spheres) < 2:
        return None  # a lone sphere's holes are all strut holes, which the other frames see
    parts = []
    turned = 0  # spheres a material seam frame was found for
    hints = [sp[2] if len(sp) > 2 else None for sp in spheres]
    sphere_cuts = [sp[3] if len(sp) > 3 else [] for sp in spheres]
    stub_cuts = [st[4] if len(st) > 4 else [] for st in stubs]
    spheres = [(sp[0], sp[1]) for sp in spheres]
    stubs = [st[:4] for st in stubs]
    for i, (c, r) in enumerate(spheres):
        # A strut that starts at this sphere's centre (one whole inside the hub) points to its far end.
        dirs = np.array([m - c if np.linalg.norm(m - c) > 1e-12 * r else e - c for m, e, _, _ in stubs]).reshape(-1, 3)
        norms = np.linalg.norm(dirs, axis=1)
        dirs = dirs[norms > 1e-12 * r] / norms[norms > 1e-12 * r, None]
        if not len(dirs):
            frame = None
        elif alternative == -2:
            frame = material_seam_frame(c, r, spheres[:i] + spheres[i + 1 :], stubs)
            turned += frame is not None
            frame = frame or sphere_frame(dirs)
        elif alternative < 0 and hints[i] is not None:
            # Seam and poles inside the skin that hides this sphere's far side.
            frame = max(hidden_seam_frames(hints[i]), key=lambda f: float(seam_clearance(dirs, *f).min()))
        elif alternative < 0:
            others = spheres[:i] + spheres[i + 1 :]
            frame = cut_seam_frame(c, r, sphere_cuts[i], dirs, others) if sphere_cuts[i] else sphere_frame(dirs)
        else:
            frames = pole_on_strut_frames(dirs)
            if alternative >= len(frames):
                return None
            frame = frames[alternative]
        parts.append(trimmed(node_solid(c, r, frame), sphere_cuts[i], c, 2 * r) if sphere_cuts[i] else node_solid(c, r, frame))
    if alternative == -2 and not turned:
        return None  # the same parts as alternative -1
    for (m, e, rm, re), cuts in zip(stubs, stub_cuts):
        piece = strut_solid(m, e, rm, re)
        parts.append(trimmed(piece, cuts, 0.5 * (m + e), np.linalg.norm(e - m) + 2 * max(rm, re)) if cuts else piece)
    return parts


def _holes_cross_frame(spheres, stubs) -> bool:
    """Whether a lone, uncut sphere's strut holes cross the poles or seam of the frame that keeps them clearest.

    Then no frame keeps them off, and a pole inside a hole is better: with
    the diamond cell's four holes of 46 degrees on a sphere 1.4 times the
    strut radius, the hole edges that the fuse returns as B-splines passed
    2.4 degrees from a pole, and the STEP reader, rebuilding their
    parameter curves there, made the face 0.3 % smaller.
    """
    if len(spheres) != 1 or (len(spheres[0]) > 2 and spheres[0][2] is not None) or (len(spheres[0]) > 3 and len(spheres[0][3])):
        return False
    c, r = np.asarray(spheres[0][0], float), float(spheres[0][1])
    ends = np.array([st[1] for st in stubs], float).reshape(-1, 3) - c
    t = np.linalg.norm(ends, axis=1)
    if not len(t) or (t <= 1e-9 * r).any():
        return False
    alpha = np.arctan2(np.array([float(st[3]) for st in stubs]), t)
    dirs = ends / t[:, None]
    return bool((seam_clearance(dirs, *sphere_frame(dirs)) < alpha).any())


def _fused_hub(parts: list[TopoDS_Shape], fuzzy: float, discs: list | None = None, rings: np.ndarray | None = None) -> TopoDS_Shape | None:
    """A sound hub (:func:`_sound_hub`) from ``parts``, in one fuse or else one part at a time; None when neither gives it."""
    hub = _try_fuse(parts, fuzzy)
    if hub is not None and _sound_hub(hub, discs, rings):
        return hub
    if discs:
        return None  # pieces a cut parted do not join one at a time either
    hub = parts[0]
    for p in parts[1:]:
        hub = _try_fuse([hub, p], fuzzy)
        if hub is None or not _sound_hub(hub, None):
            return None
    return hub if _keeps_rings(hub, rings) else None


def build_hub(spheres, stubs, fuzzy: float) -> TopoDS_Shape:
    """Fuse one hub, validating the result.

    OCCT's multi-argument fuse is occasionally sensitive to the last bits of
    its input and returns two solids where adding the same pieces one at a
    time gives one; so a failed one-shot fuse is retried incrementally, then
    both again with a small fuzzy value. If all of that fails, or the hub
    would not read back from STEP (:mod:`cqcell.cad.seams`: checked where a
    seam is cut in pieces, or trim planes cut a merged hub), the spheres of
    a merged hub are turned so that their seams run through material, and
    then each so that a pole lies inside a strut hole (up to three ways).
    """
    fallback = None
    discs = _middle_discs(spheres, stubs)
    balls = [(np.asarray(sp[0], float), float(sp[1])) for sp in spheres]
    rings = _rings(balls, stubs)
    # A sphere cut both by trim planes and by a neighbour's circle that the cuts keep leaves the reader the most room
    # to go wrong: the three such hubs of the plate that read back wrongly, of 64 (and 194 merged hubs with cuts).
    cut_merged = any(
        len(sp) > 3 and len(sp[3]) and kept_sphere_cuts(*balls[i], balls[:i] + balls[i + 1 :], sp[3]) for i, sp in enumerate(spheres)
    )
    order = (-1,) if not spheres else (0, 1, 2, -1, -2) if _holes_cross_frame(spheres, stubs) else (-1, -2, 0, 1, 2)
    for alternative in order:
        parts = _hub_parts(spheres, stubs, alternative)
        if parts is None:
            continue
        for fz in (0.0, fuzzy):
            hub = _fused_hub(parts, fz, discs, rings)
            if hub is None:
                continue
            broken = seam_broken(hub)
            # Trimmed merged hubs that failed read back wrongly without parameter curves already (four of four on
            # the plate and the two-body export); the second file took the check from 0.66 s to 1.06 s a hub.
            if not (cut_merged or broken) or reads_back(hub, pcurves=(False, True) if broken else (False,)):
                return hub
            fallback = fallback if fallback is not None else hub
            break  # the same frame with a fuzzy value gives the same seam
    if fallback is not None:
        # Valid in memory; the re-import check of the whole STEP file reports it if it stays open.
        return fallback
    c = spheres[0][0] if spheres else stubs[0][1]
    if os.environ.get("CQCELL_DUMP_FAILED_HUB"):
        import pickle

        with open(os.environ["CQCELL_DUMP_FAILED_HUB"], "wb") as fh:
            pickle.dump((spheres, stubs), fh)
    raise CadError(f"a node hub near ({c[0]:.4g}, {c[1]:.4g}, {c[2]:.4g}) did not fuse into one valid solid")


def serial_kernel(serial: bool = True) -> None:
    """OCCT's own threads off in this process: a worker that builds hubs is itself the parallelism.

    ``serial=False`` turns them on again, for a task that runs alone on its worker (the skins' boolean).
    """
    global _PARALLEL
    _PARALLEL = not serial


def build_plan(
    nodes: np.ndarray,
    struts: np.ndarray,
    radii_ends: np.ndarray,
    with_nodes: bool = True,
    node_scale: float = 1.3,
    layout: HubLayout | None = None,
    direct: bool = True,
    seams: dict[int, np.ndarray] | None = None,
    trim: TrimPlan | None = None,
    crossings: bool = True,
) -> tuple[HubLayout, dict[int, tuple], np.ndarray | None, dict]:
    """What :func:`fuse_lattice` builds how: its hub layout, the nodes built face by face, and their end rings.

    Returns
    -------
    layout : HubLayout
        Cut points cleared of the struts they overlapped, and hubs merged where no cut clears them.
    frames : dict
        Node -> sphere frame, for each node built face by face; every other node is in a boolean hub
        (:func:`hub_jobs` of the nodes not in ``frames``).
    t : (m, 2) float or None
        End rings' axial distances (:func:`~cqcell.truss.hubs.end_rings`), None without direct nodes.
    partner : dict
        The crossing pairs (:func:`~cqcell.truss.crossings.crossing_pairs`).
    """
    lay = layout if layout is not None else lattice_layout(nodes, struts, radii_ends, with_nodes, node_scale)
    # A middle disc that another strut of its hub covers in part is not the disc the neighbour's half ends in, and
    # the glue cannot join them (on a filleted block's squeezed diamond cells it gave two solids, and the full
    # boolean that joined them took 92 s): such struts are cut where they part, or else their two hubs are one.
    lay, _, blocked = cleared_layout(nodes, struts, radii_ends, lay, 1.0)
    if blocked.any():
        lay = dataclasses.replace(lay, labels=merged(lay.labels, struts[blocked]))
    frames: dict[int, tuple] = {}  # nodes built face by face, with their sphere frames
    t, partner = None, {}
    if direct and with_nodes:
        u = (nodes[struts[:, 1]] - nodes[struts[:, 0]]) / lay.length[:, None]
        t, rho = end_rings(struts, radii_ends, lay.R, lay.length)
        prefer = {v: hidden_seam_frames(d) for v, d in (seams or {}).items()}
        clean = clean_nodes(len(nodes), struts, lay.labels, lay.length, u, t, rho, HOLE_MARGIN)
        if crossings:
            cut = np.einsum("ij,ij->i", lay.M - nodes[struts[:, 0]], u)
            paired, partner = crossing_pairs(len(nodes), struts, lay.labels, lay.length, u, t, rho, radii_ends, cut, HOLE_MARGIN, clean)
            clean |= paired
        if trim is not None:
            clean &= ~trim.forced
        frames = sphere_frames(struts, u, t, rho, clean, prefer)
    return lay, frames, t, partner


MAX_HUB_NODES = 32
"""Nodes one boolean hub may unite. A thin wall's flat cells, whose struts overlap along their whole length, merged
a 24 mm tube's 308 nodes into one hub (a boolean of the whole lattice) that OCCT had not finished after 35 minutes,
and four of its nodes alone took 43 s; the hubs of ordinary parts hold up to about a dozen."""


def _refuse_giant_hubs(nodes: np.ndarray, struts: np.ndarray, lay: HubLayout, frames: dict) -> None:
    """Stop, with what to change, where one boolean hub would unite more than :data:`MAX_HUB_NODES` nodes."""
    used = np.unique(struts)
    hub_nodes = used[[v not in frames for v in used.tolist()]] if frames else used
    if not len(hub_nodes):
        return
    labels, size = np.unique(lay.labels[hub_nodes], return_counts=True)
    if size.max() <= MAX_HUB_NODES:
        return
    members = hub_nodes[lay.labels[hub_nodes] == labels[np.argmax(size)]]
    centre = nodes[members].mean(axis=0)
    at = nodes[members[np.argmin(np.linalg.norm(nodes[members] - centre, axis=1))]]
    raise InputError(
        f"the B-rep would unite {int(size.max())} of the lattice's {len(used)} nodes near ({at[0]:.4g}, {at[1]:.4g}, {at[2]:.4g}) "
        "in one boolean, which does not finish: their struts overlap each other along their whole length, in cells much "
        "wider than the layer is thick (thin walls); --stl-only writes the lattice as a mesh, and a --cell-size nearer "
        "the layer's thickness keeps the struts apart"
    )


def fuse_lattice(
    nodes: np.ndarray,
    struts: np.ndarray,
    radii_ends: np.ndarray,
    with_nodes: bool = True,
    node_scale: float = 1.3,
    engine=None,
    progress=None,
    layout: HubLayout | None = None,
    direct: bool = True,
    bodies: int = 1,
    seams: dict[int, np.ndarray] | None = None,
    trim: TrimPlan | None = None,
    crossings: bool = True,
    idle: Callable[[], None] | None = None,
) -> FuseResult:
    """Build and fuse the lattice into valid solids, one per connected piece of the lattice.

    Parameters
    ----------
    nodes : (n, 3) float
    struts : (m, 2) int
    radii_ends : (m, 2) float
        Strut radius at each end (equal for cylinders).
    with_nodes : bool
        Spheres at the nodes (``--nodes sphere``).
    node_scale : float
        Smallest sphere radius over the largest strut radius at the node.
    engine : cqcell.engine.Engine or None
        Where the boolean hubs are built, as tasks of a few dozen hubs
        each; None builds them here, one after another.
    progress : callable or None
        Called as ``progress(done, total)`` while nodes and hubs are built.
    layout : HubLayout or None
        Spheres and cut points, when the caller already has them (the mesh
        engine uses the same).
    direct : bool
        Build clean nodes face by face (:mod:`cqcell.cad.direct`) and only
        the other hubs by boolean. False builds every hub by boolean.
    bodies : int
        Connected pieces of the lattice: the result must hold as many valid solids.
    seams : dict or None
        Node -> direction (3,) that its sphere's seam should face where
        possible: into a skin, which hides it (:func:`hidden_seam_frames`).
    trim : TrimPlan or None
        Cuts at the cells' envelope (``--trim``): its nodes are built as
        hubs, each sphere and strut piece cut before the hub's boolean. Where
        that does not fuse, CadError is raised at once, without the
        every-hub-by-boolean retry: the caller builds the lattice untrimmed.
    crossings : bool
        Also build face by face the nodes whose struts cross outside the
        sphere in pairs (:mod:`cqcell.cad.crossing`); False leaves them to
        the boolean hubs.
    idle : callable or None
        Called once, when the boolean hubs turn out to be built here: the
        engine's workers then have nothing of the B-rep to do, and the
        caller may give them other work.

    Returns
    -------
    FuseResult
    """
    lay, frames, t, partner = build_plan(nodes, struts, radii_ends, with_nodes, node_scale, layout, direct, seams, trim, crossings)
    _refuse_giant_hubs(nodes, struts, lay, frames)
    if idle is not None:
        idle = _once(idle)  # the build may start again, with every hub by boolean
    try:
        return _fuse(nodes, struts, radii_ends, with_nodes, lay, frames, t, engine, progress, bodies, seams, trim, partner, idle)
    except CadError as exc:
        if not frames or trim is not None:
            # A trimmed lattice goes back to the caller, which builds it untrimmed: directly, as a rule, where
            # every hub by boolean with its cuts took 13 minutes on a chamfered rod and still failed.
            raise
        log.warning("the directly built lattice did not fuse (%s); building every hub by boolean", exc)
        return _fuse(nodes, struts, radii_ends, with_nodes, lay, {}, t, engine, progress, bodies, seams, trim, idle=idle)


def _once(fn: Callable[[], None]) -> Callable[[], None]:
    """``fn``, called on the first call only."""
    done = []

    def call() -> None:
        if not done:
            done.append(True)
            fn()

    return call


def hub_jobs(
    nodes, struts, radii_ends, with_nodes, lay: HubLayout, clean: np.ndarray, seams: dict | None = None, trim: TrimPlan | None = None
) -> list:
    """One job per hub that has a node not built directly: its spheres (with a seam direction, if any) and the half-struts that leave it.

    With ``trim``, each sphere and half-strut carries the cuts that reach it.
    """
    R, A, B, M, rA, rB, rM, labels = lay.R, lay.A, lay.B, lay.M, lay.r_A, lay.r_B, lay.r_M, lay.labels
    tol = 1e-6 * float(np.median(lay.length))

    def stub(k, p0, p1, r0, r1):
        cuts = [] if trim is None else [c for c in trim.strut_cuts[k] if crosses(c, p0, p1, r0, r1, tol)]
        return (p0, p1, r0, r1, cuts) if cuts else (p0, p1, r0, r1)

    groups: dict[int, tuple[list, list]] = {}
    for v in np.unique(struts).tolist():
        if clean[v]:
            continue
        sp, _ = groups.setdefault(int(labels[v]), ([], []))
        if with_nodes:
            cuts = [] if trim is None else trim.sphere_cuts(v, nodes[v], float(R[v]), tol)
            sp.append((nodes[v], float(R[v]), (seams or {}).get(v), cuts))
    for k, (a, b) in enumerate(struts.tolist()):
        la, lb = int(labels[a]), int(labels[b])
        if la == lb:
            if la in groups:  # inside one hub: the whole strut belongs to it
                groups[la][1].append(stub(k, nodes[a], nodes[b], float(radii_ends[k, 0]), float(radii_ends[k, 1])))
            continue
        if la in groups:
            groups[la][1].append(stub(k, M[k], A[k], float(rM[k]), float(rA[k])))
        if lb in groups:
            groups[lb][1].append(stub(k, M[k], B[k], float(rM[k]), float(rB[k])))
    return [groups[k] for k in sorted(groups)]


def _fuse(
    nodes,
    struts,
    radii_ends,
    with_nodes,
    lay: HubLayout,
    frames: dict,
    t,
    engine,
    progress,
    bodies: int = 1,
    seams=None,
    trim=None,
    partner=None,
    idle=None,
) -> FuseResult:
    """Build the nodes in ``frames`` face by face and the other hubs by boolean, then glue; ``t`` from :func:`end_rings`."""
    fuzzy = 1e-6 * float(np.median(lay.length))
    t0 = time.perf_counter()
    frames = dict(frames)
    direct_part: list[TopoDS_Shape] = []
    t_direct = 0.0
    for _ in range(3):
        clean = np.zeros(len(nodes), dtype=bool)
        clean[list(frames)] = True
        jobs = hub_jobs(nodes, struts, radii_ends, with_nodes, lay, clean, seams, trim)
        total = len(jobs) + len(frames)
        batch = _Hubs(engine, jobs, fuzzy)
        if idle is not None and batch.batch is None:
            idle()
        try:
            done_direct = 0
            if frames:

                def tick(k):
                    nonlocal done_direct
                    done_direct = k
                    if progress:
                        progress(done_direct + batch.hubs_done(), total)

                try:
                    part = direct_solids(nodes, struts, radii_ends, lay.R, lay.M, t, frames, tick, partner)
                except Exception as exc:  # a kernel exception: the caller's all-boolean fallback applies
                    raise CadError(f"the face-by-face build raised {type(exc).__name__}: {exc}") from exc
                if part.failed:
                    log.info("%d node(s) rejected face by face; building them by boolean", len(part.failed))
                    for v in part.failed:
                        del frames[v]
                    batch.cancel()
                    continue
                direct_part = part.solids
            t_direct = time.perf_counter() - t0
            hubs = batch.wait(lambda d: progress(done_direct + d, total) if progress else None)
        except BaseException:
            batch.cancel()
            raise
        break
    else:
        raise CadError("nodes kept failing to build face by face")
    shapes = direct_part + hubs
    t1 = time.perf_counter()
    if len(shapes) == 1:
        shape, mode = shapes[0], "none"
        if count(shape, TopAbs_SOLID) != bodies or not is_valid(shape, parallel=True):
            raise CadError("the lattice built face by face is not a valid solid")
    else:
        shape, mode = None, ""
        for glue, name in ((BOPAlgo_GlueFull, "full"), (BOPAlgo_GlueShift, "shift"), (None, "off")):
            candidate = _try_fuse(shapes, 0.0, glue)
            if candidate is None:
                log.warning("glue mode %s: the OCCT fuse reported an error; trying the next mode", name)
                continue
            solids = count(candidate, TopAbs_SOLID)
            valid = solids == bodies and is_valid(candidate, parallel=True)  # one check of the whole lattice, not two
            if valid:
                shape, mode = candidate, name
                break
            log.warning("glue mode %s gave %d solid(s)%s; trying the next mode", name, solids, ", invalid" if solids == bodies else "")
        if shape is None:
            raise CadError(f"the node hubs did not fuse into {bodies} valid solid(s) in any glue mode")
    filled_shape, filled = without_cavities(shape)
    if filled and is_valid(filled_shape, parallel=True):
        shape = filled_shape
    else:
        filled = 0
    t2 = time.perf_counter()
    return FuseResult(shape, volume(shape), t1 - t0, t2 - t1, len(hubs), mode, len(frames), filled, t_direct, batch.task_seconds)


_MIN_TASK_HUBS = 64  # fewer hubs are built here: a worker's start and OCCT import cost about 3 s
_HUBS_PER_TASK = 6  # a task's overhead is milliseconds, a hub's boolean about 0.3 s
_TASKS_PER_WORKER = 32


class _Hubs:
    """Boolean hubs being built: as engine tasks in chunks, or here at :meth:`wait`."""

    def __init__(self, engine, jobs: list, fuzzy: float) -> None:
        self.jobs, self.fuzzy, self.batch, self.chunks = jobs, fuzzy, None, []
        self.task_seconds: tuple[float, ...] = ()
        if engine is None or engine.serial or len(jobs) < _MIN_TASK_HUBS:
            return
        from .tasks import hub_chunk

        # Small chunks, the costliest (most pieces) sent first, keep both workers busy to the end: 8 chunks of 36
        # hubs left one worker idle for a sixth of the demo's hub time. Results come back in job order, so the
        # glued solid does not depend on how many workers built it or in which order.
        n = min(len(jobs), _TASKS_PER_WORKER * engine.nworkers(), max(1, len(jobs) // _HUBS_PER_TASK))
        bounds = np.linspace(0, len(jobs), n + 1).astype(int)
        self.chunks = [jobs[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        cost = [sum(len(sp) + len(st) for sp, st in c) for c in self.chunks]
        self.order = sorted(range(n), key=lambda i: -cost[i])
        self.batch = engine.start_map(hub_chunk, [self.chunks[i] for i in self.order], fuzzy=fuzzy)

    def hubs_done(self) -> int:
        if self.batch is None:
            return 0
        return sum(len(self.chunks[i]) for i, f in zip(self.order, self.batch.futures, strict=True) if f.done())

    def wait(self, progress=None) -> list[TopoDS_Shape]:
        """Every hub, in job order; ``progress(done)`` while waiting."""
        if self.batch is None:
            out = []
            for sp, st in self.jobs:
                out.append(build_hub(sp, st, self.fuzzy))
                if progress:
                    progress(len(out))
            return out
        from .tasks import hubs_from_bytes

        done = 0

        def tick(i, _):
            nonlocal done
            done += len(self.chunks[self.order[i]])
            if progress:
                progress(done)

        sent = self.batch.wait(tick)
        results = [None] * len(sent)
        for i, r in zip(self.order, sent, strict=True):
            results[i] = r
        self.task_seconds = tuple(round(sec, 4) for _, sec in results)
        return [h for data, _ in results for h in hubs_from_bytes(data)]

    def cancel(self) -> None:
        if self.batch is not None:
            self.batch.cancel()
