"""Mirror reflections (spec 1 and 11): ``I = local + Kr * I(reflected)``.

At a surface sample whose triangle's material has ``Kr > 0`` the mirror ray

    R = 2 (N.V) N - V

leaves the sample's point (moved off its triangle by
:func:`trace.offset_ray_origin`, along the triangle's geometric normal on
the side ``R`` leaves on). Its closest hit (:func:`trace.intersect` over a
:class:`bvh.BVH` of every triangle of the render) is shaded by the same
shading stage (:class:`surface.Shader`), per hit, as PHONG whatever the
mode: the hit's position and normal interpolated from its triangle's
corners (:func:`surface.corner_table`), the normal flipped where the ray
meets the triangle's back (as a camera sees back faces), its own material,
the lighting's own shadows (``ShadeOptions.shadows``), and ``V = -R``
(:class:`lighting.Viewer` ``RAYS``, one V per hit). A hit whose Kr > 0
reflects in turn, up to ``depth`` bounces. A miss takes the world colour.
So a sample's colour is

    I0 = L0 + Kr0 (L1 + Kr1 (L2 + ...))

with ``L_b`` the local model at bounce ``b``, each term added with the
product of the Kr's before it. At the primary sample, ``V`` is the viewer
of the shade (the scene camera, spec 3); ``N`` is the sample's normal:
PHONG's interpolated one, GOURAUD's interpolated corner normals, FLAT's
geometric face normal (of the triangle). Where ``N.V <= 0`` (a viewer
behind the shading normal) there is no reflection.

A reflected view has no corners of its own to interpolate, so every
reflected hit is PHONG; and it needs the hit's material per triangle
(:func:`tri_kr`). :class:`Mirrors` counts the rays per bounce.

The texture and vertex colours reflect too (V the scene camera's, spec 11),
in the scene geometry of :func:`scene_mirrors`: the shaded mesh first (so
its triangle numbers are the bake's), then every other visible mesh. A
texture's PHONG and GOURAUD texels reflect as a render's samples do; its
FLAT texels take one ray per face, from the face's centre along the face's
normal (:meth:`Mirrors.face_frames`). Vertex colours take one ray per
corner (:func:`corner_reflections`).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field, replace

import numpy as np

from . import bvh as bvh_mod
from . import pipelines, surface
from . import trace
from .lighting import ShadingError, Viewer

#: Reflection Depth: at most this many bounces (spec 11).
MAX_DEPTH = 8
DEFAULT_DEPTH = 2


def check_depth(depth) -> int:
    """The reflection depth as an int in 0 .. :data:`MAX_DEPTH`, else :class:`ShadingError`."""
    if isinstance(depth, bool) or not isinstance(depth, (int, float, np.integer)) or int(depth) != depth \
            or not 0 <= depth <= MAX_DEPTH:
        raise ShadingError(f"reflection depth must be a whole number from 0 to {MAX_DEPTH}, got {depth!r}")
    return int(depth)


def any_mirror(material, materials=None) -> bool:
    """Whether any material of a shade has Kr > 0 (``material``, or the
    entries of a ``materials.MaterialTable``)."""
    if materials is not None:
        return any(float(getattr(e.material, "kr", 0.0)) > 0 for e in materials.entries)
    return float(getattr(material, "kr", 0.0)) > 0


def tri_kr(lighting: surface.Lighting, n_triangles: int) -> np.ndarray:
    """``(T,) float32``: Kr of each global triangle's material (the material
    table's, else the lighting's one material)."""
    table = getattr(lighting, "materials", None)
    if table is None:
        return np.full(n_triangles, float(getattr(lighting.material, "kr", 0.0)), np.float32)
    per = np.array([float(getattr(e.material, "kr", 0.0)) for e in table.entries], np.float32)
    return per[table.tri_material]


class Mirrors:
    """The reflections of one shade.

    - ``geometry``: the :class:`surface.SurfaceGeometry` the samples refer to;
    - ``corner_phong``: global triangles ``(n,) int64`` -> their PHONG
      corners ``(n, 3, 6) float64`` (position minus ``geometry.origin``, normal);
    - ``depth``: bounces (1 .. :data:`MAX_DEPTH`);
    - ``world`` ``(3,)``: the colour of a miss;
    - ``tree``: a BVH over every global triangle with ``tree_tri`` the global
      triangle of each of its triangles (built here if None);
    - ``camera``, ``s``: a render's camera and supersampling (its FLAT
      samples may carry no corner weights: their point is found on the
      sample's camera ray).

    ``rays`` ``(depth,) int64``: rays traced per bounce (summed over calls).
    """

    def __init__(self, geometry: surface.SurfaceGeometry, corner_phong, depth: int, world=None, tree=None,
                 tree_tri=None, camera=None, s: int = 1):
        self.geometry = geometry
        self.camera, self.s = camera, int(s)
        self.corner_phong = corner_phong
        self.depth = check_depth(depth)
        self.world = np.zeros(3) if world is None else np.asarray(world, np.float64).reshape(3)
        positions = []
        for sob in geometry.objects:
            m = sob.mesh
            positions.append(np.take(sob.world.positions, m.corner_verts[m.tri_corners], axis=0)
                             if m.n_triangles else np.zeros((0, 3, 3)))
        pos = np.concatenate(positions) if positions else np.zeros((0, 3, 3))
        self.handed = np.concatenate([np.full(o.mesh.n_triangles, o.mesh.handedness) for o in geometry.objects]) \
            if geometry.objects else np.zeros(0)
        with np.errstate(invalid="ignore"):
            finite = np.isfinite(pos).all(axis=(1, 2))
        #: ``(T, 3, 3) float64`` every triangle's world corners (zero where not finite).
        self.positions = np.where(finite[:, None, None], pos, 0.0)
        if tree is None:
            tree_tri = np.flatnonzero(finite).astype(np.int64)
            tree = bvh_mod.build(self.positions[tree_tri])
        self.tree, self.tree_tri = tree, np.asarray(tree_tri, np.int64)
        self.rays = np.zeros(self.depth, np.int64)
        self._lock = threading.Lock()

    # ---------------------------------------------------------------- geometry
    def _geometric_normals(self, tri: np.ndarray) -> np.ndarray:
        """``(k, 3) float64`` unit geometric normals (outward: the object's handedness counted)."""
        p = np.take(self.positions, tri, axis=0)
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]) * np.take(self.handed, tri)[:, None]
        length = np.linalg.norm(n, axis=1, keepdims=True)
        return np.where(length > 0, n / np.maximum(length, 1e-300), 0.0)

    def _interpolate(self, tri, bc, back=None):
        """World points and unit normals ``(k, 3) float64`` at corner weights ``bc (3, k)``."""
        corners = self.corner_phong(tri)                                       # (k, 3, 6)
        w = np.asarray(bc, np.float64)
        v = w[0][:, None] * corners[:, 0] + w[1][:, None] * corners[:, 1] + w[2][:, None] * corners[:, 2]
        p = v[:, :3] + self.geometry.origin
        n = v[:, 3:]
        length = np.linalg.norm(n, axis=1, keepdims=True)
        n = np.where(length > 0, n / np.maximum(length, 1e-300), 0.0)
        if back is not None:
            n[back] *= -1.0
        return p, n

    def sample_frames(self, chunk: surface.SurfaceSamples):
        """The primary samples' world points and normals ``(k, 3) float64``
        (see the module docstring for which normal each method uses)."""
        if chunk.method == surface.PHONG:
            return chunk.position.T.astype(np.float64) + self.geometry.origin, chunk.normal.T.astype(np.float64)
        bc = chunk.bc
        if chunk.method == surface.FLAT:
            corners = np.take(self.positions, chunk.tri, axis=0)
            n = self._geometric_normals(chunk.tri)
            if bc is not None:
                w = np.asarray(bc, np.float64)
                p = w[0][:, None] * corners[:, 0] + w[1][:, None] * corners[:, 1] + w[2][:, None] * corners[:, 2]
            else:
                # The rasterizer's FLAT samples carry no weights: the point is
                # where the sample's camera ray meets the triangle's plane.
                if self.camera is None:
                    raise ValueError("FLAT samples without corner weights need the render's camera")
                j, i = np.divmod(chunk.index, self.camera.width * self.s)
                o, d = self.camera.pixel_ray((i + 0.5) / self.s, (j + 0.5) / self.s)
                with np.errstate(divide="ignore", invalid="ignore"):
                    t = np.einsum("ij,ij->i", corners[:, 0] - o, n) / np.einsum("ij,ij->i", d, n)
                p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d
            if chunk.back is not None:
                n[chunk.back] *= -1.0
            return p, n
        return self._interpolate(chunk.tri, bc, chunk.back)

    def face_frames(self, faces: np.ndarray):
        """World centres and unit normals ``(k, 3) float64`` of global faces
        ``faces (k,) int64`` (FLAT's, :func:`pipelines.world_geometry`)."""
        offsets = np.array([o.face_offset for o in self.geometry.objects] + [self.geometry.n_faces])
        obj = np.searchsorted(offsets, faces, side="right") - 1
        P, N = np.zeros((len(faces), 3)), np.zeros((len(faces), 3))
        for k in np.unique(obj).tolist():
            sel = np.flatnonzero(obj == k)
            sob = self.geometry.objects[k]
            f = faces[sel] - sob.face_offset
            P[sel] = sob.world.face_centers[f]
            N[sel] = np.where(sob.world.face_valid[f][:, None], sob.world.face_normals[f], 0.0)
        return P, N

    # ---------------------------------------------------------------- tracing
    def reflect(self, P, N, V, weight, tri, lighting: surface.Lighting, kr_of) -> np.ndarray:
        """``(k, 3) float64``: the reflected light ``Kr0 (L1 + Kr1 (L2 + ...))``
        of points ``P``, normals ``N``, view directions ``V`` (``(k, 3)``,
        unit) on global triangles ``tri (k,)``, ``weight (k,)`` their Kr."""
        k = len(P)
        total = np.zeros((k, 3))
        owner = np.arange(k)
        w = np.asarray(weight, np.float64)
        tri = np.asarray(tri, np.int64)
        tree = self.tree
        for bounce in range(self.depth):
            ndv = np.einsum("ij,ij->i", N, V)
            go = np.flatnonzero((ndv > 0) & (w > 0))
            if not len(go):
                break
            P, N, V, w, tri, owner, ndv = P[go], N[go], V[go], w[go], tri[go], owner[go], ndv[go]
            R = 2.0 * ndv[:, None] * N - V
            R /= np.maximum(np.linalg.norm(R, axis=1, keepdims=True), 1e-300)
            ng = self._geometric_normals(tri)
            side = np.where(np.einsum("ij,ij->i", ng, R) < 0, -1.0, 1.0)
            o = trace.offset_ray_origin(trace.to_local(tree, P), (ng * side[:, None]).astype(np.float32))
            hits = trace.intersect(tree, o, R.astype(np.float32), np.inf)
            with self._lock:
                self.rays[bounce] += len(P)
            miss = ~hits.hit
            if miss.any():
                np.add.at(total, owner[miss], w[miss, None] * self.world)
            h = np.flatnonzero(hits.hit)
            if not len(h):
                break
            htri = np.take(self.tree_tri, hits.tri[h].astype(np.int64))
            hb1, hb2 = hits.b1[h].astype(np.float64), hits.b2[h].astype(np.float64)
            bc = np.stack([1.0 - hb1 - hb2, hb1, hb2])
            Vh = -R[h]
            back = np.einsum("ij,ij->i", self._geometric_normals(htri), Vh) < 0
            Ph, Nh = self._interpolate(htri, bc, back)
            local = self.shade_hits(Ph, Nh, Vh, htri, bc, lighting)
            np.add.at(total, owner[h], w[h, None] * local)
            w = w[h] * kr_of(htri)
            P, N, V, tri, owner = Ph, Nh, Vh, htri, owner[h]
        return total

    def shade_hits(self, P, N, V, tri, bc, lighting: surface.Lighting) -> np.ndarray:
        """``(k, 3) float64``: the model at reflected hits, as PHONG samples
        through the shading stage, with one V per hit."""
        samples = surface.SurfaceSamples(surface.PHONG, np.arange(len(P)), tri,
                                         position=np.ascontiguousarray((P - self.geometry.origin).T, np.float32),
                                         normal=np.ascontiguousarray(N.T, np.float32),
                                         bc=np.ascontiguousarray(bc, np.float32))
        lit = replace(lighting, viewer=Viewer("RAYS", direction=V.T))
        shader = surface.Shader(self.geometry, lit)
        if shader.with_bc:                       # a varying Cd: the hit's Cd coordinates, as PHONG samples carry
            c = np.take(shader.table.tri_coord, tri, axis=0).astype(np.float64)     # (k, 3, 3)
            samples.coord = np.ascontiguousarray((bc[0][:, None] * c[:, 0] + bc[1][:, None] * c[:, 1]
                                                  + bc[2][:, None] * c[:, 2]).T, dtype=np.float32)
        return shader.shade(samples)[:, :3].astype(np.float64)


