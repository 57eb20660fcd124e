"""Scenes with an analytic truth: what the sweep and the accuracy tests measure against.

Every scene is a parametric surface ``S(u, v)`` with an exact normal
``N(u, v)``, a generated mesh of it at a chosen tessellation (8 to 512
segments) whose UV map is the parameter ``(u, v)`` itself, and the lights,
viewer and material that light it:

- ``sphere``: a unit UV sphere (poles as triangle fans, quads elsewhere) under
  a point light with a sharp Phong highlight (n = 200).
- ``torus``: major radius 1, minor 0.35, the same sharp point light.
- ``plane``: the square [-1, 1]^2 at z = 0, lit by a point light just above
  one edge (a grazing light: N.L is small and changes fast across the plane).
- ``cube``: a cube of half-size 1, each face split into a grid, under a sun
  and seen by an orthographic viewer: the lighting is constant on each face,
  so flat shading is exact.

The mesh's corner normals are the exact normals at its vertices (so the
smooth modes are given the best normals there are), and, for the cube, the
face normal on every corner (sharp edges).

The truth at a texel is the lighting model evaluated, in float64, at the
exact surface point ``S(u, v)`` with the exact normal ``N(u, v)`` for the
texel centre's ``(u, v)`` (spec 6: ``u = (i + 0.5) / W``). A texel that no
UV triangle covers has no truth (NaN); the comparison uses covered texels
only. An evaluation tool (bpy-free): the shader never imports it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..geometry import Mesh
from ..lighting import Light, Material, ShadeOptions, Viewer, shade_points

SCENES = ("sphere", "torus", "plane", "cube")
MIN_SEGMENTS, MAX_SEGMENTS = 4, 2048


@dataclass
class AnalyticScene:
    """One scene of the sweep.

    - ``name``, ``segments``: the scene and its tessellation.
    - ``mesh``: the generated :class:`Mesh` with ``uv`` and exact ``corner_normals``.
    - ``material``, ``lights``, ``viewer``: what lights it.
    - ``surface(u, v) -> (points (n, 3), normals (n, 3), valid (n,))``: the
      exact surface for parameters in [0, 1]^2 (``valid`` False outside the
      parametrised part of the UV square, e.g. between the cube's faces).
    """

    name: str
    segments: int
    mesh: Mesh
    material: Material
    lights: list
    viewer: Viewer
    surface: object = field(repr=False)
    description: str = ""

    def truth_at_uv(self, u, v, material: Material | None = None) -> np.ndarray:
        """``(n, 3) float64`` exact lighting at parameters ``(u, v)``; NaN where
        the parameters are outside the surface."""
        u = np.asarray(u, dtype=np.float64).ravel()
        v = np.asarray(v, dtype=np.float64).ravel()
        points, normals, valid = self.surface(u, v)
        out = shade_points(points, normals, None, material or self.material, self.lights, self.viewer,
                           ShadeOptions(dtype=np.float64))
        out[~valid] = np.nan
        return out

    def truth_texture(self, resolution: int, material: Material | None = None) -> np.ndarray:
        """``(H, W, 3) float64`` truth at every texel centre (row 0 = v near 0)."""
        u, v = texel_uv(resolution)
        return self.truth_at_uv(u, v, material).reshape(resolution, resolution, 3)


def texel_uv(resolution: int):
    """Texel centres ``(u, v)`` of a square image, flattened row by row from
    the bottom row (spec 6)."""
    c = (np.arange(resolution, dtype=np.float64) + 0.5) / resolution
    v, u = np.meshgrid(c, c, indexing="ij")
    return u.ravel(), v.ravel()


def _grid_quads(cols: int, rows: int, wrap_u: bool):
    """Vertex and UV index arrays of a (cols x rows) grid of quads.

    Vertex (i, j), i in [0, cols) (or cols + 1 without wrap), j in [0, rows];
    UV vertex (i, j) for i in [0, cols], j in [0, rows] (the seam is
    duplicated in UV only). Returns (quad_verts (q, 4), quad_uvs (q, 4)),
    counter-clockwise in (u, v)."""
    vcols = cols if wrap_u else cols + 1
    i, j = np.meshgrid(np.arange(cols), np.arange(rows), indexing="xy")
    i, j = i.ravel(), j.ravel()

    def vid(ii, jj):
        return (jj * vcols + (ii % vcols if wrap_u else ii))

    def uid(ii, jj):
        return jj * (cols + 1) + ii

    quad_v = np.stack([vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j + 1)], axis=1)
    quad_uv = np.stack([uid(i, j), uid(i + 1, j), uid(i + 1, j + 1), uid(i, j + 1)], axis=1)
    return quad_v, quad_uv


def _mesh_from_polys(positions, polys_v, polys_uv, uv_coords, corner_normals) -> Mesh:
    sizes = np.array([len(p) for p in polys_v], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    cv = np.concatenate([np.asarray(p, dtype=np.int64) for p in polys_v])
    cu = np.concatenate([np.asarray(p, dtype=np.int64) for p in polys_uv])
    return Mesh(positions, cv, starts, sizes, uv=np.asarray(uv_coords)[cu],
                corner_normals=corner_normals(cv, cu))


def _check_segments(segments: int) -> int:
    segments = int(segments)
    if not MIN_SEGMENTS <= segments <= MAX_SEGMENTS:
        raise ValueError(f"segments must lie in [{MIN_SEGMENTS}, {MAX_SEGMENTS}], got {segments}")
    return segments


# --------------------------------------------------------------------- sphere

def sphere_surface(u, v, radius=1.0):
    """Unit sphere: phi = 2 pi u around +Z, theta = pi (1 - v) from the north
    pole (v = 1 at the north pole, v = 0 at the south pole)."""
    phi = 2.0 * np.pi * np.asarray(u, dtype=np.float64)
    theta = np.pi * (1.0 - np.asarray(v, dtype=np.float64))
    n = np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=-1)
    return radius * n, n, np.ones(len(n), dtype=bool)


def make_sphere_mesh(segments: int) -> Mesh:
    """UV sphere with ``segments`` around and ``segments // 2`` rings, UV = the
    parameters, exact corner normals. Poles: triangles, whose pole corner sits
    at the middle of its column in UV."""
    segments = _check_segments(segments)
    rings = max(segments // 2, 2)
    # Rings of vertices j = 1 .. rings-1 (theta = pi j / rings), plus the poles.
    j = np.arange(1, rings)
    i = np.arange(segments)
    jj, ii = np.meshgrid(j, i, indexing="ij")
    u_ring = ii.ravel() / segments
    v_ring = 1.0 - jj.ravel() / rings
    ring_pos, _, _ = sphere_surface(u_ring, v_ring)
    north, south = len(ring_pos), len(ring_pos) + 1
    positions = np.concatenate([ring_pos, [[0, 0, 1.0]], [[0, 0, -1.0]]])

    def vid(r, s):  # r in 1..rings-1
        return (r - 1) * segments + (s % segments)

    # UV vertices: grid (segments + 1) x (rings - 1) for the rings, then the
    # pole corners (one per column) for north and south.
    uu, vv = np.meshgrid(np.arange(segments + 1) / segments, 1.0 - np.arange(1, rings) / rings, indexing="xy")
    uv_ring = np.stack([uu.ravel(), vv.ravel()], axis=1)
    mid = (np.arange(segments) + 0.5) / segments
    uv_north = np.stack([mid, np.ones(segments)], axis=1)
    uv_south = np.stack([mid, np.zeros(segments)], axis=1)
    uv_coords = np.concatenate([uv_ring, uv_north, uv_south])
    n_ring_uv = len(uv_ring)

    def uid(r, s):
        return (r - 1) * (segments + 1) + s

    polys_v, polys_uv = [], []
    s = np.arange(segments)
    # North fan: (pole, ring1 s, ring1 s+1) counter-clockwise from outside.
    polys_v += list(np.stack([np.full(segments, north), vid(1, s), vid(1, s + 1)], axis=1))
    polys_uv += list(np.stack([n_ring_uv + s, uid(1, s), uid(1, s + 1)], axis=1))
    for r in range(1, rings - 1):
        polys_v += list(np.stack([vid(r, s), vid(r + 1, s), vid(r + 1, s + 1), vid(r, s + 1)], axis=1))
        polys_uv += list(np.stack([uid(r, s), uid(r + 1, s), uid(r + 1, s + 1), uid(r, s + 1)], axis=1))
    polys_v += list(np.stack([np.full(segments, south), vid(rings - 1, s + 1), vid(rings - 1, s)], axis=1))
    polys_uv += list(np.stack([n_ring_uv + segments + s, uid(rings - 1, s + 1), uid(rings - 1, s)], axis=1))

    def normals(cv, cu):
        return positions[cv] / np.linalg.norm(positions[cv], axis=1, keepdims=True)

    return _fast_mesh(positions, polys_v, polys_uv, uv_coords, normals)


def _fast_mesh(positions, polys_v, polys_uv, uv_coords, corner_normals) -> Mesh:
    """Like :func:`_mesh_from_polys`, grouping equal-size polygons first."""
    sizes = np.fromiter((len(p) for p in polys_v), dtype=np.int64, count=len(polys_v))
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    cv = np.concatenate(polys_v).astype(np.int64)
    cu = np.concatenate(polys_uv).astype(np.int64)
    return Mesh(positions, cv, starts, sizes, uv=np.asarray(uv_coords)[cu], corner_normals=corner_normals(cv, cu))


# ---------------------------------------------------------------------- torus

TORUS_MAJOR, TORUS_MINOR = 1.0, 0.35


def torus_surface(u, v, major=TORUS_MAJOR, minor=TORUS_MINOR):
    """phi = 2 pi u around +Z, theta = 2 pi v around the tube."""
    phi = 2.0 * np.pi * np.asarray(u, dtype=np.float64)
    theta = 2.0 * np.pi * np.asarray(v, dtype=np.float64)
    n = np.stack([np.cos(theta) * np.cos(phi), np.cos(theta) * np.sin(phi), np.sin(theta)], axis=-1)
    centre = np.stack([major * np.cos(phi), major * np.sin(phi), np.zeros_like(phi)], axis=-1)
    return centre + minor * n, n, np.ones(len(n), dtype=bool)


def make_torus_mesh(segments: int) -> Mesh:
    """``segments`` around the main axis, ``max(segments // 2, 4)`` around the tube."""
    segments = _check_segments(segments)
    minor_segs = max(segments // 2, 4)
    jj, ii = np.meshgrid(np.arange(minor_segs), np.arange(segments), indexing="ij")
    positions, _, _ = torus_surface(ii.ravel() / segments, jj.ravel() / minor_segs)
    uu, vv = np.meshgrid(np.arange(segments + 1) / segments, np.arange(minor_segs + 1) / minor_segs, indexing="xy")
    uv_coords = np.stack([uu.ravel(), vv.ravel()], axis=1)
    i, j = np.meshgrid(np.arange(segments), np.arange(minor_segs), indexing="xy")
    i, j = i.ravel(), j.ravel()

    def vid(a, b):
        return (b % minor_segs) * segments + (a % segments)

    def uid(a, b):
        return b * (segments + 1) + a

    quad_v = np.stack([vid(i, j), vid(i + 1, j), vid(i + 1, j + 1), vid(i, j + 1)], axis=1)
    quad_uv = np.stack([uid(i, j), uid(i + 1, j), uid(i + 1, j + 1), uid(i, j + 1)], axis=1)

    def normals(cv, cu):
        _, n, _ = torus_surface(uv_coords[cu, 0], uv_coords[cu, 1])
        return n

    return _quad_mesh(positions, quad_v, quad_uv, uv_coords, normals)


def _quad_mesh(positions, quad_v, quad_uv, uv_coords, corner_normals) -> Mesh:
    q = len(quad_v)
    cv, cu = quad_v.ravel(), quad_uv.ravel()
    return Mesh(positions, cv, np.arange(q, dtype=np.int64) * 4, np.full(q, 4, dtype=np.int64),
                uv=uv_coords[cu], corner_normals=corner_normals(cv, cu))


# ---------------------------------------------------------------------- plane

def plane_surface(u, v):
    """The square [-1, 1]^2 at z = 0, normal +Z."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    p = np.stack([2.0 * u - 1.0, 2.0 * v - 1.0, np.zeros_like(u)], axis=-1)
    n = np.zeros_like(p)
    n[:, 2] = 1.0
    return p, n, np.ones(len(p), dtype=bool)


def make_plane_mesh(segments: int) -> Mesh:
    segments = _check_segments(segments)
    quad_v, quad_uv = _grid_quads(segments, segments, wrap_u=False)
    uu, vv = np.meshgrid(np.arange(segments + 1) / segments, np.arange(segments + 1) / segments, indexing="xy")
    uv_coords = np.stack([uu.ravel(), vv.ravel()], axis=1)
    positions, _, _ = plane_surface(uv_coords[:, 0], uv_coords[:, 1])
    return _quad_mesh(positions, quad_v, quad_uv, uv_coords,
                      lambda cv, cu: np.tile([0.0, 0.0, 1.0], (len(cv), 1)))


# ----------------------------------------------------------------------- cube

#: The cube's faces in the UV atlas: (normal, tangent s, tangent t, column, row).
CUBE_FACES = (
    ((1, 0, 0), (0, 1, 0), (0, 0, 1), 0, 0),
    ((-1, 0, 0), (0, -1, 0), (0, 0, 1), 1, 0),
    ((0, 1, 0), (-1, 0, 0), (0, 0, 1), 2, 0),
    ((0, -1, 0), (1, 0, 0), (0, 0, 1), 0, 1),
    ((0, 0, 1), (1, 0, 0), (0, 1, 0), 1, 1),
    ((0, 0, -1), (1, 0, 0), (0, -1, 0), 2, 1),
)
#: Each face occupies a cell of a 3 x 2 atlas, inset by this fraction of the cell.
CUBE_INSET = 0.04


def _cube_cell_uv(col, row, s, t):
    """Local face coordinates (s, t) in [0, 1]^2 -> atlas UV."""
    lo = CUBE_INSET
    return (col + lo + (1 - 2 * lo) * s) / 3.0, (row + lo + (1 - 2 * lo) * t) / 2.0


def cube_surface(u, v):
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    col = np.clip(np.floor(u * 3.0), 0, 2).astype(int)
    row = np.clip(np.floor(v * 2.0), 0, 1).astype(int)
    lo = CUBE_INSET
    s = (u * 3.0 - col - lo) / (1 - 2 * lo)
    t = (v * 2.0 - row - lo) / (1 - 2 * lo)
    valid = (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    points = np.zeros((len(u), 3))
    normals = np.zeros((len(u), 3))
    for n, ds, dt, c, r in CUBE_FACES:
        m = (col == c) & (row == r)
        n, ds, dt = (np.asarray(x, dtype=np.float64) for x in (n, ds, dt))
        points[m] = n + (2 * s[m, None] - 1) * ds + (2 * t[m, None] - 1) * dt
        normals[m] = n
    return points, normals, valid


def make_cube_mesh(segments: int) -> Mesh:
    """Each face a ``k x k`` grid with ``k = max(1, segments // 8)``; sharp
    edges (the face normal on every corner)."""
    segments = _check_segments(segments)
    k = max(1, segments // 8)
    positions, quads, normals_list, uvs = [], [], [], []
    base = 0
    for n, ds, dt, c, r in CUBE_FACES:
        n, ds, dt = (np.asarray(x, dtype=np.float64) for x in (n, ds, dt))
        ss, tt = np.meshgrid(np.arange(k + 1) / k, np.arange(k + 1) / k, indexing="xy")
        ss, tt = ss.ravel(), tt.ravel()
        positions.append(n + (2 * ss[:, None] - 1) * ds + (2 * tt[:, None] - 1) * dt)
        uvs.append(np.stack(_cube_cell_uv(c, r, ss, tt), axis=1))
        qv, _ = _grid_quads(k, k, wrap_u=False)
        quads.append(qv + base)
        normals_list.append(np.tile(n, (len(qv) * 4, 1)))
        base += (k + 1) ** 2
    positions = np.concatenate(positions)
    uv_coords = np.concatenate(uvs)
    quad_v = np.concatenate(quads)
    corner_n = np.concatenate(normals_list)
    return _quad_mesh(positions, quad_v, quad_v, uv_coords, lambda cv, cu: corner_n)


# --------------------------------------------------------------------- scenes

def make_scene(name: str, segments: int) -> AnalyticScene:
    """One of :data:`SCENES` at ``segments`` segments."""
    name = name.lower()
    if name == "sphere":
        return AnalyticScene(
            name, segments, make_sphere_mesh(segments),
            Material(ka=0.1, kd=0.6, ks=0.5, shininess=200.0),
            [Light("POINT", position=(3.0, -2.0, 4.0))],
            Viewer("PERSPECTIVE", position=(0.0, -5.0, 1.5)),
            sphere_surface, "unit UV sphere, point light, sharp highlight (n = 200)")
    if name == "torus":
        return AnalyticScene(
            name, segments, make_torus_mesh(segments),
            Material(ka=0.1, kd=0.6, ks=0.5, shininess=200.0),
            [Light("POINT", position=(2.0, -3.0, 3.0))],
            Viewer("PERSPECTIVE", position=(0.0, -4.0, 3.0)),
            torus_surface, "torus R = 1, r = 0.35, point light, sharp highlight (n = 200)")
    if name == "plane":
        return AnalyticScene(
            name, segments, make_plane_mesh(segments),
            Material(ka=0.1, kd=0.8, ks=0.3, shininess=30.0),
            [Light("POINT", position=(-1.3, 0.0, 0.12))],
            Viewer("PERSPECTIVE", position=(2.5, 0.3, 1.0)),
            plane_surface, "plane [-1, 1]^2, point light 0.12 above one edge (grazing)")
    if name == "cube":
        return AnalyticScene(
            name, segments, make_cube_mesh(segments),
            Material(ka=0.1, kd=0.7, ks=0.4, shininess=20.0),
            [Light("SUN", axis=-np.array([0.3, -0.5, 0.81]))],
            Viewer("ORTHOGRAPHIC", direction=(0.4, -0.7, 0.6)),
            cube_surface, "cube, sun and orthographic viewer: flat shading is exact")
    raise ValueError(f"unknown scene {name!r}; choose from {', '.join(SCENES)}")


def specular_only(material: Material) -> Material:
    """The material with the ambient and diffuse terms off (for the highlight
    energy metric)."""
    return Material(ka=0.0, kd=0.0, ks=material.ks, shininess=material.shininess,
                    base_color=material.base_color, specular_color=material.specular_color,
                    ambient_color=material.ambient_color, specular_model=material.specular_model)
