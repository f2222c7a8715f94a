"""The skins' stage: slabs beside the lattice, its nodes embedded in them, one solid and one shell.

:mod:`cqcell.skin` gives the slabs and node positions as arrays; here they
join a run. The printable mesh is the manifold3d union of the lattice mesh
with the slab meshes, less the drain holes. The B-rep is the fused lattice
with the slab solids (:mod:`cqcell.cad.skin`), built the same way. A closed
B-rep part keeps its own CAD faces as the skin's outer face.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from dataclasses import replace as dataclasses_replace
from typing import TYPE_CHECKING

import manifold3d as m3
import numpy as np
import trimesh

from .config import Config, Core, NodeMode
from .errors import CadError, InputError
from .skin import Refined, SkinPlan, drain_points, plan, refine, skin_frames, skin_struts, slab_mesh, without_pinches
from .surface.distance import depth_inside
from .truss.graph import LatticeGraph
from .truss.layout import lattice_layout

if TYPE_CHECKING:
    from .mesh_out.stl import MeshCheck

log = logging.getLogger(__name__)

#: Greatest distance of a skin's outer face from the input, as a fraction of the thinnest skin.
FACE_TOLERANCE = 0.1
#: How far inside a skin's outer face a node sphere stays, as a fraction of the skin.
NODE_MARGIN = 0.1
#: Voids of the skinned mesh below this fraction of a strut length cubed are slivers, and filled.
SLIVER_VOID = 1e-3


@dataclass(eq=False)
class Slab:
    """One skin or core as a closed, outward-wound triangle mesh."""

    name: str
    mesh: trimesh.Trimesh
    depth_from: float
    depth_to: float | None


def skin_plan(cfg: Config, closed: bool) -> SkinPlan:
    """The run's slabs (:func:`cqcell.skin.plan`)."""
    if cfg.drain_holes and not closed:
        raise InputError("--drain-holes drains the spaces inside a closed part; an open surface has none: leave it out")
    return plan(cfg.skin, cfg.inner_skin, cfg.core, closed, cfg.offset, cfg.layers)


def without_skin_struts(g: LatticeGraph, p: SkinPlan) -> LatticeGraph:
    """The graph less the struts that lie in a skin, which the skin replaces."""
    inside = skin_struts(g.height, g.struts, p)
    return g.keeping(~inside) if inside.any() else g


def embed(surface, g: LatticeGraph, cfg: Config, p: SkinPlan) -> int:
    """Move the graph's skin-side nodes deep enough that their spheres stay inside the skins; the count moved.

    Raises
    ------
    InputError
        When a skin is thinner than half the strut diameter: the struts could
        not overlap it by that much.
    """
    d = 2.0 * float(g.radii_ends.max())
    for flag, t in (("--skin", p.outer), ("--inner-skin", p.inner)):
        if t > 0 and t < 0.5 * d * (1 + NODE_MARGIN):
            least = 0.5 * d * (1 + NODE_MARGIN)
            raise InputError(
                f"a skin of {t:.4g} ({flag}) is thinner than the struts need to overlap it (half their diameter, "
                f"{0.5 * d:.4g}); use {flag} {least:.3g} or more, or struts of at most {2 * t / (1 + NODE_MARGIN):.3g}"
            )
    with_nodes = cfg.nodes is NodeMode.SPHERE
    margin = NODE_MARGIN * min(t for t in (p.outer, p.inner) if t > 0)
    moved = np.zeros(len(g.nodes), dtype=bool)
    for _ in range(4):
        # Moving a node changes its struts' angles and so its sphere: repeat until every sphere fits.
        reach = lattice_layout(g.nodes, g.struts, g.radii_ends, with_nodes, cfg.node_scale).R.copy()
        # Without spheres a strut's own end disc reaches its radius from the node.
        np.maximum.at(reach, g.struts[:, 0], g.radii_ends[:, 0])
        np.maximum.at(reach, g.struts[:, 1], g.radii_ends[:, 1])
        depth, inward = skin_frames(surface, g.nodes, g.height, p)
        shortfall = reach + margin - depth
        go = shortfall > 1e-6 * cfg.cell_size
        if not go.any():
            break
        g.nodes = g.nodes + np.where(go, shortfall, 0.0)[:, None] * inward
        moved |= go
    return int(moved.sum())


