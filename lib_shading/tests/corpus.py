"""The bpy-free corpus of hard and bad meshes.

Each builder returns a :class:`Case`: a mesh, a material, lights and a viewer,
built by script from nothing but NumPy, so that the same scenes serve the
corpus tests (test_corpus.py), the float32-vs-float64 precision report and
the failure-mode gallery (docs/make_gallery.py).

``truth_point`` is an independent float64 evaluation of spec 1 at one point,
written out scalar by scalar; it shares no code with lib_shading.lighting.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field

import numpy as np

_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if _ROOT not in sys.path:
    sys.path.insert(0, _ROOT)

from lib_shading.geometry import Mesh  # noqa: E402
from lib_shading.lighting import Light, Material, Viewer  # noqa: E402

UP = np.array([0.0, 0.0, 1.0])


@dataclass
class Case:
    """One corpus scene. ``normals``: the vertex-normal methods to run."""

    mesh: Mesh
    material: Material = field(default_factory=Material)
    lights: list = field(default_factory=list)
    viewer: Viewer | None = None
    normals: tuple = ("MEAN", "AREA", "ANGLE")
    attenuation: str = "NONE"
    note: str = ""


# --------------------------------------------------------------------------- truth

def truth_point(p, n, material: Material, lights, viewer, attenuation="NONE"):
    """Spec 1 at world point ``p`` with unit normal ``n`` (None: no normal,
    ambient only), in float64, one light at a time. Phong specular needs
    N.L > 0, R.V > 0 and N.V > 0 (a viewer behind the surface sees none)."""
    m = material
    cd, cs, ia = (np.asarray(c, dtype=np.float64) for c in (m.base_color, m.specular_color, m.ambient_color))
    out = ia * m.ka * cd
    if n is None:
        return out
    p = np.asarray(p, dtype=np.float64)
    n = np.asarray(n, dtype=np.float64)
    v = None
    if viewer is not None:
        if viewer.kind == "ORTHOGRAPHIC":
            v = np.asarray(viewer.direction, dtype=np.float64)
        else:
            d = np.asarray(viewer.position, dtype=np.float64) - p
            v = d / math.sqrt(d @ d) if math.sqrt(d @ d) > 1e-9 else None
    for light in lights:
        if light.kind == "SUN":
            L, att = -np.asarray(light.axis, dtype=np.float64), 1.0
        else:
            d = np.asarray(light.position, dtype=np.float64) - p
            dist = math.sqrt(d @ d)
            if dist <= 1e-9:
                continue
            L = d / dist
            att = 1.0 / (dist * dist) if attenuation == "INVERSE_SQUARE" else 1.0
        ndl = float(n @ L)
        if ndl <= 0:
            continue
        spec = 0.0
        if m.ks > 0 and v is not None and float(n @ v) > 0:
            r = 2.0 * ndl * n - L
            rdv = float(r @ v)
            if rdv > 0:
                spec = min(rdv, 1.0) ** m.shininess
        out = out + att * np.asarray(light.color, dtype=np.float64) * (m.kd * cd * ndl + m.ks * cs * spec)
    return out


def ambient(material: Material):
    return truth_point((0, 0, 0), None, material, [], None)


# --------------------------------------------------------------------------- builders

def tri_mesh(positions, faces, **kw) -> Mesh:
    return Mesh.from_faces(np.asarray(positions, dtype=np.float64), faces, **kw)


def cube_mesh(half=1.0, center=(0.0, 0.0, 0.0), matrix_world=None) -> Mesh:
    """Axis-aligned cube, 8 vertices, 6 outward quads (checked with np.cross)."""
    c = np.asarray(center, dtype=np.float64)
    pos = np.array([[(1 if i & 1 else -1), (1 if i & 2 else -1), (1 if i & 4 else -1)]
                    for i in range(8)], dtype=np.float64) * half + c
    faces = [[0, 4, 6, 2], [1, 3, 7, 5], [0, 1, 5, 4], [2, 6, 7, 3], [0, 2, 3, 1], [4, 5, 7, 6]]
    for f in faces:
        p = pos[f]
        nrm = np.cross(p[1] - p[0], p[2] - p[0])
        assert nrm @ (p.mean(axis=0) - c) > 0
    kw = {} if matrix_world is None else {"matrix_world": matrix_world}
    return Mesh.from_faces(pos, faces, **kw)


def grid_mesh(n=4, size=2.0, z=0.0) -> Mesh:
    """An n x n grid of quads in the plane z, facing +z."""
    xs = np.linspace(-size / 2, size / 2, n + 1)
    pos = np.array([(x, y, z) for y in xs for x in xs])
    faces = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            faces.append([a, a + 1, a + n + 2, a + n + 1])
    return Mesh.from_faces(pos, faces)


def rotation(axis, angle) -> np.ndarray:
    """``(3, 3)`` rotation about ``axis`` by ``angle`` radians (Rodrigues)."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


