"""Surface samples: the one buffer between rasterizing and shading, for the
texture and the camera render alike.

    rasterize (raster.Rasterizer, UV or screen space; runs as raster.SampleRows)
        -> surface samples (:func:`interpolate`, :class:`SurfaceSamples`)
        -> shade (:class:`Shader`, one lighting stage for FLAT, GOURAUD, PHONG and MIXED)
        -> resolve (the texture: scatter into the image, then the margin;
                    the render: scatter into the band's samples, then the box
                    filter and the coverage)

A *sample* is a texel of the texture, or one screen sample of the render
(``s x s`` per pixel with supersampling). Samples come in chunks, each chunk
in one shading method.

Layout of one chunk (:class:`SurfaceSamples`, ``k`` samples)
------------------------------------------------------------
- ``method`` ``int``: 0 FLAT, 1 GOURAUD, 2 PHONG (:data:`METHODS`).
- ``index`` ``(k,) int64``: the sample's flat index in its target's sample
  grid, ``j * width + i`` (texel ``(i, j)``, or screen sample ``(i, j)`` of
  the supersampled grid), row 0 at the bottom.
- ``tri`` ``(k,) int64``: the source triangle, numbered over all objects
  (:class:`SurfaceGeometry`: object ``o``'s triangle ``t`` is
  ``tri_offset[o] + t``, ``t`` in ``mesh.tri_corners`` order).
- ``back`` ``(k,) bool`` or None: the sample shows the back of its triangle
  (the render; it is shaded with the normals flipped). None: every sample
  is a front.
- PHONG: ``position`` ``(3, k) float32``, the world position minus
  :attr:`SurfaceGeometry.origin`, and ``normal`` ``(3, k) float32``, the
  interpolated world normal, renormalised (flipped on back faces); a zero
  column means "no normal" (ambient only).
- GOURAUD: ``bc`` ``(3, k) float32``, the weights of the source triangle's
  three corners (perspective-correct in the render unless AFFINE), which
  interpolate the corner colours.
- FLAT: nothing more: the colour is the face's (``SurfaceGeometry.tri_face``).
- Where Cd varies (a material table with an image or attribute Cd):
  PHONG also ``coord`` ``(3, k) float32``, the Cd coordinates (UV, or the
  attribute colour) interpolated; FLAT also ``bc`` as GOURAUD.

All arrays are structure-of-arrays (one contiguous row per coordinate), as
the lighting kernel (:func:`lighting.shade_rows`) takes them.

The shading stage and the relight contract
------------------------------------------
:meth:`Shader.shade` turns one chunk into RGBA ``(k, 4) float32`` (alpha 1)
from the chunk and the lighting (:class:`Lighting`: material, lights,
viewer, options) alone:

- FLAT: one evaluation of the model per face (at its centre, with its face
  normal), gathered per sample;
- GOURAUD: one per corner of the triangles, interpolated per sample with ``bc``;
- PHONG: one per sample, at ``position`` with ``normal``.

Per-face and per-corner colours are computed once per :class:`Shader` (per
orientation, the back ones only when a chunk has back samples).

Where no buffer is kept, the bake does not make its samples into chunks: it
shades them straight from the rasterizer's runs (:meth:`Shader.shade_runs`):
FLAT gathers the face colour once per piece of a run and copies it along
the piece; GOURAUD interpolates the colour itself along the runs, from
colour planes per triangle built from its corner colours
(:func:`colour_planes`, as PHONG's position and normal planes: 3 channels
per sample, no per-sample weights and no gather); PHONG is as above. This
equals :meth:`Shader.shade` of the chunks up to float32 rounding (GOURAUD:
the colour's plane is rounded instead of the weights'; a few units in the
last place). A kept buffer holds the chunks above (GOURAUD with ``bc``),
and the bake that keeps it shades those chunks, so the relight below gives
what the bake that kept the buffer gave. So a kept
buffer (:class:`SurfaceBuffer`, what ``keep=True`` gives back from
``bake.bake_texture`` and ``render.render``) is relit by building a new
:class:`Shader` for the new lighting, shading every kept chunk and resolving
again (:meth:`SurfaceBuffer.relight`); nothing is rasterized or
interpolated again. The samples depend on the geometry, the camera (render),
the image size and the normals method only: a change of any of those needs
a new buffer. The viewer is part of the lighting, but in the render the
camera is also the viewer, so moving the camera needs a new buffer.
"""

from __future__ import annotations

import os
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from dataclasses import dataclass, field

import numpy as np

from . import allocator, pipelines
from .geometry import INDEX
from .lighting import (Material, ShadeOptions, ShadingError, Viewer, check_inputs, normalize_rows, shade_points,
                       shade_rows)