def seam_directions(surface, g: LatticeGraph, p: SkinPlan) -> dict[int, np.ndarray]:
    """Node -> the direction into its skin's material, for every node on a skin side (where its sphere hides a seam)."""
    depth, inward = skin_frames(surface, g.nodes, g.height, p)
    return {int(v): -inward[v] for v in np.flatnonzero(np.isfinite(depth))}


def _refined(res, tolerance: float, most: int, mesh=None) -> tuple[Refined, list[np.ndarray]]:
    """The run's surface mesh (or ``mesh``, on the same points) refined for its slabs, less the elements at pinch vertices (:func:`without_pinches`)."""
    m = res.mesh if mesh is None else mesh
    elements = without_pinches([m.quads, m.tris])
    return refine(res.surface, m.points, elements, tolerance, most), elements


def _slab(res, refined: Refined, name: str, a: float, b: float | None) -> Slab:
    mesh = slab_mesh(res.surface, refined, res.mesh.points, res.offsets.layers, res.config.offset, a, b)
    return Slab(name, mesh, a, b)


def panel_slabs(res, p: SkinPlan) -> tuple[list[Slab], float]:
    """The skins of an open surface as closed meshes, refined until the outer face follows the input; and the free space's volume."""
    refined, _ = _refined(res, FACE_TOLERANCE * min(t for t in (p.outer, p.inner) if t > 0), 3)
    slabs = [_slab(res, refined, name, a, b) for name, a, b in p.slabs()]
    return slabs, float(_slab(res, refined, "free", p.outer, p.height - p.inner).mesh.volume)


def hollows(res, p: SkinPlan, beyond: bool = False) -> tuple[list[Slab], Slab | None, float]:
    """What a closed part loses inside its skin: the lattice's space and, for a hollow core, the core; and how deep they lie.

    The lattice's space covers only the cells that were kept: where cells
    are left out (walls thinner than the layer, fillets tighter than it,
    struts that crowd), the part stays solid. A hollow core spans the cells
    left out for crowding too, since their layer holds. With ``beyond``, and every cell kept, also the
    part beyond the lattice's space, closed: the space is then the part's
    inner offset less it (:func:`cqcell.cad.skin.inner_offset`). The
    least depth of the hollows' vertices in the tessellated part comes last.

    Raises
    ------
    InputError
        For a hollow core when cells were left out where the layer does not
        hold: the core would have no closed inner skin. Where a hollow would
        cross the part's faces.
    """
    # Inner faces need not follow the input as closely as a skin's outer face: within a fifth of the skin.
    refined, elements = _refined(res, 2 * FACE_TOLERANCE * p.outer, 2)
    out = [_slab(res, refined, "lattice space", p.outer, p.height - p.inner)]
    left = _left_out(res, elements)
    if p.core is Core.HOLLOW:
        # Cells left out only where struts crowd keep a layer that holds: the core spans them, and they stay solid.
        spans = res.mesh if res.layer_mesh is None else res.layer_mesh
        spanned, held = (refined, elements) if spans is res.mesh else _refined(res, 2 * FACE_TOLERANCE * p.outer, 2, spans)
        core = _slab(res, spanned, "hollow core", p.height, None)
        if not core.mesh.is_watertight:
            unheld = spans.n_elements - sum(len(e) for e in held)
            unheld += res.report.get("offset", {}).get("thinning", {}).get("elements_left_out", 0)
            where = f"it does not hold at {unheld} of its cells" if unheld else "its far side does not close"
            raise InputError(
                f"--core hollow needs the layer all round the part, but {where} (walls thinner than the layer, fillets "
                "tighter than it); use --core solid, or a smaller --offset or fewer --layers"
            )
        out.append(core)
    # The hollows become inner shells of the part with no boolean against it, so none may cross its faces.
    depth = [depth_inside(res.surface, np.asarray(h.mesh.vertices)) for h in out]
    crossing = [(h.name, d) for h, d in zip(out, depth) if (d < 0).any()]
    if crossing:
        name, d = crossing[0]
        raise InputError(
            f"the {name} would cross the part's faces ({int(np.count_nonzero(d < 0))} of its points lie outside the "
            f"part, up to {-float(d.min()):.3g} out): the part has walls thinner than the skin and the layer on both "
            "sides; use a smaller --offset or --skin"
        )
    rest = None
    if beyond and left == 0:
        rest = _slab(res, refined, "beyond the lattice's space", p.height - p.inner, None)
        rest = rest if rest.mesh.is_watertight else None
    return out, rest, min(float(d.min()) for d in depth)


