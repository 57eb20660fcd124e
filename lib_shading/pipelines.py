"""FLAT and GOURAUD pipelines (spec 5): mesh in, colour arrays out.

    object-space mesh --matrix_world--> world positions
    object-space normals --inverse transpose--> world normals
    world positions + world normals --lighting model--> colours

- FLAT:    one colour per face, at the face centre with the face normal.
- GOURAUD: one colour per corner, at its vertex with its corner normal; the
  rasterizers interpolate these across each triangle.
"""

from __future__ import annotations

import dataclasses
import threading
from dataclasses import dataclass

import numpy as np

from . import geometry, normals as normals_mod
from .geometry import Mesh
from .lighting import (Material, ShadeOptions, ShadingError, Viewer, check_inputs, normalize_rows,
                       shade_rows)
from .tolerances import MIN_NORMAL_LENGTH

MODES = ("FLAT", "GOURAUD", "PHONG")


@dataclass
class WorldGeometry:
    """A mesh's geometry in world space, ready for shading.

    - ``positions``      ``(v, 3) float64``: world vertex positions, made on
      first use from ``object_positions`` (the mesh's own) and
      ``matrix_world`` when not given; :attr:`source_positions` gives the
      same values without making them where the matrix is the identity.
    - ``face_normals``   ``(f, 3) float64``, ``face_valid (f,) bool``.
    - ``face_centers``   ``(f, 3) float64``: world face centres.
    - ``corner_normals`` ``(c, 3) float64``, ``corner_valid (c,) bool``
      (None unless asked for).
    - ``origin``         ``(3,) float64``: a point near the mesh (the world
      bounding-box centre) that the lighting kernel works relative to.
    - ``vertex_normals`` ``(v, 3) float64``, ``vertex_valid (v,) bool``: when
      every corner takes its vertex's normal (BLENDER normals given per
      vertex), the world normals per vertex, of which ``corner_normals`` is
      the gather by ``corner_verts`` ``(c,) int``, made on first use only
      (on a dense mesh the per-corner copy is the largest array, and the
      render and the bake gather from the vertices themselves); else None.
    """

    _positions: np.ndarray
    face_normals: np.ndarray
    face_valid: np.ndarray
    face_centers: np.ndarray
    _corner_normals: np.ndarray = None
    _corner_valid: np.ndarray = None
    origin: np.ndarray = None
    vertex_normals: np.ndarray = None
    vertex_valid: np.ndarray = None
    corner_verts: np.ndarray = None
    object_positions: np.ndarray = None
    matrix_world: np.ndarray = None
    _lock: threading.Lock = dataclasses.field(default_factory=threading.Lock, repr=False, compare=False)

    @property
    def positions(self) -> np.ndarray:
        if self._positions is None:
            with self._lock:                    # bands may ask at once: made once
                if self._positions is None:
                    self._positions = geometry.transform_points(self.object_positions, self.matrix_world)
        return self._positions

    @positions.setter
    def positions(self, value):
        self._positions = value

    @property
    def source_positions(self) -> np.ndarray:
        """``(v, 3) float``: :attr:`positions`, or, where they are not made yet
        and ``matrix_world`` is the identity, the object's positions they
        would be the float64 copy of (the same values: whatever computes
        with them does so in float64)."""
        if self._positions is None and self.matrix_world is not None and np.array_equal(self.matrix_world, np.eye(4)):
            return self.object_positions
        return self.positions

    @property
    def has_normals(self) -> bool:
        """Whether the corners have normals (given per corner or per vertex)."""
        return self._corner_normals is not None or self.vertex_normals is not None

    @property
    def corner_normals(self):
        if self._corner_normals is None and self.vertex_normals is not None:
            self._corner_normals = np.take(self.vertex_normals, self.corner_verts, axis=0)
        return self._corner_normals

    @property
    def corner_valid(self):
        if self._corner_valid is None and self.vertex_valid is not None:
            self._corner_valid = np.take(self.vertex_valid, self.corner_verts)
        return self._corner_valid

    @corner_normals.setter
    def corner_normals(self, value):
        self._corner_normals = value

    @corner_valid.setter
    def corner_valid(self, value):
        self._corner_valid = value


