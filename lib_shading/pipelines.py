"""FLAT and GOURAUD pipelines (spec 5): mesh in, colour arrays out.

    object-space mesh --matrix_world--> world positions
    object-space normals --inverse transpose--> world normals
    world positions + world normals --lighting model--> colours

- FLAT:    one colour per face, at the face centre with the face normal.
- GOURAUD: one colour per corner, at its vertex with its corner normal; the
  rasterizers interpolate these across each triangle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import geometry, normals as normals_mod
from .geometry import Mesh
from .lighting import Material, ShadeOptions, ShadingError, Viewer, shade_points

MODES = ("FLAT", "GOURAUD", "PHONG")


@dataclass
class WorldGeometry:
    """A mesh's geometry in world space, ready for shading.

    - ``positions``      ``(v, 3) float64``: world vertex positions.
    - ``face_normals``   ``(f, 3) float64``, ``face_valid (f,) bool``.
    - ``face_centers``   ``(f, 3) float64``: world face centres.
    - ``corner_normals`` ``(c, 3) float64``, ``corner_valid (c,) bool``
      (None unless asked for).
    - ``origin``         ``(3,) float64``: a point near the mesh (the world
      bounding-box centre) that the lighting kernel works relative to.
    """

    positions: np.ndarray
    face_normals: np.ndarray
    face_valid: np.ndarray
    face_centers: np.ndarray
    corner_normals: np.ndarray = None
    corner_valid: np.ndarray = None
    origin: np.ndarray = None


def world_geometry(mesh: Mesh, normals_method: str | None = None, need_faces: bool = True) -> WorldGeometry:
    """Face (and, if ``normals_method`` is given, corner) normals computed in
    object space and carried to world space (spec 4).

    With ``need_faces=False`` and BLENDER normals the face fields are None
    (the faces are then computed only if a corner normal needs a fallback)."""
    world_pos = mesh.world_positions()
    faces = fn = fvalid = centers = None
    if need_faces or normals_method is None or normals_method.upper() != "BLENDER":
        faces = geometry.face_geometry(mesh.positions, mesh)
        fn, fvalid = normals_mod.transform_normals(faces.normals, mesh.matrix_world, faces.valid)
        centers = geometry.transform_points(faces.centers, mesh.matrix_world)
    cn = cvalid = None
    if normals_method is not None:
        on, ovalid = normals_mod.corner_normals(mesh.positions, mesh, normals_method, faces)
        cn, cvalid = normals_mod.transform_normals(on, mesh.matrix_world, ovalid)
    return WorldGeometry(world_pos, fn, fvalid, centers, cn, cvalid, _origin(world_pos))


#: Points sampled (evenly strided) to place the working origin.
ORIGIN_SAMPLES = 4096


def _origin(world_pos: np.ndarray) -> np.ndarray:
    """``(3,) float64``: a point near the mesh that the float32 kernel works
    relative to: the bounding-box centre of up to :data:`ORIGIN_SAMPLES`
    evenly strided finite points (any point near the mesh keeps the
    precision; a full pass over a large mesh would cost more than shading)."""
    step = max(1, len(world_pos) // ORIGIN_SAMPLES)
    sample = world_pos[::step]
    finite = sample[np.all(np.isfinite(sample), axis=1)]
    if not len(finite):  # the strided sample may have missed the finite points
        finite = world_pos[np.all(np.isfinite(world_pos), axis=1)]
    return 0.5 * (finite.min(axis=0) + finite.max(axis=0)) if len(finite) else np.zeros(3)


def shade_flat(mesh: Mesh, material: Material, lights, viewer: Viewer | None,
               options: ShadeOptions | None = None, world: WorldGeometry | None = None) -> np.ndarray:
    """FLAT: ``(f, 3) float32`` colour of each face. A degenerate face gets the
    ambient term only."""
    world = world or world_geometry(mesh)
    options = _with_origin(options, world)
    return shade_points(world.face_centers, world.face_normals, world.face_valid,
                        material, lights, viewer, options)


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
    if normals_method.upper() == "BLENDER" and mesh.vertex_normals is not None and world is None:
        # Blender's normals are per vertex (a smooth mesh): no face work needed.
        world_pos = mesh.world_positions()
        # Blender's vertex normals are unit (or zero for a loose vertex);
        # transform_normals renormalises and flags the zero ones invalid.
        vn, vvalid = normals_mod.transform_normals(mesh.vertex_normals, mesh.matrix_world)
        options = _with_origin(options, WorldGeometry(world_pos, None, None, None, origin=_origin(world_pos)))
        return shade_points(world_pos, vn, vvalid, material, lights, viewer, options), mesh.corner_verts
    if normals_method.upper() == "BLENDER":
        world = world if world is not None and world.corner_normals is not None else world_geometry(mesh, "BLENDER")
        options = _with_origin(options, world)
        pos = world.positions[mesh.corner_verts]
        return shade_points(pos, world.corner_normals, world.corner_valid, material, lights, viewer, options), None
    faces = geometry.face_geometry(mesh.positions, mesh)
    vn, vvalid = normals_mod.vertex_normals(mesh.positions, mesh, normals_method, faces)
    vn, vvalid = normals_mod.transform_normals(vn, mesh.matrix_world, vvalid)
    world = world or world_geometry(mesh)
    options = _with_origin(options, world)
    return shade_points(world.positions, vn, vvalid, material, lights, viewer, options), mesh.corner_verts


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
    mode = mode.upper()
    if mode == "FLAT":
        return shade_flat(mesh, material, lights, viewer, options), mesh.corner_faces()
    if mode == "GOURAUD":
        return shade_gouraud_indexed(mesh, material, lights, viewer, normals_method, options)
    if mode == "PHONG":
        raise ShadingError(
            "Phong shading is per pixel and cannot be stored per corner: "
            "use the texture or render target, or choose Flat or Gouraud"
        )
    raise ValueError(f"unknown mode {mode!r}; use FLAT, GOURAUD or PHONG")


def _with_origin(options: ShadeOptions | None, world: WorldGeometry) -> ShadeOptions:
    options = options or ShadeOptions()
    if not np.any(options.origin) and world.origin is not None:
        options = ShadeOptions(options.attenuation, options.units, options.chunk, options.dtype, world.origin)
    return options