def affine(linear=None, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A ``(4, 4)`` matrix from a ``(3, 3)`` linear part and a translation."""
    m = np.eye(4)
    if linear is not None:
        m[:3, :3] = linear
    m[:3, 3] = translation
    return m


def point(pos, color=(1.0, 1.0, 1.0)):
    return Light("POINT", position=pos, color=color)


def persp(pos):
    return Viewer("PERSPECTIVE", position=pos)


def _std(mesh, **kw) -> Case:
    """A mesh lit by a point light and a sun, seen by a perspective camera."""
    kw.setdefault("material", Material(ka=0.1, kd=0.7, ks=0.5, shininess=20.0, base_color=(0.9, 0.6, 0.3)))
    kw.setdefault("lights", [point((1.5, -2.0, 3.0), (1.0, 0.9, 0.8)),
                             Light("SUN", axis=(-0.3, 0.4, -1.0), color=(0.3, 0.35, 0.4))])
    kw.setdefault("viewer", persp((0.5, -4.0, 2.5)))
    return Case(mesh, **kw)


CORPUS = {}


def corpus(fn):
    CORPUS[fn.__name__] = fn
    return fn


@corpus
def single_triangle():
    return _std(tri_mesh([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [[0, 1, 2]]))


@corpus
def zero_area_face():
    # Face 1 is three collinear points (zero area); vertices 3, 4 are only on it.
    return _std(tri_mesh([(0, 0, 0), (1, 0, 0), (0, 1, 0), (2, 0, 0), (3, 0, 0)],
                         [[0, 1, 2], [1, 3, 4]]))


@corpus
def collinear_vertices():
    # A quad whose corner 1 is the midpoint of edge 0-2: the fan triangle
    # (0, 1, 2) is degenerate, the face is not.
    return _std(tri_mesh([(0, 0, 0), (1, 0, 0), (2, 0, 0), (1, 1, 0)], [[0, 1, 2, 3]]))


@corpus
def duplicate_vertices():
    # Face 0: a quad with two coincident vertices (a triangle in effect).
    # Face 1: a triangle whose three vertices coincide (no edge length at all).
    return _std(tri_mesh([(0, 0, 0), (1, 0, 0), (1, 0, 0), (0, 1, 0), (2, 2, 0), (2, 2, 0), (2, 2, 0)],
                         [[0, 1, 2, 3], [4, 5, 6]]))


@corpus
def loose_vertices():
    # Two vertices that belong to no face (a loose edge's ends in Blender).
    return _std(tri_mesh([(0, 0, 0), (1, 0, 0), (0, 1, 0), (3, 3, 3), (4, 3, 3)], [[0, 1, 2]]))


@corpus
def non_manifold_edge():
    # Three triangles share the edge 0-1 (a fin).
    return _std(tri_mesh([(0, 0, 0), (1, 0, 0), (0.5, 1, 0), (0.5, -0.5, 0.8), (0.5, 0.2, 1.0)],
                         [[0, 1, 2], [1, 0, 3], [0, 1, 4]]))


@corpus
def opposite_faces_cancel():
    # The same triangle twice with opposite windings: summed normals cancel.
    return _std(tri_mesh([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [[0, 1, 2], [0, 2, 1]]))


@corpus
def flipped_normal():
    mesh = cube_mesh()
    f = mesh.face_starts[5]
    mesh.corner_verts[f:f + 4] = mesh.corner_verts[f:f + 4][::-1].copy()  # +z face wound inward
    return _std(mesh, lights=[point((0.3, 0.2, 4.0))])


@corpus
def empty_mesh():
    return _std(Mesh(np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0)))


@corpus
def concave_ngon():
    # An L-shaped hexagon, counter-clockwise in z = 0 (area 3).
    pos = [(0, 0, 0), (2, 0, 0), (2, 1, 0), (1, 1, 0), (1, 2, 0), (0, 2, 0)]
    return _std(tri_mesh(pos, [[0, 1, 2, 3, 4, 5]]))


@corpus
def ngon_100():
    ang = 2 * math.pi * np.arange(100) / 100
    pos = np.stack([np.cos(ang), np.sin(ang), np.zeros(100)], axis=1) @ rotation((1, 2, 0), 0.7).T
    return _std(tri_mesh(pos, [list(range(100))]), viewer=persp((0.2, 0.1, 4.0)))


@corpus
def light_on_vertex():
    # The light sits on vertex 0 of face 0 (so in that face's plane); face 1,
    # a wall at x = 2 facing -x, is lit by it.
    return _std(tri_mesh([(0, 0, 0), (1, 0, 0), (0, 1, 0), (2, -1, -1), (2, 1, -1), (2, 0, 1)],
                         [[0, 1, 2], [3, 5, 4]]),
                lights=[point((0.0, 0.0, 0.0))], attenuation="INVERSE_SQUARE")


@corpus
def light_inside_object():
    return _std(cube_mesh(), lights=[point((0.1, -0.2, 0.05))])


@corpus
def no_lights():
    return _std(cube_mesh(), lights=[])


@corpus
def shininess_0():
    return _std(tri_mesh([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [[0, 1, 2]]),
                material=Material(ka=0.1, kd=0.5, ks=0.4, shininess=0.0),
                lights=[point((-1.0, 0.2, 2.0))], viewer=persp((1.5, 0.3, 2.0)))


@corpus
def shininess_10000():
    # The viewer is exactly at the mirror direction of the light at vertex 0.
    return _std(tri_mesh([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [[0, 1, 2]]),
                material=Material(ka=0.1, kd=0.5, ks=0.4, shininess=10000.0),
                lights=[point((-1.0, 0.0, 1.0))], viewer=persp((1.0, 0.0, 1.0)))


@corpus
def all_coefficients_zero():
    return _std(cube_mesh(), material=Material(ka=0.0, kd=0.0, ks=0.0, shininess=0.0))


def _offset(case: Case, offset, scale=1.0) -> Case:
    """The case with mesh, lights and viewer scaled, then moved by ``offset``."""
    m = case.mesh
    o = np.asarray(offset, dtype=np.float64)
    mesh = Mesh(m.positions * scale + o, m.corner_verts, m.face_starts, m.face_sizes)
    lights = [Light(li.kind, li.position * scale + o, li.axis, li.color) for li in case.lights]
    viewer = persp(case.viewer.position * scale + o)
    return Case(mesh, case.material, lights, viewer, case.normals, case.attenuation)


def _unit_scene():
    """A turned cube of size 1 at the origin, with lights and viewer at
    coordinates that are not short binary fractions (so that float32
    rounding at a large offset is not the same for all of them)."""
    mesh = cube_mesh(half=0.5)
    mesh.positions = mesh.positions @ rotation((1, 2, 3), 0.4).T
    return _std(mesh, lights=[point((1.37, -2.11, 3.03), (1.0, 0.9, 0.8)),
                              Light("SUN", axis=(-0.3, 0.4, -1.0), color=(0.3, 0.35, 0.4))],
                viewer=persp((0.53, -4.07, 2.41)))


@corpus
def huge_coordinates():
    # Not multiples of a float32 step there (0.125 at 2e6), so rounding shows.
    return _offset(_unit_scene(), (1234567.891, -2345678.123, 987654.321))


@corpus
def tiny_coordinates():
    return _offset(_unit_scene(), (0, 0, 0), scale=1e-6)


@corpus
def nan_coordinates():
    mesh = grid_mesh(2)
    mesh.positions[0] = np.nan
    return _std(mesh)


@corpus
def inf_coordinates():
    mesh = grid_mesh(2)
    mesh.positions[8] = (np.inf, -np.inf, 0.0)
    return _std(mesh)


@corpus
def overflowing_coordinates():
    # Finite, but edge products overflow float64 (1e200^2).
    return _std(tri_mesh([(0, 0, 0), (1e200, 0, 0), (0, 1e200, 0)], [[0, 1, 2]]))


@corpus
def nan_matrix_world():
    return _std(cube_mesh(matrix_world=affine(np.diag([1.0, np.nan, 1.0]))))


@corpus
def negative_scale():
    return _std(cube_mesh(matrix_world=affine(np.diag([-1.0, 1.0, 1.0]) @ rotation((0, 0, 1), 0.3),
                                               (0.2, 0.0, 0.1))))


@corpus
def non_uniform_scale():
    return _std(cube_mesh(matrix_world=affine(rotation((1, 1, 0), 0.5) @ np.diag([3.0, 0.5, 1.0]),
                                               (0.0, 0.5, 0.0))))


@corpus
def zero_scale():
    return _std(cube_mesh(matrix_world=affine(np.diag([1.0, 1.0, 0.0]))))


@corpus
def viewer_on_surface():
    return _std(tri_mesh([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [[0, 1, 2]]), viewer=persp((1.0, 0.0, 0.0)))


@corpus
def light_nearly_on_surface():
    # 1e-10 from vertex 0 (under MIN_DISTANCE) and 1e-6 above vertex 1, inverse-square.
    return _std(tri_mesh([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [[0, 1, 2]]),
                lights=[point((0.0, 0.0, 1e-10)), point((1.0, 0.0, 1e-6))],
                material=Material(ka=0.1, kd=0.7, ks=0.0), viewer=None, attenuation="INVERSE_SQUARE")


@corpus
def bad_blender_normals():
    mesh = grid_mesh(1)
    mesh.corner_normals = np.array([[0, 0, 1], [0, 0, 0], [np.nan, 0, 1], [0, 0, 1e-30]], dtype=np.float64)
    return _std(mesh, normals=("BLENDER", "MEAN"))


# --------------------------------------------------------------------------- running

def run_case(case: Case, dtype=np.float32) -> dict:
    """Every vertex-colour output of lib_shading for ``case``: ``flat`` (f, 3),
    ``corners_flat`` (c, 3) and ``gouraud_<METHOD>`` (c, 3) for each method."""
    from lib_shading import pipelines
    from lib_shading.lighting import ShadeOptions

    opts = ShadeOptions(attenuation=case.attenuation, dtype=dtype)
    out = {"flat": pipelines.shade_flat(case.mesh, case.material, case.lights, case.viewer, opts),
           "corners_flat": pipelines.shade_corners(case.mesh, "FLAT", case.material, case.lights, case.viewer,
                                                   "MEAN", opts)}
    for method in case.normals:
        out[f"gouraud_{method}"] = pipelines.shade_gouraud(case.mesh, case.material, case.lights, case.viewer,
                                                           method, opts)
    return out


def precision_table(names=None) -> list:
    """``[(case, largest |float32 - float64|, largest |float64| value)]`` over
    every output of every corpus case."""
    rows = []
    for name in names or CORPUS:
        case = CORPUS[name]()
        a, b = run_case(case, np.float32), run_case(case, np.float64)
        diff = max((float(np.abs(a[k].astype(np.float64) - b[k]).max(initial=0.0)) for k in a), default=0.0)
        top = max((float(np.abs(b[k]).max(initial=0.0)) for k in b), default=0.0)
        rows.append((name, diff, top))
    return rows