from .tolerances import MIN_NORMAL_LENGTH

METHODS = ("FLAT", "GOURAUD", "PHONG")
_RGBA = np.dtype("V16")   # one RGBA float32 sample as one item (a copy of those is one move)
FLAT, GOURAUD, PHONG = 0, 1, 2

#: Channels interpolated per sample, by method: PHONG position and normal,
#: GOURAUD the three corner weights, FLAT none.
CHANNELS = (0, 3, 6)

#: Most worker threads a bake, a render or a relight uses.
MAX_THREADS = 8


def worker_threads(threads: int | None) -> int:
    """The worker threads of a bake, a render or a relight: ``threads``, or
    the machine's cores when None, from 1 to :data:`MAX_THREADS`."""
    return max(1, min(int(threads if threads is not None else (os.cpu_count() or 1)), MAX_THREADS))


@dataclass
class SurfaceSamples:
    """One chunk of surface samples in one method (see the module docstring)."""

    method: int
    index: np.ndarray
    tri: np.ndarray
    back: np.ndarray = None
    position: np.ndarray = None
    normal: np.ndarray = None
    bc: np.ndarray = None
    #: PHONG where Cd varies: ``(3, k) float32`` the Cd coordinates
    #: (``materials.MaterialTable.tri_coord``) interpolated, instead of ``bc``.
    coord: np.ndarray = None

    def __len__(self) -> int:
        return len(self.index)


@dataclass
class Lighting:
    """What the shading stage needs besides the samples: a valid
    :class:`Material`, the lights, the viewer (None without specular) and
    the :class:`ShadeOptions` (their ``origin`` is the geometry's)."""

    material: Material
    lights: list
    viewer: Viewer | None
    options: ShadeOptions
    #: ``materials.MaterialTable`` or None: the materials per triangle
    #: (spec 10); None, or one material with a constant Cd, is ``material``
    #: everywhere.
    materials: object = None


@dataclass
class SurfaceObject:
    """One mesh of a :class:`SurfaceGeometry`: its world geometry
    (:func:`pipelines.world_geometry`) and where its triangles and faces
    start in the global numbering."""

    mesh: object
    world: pipelines.WorldGeometry
    tri_offset: int
    face_offset: int


@dataclass
class SurfaceGeometry:
    """The meshes that samples refer to, and the per-face and per-corner data
    the FLAT and GOURAUD lighting needs.

    - ``objects``: :class:`SurfaceObject` list; ``n_triangles``, ``n_faces`` in all.
    - ``tri_face`` ``(T,) int``: the global face of each global triangle
      (``geometry.INDEX`` while the faces fit in it; one object's own
      ``tri_faces``, not a copy).
    - ``origin`` ``(3,) float64``: PHONG positions are relative to it.
    - ``normals``: the corner-normal method (``pipelines.world_geometry``).
    """

    objects: list
    origin: np.ndarray
    normals: str = "BLENDER"
    tri_face: np.ndarray = None
    n_triangles: int = 0
    n_faces: int = 0

    @classmethod
    def build(cls, meshes, normals: str | None, origin=None, worlds=None,
              need_faces: bool = True) -> "SurfaceGeometry":
        """From meshes (with their ``matrix_world``); ``normals`` None skips
        the corner normals (FLAT only), ``need_faces=False`` the face
        geometry where it is not needed (computed later if FLAT needs it).
        ``origin`` defaults to the mean of the meshes' working origins."""
        objects, tri_off, face_off = [], 0, 0
        for k, mesh in enumerate(meshes):
            world = worlds[k] if worlds is not None else \
                pipelines.world_geometry(mesh, normals, need_faces=need_faces)
            objects.append(SurfaceObject(mesh, world, tri_off, face_off))
            tri_off += mesh.n_triangles
            face_off += mesh.n_faces
        if origin is None:
            origins = [o.world.origin for o in objects if o.world.origin is not None]
            origin = np.mean(origins, axis=0) if origins else np.zeros(3)
        if len(objects) == 1:
            tri_face = objects[0].mesh.tri_faces
        else:
            dtype = INDEX if face_off < np.iinfo(INDEX).max else np.int64
            tri_face = np.concatenate([o.mesh.tri_faces.astype(dtype) + dtype(o.face_offset) for o in objects]) \
                if objects else np.zeros(0, INDEX)
        return cls(objects, np.asarray(origin, np.float64), normals or "BLENDER", tri_face, tri_off, face_off)