class ReflectingShader:
    """A :class:`surface.Shader` with mirror reflections: :meth:`shade` gives
    the local colour plus ``Kr`` times the reflected light (module docstring).

    ``lighting``: the lighting of the reflected hits, whose material table
    covers every triangle of ``mirrors.geometry`` (default: the shader's
    own, when its geometry is the mirrors'). A bake's samples refer to the
    triangles of its one mesh, the first object of the scene geometry
    (:func:`scene_mirrors`), so their numbers are the same in both."""

    def __init__(self, shader: surface.Shader, mirrors: Mirrors, viewer: Viewer, lighting=None):
        self.shader = shader
        self.mirrors = mirrors
        self.viewer = viewer
        if lighting is None:
            lighting = shader.lighting if getattr(shader, "table", None) is None else \
                replace(shader.lighting, materials=shader.table)
        self.hit_lighting = lighting
        self.kr = tri_kr(lighting, mirrors.geometry.n_triangles)

    def __getattr__(self, name):
        return getattr(self.shader, name)

    def shade(self, samples: surface.SurfaceSamples, out: np.ndarray | None = None) -> np.ndarray:
        rgba = self.shader.shade(samples, out)
        if not len(samples):
            return rgba
        kr = np.take(self.kr, samples.tri)
        sel = np.flatnonzero(kr > 0)
        if not len(sel):
            return rgba
        sub = _subset(samples, sel)
        kr_of = lambda t: np.take(self.kr, t)                                  # noqa: E731
        if sub.method == surface.FLAT and self.mirrors.camera is None:
            # A bake's FLAT texels (no render camera): one mirror ray per face,
            # from its centre along its normal (as FLAT lights the face), for
            # all its texels.
            faces, first, inverse = np.unique(np.take(self.mirrors.geometry.tri_face, sub.tri), return_index=True,
                                              return_inverse=True)
            P, N = self.mirrors.face_frames(faces)
            extra = self.mirrors.reflect(P, N, self._view(P), np.take(kr[sel], first), sub.tri[first],
                                         self.hit_lighting, kr_of)
            extra = extra[inverse.reshape(-1)]
        else:
            P, N = self.mirrors.sample_frames(sub)
            extra = self.mirrors.reflect(P, N, self._view(P), kr[sel], sub.tri, self.hit_lighting, kr_of)
        rgba[sel, :3] += extra.astype(np.float32)
        return rgba

    def _view(self, P: np.ndarray) -> np.ndarray:
        """``(k, 3)`` unit V of spec 3 at world points ``P``."""
        v = self.viewer
        if v.kind == "ORTHOGRAPHIC":
            return np.broadcast_to(v.direction, P.shape).copy()
        V = v.position - P
        return V / np.maximum(np.linalg.norm(V, axis=1, keepdims=True), 1e-300)