def world_geometry(mesh: Mesh, normals_method: str | None = None, need_faces: bool = True) -> WorldGeometry:
    """Face (and, if ``normals_method`` is given, corner) normals computed in
    object space and carried to world space (spec 4).

    With ``need_faces=False`` and BLENDER normals, or no normals, the face
    fields are None (the faces are then computed only if a corner normal
    needs a fallback): a GOURAUD bake needs the positions alone."""
    faces = fn = fvalid = centers = None
    if need_faces or (normals_method is not None and normals_method.upper() != "BLENDER"):
        faces = geometry.face_geometry(mesh.positions, mesh)
        fn, fvalid = normals_mod.transform_normals(faces.normals, mesh.matrix_world, faces.valid)
        centers = geometry.transform_points(faces.centers, mesh.matrix_world)
    cn = cvalid = vn = vvalid = None
    if normals_method is not None:
        vn, vvalid = _vertex_blender_normals(mesh, normals_method)
        if vn is None:
            on, ovalid = normals_mod.corner_normals(mesh.positions, mesh, normals_method, faces)
            cn, cvalid = normals_mod.transform_normals(on, mesh.matrix_world, ovalid, in_place=True)
    # The origin from the object-space positions, as vertex_rows finds it (the same bits).
    return WorldGeometry(None, fn, fvalid, centers, cn, cvalid, _origin(mesh.positions, mesh.matrix_world),
                         vn, vvalid, mesh.corner_verts if vn is not None else None, mesh.positions, mesh.matrix_world)


def _vertex_blender_normals(mesh: Mesh, normals_method: str):
    """World vertex normals ``((v, 3) float64, (v,) bool)`` for BLENDER
    normals given per vertex (``mesh.vertex_normals``) when every one is
    valid: renormalised and carried to world space per vertex, for the
    corners to gather. Row by row the same arithmetic as the per-corner
    path, so the same values, on a quarter of the rows of a quad mesh.
    ``(None, None)`` otherwise (the per-corner path, with its face
    fallback)."""
    if (normals_method.upper() != "BLENDER" or mesh.corner_normals is not None
            or mesh.vertex_normals is None):
        return None, None
    vn, vvalid = normals_mod.normalize(mesh.vertex_normals)
    if not vvalid.all():
        return None, None
    return normals_mod.transform_normals(vn, mesh.matrix_world, vvalid, in_place=True)


#: Points sampled (evenly strided) to place the working origin.
ORIGIN_SAMPLES = 4096