def _left_out(res, elements: list[np.ndarray]) -> int:
    """Cells the layer leaves out: at pinch vertices, where it thinned too far, and where struts crowd."""
    left = len(res.mesh.quads) + len(res.mesh.tris) - sum(len(e) for e in elements)
    left += res.report.get("offset", {}).get("thinning", {}).get("elements_left_out", 0)
    return left + res.report.get("lattice", {}).get("elements_left_out_crowded", 0)


def drains(res, p: SkinPlan, floor: trimesh.Trimesh) -> np.ndarray:
    """(k, 3) float: where drain holes start, at the lowest points of ``floor``; empty without holes.

    A hollow core drains through its inner skin, so its holes start at the
    core's floor and pass down through every skin; otherwise they start at
    the floor of the lattice's space.
    """
    cfg = res.config
    if not cfg.drain_holes:
        return np.zeros((0, 3))
    return drain_points(np.asarray(floor.vertices), cfg.drain_count, max(cfg.drain_holes, 0.25 * p.outer))


def drill_length(res, points: np.ndarray) -> float:
    """Length of a drill from the highest start point down past the part's bottom."""
    zmin = float(res.surface.bbox[0, 2])
    return float(points[:, 2].max() - zmin) + 2.0 * float(res.config.drain_holes)


def _manifold(mesh: trimesh.Trimesh) -> m3.Manifold:
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.uint64)
    return m3.Manifold(m3.Mesh64(vert_properties=v, tri_verts=f))


def _drills(holes: np.ndarray, diameter: float, length: float, segments: int) -> list[m3.Manifold]:
    out = []
    for q in holes:
        # From half a diameter above the start down through everything below it.
        c = m3.Manifold.cylinder(length, 0.5 * diameter, 0.5 * diameter, max(segments, 24))
        out.append(c.translate([float(q[0]), float(q[1]), float(q[2]) + 0.5 * diameter - length]))
    return out


def skinned_mesh(lattice: trimesh.Trimesh, sk: Skinned, segments: int) -> m3.Manifold:
    """The lattice united with the skins: an open surface's slabs, or a closed part less its hollows and drills."""
    if sk.part is None:
        return m3.Manifold.batch_boolean([_manifold(lattice)] + [_manifold(s.mesh) for s in sk.slabs], m3.OpType.Add)
    hollow = m3.Manifold.batch_boolean([_manifold(s.mesh) for s in sk.slabs], m3.OpType.Add)
    out = (_manifold(sk.part) - hollow) + _manifold(lattice)
    drills = _drills(sk.holes, sk.diameter, sk.length, segments)
    return out - m3.Manifold.batch_boolean(drills, m3.OpType.Add) if drills else out


#: Density in g/cm3 of the materials of :data:`cqcell.fem.MATERIALS`.
DENSITY = {"ti6al4v": 4.43, "316l": 7.99, "alsi10mg": 2.67, "in718": 8.19, "pa12": 1.01, "resin": 1.15}
#: Cubic centimetres per cubic model unit.
CM3 = {"mm": 1e-3, "inch": 16.387064}