@dataclass
class MirrorScene:
    """What a bake or vertex-colour shade needs to trace reflections
    (spec 11): the rest of the scene and how reflections are traced.

    - ``others``: ``geometry.Mesh`` list, every other visible mesh (with its
      ``matrix_world``), in the order of ``materials``;
    - ``materials``: a ``materials.MaterialTable`` over the triangles of the
      shaded mesh, then of ``others`` (None: the job's material everywhere);
    - ``depth`` (1 .. :data:`MAX_DEPTH`), ``world_color`` ``(3,)``: as the render's.

    After the shade, ``rays`` ``(depth,) int64`` holds the mirror rays per bounce.
    """

    others: list = field(default_factory=list)
    materials: object = None
    depth: int = DEFAULT_DEPTH
    world_color: tuple = (0.0, 0.0, 0.0)
    rays: np.ndarray = None


def scene_mirrors(scene: MirrorScene, mesh, world, normals: str, lighting: surface.Lighting):
    """The :class:`Mirrors` of a shade of ``mesh`` (its world geometry
    ``world``, whose origin the samples are relative to) in ``scene``, and
    the lighting of the reflected hits ``(Mirrors, surface.Lighting)``. The
    scene geometry holds ``mesh`` first, then ``scene.others``, each with
    PHONG corner normals (``normals``); the hits' lighting is ``lighting``
    with ``scene.materials``."""
    if not world.has_normals or world.face_centers is None:
        world = pipelines.world_geometry(mesh, normals, need_faces=True)
    worlds = [world] + [pipelines.world_geometry(m, normals, need_faces=True) for m in scene.others]
    geometry = surface.SurfaceGeometry.build([mesh] + list(scene.others), normals, world.origin, worlds)
    mirrors = Mirrors(geometry, SceneCorners(geometry).phong, scene.depth, scene.world_color)
    hit = lighting if scene.materials is None else replace(lighting, materials=scene.materials)
    if scene.materials is None and lighting.materials is not None:
        raise ValueError("a material table over the shaded mesh needs one over the scene (MirrorScene.materials)")
    return mirrors, hit