def _origin(points: np.ndarray, matrix_world: np.ndarray | None = None) -> np.ndarray:
    """``(3,) float64``: a point near the mesh that the float32 kernel works
    relative to: the world bounding-box centre of up to :data:`ORIGIN_SAMPLES`
    evenly strided finite points (any point near the mesh keeps the
    precision; a full pass over a large mesh would cost more than shading).
    ``points (n, 3) float`` are in world space, or in object space when
    ``matrix_world (4, 4)`` is given (then only the sample is transformed)."""
    def world(p):
        return np.asarray(p, dtype=np.float64) if matrix_world is None else geometry.transform_points(p, matrix_world)

    step = max(1, len(points) // ORIGIN_SAMPLES)
    sample = world(points[::step])
    finite = sample[np.all(np.isfinite(sample), axis=1)]
    if not len(finite):  # the strided sample may have missed the finite points
        everything = world(points)
        finite = everything[np.all(np.isfinite(everything), axis=1)]
    return 0.5 * (finite.min(axis=0) + finite.max(axis=0)) if len(finite) else np.zeros(3)


@dataclass
class ShadingPoints:
    """The points where FLAT (faces) or GOURAUD (vertices or corners)
    evaluates the model, as the lighting kernel's rows: what
    :func:`shade_at` shades, and what live relighting keeps.

    - ``P`` ``(3, n)`` of ``options.dtype``: world positions minus ``options.origin``.
    - ``N`` ``(3, n)`` of ``options.dtype``: unit world normals (zero: none).
    - ``valid`` ``(n,) bool`` or None: False where there is no normal.
    - ``options``: the :class:`ShadeOptions` with the working origin.
    - ``index`` ``(c,) int`` or None: the point of each corner (None: point
      ``i`` is corner ``i``).
    """

    P: np.ndarray
    N: np.ndarray
    valid: np.ndarray
    options: ShadeOptions
    index: np.ndarray = None

    @property
    def nbytes(self) -> int:
        return int(sum(a.nbytes for a in (self.P, self.N, self.valid, self.index) if a is not None))

    def with_options(self, options: ShadeOptions | None) -> "ShadingPoints":
        """The same points, shaded with ``options`` (attenuation, units) at their own origin and dtype."""
        options = options or ShadeOptions()
        return dataclasses.replace(self, options=dataclasses.replace(options, origin=self.options.origin,
                                                                     dtype=self.options.dtype))


def _points(points, normals, valid, options: ShadeOptions, index=None) -> ShadingPoints:
    """``(n, 3)`` world points and unit normals as rows (the conversion of :func:`lighting.shade_points`)."""
    dt = options.dtype
    with np.errstate(all="ignore"):
        P = np.ascontiguousarray(np.asarray(points, dtype=np.float64).T - options.origin[:, None], dtype=dt)
        N = np.ascontiguousarray(np.asarray(normals, dtype=np.float64).T, dtype=dt)
    return ShadingPoints(P, N, None if valid is None else np.asarray(valid, dtype=bool), options, index)


def shade_at(points: ShadingPoints, material: Material, lights, viewer: Viewer | None) -> np.ndarray:
    """The model at ``points``: ``(n, 3)`` of ``points.options.dtype``, finite
    (a transposed view of the kernel's ``(3, n)`` rows)."""
    check_inputs(material, viewer)
    options = points.options
    n = points.P.shape[1]
    rgb = np.empty((3, n), dtype=options.dtype)
    step = max(int(options.chunk), 1)
    for start in range(0, n, step):
        stop = min(start + step, n)
        shade_rows(points.P[:, start:stop], points.N[:, start:stop],
                   None if points.valid is None else points.valid[start:stop], material, lights, viewer, options,
                   out=rgb[:, start:stop])
    return rgb.T


def flat_points(mesh: Mesh, options: ShadeOptions | None = None,
                world: WorldGeometry | None = None) -> ShadingPoints:
    """FLAT's points: the face centres with the face normals (one per face;
    ``index`` each corner's face)."""
    world = world or world_geometry(mesh)
    options = _with_origin(options, world.origin)
    return _points(world.face_centers, world.face_normals, world.face_valid, options, mesh.corner_faces())


def shade_flat(mesh: Mesh, material: Material, lights, viewer: Viewer | None,
               options: ShadeOptions | None = None, world: WorldGeometry | None = None) -> np.ndarray:
    """FLAT: ``(f, 3) float32`` colour of each face. A degenerate face gets the
    ambient term only."""
    return np.ascontiguousarray(shade_at(flat_points(mesh, options, world), material, lights, viewer))


def shade_gouraud(mesh: Mesh, material: Material, lights, viewer: Viewer | None,
                  normals_method: str = "BLENDER", options: ShadeOptions | None = None,
                  world: WorldGeometry | None = None) -> np.ndarray:
    """GOURAUD: ``(c, 3) float32`` colour of each corner, evaluated at the
    corner's vertex with its corner normal.

    With per-vertex normals (MEAN, AREA, ANGLE, or BLENDER normals given per
    vertex, ``mesh.vertex_normals``) the model runs once per vertex and is
    gathered to corners; with BLENDER corner normals, once per corner.
    """
    values, index = shade_gouraud_indexed(mesh, material, lights, viewer, normals_method, options, world)
    return values if index is None else values[index]


def shade_gouraud_indexed(mesh: Mesh, material: Material, lights, viewer: Viewer | None,
                          normals_method: str = "BLENDER", options: ShadeOptions | None = None,
                          world: WorldGeometry | None = None):
    """GOURAUD as ``(values (k, 3) float32, index (c,) int64 or None)``: the
    colour of corner ``i`` is ``values[index[i]]`` (``values[i]`` when
    ``index`` is None). Per-vertex shading returns the vertex colours and
    ``mesh.corner_verts``, so that a writer can gather once, straight into its
    own buffer."""
    points = gouraud_points(mesh, normals_method, options, world)
    return shade_at(points, material, lights, viewer), points.index


def gouraud_points(mesh: Mesh, normals_method: str = "BLENDER", options: ShadeOptions | None = None,
                   world: WorldGeometry | None = None) -> ShadingPoints:
    """GOURAUD's points: one per vertex with per-vertex normals (MEAN, AREA,
    ANGLE, or Blender's given per vertex; ``index`` is then
    ``mesh.corner_verts``), else one per corner (Blender's corner normals)."""
    if normals_method.upper() == "BLENDER" and mesh.vertex_normals is not None:
        # Blender's normals are per vertex (a smooth mesh): no face work needed
        # (``world`` or not, so that every caller gets the same bits).
        return vertex_rows(mesh, options)
    if normals_method.upper() == "BLENDER":
        world = world if world is not None and world.has_normals else world_geometry(mesh, "BLENDER")
        options = _with_origin(options, world.origin)
        pos = world.positions[mesh.corner_verts]
        return _points(pos, world.corner_normals, world.corner_valid, options)
    faces = geometry.face_geometry(mesh.positions, mesh)
    vn, vvalid = normals_mod.vertex_normals(mesh.positions, mesh, normals_method, faces)
    vn, vvalid = normals_mod.transform_normals(vn, mesh.matrix_world, vvalid)
    world = world or world_geometry(mesh)
    options = _with_origin(options, world.origin)
    return _points(world.positions, vn, vvalid, options, mesh.corner_verts)


def vertex_rows(mesh: Mesh, options: ShadeOptions | None = None) -> ShadingPoints:
    """The vertices with Blender's per-vertex normals (``mesh.vertex_normals``)
    as the kernel's rows, ``index`` ``mesh.corner_verts``.

    The fast path of the vertex-colour target: object-space positions and
    normals go straight to the kernel's structure-of-arrays rows (world
    space relative to the working origin, normals by the inverse transpose,
    renormalised), with no ``(n, 3)`` float64 round trip and no face work.
    A zero (or, for a singular ``matrix_world``, every) normal gives the
    ambient term only, as in :func:`shade_points`.
    """
    m = mesh.matrix_world
    n = mesh.n_vertices
    options = _with_origin(options, _origin(mesh.positions, m))
    dt = options.dtype
    P = geometry.affine_rows(mesh.positions, m[:3, :3], m[:3, 3] - options.origin, dt)
    nm, ok = normals_mod.normal_matrix(m)
    if ok:
        # Directions only: scaling the normal matrix keeps float32 away from
        # overflow and underflow for extreme object scales.
        N = geometry.affine_rows(mesh.vertex_normals, nm / np.abs(nm).max(), np.zeros(3), dt, work_dtype=dt)
        normalize_rows(N, dt, MIN_NORMAL_LENGTH)
    else:
        N = np.zeros((3, n), dtype=dt)
    return ShadingPoints(P, N, None, options, mesh.corner_verts)


def face_colors_to_corners(mesh: Mesh, face_colors: np.ndarray) -> np.ndarray:
    """``(f, 3)`` -> ``(c, 3)``: each face's colour on each of its corners."""
    return np.asarray(face_colors)[mesh.corner_faces()]


def shade_corners(mesh: Mesh, mode: str, material: Material, lights, viewer: Viewer | None,
                  normals_method: str = "BLENDER", options: ShadeOptions | None = None) -> np.ndarray:
    """The vertex-colour target: ``(c, 3) float32`` per corner for FLAT or
    GOURAUD. PHONG cannot be stored per corner (spec 6)."""
    values, index = shade_corners_indexed(mesh, mode, material, lights, viewer, normals_method, options)
    return values if index is None else values[index]


def shade_corners_indexed(mesh: Mesh, mode: str, material: Material, lights, viewer: Viewer | None,
                          normals_method: str = "BLENDER", options: ShadeOptions | None = None):
    """:func:`shade_corners` as ``(values (k, 3) float32, index (c,) or None)``
    (see :func:`shade_gouraud_indexed`): FLAT gives the face colours and each
    corner's face."""
    points = corner_points(mesh, mode, normals_method, options)
    return shade_at(points, material, lights, viewer), points.index


def shade_corners_materials(mesh: Mesh, mode: str, table, lights, viewer: Viewer | None,
                            normals_method: str = "BLENDER", options: ShadeOptions | None = None) -> np.ndarray:
    """The vertex-colour target with a ``materials.MaterialTable`` over the
    mesh's triangles (spec 10): ``(c, 3) float32`` per corner. Each point
    (FLAT: face, GOURAUD: vertex or corner) is lit with the material of the
    corner's face, as the two factors (``shade_rows`` ``split``), and the
    corner takes Cd at the corner: ``I = Cd * F + S``."""
    points = corner_points(mesh, mode, normals_method, options)
    tc = mesh.tri_corners
    n_c = mesh.n_corners
    face_mat = np.zeros(mesh.n_faces, np.int32)
    face_mat[mesh.tri_faces] = table.tri_material
    corner_mat = np.take(face_mat, mesh.corner_faces())
    corner_tri = np.zeros(n_c, np.int64)
    corner_slot = np.zeros(n_c, np.int64)
    corner_tri[tc.ravel()] = np.repeat(np.arange(len(tc)), 3)
    corner_slot[tc.ravel()] = np.tile(np.arange(3), len(tc))
    cd = table.cd_at_corners(corner_tri, corner_slot) if len(tc) else np.ones((3, n_c), np.float32)
    out = np.empty((n_c, 3), np.float32)
    for m, sel in table.groups_of(corner_mat):
        at = np.arange(n_c)[sel] if points.index is None else points.index[sel]
        used, inverse = np.unique(at, return_inverse=True)
        valid = None if points.valid is None else points.valid[used]
        f = shade_rows(points.P[:, used], points.N[:, used], valid, table.entries[m].material, lights, viewer,
                       points.options, split=True)[:, inverse.ravel()]
        colour = f[:3] * cd[:, sel]
        colour += f[3:]
        out[sel] = colour.T
    return out


def corner_points(mesh: Mesh, mode: str, normals_method: str = "BLENDER",
                  options: ShadeOptions | None = None) -> ShadingPoints:
    """The points that the vertex-colour target shades in ``mode`` (FLAT:
    :func:`flat_points`, GOURAUD: :func:`gouraud_points`)."""
    mode = mode.upper()
    if mode == "FLAT":
        return flat_points(mesh, options)
    if mode == "GOURAUD":
        return gouraud_points(mesh, normals_method, options)
    if mode == "PHONG":
        raise ShadingError(
            "Phong shading is per pixel and cannot be stored per corner: "
            "use the texture or render target, or choose Flat or Gouraud"
        )
    raise ValueError(f"unknown mode {mode!r}; use FLAT, GOURAUD or PHONG")


def face_methods(face_modes, n_faces: int) -> np.ndarray:
    """The method of each face for a MIXED (Auto) bake or render:
    ``face_modes (f,)`` integers, 0 FLAT, 1 GOURAUD, 2 PHONG, checked and
    returned as ``(f,) int8``; :class:`ShadingError` otherwise."""
    fm = np.asarray(face_modes)
    if fm.shape != (n_faces,):
        raise ShadingError(f"face_modes must have one entry per face ({n_faces}), got shape {fm.shape}")
    if fm.size and (not np.issubdtype(fm.dtype, np.integer) or fm.min() < 0 or fm.max() > 2):
        raise ShadingError("face_modes must hold 0 (FLAT), 1 (GOURAUD) or 2 (PHONG) per face")
    return fm.astype(np.int8)


def _with_origin(options: ShadeOptions | None, origin) -> ShadeOptions:
    """``options`` (default ones if None) working relative to ``origin (3,)``
    (a point near the mesh), unless they already name an origin."""
    options = options or ShadeOptions()
    if not np.any(options.origin) and origin is not None:
        options = dataclasses.replace(options, origin=origin)
    return options