def mass_g(volume: float, material: str, units: str) -> float | None:
    """Grams of ``volume`` (cubic model units) in ``material``; None for a material without a density here."""
    rho = DENSITY.get(material)
    return None if rho is None else volume * CM3[units] * rho


@dataclass(eq=False)
class Skinned:
    """The skins of a run, and what they add to its solid and its mesh.

    On an open surface the skins are ``slabs`` united with the lattice. On a
    closed ``part`` they are what is left of it once the ``slabs`` (the
    lattice's space, a hollow core) and the drill holes are taken away.
    """

    plan: SkinPlan
    slabs: list[Slab]
    part: trimesh.Trimesh | None
    holes: np.ndarray
    bodies: int
    diameter: float
    length: float
    free: float
    skin_faces: int | None = None
    cad_part: object | None = None  # the part's CAD solids as one TopoDS_Shape, when the skin's outer face is theirs
    outer_faces: str = "faceted"  # "cad" with ``cad_part``; otherwise why not, for the report
    beyond: Slab | None = None  # the part beyond the lattice's space, with ``inner``
    inner: object | None = None  # the part's inner offset (TopoDS_Shape): the skin's inner face, where it exists
    inner_faces: str = "faceted"  # "cad" with ``inner``; otherwise why not, for the report

    def brep(self, fused, engine=None, limit: float | None = None, limit_given: bool = False):
        """The fused lattice (:class:`cqcell.cad.fuse.FuseResult`) with its skins and drain holes.

        With an ``engine`` that has workers, the boolean runs as a task and
        is stopped after ``limit`` seconds: OCCT's boolean can run for hours
        on some parts, and cannot be interrupted in this process.
        ``limit_given`` says the user chose it, for the error's advice.
        """
        from .cad.skin import readable
        from .cad.solids import volume

        try:
            if engine is None or engine.serial:
                shape, self.skin_faces = self._joined(fused.shape)
            else:
                shape, self.skin_faces = self._joined_on(engine, fused.shape, limit, limit_given)
        except CadError as exc:
            # OCCT's one boolean of the whole lattice with its skins; the mesh engine does not depend on it.
            raise InputError(
                f"the lattice with its skins did not come out as one valid B-rep solid ({exc}): the CAD kernel's boolean "
                "of the lattice with its skins fails on this part; --stl-only writes it as a watertight STL and 3MF without the B-rep"
            ) from None
        shape = readable(shape)
        return dataclasses_replace(fused, shape=shape, volume=volume(shape))

    def _joined_on(self, engine, lattice, limit: float | None, limit_given: bool):
        """:meth:`_joined` as an ``engine`` task, stopped after ``limit`` seconds."""
        from .cad.tasks import from_bytes, to_bytes

        portable = self.with_shapes(to_bytes)
        # Scattered, not sent in the task itself: a graph of tens of MB makes dask warn on the user's terminal.
        pending = engine.submit(joined_task, engine.share(portable), engine.share(to_bytes(lattice)))
        try:
            data, faces = pending.result(timeout=limit)
        except TimeoutError:
            shown = f"{limit:.0f}" if limit >= 10 else f"{limit:g}"
            longer = f"a --skin-time-limit above {shown}" if limit_given else "--skin-time-limit S"
            raise InputError(
                f"the CAD kernel's boolean of the lattice with its skins ran past {shown} s on this part and was stopped; "
                f"--stl-only writes it as a watertight STL and 3MF without the B-rep, or {longer} lets the kernel run longer"
            ) from None
        return from_bytes(data), faces

    def _joined(self, lattice):
        """The lattice (TopoDS_Shape) with the skins, and the count of the skins' faces."""
        from .cad.skin import drill, face_count, faceted_solid, lightened, with_skins

        if self.part is None:
            solids = [faceted_solid(np.asarray(s.mesh.vertices), np.asarray(s.mesh.faces)) for s in self.slabs]
            return with_skins(lattice, solids, self.bodies), sum(face_count(s) for s in solids)
        part = self.cad_part if self.cad_part is not None else faceted_solid(np.asarray(self.part.vertices), np.asarray(self.part.faces))
        drills = [drill(q, self.diameter, self.length) for q in self.holes]
        cores = [faceted_solid(np.asarray(s.mesh.vertices), np.asarray(s.mesh.faces)) for s in self.slabs[1:]]
        if self.inner is None:
            space = faceted_solid(np.asarray(self.slabs[0].mesh.vertices), np.asarray(self.slabs[0].mesh.faces))
            shape = lightened(part, space, cores, lattice, drills, self.bodies)
        else:
            # The space is the part's inner offset less the part beyond it, cut with the lattice in one boolean.
            space = self.inner
            beyond = faceted_solid(np.asarray(self.beyond.mesh.vertices), np.asarray(self.beyond.mesh.faces))
            shape = lightened(part, space, cores, lattice, drills, self.bodies, beyond)
        return shape, sum(face_count(s) for s in [*cores, space, part])

    def with_shapes(self, convert) -> Skinned:
        """A copy whose CAD shapes (``cad_part``, ``inner``) are ``convert``-ed: to BRep bytes for a worker, and back."""
        return dataclasses_replace(
            self,
            cad_part=None if self.cad_part is None else convert(self.cad_part),
            inner=None if self.inner is None else convert(self.inner),
        )

    def mesh(self, lattice: trimesh.Trimesh, length: float, segments: int) -> tuple[trimesh.Trimesh, MeshCheck]:
        """The lattice mesh with its skins, float32-safe, without sliver voids or loose crumbs, and its check.

        Where the lattice's space reaches into a part's corners and edges,
        the union can leave slivers of it closed off from the rest: voids of
        a few triangles and next to no volume, each a part of its own to a
        slicer. They are filled; a closed space the size of a cell is not.
        """
        mesh, check, notes = self._mesh(lattice, length, segments)
        for note in notes:
            log.warning(*note)
        return mesh, check

    def _mesh(self, lattice: trimesh.Trimesh, length: float, segments: int) -> tuple[trimesh.Trimesh, MeshCheck, list[tuple]]:
        """:meth:`mesh`, and its warnings as logging arguments, unlogged."""
        from .mesh_out.stl import check_mesh, clean_mesh, without_cavity_shells, without_strays

        mesh = clean_mesh(skinned_mesh(lattice, self, segments), length)
        filled, largest, voids = without_cavity_shells(mesh, SLIVER_VOID * length**3)
        notes = []
        if voids:
            notes.append(
                (
                    "filled %d sliver void(s) of the lattice's space, of up to %.3g across, that the skins closed off in the "
                    "part's corners and edges, so that no powder or resin is trapped there",
                    voids,
                    largest,
                )
            )
        # The union with the part can part a crumb of a strut from the rest where it grazes a skin's face: it would print loose.
        kept, check, _, loose = without_strays(filled, check_mesh(filled, self.bodies), self.bodies, length, True)
        if loose:
            notes.append(
                (
                    "left out %d loose crumb(s) of the lattice that the skins' union parted from it (each under a thousandth of a strut length cubed)",
                    loose,
                )
            )
        return kept, check, notes

    def drained(self, lattice: trimesh.Trimesh, length: float, segments: int) -> tuple[Skinned, trimesh.Trimesh, MeshCheck]:
        """These skins with a drain hole more at the lowest point of each pocket of the free space that the holes miss, and their mesh and its check (:meth:`mesh`).

        The lattice's nodes and struts can close a pocket of the space off
        from the rest, next to cells left out as solid (a plate's bolt holes:
        four pockets), and the holes at the lowest points do not reach it.
        The drills go down from each pocket's floor through every skin below.
        Without drain holes asked for, nothing is added.
        """
        from .mesh_out.stl import cavity_floors

        if not len(self.holes):
            return self, *self.mesh(lattice, length, segments)
        mesh, check, notes = self._mesh(lattice, length, segments)
        if not check.cavities:
            for note in notes:
                log.warning(*note)
            return self, mesh, check
        floors = cavity_floors(mesh)
        # The drill reaches from the highest start down past the part's bottom.
        top = float(self.holes[:, 2].max())
        more = dataclasses_replace(
            self, holes=np.vstack([self.holes, floors]), length=self.length + max(0.0, float(floors[:, 2].max()) - top)
        )
        log.warning(
            "drilled %d drain hole(s) more, one at the floor of each pocket of the lattice's space that the lattice closes off "
            "from the rest (next to cells left out as solid), so that powder or resin escapes there too",
            len(floors),
        )
        return more, *more.mesh(lattice, length, segments)

    def part_volume(self) -> float:
        """The closed part's volume: its CAD solids' where the skin keeps their faces, else its mesh's."""
        if self.cad_part is not None:
            from .cad.solids import volume

            return volume(self.cad_part)
        return float(self.part.volume)

    def skin_volume(self) -> float:
        if self.part is None:
            return sum(float(s.mesh.volume) for s in self.slabs)
        return self.part_volume() - self.free - sum(float(s.mesh.volume) for s in self.slabs[1:])

    def report(self, lattice_volume: float, total: float, material: str, units: str) -> dict:
        """Volumes, mass and, on a closed part, the weight saved against the solid part."""
        skins = self.skin_volume()
        out = {
            "slabs": [{"name": s.name, "from": s.depth_from, "to": s.depth_to, "volume": float(s.mesh.volume)} for s in self.slabs],
            "skin_volume": skins,
            "lattice_volume": total - skins,
            "lattice_volume_with_overlap": lattice_volume,
            "total_volume": total,
            "free_space_volume": self.free,
            "relative_density": (total - skins) / self.free if self.free > 0 else None,
            "material": material,
            "mass_g": mass_g(total, material, units),
            "drain_holes": [[float(c) for c in q] for q in self.holes],
            "skin_faces": self.skin_faces,
            "outer_faces": self.outer_faces,
            "inner_faces": self.inner_faces,
        }
        if self.part is not None:
            part = self.part_volume()
            out["part_volume"] = part
            out["weight_saved"] = 1.0 - total / part
        return out


