"""Parameters of every stage, as one frozen dataclass loaded from flags or TOML."""

from __future__ import annotations

import dataclasses
import enum
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from .errors import InputError


class OffsetMethod(enum.StrEnum):
    """How the offset surface is computed (thesis §3.7)."""

    FAST = "fast"
    POINTCLOUD = "pointcloud"


class Flattening(enum.StrEnum):
    """How a partition is flattened (thesis §3.4 or a modern parameterisation)."""

    UNFOLD = "unfold"  # the thesis's circle-intersection unfolding
    LSCM = "lscm"  # least-squares conformal map (default, measured best)
    ARAP = "arap"  # as-rigid-as-possible, started from LSCM


class Mesher(enum.StrEnum):
    """How partitions are filled with elements."""

    AUTO = "auto"  # every mesh below, keeping the best (default)
    GRID = "grid"  # grid squares clipped to the partition, band triangles to its boundary
    PATCHES = "patches"  # four-sided partitions as structured patches, on the normal and the polycube-like partitions


class BoundaryMatching(enum.StrEnum):
    """How partitions' meshes are joined (thesis §3.5-3.6 or shared boundary nodes)."""

    SHARED = "shared"  # nodes placed once per boundary line, used by both sides (default, measured best)
    THESIS = "thesis"  # row/column boundary points per partition, matched afterwards


class NodeMode(enum.StrEnum):
    """Spheres at lattice nodes."""

    SPHERE = "sphere"
    NONE = "none"


class FemSupport(enum.StrEnum):
    """How the FEM compression test holds the inner (surface) nodes."""

    CLAMPED = "clamped"  # bonded to the part
    SLIDING = "sliding"  # frictionless platen: held along the normal only


class Side(enum.StrEnum):
    """Which side of a closed part the layer goes (open surfaces follow their normals)."""

    AUTO = "auto"  # closed: in; open: along the normals (against them with flip)
    IN = "in"
    OUT = "out"


class Core(enum.StrEnum):
    """What a lightened closed part keeps beyond its layer."""

    SOLID = "solid"  # the inside stays material
    HOLLOW = "hollow"  # an inner skin, and empty behind it


class Units(enum.StrEnum):
    MM = "mm"
    INCH = "inch"