def corner_reflections(scene: MirrorScene, mesh, face_flat, normals: str, material, lights, viewer, options=None,
                       materials=None):
    """``(c, 3) float32``: what mirror reflections add to each corner's
    colour of the vertex-colour target (``Kr0 (L1 + Kr1 (L2 + ...))``), or
    None where no face of ``mesh`` reflects.

    ``face_flat`` ``(f,) bool``: the faces shaded FLAT, whose corners all take
    one mirror ray from the face's centre along its normal; the others'
    (GOURAUD) corners each take one from the corner, along its normal (a
    vertex colour is stored per corner and interpolated with it). V is the
    scene camera's (``viewer``). ``material``, ``lights``, ``options``,
    ``materials`` (a table over ``mesh``'s triangles): the job's.
    ``scene.rays`` counts the rays per bounce."""
    if scene.depth <= 0 or mesh.n_corners == 0:
        return None
    world = pipelines.world_geometry(mesh, normals, need_faces=True)
    lighting = surface.Lighting(material, list(lights), viewer, pipelines._with_origin(options, world.origin),
                                materials)
    mirrors, hit = scene_mirrors(scene, mesh, world, normals, lighting)
    kr = tri_kr(hit, mirrors.geometry.n_triangles)
    if not kr[:mesh.n_triangles].any():
        return None
    if viewer is None:
        raise ShadingError("mirror reflections need a viewer: add a camera to the scene (or set Kr to 0)")
    corner_tri = np.zeros(mesh.n_corners, np.int64)
    corner_tri[mesh.tri_corners.reshape(-1)] = np.repeat(np.arange(mesh.n_triangles), 3)
    faces = mesh.corner_faces()
    flat = np.asarray(face_flat, bool)[faces]
    P = np.where(flat[:, None], world.face_centers[faces], world.positions[mesh.corner_verts])
    N = np.where(flat[:, None], np.where(world.face_valid[faces][:, None], world.face_normals[faces], 0.0),
                 np.where(world.corner_valid[:, None], world.corner_normals, 0.0))
    with np.errstate(invalid="ignore"):
        good = np.isfinite(P).all(axis=1) & np.isfinite(N).all(axis=1)
    P, N = np.where(good[:, None], P, 0.0), np.where(good[:, None], N, 0.0)      # N = 0: no mirror ray
    shader = ReflectingShader(surface.Shader(mirrors.geometry, hit), mirrors, viewer, hit)
    V = shader._view(P)
    w = np.take(kr, corner_tri)
    out = mirrors.reflect(P, N, V, w, corner_tri, hit, lambda t: np.take(kr, t))
    scene.rays = mirrors.rays.copy()
    return out.astype(np.float32)