class Shader:
    """The shading stage: :meth:`shade` gives the RGBA of a chunk of
    :class:`SurfaceSamples` under one :class:`Lighting`.

    The FLAT face colours ``(F, 3) float32`` and GOURAUD corner colours
    ``(9, T) float32`` (row ``3 v + c``: corner ``v``, channel ``c``) are
    evaluated on first use, once per orientation,
    for all faces (triangles) of the method given by ``tri_methods`` (a
    ``(T,) int8`` method per global triangle, or None: all)."""

    def __init__(self, geometry: SurfaceGeometry, lighting: Lighting, tri_methods=None):
        table = lighting.materials
        if table is not None and table.uniform is not None:
            # One material with a constant Cd: today's shade, with its fast paths.
            lighting = Lighting(table.uniform, lighting.lights, lighting.viewer, lighting.options)
            table = None
        self.geometry = geometry
        self.lighting = lighting
        self.tri_methods = tri_methods
        #: The material table when triangles differ in material or Cd varies
        #: (the general path: the factors of :func:`lighting.shade_rows`
        #: ``split``, Cd per sample), else None.
        self.table = table
        #: The samples carry their corner weights ``bc`` in every method (Cd
        #: from an image or attribute is interpolated with them).
        self.with_bc = table is not None and table.varying
        self._tables = {}
        self._lock = threading.Lock()

    # ------------------------------------------------------------ per face / corner
    def _table(self, method: int, back: bool) -> np.ndarray:
        key = (method, back)
        table = self._tables.get(key)
        if table is None:
            with self._lock:                       # threads shading bands share the tables
                table = self._tables.get(key)
                if table is None:
                    parts = [self._object_table(o, method, back) for o in self.geometry.objects]
                    width = (3 if method == FLAT else 9) * (1 if self.table is None else 2)
                    table = np.concatenate(parts) if parts else np.zeros((0, width), np.float32)
                    if method == GOURAUD:                 # (9, T): one contiguous row to gather from each
                        table = np.ascontiguousarray(table.T)
                    self._tables[key] = table
        return table

    def _object_table(self, obj: SurfaceObject, method: int, back: bool) -> np.ndarray:
        """FLAT: ``(f, 3) float32`` face colours; GOURAUD: ``(t, 9) float32``
        the colours at each triangle's three corners. With a material table:
        the two factors instead (``(f, 6)``, ``(t, 18)``; :meth:`_object_split`)."""
        if self.table is not None:
            return self._object_split(obj, method, back)
        L = self.lighting
        mesh, world = obj.mesh, obj.world
        if method == FLAT and world.face_normals is None:
            world = obj.world = pipelines.world_geometry(mesh, self.geometry.normals if world.has_normals
                                                         else None)
        if method == FLAT:
            if not back:
                return pipelines.shade_flat(mesh, L.material, L.lights, L.viewer, L.options, world)
            return shade_points(world.face_centers, -world.face_normals, world.face_valid, L.material,
                                L.lights, L.viewer, pipelines._with_origin(L.options, world.origin))
        tc = mesh.tri_corners
        if not back:
            values, index = pipelines.shade_gouraud_indexed(mesh, L.material, L.lights, L.viewer,
                                                            self.geometry.normals, L.options, world)
            at = tc if index is None else index[tc]
        else:
            values = shade_points(world.positions[mesh.corner_verts], -world.corner_normals, world.corner_valid,
                                  L.material, L.lights, L.viewer, pipelines._with_origin(L.options, world.origin))
            at = tc
        return np.ascontiguousarray(np.take(values, at, axis=0).reshape(len(tc), 9), dtype=np.float32)

    def _world(self, obj: SurfaceObject, method: int):
        world = obj.world
        if method == FLAT and world.face_normals is None:
            world = obj.world = pipelines.world_geometry(obj.mesh, self.geometry.normals if world.has_normals
                                                         else None)
        return world

    def _object_split(self, obj: SurfaceObject, method: int, back: bool) -> np.ndarray:
        """The general path's tables: the two lighting factors (Cd = 1, then
        the specular term; :func:`lighting.shade_rows` ``split``) of each
        face (FLAT, ``(f, 6) float32``) or of each triangle's three corners
        (GOURAUD, ``(t, 18) float32``, corner ``v`` channel ``c`` at
        ``6 v + c``), each point lit with its face's material."""
        L, table, mesh = self.lighting, self.table, obj.mesh
        world = self._world(obj, method)
        options = pipelines._with_origin(L.options, world.origin)
        tri_mat = table.tri_material[obj.tri_offset:obj.tri_offset + mesh.n_triangles]
        if method == FLAT:
            face_mat = np.zeros(mesh.n_faces, np.int32)
            face_mat[mesh.tri_faces] = tri_mat
            points = pipelines._points(world.face_centers, -world.face_normals if back else world.face_normals,
                                       world.face_valid, options)
            out = np.zeros((mesh.n_faces, 6), np.float32)
            for m, sel in table.groups_of(face_mat):
                out[sel] = self._split(points, sel, table.entries[m].material).T
            return out
        tc = mesh.tri_corners
        if not back:
            points = pipelines.gouraud_points(mesh, self.geometry.normals, options, world)
        else:
            points = pipelines._points(world.positions[mesh.corner_verts], -world.corner_normals,
                                       world.corner_valid, options)
        at = tc if points.index is None else np.take(points.index, tc)      # (t, 3) point of each corner
        out = np.zeros((len(tc), 3, 6), np.float32)
        for m, sel in table.groups_of(tri_mat):
            pts = at[sel]
            used, inverse = np.unique(pts, return_inverse=True)
            values = self._split(points, used, table.entries[m].material).T         # (u, 6)
            out[sel] = np.take(values, inverse.reshape(pts.shape), axis=0)
        return out.reshape(len(tc), 18)

    def _split(self, points, sel, material) -> np.ndarray:
        """``(6, n) float32``: the two factors at ``points`` (``pipelines.ShadingPoints``) ``sel``."""
        L = self.lighting
        P, N = points.P[:, sel], points.N[:, sel]
        valid = None if points.valid is None else points.valid[sel]
        return shade_rows(P, N, valid, material, L.lights, L.viewer, points.options, split=True)

    def corner_colors(self, tris: np.ndarray) -> np.ndarray:
        """``(m, 3, 3) float32``: the front GOURAUD colours at the corners of
        the global triangles ``tris (m,) int64`` (corner, channel)."""
        table = self._table(GOURAUD, False)                                # (9, T)
        return np.take(table, tris, axis=1).T.reshape(len(tris), 3, 3)

    def shade_runs(self, sr, method: int, tri: np.ndarray, planes: "Planes | None") -> np.ndarray:
        """``(k, 4) float32`` RGBA (alpha 1) of the samples of ``sr``
        (:class:`raster.SampleRows`) in ``method``, front faces only, without
        making them into :class:`SurfaceSamples` (the bake's path when no
        buffer is kept). ``tri (p,) int64``: the global triangle of each
        piece of ``sr``. ``planes``: GOURAUD the colour planes of
        :func:`colour_planes` (3 colour channels and alpha, interpolated
        along the runs: no gather per sample); PHONG the position and normal
        planes; FLAT None (the face colour is gathered per piece and copied
        along it). Equal to :meth:`shade` of the same samples up to float32
        rounding (GOURAUD interpolates the colours instead of the weights)."""
        k = sr.k
        rgba = np.empty((k, 4), np.float32)
        if k == 0:
            return rgba
        if method == FLAT:
            per_piece = np.empty((len(tri), 4), np.float32)
            np.take(self._table(FLAT, False), np.take(self.geometry.tri_face, tri), axis=0, out=per_piece[:, :3])
            per_piece[:, 3] = 1.0
            return sr.spread(per_piece.view(_RGBA).reshape(-1)).view(np.float32).reshape(k, 4)
        if method == GOURAUD:
            interpolate(sr, planes, out=rgba.T)                            # alpha: the constant plane 1
            return rgba
        values = interpolate(sr, planes)
        return self.shade(phong_samples(values, sr.pixel, None), out=rgba)

    def prefetch(self, chunks) -> None:
        """Before shading many small kept chunks: with kept ray-traced
        shadows (``options.shadows.keep``), trace the PHONG chunks' shadow
        rays in one batch (:meth:`shadows.Shadows.prefetch`), so that each
        chunk's :meth:`shade` finds its visibility kept (a wavefront of a few
        hundred rays costs about as many NumPy calls as one of a million)."""
        sh = self.lighting.options.shadows
        if sh is None or not getattr(sh, "keep", False) or self.table is not None:
            return
        rows = [(c.position, c.normal) for c in chunks if c.method == PHONG and len(c)]
        if rows:
            sh.prefetch(rows, self.lighting)

    # ------------------------------------------------------------ samples
    def shade(self, samples: SurfaceSamples, out: np.ndarray | None = None) -> np.ndarray:
        """``(k, 4) float32`` RGBA of the chunk (alpha 1), in ``out`` if given."""
        k = len(samples)
        rgba = np.empty((k, 4), np.float32) if out is None else out
        if k == 0:
            return rgba
        if self.table is not None:
            return self._shade_general(samples, rgba)
        L = self.lighting
        if samples.method == PHONG:
            shade_rows(samples.position, samples.normal, None, L.material, L.lights, L.viewer, L.options,
                       finite=True, texels=rgba)
            return rgba
        rows = samples.tri
        if samples.method == FLAT:
            rows = np.take(self.geometry.tri_face, rows)
        front = self._table(samples.method, False)
        if samples.back is not None and samples.back.any():
            axis = 0 if samples.method == FLAT else 1
            table = np.concatenate([front, self._table(samples.method, True)], axis=axis)
            rows = rows + samples.back * front.shape[axis]
        else:
            table = front
        if samples.method == FLAT:
            rgba[:, :3] = np.take(table, rows, axis=0)
        else:
            # table (9, T): corner v, channel c in row 3 v + c; nine contiguous
            # gathers measured faster than one (k, 9) row gather.
            bc = samples.bc
            for c in range(3):
                value = np.take(table[c], rows)
                value *= bc[0]
                value += np.take(table[3 + c], rows) * bc[1]
                value += np.take(table[6 + c], rows) * bc[2]
                rgba[:, c] = value
        rgba[:, 3] = 1.0
        return rgba


    def _cd(self, samples: SurfaceSamples) -> np.ndarray:
        """``(3, k) float32`` Cd of the chunk: from the table, or, where Cd
        varies, from the chunk's cache when the table's ``cd_key`` is the
        one it was made with (a relight after a coefficient change samples
        no image again; 12 bytes per sample)."""
        table = self.table
        if not self.with_bc:
            return table.cd_at(samples.tri, None)
        key = table.cd_key
        cached = samples.__dict__.get("_cd")
        if cached is not None and cached[0] == key:
            return cached[1]
        cd = table.cd_at(samples.tri, samples.bc, samples.coord)
        samples.__dict__["_cd"] = (key, cd)
        return cd

    def _shade_general(self, samples: SurfaceSamples, rgba: np.ndarray) -> np.ndarray:
        """:meth:`shade` with a material table: Cd per sample
        (``MaterialTable.cd_at``, with the samples' ``bc`` where it varies);
        PHONG lit per material group with Cd in the kernel; FLAT and GOURAUD
        ``I = Cd * F + S`` from the per-face or interpolated corner factors
        (spec 10)."""
        L, table = self.lighting, self.table
        tri = samples.tri
        cd = self._cd(samples)
        if samples.method == PHONG:
            groups = table.groups(tri)
            if len(groups) == 1:
                shade_rows(samples.position, samples.normal, None, table.entries[groups[0][0]].material, L.lights,
                           L.viewer, L.options, finite=True, texels=rgba, cd=cd)
                return rgba
            for m, sel in groups:
                viewer = None if L.viewer is None else L.viewer.take(sel)      # RAYS: one V per sample
                rgb = shade_rows(samples.position[:, sel], samples.normal[:, sel], None, table.entries[m].material,
                                 L.lights, viewer, L.options, finite=True, cd=cd[:, sel])
                rgba[sel, :3] = rgb.T
            rgba[:, 3] = 1.0
            return rgba
        rows = tri
        if samples.method == FLAT:
            rows = np.take(self.geometry.tri_face, rows)
        front = self._table(samples.method, False)
        axis = 0 if samples.method == FLAT else 1
        if samples.back is not None and samples.back.any():
            table_ = np.concatenate([front, self._table(samples.method, True)], axis=axis)
            rows = rows + samples.back * front.shape[axis]
        else:
            table_ = front
        if samples.method == FLAT:
            f = np.take(table_, rows, axis=0).T                              # (6, k)
        else:
            bc = samples.bc
            f = np.empty((6, len(rows)), np.float32)
            for c in range(6):
                value = np.take(table_[c], rows)
                value *= bc[0]
                value += np.take(table_[6 + c], rows) * bc[1]
                value += np.take(table_[12 + c], rows) * bc[2]
                f[c] = value
        colour = f[:3]
        colour *= cd
        colour += f[3:]
        rgba[:, :3] = colour.T
        rgba[:, 3] = 1.0
        return rgba