@dataclass(frozen=True)
class Config:
    """Every parameter of a cqcell run. Lengths are in model units.

    Attributes
    ----------
    cell_size : float
        Target side length L of the surface mesh elements.
    offset : float
        Layer thickness D: distance between the surface and its offset.
    angle_criterion : float
        Largest angle in radians between a face normal and its partition's seed normal.
    sample_length : float or None
        Sampling increment; a third of ``cell_size`` when neither it nor
        ``sampling_criterion`` is given.
    sampling_criterion : float or None
        The bounding box's largest extent divided by this gives the increment.
    layers : int
        Number of cell layers, each of thickness ``offset``.
    flip : bool
        Offset open surfaces against their normals instead of along them.
    side : Side
        Closed parts: ``auto`` and ``in`` put the layer inside the material, ``out`` outside.
    bodies : str
        ``all``, ``largest`` or body indices such as ``"0,2"`` (largest body first).
    faces : str or None
        Region to lattice: a CadQuery selector on B-rep input (``">Z"``), or
        ``normal:X,Y,Z:DEG`` on a mesh.
    strict_offset : bool
        Refuse an offset that folds instead of thinning the layer there.
    cell : str
        Unit-cell template name.
    strut_diameter : float or None
        Constant strut diameter; None chooses 12 % of ``cell_size``, or less
        where neighbouring struts would touch.
    strut_grading : str or None
        Graded diameter: ``linear:D_IN:D_OUT``, ``layers:D1,D2,...`` or an
        expression of x, y, z and h such as ``"0.01 + 0.005*h"``.
    target_density : float or None
        Solve for the diameter that gives this relative density (0-1).
    offset_method : OffsetMethod
        ``fast`` per-vertex offset (default) or the thesis's ``pointcloud``.
    flattening : Flattening
        Partition flattening: ``lscm`` (default), ``arap`` or the thesis's ``unfold``.
    snap_to_samples : bool
        Move inner grid nodes to their nearest sample, as the thesis does.
    boundary_matching : BoundaryMatching
        ``shared`` boundary nodes (default) or the thesis's matching.
    mesher : Mesher
        ``auto`` (default: the best of every mesh below), ``grid`` or ``patches``.
    weld_tolerance : float
        Vertex weld distance relative to the bounding-box diagonal.
    nodes : NodeMode
        Spheres at the nodes (``sphere``, default) or ``none``.
    node_scale : float
        Smallest node-sphere radius over the largest strut radius at the node (at least 1.3 is used).
    units : Units
        Length unit written to STEP and 3MF: ``mm`` (default) or ``inch``.
    templates : str or None
        An extra folder of template ``.toml`` files.
    max_cells : int
        Refuse jobs estimated above this many cells.
    stl_only : bool
        Skip the B-rep: STL and 3MF only.
    trim : bool or None
        Cut node spheres and strut ends back to the cells' envelope (the
        surface side, the outer offset and the open edges), so that the
        lattice stays inside its layer; each cut is a half-space on one
        sphere or strut piece. With skins, only the sides they leave open
        are cut (there the nodes sit inside a skin). None (default): on for
        closed parts and with skins, off on open surfaces. Where the cut
        lattice fails its checks, the run warns and builds it untrimmed.
    beams_3mf : bool
        Also write ``lattice_beams.3mf``: nodes, beams and radii in the 3MF
        Beam Lattice extension, for lattice-native tools (nTop, Netfabb).
    segments : int
        Sides of each strut's polygon in the STL.
    workers : int or None
        Worker processes of the embedded dask cluster (default one per
        core); 1 runs everything in this process.
    scheduler : str or None
        Address of a running dask scheduler (``tcp://host:8786``) to run
        tasks on instead; default ``CQCELL_SCHEDULER`` or the embedded cluster.
    fem : bool
        Write the beam and cell models for CalculiX.
    solve : bool
        With ``fem``: run CalculiX and write the stiffness.
    material : str
        ``ti6al4v`` (default), ``316l``, ``alsi10mg``, ``in718``, ``pa12`` or ``resin``.
    youngs_modulus, poisson : float or None
        Young's modulus (MPa) and Poisson's ratio, instead of ``material``.
    fem_support : FemSupport
        Inner nodes ``clamped`` (default) or ``sliding`` in the compression test.
    skin : float or None
        Thickness of a solid skin on the surface side of the layer; on a
        closed part, the part's own outer skin, with the layer inside it.
    inner_skin : float or None
        Thickness of a skin on the far side of the layer (a sandwich panel);
        on a closed part with ``core`` hollow it defaults to ``skin``.
    core : Core or None
        Closed parts with a skin: ``solid`` (default) keeps the inside
        material, ``hollow`` leaves it empty behind an inner skin.
    drain_holes : float or None
        Diameter of the holes drilled along -Z from the lowest points of the
        enclosed spaces of a closed part with a skin, through every skin.
    drain_count : int
        How many drain holes.
    skin_time_limit : float or None
        Seconds the CAD kernel's boolean of the lattice with its skins may
        take before the run stops with an error; None (default): 10 times
        the lattice's own B-rep, and at least two minutes.
    """

    cell_size: float = 0.0
    offset: float = 0.0
    angle_criterion: float = 0.87
    sample_length: float | None = None
    sampling_criterion: float | None = None
    layers: int = 1
    flip: bool = False
    side: Side = Side.AUTO
    bodies: str = "all"
    faces: str | None = None
    strict_offset: bool = False
    cell: str = "thesis"
    strut_diameter: float | None = None
    strut_grading: str | None = None
    target_density: float | None = None
    offset_method: OffsetMethod = OffsetMethod.FAST
    flattening: Flattening = Flattening.LSCM
    snap_to_samples: bool = False
    boundary_matching: BoundaryMatching = BoundaryMatching.SHARED
    mesher: Mesher = Mesher.AUTO
    weld_tolerance: float = 1e-7
    nodes: NodeMode = NodeMode.SPHERE
    node_scale: float = 1.0
    units: Units = Units.MM
    templates: str | None = None
    max_cells: int = 100_000
    stl_only: bool = False
    trim: bool | None = None
    beams_3mf: bool = False
    segments: int = 24
    workers: int | None = None
    scheduler: str | None = None
    fem: bool = False
    solve: bool = False
    material: str = "ti6al4v"
    youngs_modulus: float | None = None
    poisson: float | None = None
    fem_support: FemSupport = FemSupport.CLAMPED
    skin: float | None = None
    inner_skin: float | None = None
    core: Core | None = None
    drain_holes: float | None = None
    drain_count: int = 2
    skin_time_limit: float | None = None

    def __post_init__(self) -> None:
        for name, enum_type in _ENUM_FIELDS.items():
            value = getattr(self, name)
            if value is None:
                continue
            try:
                object.__setattr__(self, name, enum_type(value))
            except ValueError:
                choices = ", ".join(e.value for e in enum_type)
                raise InputError(f"--{name.replace('_', '-')} must be one of {choices}, not {value!r}") from None

    def validate(self) -> None:
        """Check the parameters on their own; raise :class:`InputError` naming the fix."""
        if not self.cell_size > 0:
            raise InputError(f"--cell-size must be positive (got {self.cell_size:g}); give the element side length")
        if not self.offset > 0:
            raise InputError(f"--offset must be positive (got {self.offset:g}); give the layer thickness")
        if not 0 < self.angle_criterion <= 3.14159:
            raise InputError(f"--angle-criterion must be in (0, pi] radians (got {self.angle_criterion:g})")
        if self.sample_length is not None:
            if not self.sample_length > 0:
                raise InputError(f"--sample-length must be positive (got {self.sample_length:g})")
            if self.sample_length > self.cell_size:
                raise InputError(
                    f"--sample-length {self.sample_length:g} is larger than --cell-size {self.cell_size:g}; "
                    "sample at least as finely as the cell size (e.g. a quarter of it)"
                )
        if self.sampling_criterion is not None and not self.sampling_criterion > 0:
            raise InputError(f"--sampling-criterion must be positive (got {self.sampling_criterion:g})")
        if not (isinstance(self.layers, int) and self.layers >= 1):
            raise InputError(f"--layers must be a whole number of at least 1 (got {self.layers})")
        if self.strut_diameter is not None and not self.strut_diameter > 0:
            raise InputError(f"--strut-diameter must be positive (got {self.strut_diameter:g})")
        if self.target_density is not None and not 0 < self.target_density < 1:
            raise InputError(f"--target-density must be between 0 and 1 (got {self.target_density:g})")
        if self.max_cells < 1:
            raise InputError("--max-cells must be at least 1")
        if self.segments < 6:
            raise InputError("--segments must be at least 6")
        if self.workers is not None and self.workers < 1:
            raise InputError("--workers must be at least 1")
        if self.skin_time_limit is not None and not self.skin_time_limit > 0:
            raise InputError(
                f"--skin-time-limit must be a positive number of seconds (got {self.skin_time_limit:g}); "
                "leave it out for 10 times the lattice's B-rep"
            )
        for name in ("skin", "inner_skin", "drain_holes"):
            value = getattr(self, name)
            if value is not None and not value > 0:
                raise InputError(f"--{name.replace('_', '-')} must be positive (got {value:g}); leave it out for none")
        if not (isinstance(self.drain_count, int) and self.drain_count >= 1):
            raise InputError(f"--drain-count must be a whole number of at least 1 (got {self.drain_count})")
        if self.drain_holes is not None and not self.skin:
            raise InputError("--drain-holes opens the spaces inside a skin: give --skin too")

    def increment(self, extent: float) -> float:
        """The sampling increment for a surface whose largest bounding-box extent is ``extent``."""
        if self.sample_length is not None:
            return float(self.sample_length)
        if self.sampling_criterion is not None:
            return float(extent) / self.sampling_criterion
        return self.cell_size / 3.0

    def replace(self, **changes: Any) -> Config:
        return dataclasses.replace(self, **changes)


_ENUM_FIELDS: dict[str, type[enum.Enum]] = {
    "offset_method": OffsetMethod,
    "flattening": Flattening,
    "boundary_matching": BoundaryMatching,
    "mesher": Mesher,
    "nodes": NodeMode,
    "fem_support": FemSupport,
    "units": Units,
    "side": Side,
    "core": Core,
}


def config_keys() -> list[str]:
    return [f.name for f in fields(Config)]


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a config file; unknown keys are an error that names them.

    Keys may use dashes (as the flags do) or underscores.
    """
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such config file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    raw = raw.get("cqcell", raw)
    known = set(config_keys())
    out: dict[str, Any] = {}
    for key, value in raw.items():
        name = key.replace("-", "_")
        if name not in known:
            raise InputError(f"{path}: unknown key '{key}'; known keys are {', '.join(sorted(k.replace('_', '-') for k in known))}")
        out[name] = value
    return out