class SceneCorners:
    """PHONG corners ``(n, 3, 6) float64`` (world position minus the
    geometry's origin, then the normal; :func:`surface.corner_table`) of any
    global triangles of a :class:`surface.SurfaceGeometry`."""

    def __init__(self, geometry: surface.SurfaceGeometry):
        self.geometry = geometry
        self.offsets = np.array([o.tri_offset for o in geometry.objects] + [geometry.n_triangles])
        self._tables = {}
        self._lock = threading.Lock()

    def phong(self, src: np.ndarray) -> np.ndarray:
        out = np.zeros((len(src), 3, 6))
        obj = np.searchsorted(self.offsets, src, side="right") - 1
        origin = self.geometry.origin
        for k in np.unique(obj).tolist():
            sel = np.flatnonzero(obj == k)
            sob = self.geometry.objects[k]
            with self._lock:
                if k not in self._tables:
                    self._tables[k] = surface.vertex_table(sob.world, origin)
            out[sel] = surface.corner_table(sob.mesh, surface.PHONG, sob.world, origin, src[sel] - sob.tri_offset,
                                            self._tables[k])
        return out


def _subset(samples: surface.SurfaceSamples, sel: np.ndarray) -> surface.SurfaceSamples:
    def take(a):
        return None if a is None else (a[sel] if a.ndim == 1 else a[:, sel])
    return surface.SurfaceSamples(samples.method, samples.index[sel], samples.tri[sel], take(samples.back),
                                  take(samples.position), take(samples.normal), take(samples.bc))


__all__ = ["DEFAULT_DEPTH", "MAX_DEPTH", "MirrorScene", "Mirrors", "ReflectingShader", "SceneCorners", "check_depth",
           "corner_reflections", "scene_mirrors", "tri_kr"]