# --------------------------------------------------------------------------
# Interpolation along runs: rasterizer -> surface samples


def local_planes(bc_planes: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``bc_planes (t, 3, 3)`` from :meth:`Rasterizer.barycentric_planes`
    (``bc[v] = P[0, v] i + P[1, v] j + P[2, v]``) rewritten relative to a
    reference sample ``reference (t, 2) int64`` near each triangle:
    ``bc[v] = P[0, v] (i - i_ref) + P[1, v] (j - j_ref) + P'[2, v]``."""
    local = bc_planes.copy()
    ref = reference.astype(np.float64)
    local[:, 2] += local[:, 0] * ref[:, :1]
    local[:, 2] += local[:, 1] * ref[:, 1:]
    return local


def value_planes(local: np.ndarray, corner: np.ndarray) -> np.ndarray:
    """Barycentric interpolation as planes, as float32 rows.

    ``local (t, 3, 3)`` from :func:`local_planes` and ``corner (t, 3, ch)``
    give ``Q (t, 3 * ch) float32`` with, for channel ``c``,

        value(i, j) = sum_v bc[v] corner[v, c]
                    = Q[c + 2 ch] + Q[c] (i - i_ref) + Q[c + ch] (j - j_ref).

    Working relative to a sample near the triangle keeps float32 precise; one
    row per triangle makes the per-piece gather a single row copy.
    """
    q = np.matmul(local, corner)                                      # (t, 3, ch) float64
    return np.ascontiguousarray(q.reshape(len(q), 3 * corner.shape[2]), dtype=np.float32)


def reference_samples(rast) -> np.ndarray:
    """``(t, 2) int64``: a sample near each triangle of ``rast`` (a
    :class:`raster.Rasterizer`), the lowest corner of its clipped bounding
    box (0 for triangles that cover nothing)."""
    ref = np.zeros((rast.n_triangles, 2), dtype=np.int64)
    ref[rast.tri_index, 0] = rast.i0
    ref[rast.tri_index, 1] = rast.j0
    return ref


# --------------------------------------------------------------------------
# Per-triangle corner tables: what the corners of the triangles interpolate


def corner_table(mesh, code: int, world: pipelines.WorldGeometry, origin, tris=None,
                 vertex_table=None, by_vertex: bool = False) -> np.ndarray | None:
    """``(t, 3, ch) float64``: what the corners of the triangles ``tris``
    (indices; all if None) interpolate into their surface samples
    (the bake's and the render's): PHONG the position minus ``origin``, then
    the normal (``ch = 6``); GOURAUD the corner weights, the identity
    (``ch = 3``); FLAT None. ``vertex_table``: :func:`vertex_table` of
    ``world`` and ``origin``, when the corners take their vertices' normals
    (PHONG's table is then one gather of it); ``by_vertex``: then, without
    a table, the same rows made for the corners' vertices alone
    (:func:`vertex_rows`)."""
    tc = mesh.tri_corners if tris is None else np.take(mesh.tri_corners, tris, axis=0)
    if code == FLAT:
        return None
    if code == GOURAUD:
        return np.broadcast_to(np.eye(3), (len(tc), 3, 3))
    if vertex_table is not None:
        # np.take: several times faster than fancy indexing for these gathers.
        return np.take(vertex_table, np.take(mesh.corner_verts, tc), axis=0)   # (t, 3, 6)
    if by_vertex and world.vertex_normals is not None:
        return vertex_rows(world, origin, np.take(mesh.corner_verts, tc).ravel()).reshape(len(tc), 3, 6)
    with np.errstate(invalid="ignore", over="ignore"):
        pos = np.take(world.positions, mesh.corner_verts[tc], axis=0)       # (t, 3, 3)
        pos -= origin
        nrm = np.take(world.corner_normals, tc, axis=0)                     # (t, 3, 3)
        _clear_bad(pos, nrm)
    invalid = ~np.take(world.corner_valid, tc)
    if invalid.any():
        nrm[invalid] = 0.0
    return np.concatenate([pos, nrm], axis=2)                                # (t, 3, 6)


def _clear_bad(pos: np.ndarray, nrm: np.ndarray) -> None:
    """Non-finite (or float32-overflowing) positions ``pos (..., 3)`` get the
    ambient term only: their position and normal ``nrm (..., 3)`` become
    zero, as do non-finite normals; in place. Checked on the whole arrays
    first, per row only if needed."""
    with np.errstate(invalid="ignore", over="ignore"):
        if not (np.abs(pos).max(initial=0.0) < 1e37 and np.isfinite(nrm).all()):
            bad = ~np.all(np.isfinite(pos) & (np.abs(pos) < 1e37), axis=-1)
            pos[bad] = 0.0
            nrm[bad] = 0.0
            nrm[~np.all(np.isfinite(nrm), axis=-1)] = 0.0


def vertex_table(world: pipelines.WorldGeometry, origin) -> np.ndarray | None:
    """``(v, 6) float64``: per vertex the world position minus ``origin`` and
    the world normal (zero where invalid or not finite), what PHONG's
    :func:`corner_table` gathers, when the corners take their vertices'
    normals (``world.vertex_normals``); else None. The same values as the
    per-corner table, computed once per vertex instead of per triangle
    corner and band."""
    if world.vertex_normals is None:
        return None
    return _vertex_rows(world.source_positions, world.vertex_normals, world.vertex_valid, origin)


def vertex_rows(world: pipelines.WorldGeometry, origin, verts: np.ndarray) -> np.ndarray | None:
    """``(n, 6) float64``: the rows ``verts (n,) int`` of :func:`vertex_table`
    of ``world`` and ``origin``, made for those vertices alone (each row is
    of its own vertex: the same values), or None as there. For a render that
    draws a small part of a dense mesh's vertices: no table of them all."""
    if world.vertex_normals is None:
        return None
    return _vertex_rows(np.take(world.source_positions, verts, axis=0), np.take(world.vertex_normals, verts, axis=0),
                        np.take(world.vertex_valid, verts), origin)


def _vertex_rows(points, normals, valid, origin) -> np.ndarray:
    """:func:`vertex_table`'s rows of the vertices at ``points (n, 3)``
    (float64, or the float32 they are the copy of), ``normals (n, 3)
    float64``, ``valid (n,) bool``."""
    table = np.empty((len(points), 6))
    with np.errstate(invalid="ignore", over="ignore"):
        np.subtract(points, np.asarray(origin, dtype=np.float64), out=table[:, :3], dtype=np.float64)
    table[:, 3:] = normals
    pos, nrm = table[:, :3], table[:, 3:]
    _clear_bad(pos, nrm)
    nrm[~valid] = 0.0
    return table


@dataclass
class Planes:
    """Per-triangle interpolation planes of one rasterizer's triangles:
    ``q (t, 3 ch) float32`` (:func:`value_planes`), ``ref_x``, ``ref_y``
    ``(t,) int64`` the reference samples, ``ch`` the channels."""

    q: np.ndarray
    ref_x: np.ndarray
    ref_y: np.ndarray
    ch: int

    @classmethod
    def build(cls, local: np.ndarray, reference: np.ndarray, corner: np.ndarray) -> "Planes":
        return cls(value_planes(local, corner), reference[:, 0].copy(), reference[:, 1].copy(), corner.shape[2])


def interpolate(sr, planes: Planes, out: np.ndarray | None = None) -> np.ndarray:
    """``(ch, k) float32``: the planes' values at the samples of ``sr``
    (:class:`raster.SampleRows`), filled along the runs as the lecture's
    scanline does (the value at each piece's first sample, then one step per
    sample)."""
    ch = planes.ch
    q = np.take(planes.q, sr.tri, axis=0).T.copy()                   # (3 ch, p) float32
    dx = (sr.i0 - planes.ref_x[sr.tri]).astype(np.float32)            # (p,) samples from the reference
    dy = (sr.j0 - planes.ref_y[sr.tri]).astype(np.float32)
    step = q[ch:2 * ch] if sr.vertical else q[:ch]                    # (ch, p) per sample in +y or +x
    start = q[:ch] * dx
    start += q[ch:2 * ch] * dy
    start += q[2 * ch:]                                               # (ch, p) at each piece's first sample
    return sr.expand(start, step, np.empty((ch, sr.k), dtype=np.float32) if out is None else out)


def colour_planes(local: np.ndarray, reference: np.ndarray, corner: np.ndarray) -> "Planes":
    """GOURAUD colour planes: ``corner (t, 3, 3)`` the colours at the
    triangles' corners (corner, channel), with ``local``, ``reference`` as
    for :meth:`Planes.build`; a fourth channel, alpha, is the constant 1
    (its plane set exactly), so :func:`interpolate` gives ``(4, k)`` RGBA."""
    planes = Planes.build(local, reference, corner)
    q = np.zeros((len(planes.q), 12), np.float32)                     # (t, 3 ch) with ch = 4
    for row in range(3):                                              # x slope, y slope, offset
        q[:, 4 * row:4 * row + 3] = planes.q[:, 3 * row:3 * row + 3]
    q[:, 11] = 1.0
    return Planes(q, planes.ref_x, planes.ref_y, 4)


def phong_samples(values: np.ndarray, index, tri, back=None) -> SurfaceSamples:
    """PHONG samples from interpolated ``values (6, k) float32`` (position
    minus origin, then normal; ``(9, k)`` with the Cd coordinates after
    them): the normal is renormalised in place (zero length: 0, ambient
    only)."""
    normal = values[3:6]
    normalize_rows(normal, np.float32, MIN_NORMAL_LENGTH)
    coord = values[6:9] if len(values) >= 9 else None        # the Cd coordinates, where Cd varies
    return SurfaceSamples(PHONG, index, tri, back, position=values[:3], normal=normal, coord=coord)


@dataclass
class SurfaceBuffer:
    """Surface samples kept between shades.

    - ``geometry``: the :class:`SurfaceGeometry` the samples refer to;
      ``tri_methods`` ``(T,) int8`` or None, the method per triangle (MIXED).
    - ``width``, ``height``: the sample grid (texels, or screen samples).
    - ``chunks``: :class:`SurfaceSamples` list, in the order they were
      written (a later chunk wins where two write the same index; the
      texture's overlaps are already resolved, so no two chunks do).
    - ``resolve``: the target's resolve, called as ``resolve(buffer, shader)``
      and returning what the target returns (an image).
    """

    geometry: SurfaceGeometry
    width: int
    height: int
    chunks: list = field(default_factory=list)
    tri_methods: np.ndarray = None
    resolve: object = None
    extra: dict = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        return int(sum(len(c) for c in self.chunks))

    def shader(self, lighting: Lighting) -> Shader:
        return Shader(self.geometry, lighting, self.tri_methods)

    def lighting(self, material: Material, lights, viewer: Viewer | None,
                 options: ShadeOptions | None = None, materials=None) -> Lighting:
        """New lighting for the kept samples, checked (``lighting.check_inputs``:
        :class:`ShadingError` for bad coefficients or a missing viewer), with
        the options' origin set to the geometry's. ``materials``: a
        ``materials.MaterialTable`` over the geometry's triangles, or None;
        where its Cd varies the kept samples must carry their corner weights
        (:meth:`accepts`)."""
        if materials is None:
            check_inputs(material, viewer)
        else:
            material.validate()
            if materials.needs_viewer() and viewer is None:
                check_inputs(Material(ks=1.0), viewer)                 # the same message
            if not self.accepts(materials):
                raise ShadingError("the kept surface samples have no corner weights for an image or attribute "
                                   "base colour: shade again")
        return Lighting(material, list(lights), viewer, pipelines._with_origin(options, self.geometry.origin),
                        materials)

    def accepts(self, materials) -> bool:
        """Whether a relight with ``materials`` can use these samples: a
        varying Cd needs every chunk's corner weights ``bc`` (PHONG: its Cd
        coordinates ``coord``, interpolated from the same
        ``tri_coord`` as the table's)."""
        if materials is None or materials.uniform is not None or not materials.varying:
            return True
        kept = self.extra.get("tri_coord")
        if any(c.method == PHONG for c in self.chunks) and (
                kept is None or kept.shape != materials.tri_coord.shape
                or not np.array_equal(kept, materials.tri_coord)):
            return False
        return all((c.coord if c.method == PHONG else c.bc) is not None for c in self.chunks)

    def relight(self, material: Material, lights, viewer: Viewer | None, options: ShadeOptions | None = None,
                materials=None):
        """Shade the kept samples under new lighting and resolve them again;
        returns what the target's resolve returns."""
        return self.resolve(self, self.shader(self.lighting(material, lights, viewer, options, materials)))


class StageClock:
    """Seconds per stage of one thread's work (a band of a bake or a
    render): :meth:`lap` adds the time since the previous lap (or since it
    was made) to a stage; ``seconds`` ``{stage: float}``."""

    def __init__(self):
        self.seconds = {}
        self._last = time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.seconds[stage] = self.seconds.get(stage, 0.0) + (now - self._last)
        self._last = now


class Progress:
    """Calls the user's progress callback with a fraction in [0, 1]; a False
    from it sets :attr:`cancelled` (which the bands running on other threads
    watch) and raises ``error()``, the target's exception."""

    def __init__(self, callback, error):
        self.callback = callback
        self.error = error
        self.cancelled = threading.Event()

    def __call__(self, fraction: float) -> None:
        if self.callback is not None and self.callback(min(max(float(fraction), 0.0), 1.0)) is False:
            self.cancelled.set()
            raise self.error()

    check = __call__


def run_bands(tasks, fn, threads: int, report: Progress, fraction_of, name: str = "shading_lab"):
    """Run ``fn(task, cancelled_event)`` for every ``(r0, r1)`` band of rows
    ``tasks``, on ``threads`` threads, reporting progress
    (``fraction_of(rows done)``) from this thread, at least every 0.1 s.
    Returns the results in task order. The bake's and the render's bands
    both run here. Before several bands start, the memory the set-up freed
    goes back to the system where the bands' threads could not reuse it
    (:func:`allocator.release_for_threads`), so that it does not add to what
    the bands hold at the peak."""
    results = [None] * len(tasks)
    if len(tasks) > 1:
        allocator.release_for_threads()
    done_rows = 0
    if threads == 1 or len(tasks) == 1:
        for k, task in enumerate(tasks):
            results[k] = fn(task, report.cancelled)
            done_rows += task[1] - task[0]
            report(fraction_of(done_rows))
        return results
    with ThreadPoolExecutor(max_workers=threads, thread_name_prefix=name) as pool:
        futures = {pool.submit(fn, task, report.cancelled): k for k, task in enumerate(tasks)}
        pending = set(futures)
        try:
            while pending:
                finished, pending = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
                for f in finished:
                    k = futures[f]
                    results[k] = f.result()
                    done_rows += tasks[k][1] - tasks[k][0]
                report(fraction_of(done_rows))
        except BaseException:
            report.cancelled.set()
            for f in pending:
                f.cancel()
            raise
    return results