def _part(res) -> trimesh.Trimesh:
    """The closed input as an outward-wound mesh."""
    s = res.surface
    mesh = trimesh.Trimesh(s.vertices, s.faces, process=False)
    return mesh if mesh.volume > 0 else trimesh.Trimesh(s.vertices, s.faces[:, ::-1], process=False)


def joined_task(skinned: Skinned, lattice: bytes) -> tuple[bytes, int]:
    """Worker task: :meth:`Skinned._joined` of a lattice's BRep bytes, with CAD shapes sent as BRep bytes too."""
    from .cad import fuse
    from .cad.tasks import from_bytes, to_bytes

    # The hubs are built by now and this is the only task: OCCT's own threads may take the worker machine's cores,
    # which the hub tasks turned off on this worker.
    fuse.serial_kernel(False)
    shape, faces = skinned.with_shapes(from_bytes)._joined(from_bytes(lattice))
    return to_bytes(shape), faces


def prepare(res) -> Skinned:
    """The run's skins, the lattice's free space and the drain holes, with a warning for spaces left closed."""
    p, cfg = res.skins, res.config
    bodies = len(res.prepared.bodies) if res.prepared is not None else 1
    if p.core is None:
        parts, free = panel_slabs(res, p)
        return Skinned(p, parts, None, np.zeros((0, 3)), bodies, 0.0, 0.0, free)
    prep = res.prepared
    cad_bodies = prep is not None and prep.deflection is not None and all(b.brep is not None for b in prep.bodies)
    parts, rest, depth = hollows(res, p, beyond=cad_bodies)  # the part beyond the layer only serves a CAD part's inner offset
    holes = drains(res, p, parts[-1].mesh)
    if not len(holes):
        what = "the hollow core and the lattice's space are" if p.core is Core.HOLLOW else "the lattice's space is"
        log.warning(
            "%s closed inside the skin: powder or resin stays trapped there; --drain-holes D drills %d hole(s) of diameter D at the lowest points",
            what,
            cfg.drain_count,
        )
    length = drill_length(res, holes) if len(holes) else 0.0
    cad_part, outer = _cad_part(res, depth)
    inner, why = _inner_offset(res, p, cad_part, rest)
    if inner is not None:
        parts[0] = Slab(parts[0].name, _without(inner[1], rest.mesh), parts[0].depth_from, parts[0].depth_to)
    return Skinned(
        p,
        parts,
        _part(res),
        holes,
        bodies,
        float(cfg.drain_holes or 0.0),
        length,
        float(parts[0].mesh.volume),
        cad_part=cad_part,
        outer_faces=outer,
        beyond=None if inner is None else rest,
        inner=None if inner is None else inner[0],
        inner_faces=why,
    )


def _inner_offset(res, p: SkinPlan, cad_part, rest: Slab | None) -> tuple[tuple | None, str]:
    """The part's CAD solids offset a skin inwards, as a shape and its mesh, and ``"cad"``; or None and why not.

    Both the STEP and the STL then bound the lattice's space by that offset,
    so the skin is the same thickness in both.
    """
    if cad_part is None:
        return None, "faceted, as the outer face is"
    if rest is None:
        return None, "faceted: cells were left out, so the lattice's space does not follow the whole part"
    if _depth(res, rest) < p.outer + 2 * res.prepared.deflection:
        return None, "faceted: the part beyond the lattice's space comes too close to the skin"
    from .cad.skin import boundary_mesh, inner_offset

    inner = inner_offset(cad_part, p.outer)
    if inner is None:
        return None, "faceted: OCCT's offset of the part's faces failed (a fillet or wall thinner than the skin)"
    vertices, faces = boundary_mesh(inner, res.prepared.deflection)
    return (inner, trimesh.Trimesh(vertices, faces, process=False)), "cad"


def _without(mesh: trimesh.Trimesh, tool: trimesh.Trimesh) -> trimesh.Trimesh:
    """``mesh`` less ``tool`` (manifold3d)."""
    out = (_manifold(mesh) - _manifold(tool)).to_mesh64()
    return trimesh.Trimesh(np.asarray(out.vert_properties)[:, :3], np.asarray(out.tri_verts), process=False)


def _depth(res, slab: Slab) -> float:
    """Least depth of the slab's vertices in the tessellated part; negative where one lies outside it."""
    return float(depth_inside(res.surface, np.asarray(slab.mesh.vertices)).min())


def _cad_part(res, depth: float) -> tuple[object | None, str]:
    """The chosen bodies' CAD solids as one shape, for the skin's outer face, and ``"cad"``; or None and why it stays faceted.

    The hollows are built from the tessellation, so the CAD faces bound them
    only where they lie clear inside: each of their vertices at least twice
    the tessellation's deflection (every triangle's distance from its face)
    deep in the tessellated part: ``depth`` is the least (:func:`hollows`).
    """
    prep = res.prepared
    if prep is None or prep.deflection is None:
        return None, "faceted: the input is a mesh"
    if any(b.brep is None for b in prep.bodies):
        return None, "faceted: a body is not the whole of one closed CAD solid"
    if depth < 2 * prep.deflection:
        return None, f"faceted: the lattice's space comes within {depth:.3g} of the tessellated part (deflection {prep.deflection:.3g})"
    from .cad.skin import exact_part

    return exact_part([b.brep for b in prep.bodies]), "cad"
