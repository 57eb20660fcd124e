"""The camera-view render target (spec 6, "Render").

    world triangles --camera--> camera space
        --clip: the near plane, then a guard band around the frame--> pixel space (s x s samples per pixel)
        --raster.Rasterizer (exact, top-left rule, runs), band by band-->
        --depth pass: 1/z along the runs, nearest sample kept per screen sample-->
        --surface samples of the visible samples (lib_shading.surface)-->
        --shade (surface.Shader: FLAT / GOURAUD / PHONG / MIXED)-->
        --resolve: box filter and coverage--> RGBA, row 0 at the bottom

The texture bake runs the same rasterizer, surface samples and shading
stage; only the space (UV instead of screen), the depth pass and the resolve
differ.

Conventions
-----------
- Pixel (i, j) has its centre at (i + 0.5, j + 0.5), row 0 at the bottom.
  With supersampling ``s`` the samples of pixel (i, j) are at
  ``(i + (a + 0.5)/s, j + (b + 0.5)/s)`` for a, b in 0..s-1 and are averaged
  with a box filter.
- Colours are premultiplied by coverage (as Blender's transparent film):
  RGB = sum of the colours of the covered samples / s^2, alpha = the covered
  fraction of the samples.
- Coverage is that of :mod:`lib_shading.raster` (exact in fixed point, the
  top-left rule), so an edge shared by two triangles gives each of its
  samples to exactly one of them.
- Clipping: triangles are clipped against ``depth = clip_start`` in camera
  space (a triangle that crosses it becomes one or two triangles), then
  against the four side planes of a guard band :data:`GUARD_BAND` frames
  wide around the image (planes through the eye for a perspective camera),
  so that every coordinate the rasterizer sees stays within a few frame
  sizes, where its fixed point is exact at full precision. Samples deeper
  than ``clip_end`` are dropped. Nothing behind the camera is drawn.
- Depth: the nearest surface wins (``1/z`` is interpolated linearly in
  screen space for perspective cameras, ``z`` for orthographic ones, in
  float64). The depth test compares int64 keys: the depth's float64 bits
  with the low ``b`` bits replaced by the triangle index (``b`` the bit
  length of the count of drawn triangles, the same in every band), so depths that agree to about
  ``2**(b - 52)`` relative (below 1e-8 up to 16 M triangles) are ties,
  which go to the earlier object and triangle.
- Interpolation: perspective-correct by default (attributes over ``z`` and
  ``1/z`` interpolated linearly, then divided), or ``AFFINE``, the lecture's
  screen-space interpolation.
- Back faces (spec 6): a triangle whose geometric normal (in world space,
  with the sign of the object's handedness) points away from the viewer is
  shaded with its normals flipped, as Cycles and Eevee do; with
  ``cull_backfaces`` on its object it is not drawn.
- Hidden back faces: the back faces that provably lose the depth test
  everywhere are not rasterized at all (:func:`hidden_back_faces`), which
  changes no sample: same coverage, same winners, same colours. That is the
  case for an object whose triangles form closed, consistently oriented
  surfaces, each connected component enclosing a positive volume (outward
  normals, the handedness of ``matrix_world`` counted), with every vertex
  inside the near plane and the guard band (so the camera is outside and
  nothing is clipped). The proof assumes that no component intersects
  itself; see :func:`hidden_back_faces` for what else it needs.

Memory is bounded: the triangles that cover no sample (a dense mesh: most
of them) are dropped right after projection, by the bake's cull
(:func:`raster.cull_columns`, :data:`CULL_UNSEEN`), so what is held per
triangle from then on grows with the triangles seen. The projection itself
runs over the whole mesh, per vertex; then one pass over the triangles, in
chunks of :data:`SCREEN_CHUNK` (:func:`_scan`), finds their facing, the far
plane, the cull and the hidden back faces' candidates, so it holds boolean
masks of the whole mesh but float64 temporaries of one chunk only. The
closed-surface test of the hidden back faces (:func:`encloses_outward`, a
sort of the edges, or :func:`encloses_outward_by_edges` over Blender's own,
no sort) runs in a background thread from the start of the render
on, beside the rest of the set-up. The image is processed in bands of
:data:`BAND_SAMPLES` samples (fewer rows for a dense mesh:
:data:`BAND_TRIANGLES`); the rasterizer's and the interpolation's
per-triangle set-up is made per band, for the triangles that reach the
band; the band's samples go through in chunks of :data:`CHUNK_SAMPLES`
candidate samples. A band's surface samples are held past it only for a
kept render (``keep=True``).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field, replace

import numpy as np

from . import allocator, eye_rays, pipelines, reflect, surface
from .camera import Camera
from .geometry import INDEX, Mesh, transform_points
from .lighting import Material, ShadeOptions, ShadingError
from .raster import MAX_SUBPIXEL_BITS, SMALL_TRIANGLES, Rasterizer, cull, cull_columns, subpixel_bits
from .tolerances import ENCLOSED_VOLUME_REL, FACING_AREA_REL

MODES = ("FLAT", "GOURAUD", "PHONG")
#: Each face in its own method (Auto): ``SceneObject.face_modes``.
MIXED = "MIXED"
INTERPOLATIONS = ("PERSPECTIVE", "AFFINE")

#: Candidate samples (bounding-box samples of triangles) per chunk.
CHUNK_SAMPLES = 1 << 18
#: Samples per band of rows (all per-sample buffers are band-sized; bands
#: are the unit of parallel work), for bands of at least MIN_BAND_ROWS
#: sample rows.
BAND_SAMPLES = 1 << 19
#: Drawn triangles per band, on average, at most (down to :data:`MIN_BAND_ROWS`
#: rows): a dense mesh's bands are cut smaller than :data:`BAND_SAMPLES`
#: makes them, so that the bands in flight hold the set-up of fewer
#: triangles (at 7,991,928 triangles 10 bands instead of 4, whose arrays
#: are small enough for the allocator to reuse rather than map anew). The
#: image does not depend on it.
BAND_TRIANGLES = 1 << 17
MIN_BAND_ROWS = 32
#: In the shading pass, the runs of a chunk are cut again to those of the
#: triangles with a visible sample when fewer than this share of them has one.
PASS_AGAIN = 0.9
#: The guard band: triangles are clipped to the frame widened by this many
#: frame sizes (the larger of width and height) on every side.
GUARD_BAND = 1.0


@dataclass
class SceneObject:
    """One mesh object of the scene: ``mesh`` (with its ``matrix_world``)."""

    mesh: Mesh
    name: str = ""
    cull_backfaces: bool = False
    #: With ``RenderSettings.mode == "MIXED"``: ``(f,)`` the method of each
    #: face (0 FLAT, 1 GOURAUD, 2 PHONG, as Auto chooses); a sample gets
    #: exactly what a render in its face's method gives it.
    face_modes: np.ndarray = None
    #: Optional: the mesh's world geometry already computed with the same
    #: normals method and its face geometry (``auto.choose`` gives one), so
    #: that the render does not compute it again.
    world: object = None


@dataclass
class RenderSettings:
    mode: str = "PHONG"
    normals: str = "BLENDER"
    interpolation: str = "PERSPECTIVE"
    supersample: int = 1
    #: How the screen samples find their surface: ``RASTER`` (the
    #: rasterizer and its depth pass) or ``RAYS`` (one ray per sample,
    #: :mod:`lib_shading.eye_rays`); the same samples, shading and resolve.
    visibility: str = "RASTER"
    #: Mirror bounces where a material has Kr > 0 (spec 11; 0: none).
    reflection_depth: int = reflect.DEFAULT_DEPTH

    def validate(self) -> "RenderSettings":
        self.mode = str(self.mode).upper()
        self.interpolation = str(self.interpolation).upper()
        self.visibility = str(self.visibility).upper()
        if self.visibility not in eye_rays.VISIBILITIES:
            raise ShadingError(f"visibility must be RASTER or RAYS, got {self.visibility!r}")
        self.reflection_depth = reflect.check_depth(self.reflection_depth)
        if self.mode not in MODES and self.mode != MIXED:
            raise ShadingError(f"mode must be one of {', '.join(MODES)} or {MIXED}, got {self.mode!r}")
        if self.interpolation not in INTERPOLATIONS:
            raise ShadingError(f"interpolation must be PERSPECTIVE or AFFINE, got {self.interpolation!r}")
        s = self.supersample
        if isinstance(s, bool) or int(s) != s or not 1 <= s <= 16:
            raise ShadingError(f"supersample must be a whole number from 1 to 16, got {s!r}")
        self.supersample = int(s)
        return self


@dataclass
class RenderResult:
    """- ``rgba`` ``(h, w, 4) float32``: premultiplied colour and coverage, row 0 at the bottom.
    - ``interior_object`` / ``interior_face`` ``(h, w) bool``: every sample of
      the pixel hit the same object / the same face (no silhouette, no face
      edge crosses the pixel's sampled footprint).
    - ``triangles``: triangles drawn after culling and clipping; ``pixels``:
      pixels with any coverage; ``samples``: covered samples; ``hidden``:
      back faces not rasterized because they are provably hidden
      (:func:`hidden_back_faces`; not counted in ``triangles``); ``unseen``:
      of ``triangles``, those not set up because they cover no sample
      (:data:`CULL_UNSEEN`).
    - ``seconds``: wall time of the set-up, of the bands and in total;
      ``stages``: where it went, in seconds of one thread: ``geometry``
      (world geometry, lighting), ``screen`` (cull, clip, project, hidden
      back faces), then summed over the bands' threads ``rasterize``
      (rasterizer set-up and runs), ``depth`` (1/z along the runs, the depth
      test), ``select`` (each run's samples that won the depth test),
      ``interpolate`` (the visible samples' attributes), ``shade``,
      ``resolve`` (box filter) and ``masks`` (interior masks).
    - ``rays``: with ray-cast visibility, the rays cast from the eye (one
      per screen sample; 0 when rasterized); ``stages`` then has ``tree``
      (the BVH's build) and ``trace`` (the rays) instead of ``rasterize``,
      ``depth`` and ``select``, and ``triangles`` counts the tree's.
    - ``reflection_rays``: mirror rays traced per bounce (a list, empty
      without reflections; :mod:`lib_shading.reflect`).
    - ``surface``: with ``keep=True``, the visible surface samples
      (:class:`surface.SurfaceBuffer`; ``surface.relight(...)`` gives a new
      ``rgba``), else None.
    """

    rgba: np.ndarray
    interior_object: np.ndarray
    interior_face: np.ndarray
    triangles: int = 0
    pixels: int = 0
    samples: int = 0
    hidden: int = 0
    rays: int = 0
    reflection_rays: list = field(default_factory=list)
    unseen: int = 0
    seconds: dict = field(default_factory=dict)
    stages: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    surface: object = None


# --------------------------------------------------------------------------- clipping

def clip_plane(dist: np.ndarray):
    """Clip triangles against a plane, keeping the side where the signed
    distance is >= 0.

    ``dist (t, 3) float64``: the distance of each vertex (any linear
    function of position). Returns ``(src (m,) int64, weights (m, 3, 3)
    float64)``: each output triangle's source triangle and, for each of its
    three vertices, the barycentric weights of that vertex on the source
    triangle. A triangle wholly inside gives itself (weights the identity),
    one with one vertex inside one triangle, with two inside two. Winding
    is kept; the output is ordered by source triangle.
    """
    dist = np.asarray(dist, dtype=np.float64)
    t = len(dist)
    inside = dist >= 0
    n_in = inside.sum(axis=1)
    eye = np.eye(3)
    srcs = [np.nonzero(n_in == 3)[0]]
    weights = [np.broadcast_to(eye, (len(srcs[0]), 3, 3))]

    def cut(rows, a, b):
        """Weights of the point on edge a->b where the distance is 0."""
        da, db = dist[rows, a], dist[rows, b]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.clip(da / (da - db), 0.0, 1.0)
        u = np.where(np.isfinite(u), u, 0.0)
        return (1.0 - u)[:, None] * eye[a] + u[:, None] * eye[b]

    one = np.nonzero(n_in == 1)[0]
    if len(one):
        k = np.argmax(inside[one], axis=1)             # the inside vertex
        a, b, c = k, (k + 1) % 3, (k + 2) % 3
        w = np.stack([eye[a], cut(one, a, b), cut(one, a, c)], axis=1)
        srcs.append(one)
        weights.append(w)
    two = np.nonzero(n_in == 2)[0]
    if len(two):
        k = np.argmin(inside[two], axis=1)             # the outside vertex
        a, b, c = (k + 1) % 3, (k + 2) % 3, k
        wbc, wca = cut(two, b, c), cut(two, a, c)
        srcs += [two, two]
        weights += [np.stack([eye[a], eye[b], wbc], axis=1), np.stack([eye[a], wbc, wca], axis=1)]
    if not t:
        return np.zeros(0, np.int64), np.zeros((0, 3, 3))
    src = np.concatenate(srcs).astype(np.int64)
    w = np.concatenate(weights, axis=0)
    order = np.argsort(src, kind="stable")
    return src[order], np.ascontiguousarray(w[order])


def clip_near(cam_tris: np.ndarray, near: float):
    """Clip camera-space triangles ``(t, 3, 3)`` against the plane depth = ``near``
    (depth = -Z), keeping the part with depth >= near. Returns ``(src, weights)``
    as :func:`clip_plane` does."""
    cam_tris = np.asarray(cam_tris, dtype=np.float64)
    return clip_plane(-cam_tris[:, :, 2] - near)


def _frame_planes(camera: Camera, s: int):
    """The guard band's four side planes in camera space, as ``(a (4, 3),
    b (4,))`` with the kept side ``cam @ a + b >= 0``: sample x in
    ``[-G, W s + G]`` and y in ``[-G, H s + G]``, ``G`` = :data:`GUARD_BAND`
    times the larger frame side in samples."""
    Ws, Hs = camera.width * s, camera.height * s
    G = GUARD_BAND * max(Ws, Hs)
    kx, ky = s * camera.scale, s * camera.scale / camera.ycor
    cx, cy = s * camera.cx, s * camera.cy
    if camera.orthographic:
        a = np.array([[kx, 0, 0], [-kx, 0, 0], [0, ky, 0], [0, -ky, 0]], float)
        b = np.array([cx + G, Ws + G - cx, cy + G, Hs + G - cy])
    else:                                   # with depth z = -Z: kx X + (cx + G) z >= 0, ...
        a = np.array([[kx, 0, -(cx + G)], [-kx, 0, -(Ws + G - cx)], [0, ky, -(cy + G)], [0, -ky, -(Hs + G - cy)]])
        b = np.zeros(4)
    return a, b


def _clip_planes(camera: Camera, s: int):
    """``(a (5, 3), b (5,))``: the near plane, then the guard band's four
    (:func:`_frame_planes`), the kept side ``cam @ a + b >= 0``."""
    a, b = _frame_planes(camera, s)
    return np.concatenate([[[0.0, 0.0, -1.0]], a]), np.concatenate([[-camera.clip_start], b])


def _plane_distance(cam, a: np.ndarray, b: float) -> np.ndarray:
    """``(n,) float64``: ``X a[0] + Y a[1] + Z a[2] + b`` of the camera-space
    columns ``cam = (X, Y, Z)``, in that order (no BLAS call for a product
    with 3 columns; the same bits wherever it is used)."""
    d = np.multiply(cam[0], a[0])
    d += cam[1] * a[1]
    d += cam[2] * a[2]
    d += b
    return d


def _frame_distances(points: np.ndarray, camera: Camera, s: int) -> np.ndarray:
    """``(n, 5) float64``: the signed distances of camera-space ``points (n, 3)``
    to the near plane and the four guard-band planes (kept side >= 0)."""
    a, b = _clip_planes(camera, s)
    cam = (points[:, 0], points[:, 1], points[:, 2])
    return np.stack([_plane_distance(cam, a[p], b[p]) for p in range(len(b))], axis=1)


def clip_frame(cam_tris: np.ndarray, camera: Camera, s: int = 1):
    """Clip camera-space triangles ``(t, 3, 3) float64`` against the near
    plane, then the four planes of the guard band (:func:`_frame_planes`).
    Returns ``(src (m,) int64, weights (m, 3, 3) float64)`` as
    :func:`clip_plane`, ordered by source triangle."""
    cam_tris = np.asarray(cam_tris, dtype=np.float64)
    cur, at = cam_tris, np.arange(len(cam_tris))
    w = np.broadcast_to(np.eye(3), (len(cam_tris), 3, 3))
    with np.errstate(invalid="ignore"):
        dist = _frame_distances(cam_tris.reshape(-1, 3), camera, s).reshape(len(cam_tris), 3, -1)
    for p in range(dist.shape[2]):
        sub, wp = clip_plane(dist[:, :, p])
        if p + 1 < dist.shape[2] and len(sub):
            nxt = np.einsum("mkj,mjc->mkc", wp, cur[sub])
            dist = _frame_distances(nxt.reshape(-1, 3), camera, s).reshape(len(sub), 3, -1)
            cur = nxt
        w = np.einsum("mkj,mjc->mkc", wp, w[sub])
        at = at[sub]
        if not len(at):
            break
    return at.astype(np.int64), np.ascontiguousarray(w)


# --------------------------------------------------------------------------- hidden back faces

#: Skip the provably hidden back faces (:func:`hidden_back_faces`) before
#: rasterizing. Off, every drawn triangle is rasterized; the image is the same.
HIDE_BACK_FACES = True


def _take(a: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``np.take(a, index)`` for a 1-d ``a`` and ``index``, in chunks of
    :data:`SCREEN_CHUNK`: the same values. NumPy gathers through an
    ``int64`` copy of ``int32`` indices; in chunks that copy is one chunk's,
    which the memory allocator reuses, instead of a new array the size of
    ``index`` (fresh memory, which costs as much as the gather)."""
    out = np.empty(len(index), a.dtype)
    for s in range(0, len(index), SCREEN_CHUNK):
        np.take(a, index[s:s + SCREEN_CHUNK], out=out[s:s + SCREEN_CHUNK])
    return out


def _triangle_vertices(mesh: Mesh) -> np.ndarray:
    """``(t, 3)``: the vertices of ``mesh``'s triangles (``corner_verts`` at
    ``tri_corners``), gathered in chunks (:func:`_take`)."""
    return _take(mesh.corner_verts, mesh.tri_corners.ravel()).reshape(-1, 3)


def _components(u: np.ndarray, v: np.ndarray, n: int) -> np.ndarray:
    """``(n,) int``: the connected components of the graph on ``n`` nodes
    with edges ``u[k] - v[k]`` (``(e,) int`` each), as one node of each
    component (the smallest); :data:`INDEX` when ``n`` fits it, else
    ``int64``. Runs of consecutive nodes joined by edges (``i - i + 1``: a
    mesh's neighbouring faces are mostly numbered so) are one node each
    first, found by a cumulative sum; the rest is a union-find over the runs
    (:func:`_union_find`)."""
    dtype = INDEX if n < np.iinfo(INDEX).max else np.int64
    if not len(u):
        return np.arange(n, dtype=dtype)
    join = np.zeros(n, bool)                                 # node i joined to node i + 1
    for s in range(0, len(u), SCREEN_CHUNK):
        a, b = u[s:s + SCREEN_CHUNK], v[s:s + SCREEN_CHUNK]
        d = np.subtract(a, b, dtype=np.int64)
        join[np.minimum(a, b)[(d == 1) | (d == -1)]] = True
    start = np.ones(n, bool)
    start[1:] = ~join[:-1]
    del join
    run = np.cumsum(start, dtype=dtype)                      # (n,) the run of each node
    run -= 1
    run_start = np.flatnonzero(start).astype(dtype)
    del start
    ru, rv = [], []                                          # the edges between runs, as runs
    for s in range(0, len(u), SCREEN_CHUNK):
        a, b = np.take(run, u[s:s + SCREEN_CHUNK]), np.take(run, v[s:s + SCREEN_CHUNK])
        apart = a != b
        ru.append(a[apart])
        rv.append(b[apart])
    ru, rv = np.concatenate(ru), np.concatenate(rv)
    root = _union_find(ru, rv, len(run_start)).astype(dtype, copy=False)
    del ru, rv
    return _take(run_start, _take(root, run))


def _group_labels(u: np.ndarray, v: np.ndarray, groups: np.ndarray, n: int) -> np.ndarray:
    """``(t,) int``: each triangle's component (:func:`_components`) when
    its group (``groups (t,)``, one of ``n``: its face) is joined to group
    ``v[k]`` by an edge from group ``u[k]``; edges inside one group (a face's
    own triangles) are left out."""
    apart = u != v
    if not apart.all():
        u, v = u[apart], v[apart]
    return _take(_components(u, v, n), groups)


def _union_find(u: np.ndarray, v: np.ndarray, n: int) -> np.ndarray:
    """``(n,) int``: the smallest node of each node's component (edges
    ``u[k] - v[k]``; :data:`INDEX` when ``n`` fits it, else ``int64``):
    each round hooks, for every edge joining two trees, the larger root onto
    the smaller one, then compresses every path to its root, jumping only
    the nodes whose parent is not yet a root; rounds repeat until no edge
    joins two trees (a few; each O(e + n))."""
    parent = np.arange(n, dtype=INDEX if n < np.iinfo(INDEX).max else np.int64)
    while len(u):
        pu, pv = np.take(parent, u), np.take(parent, v)
        apart = pu != pv
        if not apart.any():
            break
        if not apart.all():
            u, v, pu, pv = u[apart], v[apart], pu[apart], pv[apart]
        del apart
        parent[np.maximum(pu, pv)] = np.minimum(pu, pv)    # any smaller root joined by an edge: no cycle
        del pu, pv
        active = np.flatnonzero(np.take(parent, parent) != parent)
        while len(active):
            up = np.take(parent, active)
            grand = np.take(parent, up)
            parent[active] = grand
            active = active[grand != up]
    return parent


def _repeats_a_vertex(tv: np.ndarray) -> bool:
    """Whether a triangle of ``tv (t, 3)`` has a vertex twice."""
    return bool(np.any(tv[:, 0] == tv[:, 1]) or np.any(tv[:, 1] == tv[:, 2]) or np.any(tv[:, 2] == tv[:, 0]))


def encloses_outward(tv: np.ndarray, positions: np.ndarray, handed: float, tri_groups=None) -> bool:
    """Whether the triangles ``tv (t, 3) int`` (vertex indices into
    ``positions (v, 3)``, world space) form closed surfaces with outward
    normals: no triangle repeats a vertex; every edge is used by exactly two
    triangles, traversed in opposite directions; and every connected
    component (triangles joined across edges) has a signed volume, times
    ``handed`` (the sign of ``det(matrix_world)``), above
    :data:`tolerances.ENCLOSED_VOLUME_REL` times the sum of its terms'
    absolute values. ``tri_groups (t,) int``: if given, a group of each
    triangle (its face) such that the triangles of a group are joined across
    edges: the components are then found over the groups, fewer nodes.
    O(e log e) for the ``e = 3 t`` edges."""
    tv = np.asarray(tv)
    t = len(tv)
    if t == 0 or _repeats_a_vertex(tv):
        return False
    n = int(tv.max()) + 1
    # Edge e = k t + i runs from corner k of triangle i to corner k + 1.
    rows = np.ascontiguousarray(tv.T)                      # (3, t): contiguous rows, faster than columns
    key = np.empty(3 * t, np.int64)                        # the undirected edge: min * n + max
    forward = np.empty(3 * t, bool)
    for k in range(3):
        a, b = rows[k], rows[(k + 1) % 3]
        part = key[k * t:(k + 1) * t]
        np.minimum(a, b, out=part)
        part *= n
        part += np.maximum(a, b)
        np.less(a, b, out=forward[k * t:(k + 1) * t])
    del rows
    order = np.argsort(key, kind="stable")
    k = key[order]
    del key
    if len(k) % 2:
        return False
    first, second = order[0::2], order[1::2]
    if not np.array_equal(k[0::2], k[1::2]) or np.any(k[2::2] == k[1:-1:2]):
        return False                                       # an edge of one triangle, or of three or more
    if np.any(forward[first] == forward[second]):
        return False                                       # two triangles traverse it the same way
    del k, forward
    sides = []
    for e in (first, second):                              # the triangle on each side of the edge: e mod t
        e = np.where(e >= t, e - t, e)
        sides.append(np.where(e >= t, e - t, e).astype(np.int32 if t < 2**31 else np.int64))
    del first, second, order
    if tri_groups is None:
        label = _components(sides[0], sides[1], t)
    else:
        groups = np.asarray(tri_groups)
        label = _group_labels(np.take(groups, sides[0]), np.take(groups, sides[1]), groups,
                              int(groups.max()) + 1)
    del sides
    return _volumes_outward(tv, positions, handed, label)


def _volumes_outward(tv, positions, handed: float, label: np.ndarray) -> bool:
    """Whether every component (``label (t,)``, one value per component) of
    the triangles ``tv (t, 3)`` has a signed volume, times ``handed``, above
    :data:`tolerances.ENCLOSED_VOLUME_REL` times the sum of its terms'
    absolute values (:func:`encloses_outward`). One component (a connected
    mesh) is summed chunk by chunk, with no array of the terms."""
    t = len(tv)
    p = np.asarray(positions)
    cols = [np.ascontiguousarray(p[:, c]) for c in range(3)]        # float32 stays float32: half the memory
    one = t and label.min() == label.max()
    with np.errstate(invalid="ignore", over="ignore"):
        # About the centre of the vertices' box (min and max: exact in any order).
        centre = [0.5 * (float(col.min()) + float(col.max())) if len(col) else 0.0 for col in cols]

        def gather(c, at):                               # float64 whatever the positions are
            return np.subtract(np.take(cols[c], at), centre[c], dtype=np.float64)

        # 6 x the signed volume: sum over triangles of (z0 + z1 + z2) times
        # twice the signed area of the projection on the xy plane; the
        # terms in chunks (each is of its own triangle).
        term = None if one else np.empty(t)
        volume = size = 0.0
        for a in range(0, t, SCREEN_CHUNK):
            corners = np.ascontiguousarray(tv[a:a + SCREEN_CHUNK].T)                # (3, chunk)
            x0, y0 = gather(0, corners[0]), gather(1, corners[0])
            part = gather(0, corners[1]) - x0
            part *= gather(1, corners[2]) - y0
            other = gather(0, corners[2]) - x0
            other *= gather(1, corners[1]) - y0
            part -= other
            z = gather(2, corners[0])
            z += gather(2, corners[1])
            z += gather(2, corners[2])
            part *= z
            if not np.all(np.isfinite(part)):
                return False
            if one:
                volume += float(part.sum())
                size += float(np.abs(part).sum())
            else:
                term[a:a + SCREEN_CHUNK] = part
        del cols
        if one:
            return bool(volume * handed > ENCLOSED_VOLUME_REL * size)
        used = np.bincount(label) > 0                      # one entry per component (its label)
        volume = np.bincount(label, term * handed)[used]
        size = np.bincount(label, np.abs(term))[used]
    return bool(np.all(volume > ENCLOSED_VOLUME_REL * size))


def hidden_back_faces(tv: np.ndarray, candidate: np.ndarray, n_vertices: int) -> np.ndarray:
    """``(t,) bool``: the triangles of one object that the render need not
    rasterize because their every sample loses the depth test to a front
    face of the same object.

    ``tv (t, 3) int64`` vertex indices; ``candidate (t,) bool`` the back
    faces kept by the far plane with a screen area clearly of the back
    winding, beyond what snapping can change (:func:`_scan`, with the step
    of :func:`_hide_step`).

    The object must be closed with outward normals (:func:`encloses_outward`)
    and have every vertex inside (the camera is outside it and nothing is
    clipped). Then along the line of sight through any sample, the crossings
    of the surface alternate in, out, ... from the camera side (each
    component bounds a region of positive volume), so a back face is never
    the nearest; and the exact rasterizer, whose coverage is that of the
    snapped triangles with the top-left rule, keeps this: the snapped closed
    surface covers every sample as many times with the front winding as with
    the back one, so a sample of a hidden back face has a front face in
    front of it. A candidate is skipped when no triangle at any of its
    vertices is not a candidate: so a front face and a skipped one never
    meet, and cannot tie in depth at a silhouette.

    Assumed, not checked (a full test would cost more than it saves): no
    component intersects itself, and parts of the surface that face each
    other are farther apart than the depth test's tie distance and the
    snap step. A surface folded through itself may show a back face; such
    meshes render correctly with :data:`HIDE_BACK_FACES` off.
    """
    t = len(candidate)
    other = np.zeros(n_vertices, bool)                       # vertices of a triangle that is not a candidate
    for a in range(0, t, SCREEN_CHUNK):                      # (in chunks: temporaries the allocator reuses)
        other[tv[a:a + SCREEN_CHUNK][~candidate[a:a + SCREEN_CHUNK]].ravel()] = True
    hide = np.zeros(t, bool)
    for a in range(0, t, SCREEN_CHUNK):
        at = np.flatnonzero(candidate[a:a + SCREEN_CHUNK])
        rows = tv[a:a + SCREEN_CHUNK][at]
        touches = np.take(other, rows[:, 0])
        for k in (1, 2):
            touches |= np.take(other, rows[:, k])
        hide[at[~touches] + a] = True
    return hide


def _hide_step(camera: Camera, s: int) -> float:
    """The snap step ``d`` that :func:`hidden_back_faces`' screen test allows
    for: the snap moves a vertex by at most ``2**-(bits + 1)`` samples,
    ``bits`` at least that of a triangle reaching twice past the guard band."""
    Ws, Hs = camera.width * s, camera.height * s
    reach = 2.0 * (1.0 + 2.0 * GUARD_BAND) * max(Ws, Hs)
    bits = subpixel_bits(np.array([[[-reach, -reach], [reach, -reach], [-reach, reach]]]), Ws, Hs)
    return 2.0 ** -(bits + 1)


# --------------------------------------------------------------------------- the renderer

@dataclass
class _Drawn:
    """The drawn (culled, clipped, projected) triangles, ``m`` of them, in
    source order:

    - ``xy`` ``(m, 3, 2) float64``: sample-space vertices (``s`` samples per pixel);
    - ``z`` ``(m, 3) float64``: their depth;
    - ``src`` ``(m,) int64``: the global source triangle;
    - ``back`` ``(m,) bool``: back-facing (shaded with flipped normals);
    - ``cut_at`` ``(m,) int64``: for a triangle made by clipping, its row
      of ``w_cut``, else -1; ``w_cut`` ``(k, 3, 3) float64``: each vertex's
      weights on the source corners (the identity for the others, which
      are not stored: :meth:`weights`);
    - ``hidden``: the hidden back faces left out (:func:`hidden_back_faces`);
      ``unseen``: the drawn triangles left out because they cover no sample
      (:func:`raster.cull`, with :data:`CULL_UNSEEN`); ``m`` does not count
      them;
    - ``bits``: the snap precision of every band, that of all the drawn
      triangles and the hidden ones (:func:`raster.subpixel_bits`);
      ``key_bits``: the triangle's bits in the depth-test keys, the bit
      length of their count. Both are those of the whole set, hidden and
      unseen triangles included, so that leaving those out changes no
      sample.
    """

    xy: np.ndarray
    z: np.ndarray
    src: np.ndarray
    back: np.ndarray
    cut_at: np.ndarray
    w_cut: np.ndarray
    hidden: int = 0
    unseen: int = 0
    bits: int = 16
    key_bits: int = 1

    @property
    def cut(self) -> np.ndarray:
        """``(m,) bool``: made by clipping."""
        return self.cut_at >= 0

    def weights(self, sel: np.ndarray) -> np.ndarray:
        """``(len(sel), 3, 3) float64``: the corner weights of the drawn triangles ``sel``."""
        w = np.broadcast_to(np.eye(3), (len(sel), 3, 3)).copy()
        at = self.cut_at[sel]
        cut = np.flatnonzero(at >= 0)
        if len(cut):
            w[cut] = self.w_cut[at[cut]]
        return w

    @classmethod
    def empty(cls) -> "_Drawn":
        return cls(np.zeros((0, 3, 2)), np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, bool),
                   np.zeros(0, np.int64), np.zeros((0, 3, 3)))


#: Leave out the drawn triangles that cover no sample (:func:`raster.cull`,
#: the bake's cull) before any per-triangle set-up. Off, every drawn
#: triangle is set up and rasterized; the image is the same.
CULL_UNSEEN = True


#: Triangles per chunk of the whole-mesh passes (facing, the far plane, the
#: hidden back faces' area test): their float64 temporaries are of one
#: chunk, never of the whole mesh. Every value is per triangle, so the
#: result does not depend on it.
SCREEN_CHUNK = 1 << 18


def _camera_back(cam, camera: Camera, handed: float) -> np.ndarray:
    """``(n,) bool``: back-facing, the geometric normal of ``n`` triangles
    (``cam``: their vertices' camera-space ``X, Y, Z``, ``(n, 3) float64``
    each), times ``handed``, pointing away from the viewer."""
    with np.errstate(invalid="ignore", over="ignore"):
        e1 = [c[:, 1] - c[:, 0] for c in cam]
        e2 = [c[:, 2] - c[:, 0] for c in cam]
        # The geometric normal's component toward the viewer (camera space).
        gz = e1[0] * e2[1] - e1[1] * e2[0]
        if camera.orthographic:
            facing = gz * handed
        else:
            gx = e1[1] * e2[2] - e1[2] * e2[1]
            gy = e1[2] * e2[0] - e1[0] * e2[2]
            facing = -(gx * cam[0][:, 0] + gy * cam[1][:, 0] + gz * cam[2][:, 0]) * handed
        return facing < 0


@dataclass
class _Scan:
    """What the whole-mesh pass (:func:`_scan`) finds of one object's ``t``
    triangles: ``back``, ``keep`` (finite, not wholly beyond the far plane,
    not a culled back face), ``whole`` (every vertex inside the near plane
    and the guard band) and ``candidate`` (a back face clearly of the back
    winding on screen, for :func:`hidden_back_faces`), ``(t,) bool`` each;
    ``seen (n,) int64`` the kept whole triangles that can cover a sample
    (all the kept whole ones without the cull), in order; ``bits`` the snap
    precision of all the kept whole ones (:func:`raster.cull_columns`)."""

    back: np.ndarray
    keep: np.ndarray
    whole: np.ndarray
    candidate: np.ndarray
    seen: np.ndarray
    bits: int


def _scan(tv, verts: "_Vertices", camera: Camera, s: int, handed: float, cull_backfaces: bool,
          hide_step: float | None) -> _Scan:
    """One pass over the triangles ``tv (t, 3)`` (vertex indices), in chunks
    of :data:`SCREEN_CHUNK`: their facing, the far plane, the cull and the
    hidden back faces' screen test, from one gather of their vertices' flags
    and sample-space coordinates (``verts``, :func:`_vertex_columns`).

    Facing: the sign of the screen area, times ``handed``, for the whole
    triangles (equal to the camera-space test's when all three vertices are
    in front of the eye); the nearly edge-on ones
    (:data:`tolerances.FACING_AREA_REL`) and those not whole take the
    camera-space test itself (:func:`_camera_back`). ``hide_step``: the snap
    step ``d`` of :func:`hidden_back_faces` (None: no candidates)."""
    t = len(tv)
    Ws, Hs = camera.width * s, camera.height * s
    px, py, flags = verts.px, verts.py, verts.flags
    # Float64 rounding of a whole triangle's coordinates, which lie in the guard band.
    coord_err = 64.0 * np.finfo(np.float64).eps * (1.0 + 2.0 * GUARD_BAND) * max(Ws, Hs)
    holding = CULL_UNSEEN and t * SMALL_TRIANGLES > Ws * Hs
    back, keep = np.empty(t, bool), np.empty(t, bool)
    whole, candidate = np.empty(t, bool), np.zeros(t, bool)
    seen, bits = [], MAX_SUBPIXEL_BITS
    for a in range(0, t, SCREEN_CHUNK):
        b = min(t, a + SCREEN_CHUNK)
        cv = np.ascontiguousarray(tv[a:b].T)                                 # (3, chunk)
        f = np.take(flags, cv)                                               # (3, chunk): the flags of all three
        f = f[0] & f[1] & f[2]
        kp = (f & FINITE) != 0
        kp &= (f & FAR) == 0
        wh = (f & INSIDE) != 0
        x = [np.take(px, c) for c in cv]
        y = [np.take(py, c) for c in cv]
        with np.errstate(invalid="ignore", over="ignore"):
            e1x, e1y, e2x, e2y = x[1] - x[0], y[1] - y[0], x[2] - x[0], y[2] - y[0]
            area2 = e1x * e2y
            area2 -= e1y * e2x
            area2 *= handed                                                  # > 0 for the front winding
            l1, l2 = np.abs(e1x) + np.abs(e1y), np.abs(e2x) + np.abs(e2y)
            sure = np.abs(area2) > FACING_AREA_REL * l1 * l2 + coord_err * (l1 + l2)
        sure &= wh
        bk = area2 < 0
        unsure = np.flatnonzero(~sure)
        if len(unsure):
            bk[unsure] = _camera_back(verts.camera_columns(tv[a:b][unsure]), camera, handed)
        if cull_backfaces:
            kp &= ~bk
        back[a:b], keep[a:b], whole[a:b] = bk, kp, wh
        if hide_step is not None:
            d = hide_step
            with np.errstate(invalid="ignore", over="ignore"):
                slack = 2.0 * np.sqrt(2.0) * d * (np.hypot(e1x, e1y) + np.hypot(e2x, e2y)) + 8.0 * d * d
                candidate[a:b] = bk & kp & (area2 < -2.0 * slack)
        kw = np.flatnonzero(kp & wh)
        if len(kw):
            every = len(kw) == b - a                                         # no gather of them all
            got, bb = cull_columns(x if every else [np.take(c, kw) for c in x],
                                   y if every else [np.take(c, kw) for c in y], Ws, Hs, holding=holding)
            bits = min(bits, bb)
            seen.append(kw[got] + a if CULL_UNSEEN else kw + a)
    seen = np.concatenate(seen) if seen else np.zeros(0, np.int64)
    return _Scan(back, keep, whole, candidate, seen, bits)


def _closed_outward(mesh: Mesh, tv: np.ndarray | None = None, release: bool = False) -> bool:
    """:func:`encloses_outward` of ``mesh``'s triangles in object space, over
    its faces: the orientation that counts is the mesh's own (a mirroring
    ``matrix_world`` turns both the winding's front and the volume's sign,
    and the render counts it in the facing). With Blender's edges
    (``mesh.corner_edges``) the same test without sorting the edges
    (:func:`encloses_outward_by_edges`). ``tv (t, 3)``: the triangles'
    vertices, if already gathered. ``release``: then give what the test
    freed back to the system, where other threads could not reuse it
    (:func:`allocator.release_for_threads`; in a thread of its own, the
    test's temporaries stay in that thread's heap)."""
    tv = _triangle_vertices(mesh) if tv is None else tv
    if mesh.corner_edges is not None:
        closed = encloses_outward_by_edges(mesh, tv)
    else:
        closed = encloses_outward(tv, mesh.positions, 1.0, mesh.tri_faces)
    if release:
        allocator.release_for_threads()
    return closed


def encloses_outward_by_edges(mesh: Mesh, tv: np.ndarray) -> bool:
    """:func:`encloses_outward` (object space) of a mesh that carries its
    edges (``corner_edges``, ``edge_count``), at the level of its faces: no
    triangle repeats a vertex; every edge a face uses is used by exactly two
    corners, which start at different vertices (traversed in opposite
    directions: a corner's edge joins its vertex and the next corner's, as
    Blender keeps them); and every component of faces joined across edges
    encloses a positive volume, as there. Blender's triangulation of a face
    is a disk whose inner edges its own triangles traverse both ways, so the
    triangles are then closed and consistent as the faces are, and their
    components are the faces'. O(c) for the ``c`` corners: scatters and
    gathers, no sort. ``tv (t, 3)``: the triangles' vertices."""
    t = len(tv)
    if t == 0 or _repeats_a_vertex(tv):
        return False
    ce, cv = mesh.corner_edges, mesh.corner_verts
    n_c, n_e = len(ce), mesh.edge_count
    # Each edge's slot holds the corner written last into it; ``one`` are the
    # other corners. (Chunks of corners: the same values, with temporaries a
    # memory allocator reuses.)
    slot = np.empty(n_e, INDEX)
    for a in range(0, n_c, SCREEN_CHUNK):
        b = min(n_c, a + SCREEN_CHUNK)
        slot[ce[a:b]] = np.arange(a, b, dtype=INDEX)
    one = []
    for a in range(0, n_c, SCREEN_CHUNK):
        b = min(n_c, a + SCREEN_CHUNK)
        one.append(np.flatnonzero(np.take(slot, ce[a:b]) != np.arange(a, b, dtype=INDEX)).astype(INDEX) + a)
    one = np.concatenate(one)
    # Every used edge has exactly two corners: then ``one`` holds half of them,
    # on as many edges (none of one corner, none of three or more).
    if 2 * len(one) != n_c:
        return False
    edge_of_one = _take(ce, one)
    seen = np.zeros(n_e, bool)
    for s in range(0, len(one), SCREEN_CHUNK):
        seen[edge_of_one[s:s + SCREEN_CHUNK]] = True
    if np.count_nonzero(seen) != len(one):
        return False
    del seen
    other = _take(slot, edge_of_one)                       # each edge's other corner
    del slot, edge_of_one
    if np.any(_take(cv, one) == _take(cv, other)):
        return False                                       # two corners traverse it the same way
    face_of = np.empty(n_c, INDEX)                     # each corner's face, from the triangles at it
    for k in range(3):
        face_of[mesh.tri_corners[:, k]] = mesh.tri_faces
    u, v = _take(face_of, one), _take(face_of, other)
    del one, other, face_of
    label = _group_labels(u, v, mesh.tri_faces, mesh.n_faces)
    del u, v
    return _volumes_outward(tv, mesh.positions, 1.0, label)


def _start_closed_tests(objects, camera: Camera, s: int, threads: int) -> dict:
    """``{object index: (concurrent.futures.Future of _closed_outward, tv)}``
    (``tv (t, 3)`` the triangles' vertices, gathered once for the test and
    :func:`_screen_triangles`) for
    the objects of more than :data:`SCREEN_CHUNK` triangles whose world
    bounding box lies inside the near plane and the guard band (so every
    vertex does, and :func:`_screen_triangles` will ask): started in one
    background thread, beside the rest of the set-up (on a dense mesh the
    test costs as much as the set-up and the whole-mesh pass together).
    Empty with one thread, or when back faces are not skipped."""
    if not HIDE_BACK_FACES or threads < 2:
        return {}
    futures, pool = {}, None
    for i, obj in enumerate(objects):
        mesh = obj.mesh
        if obj.cull_backfaces or mesh.n_triangles <= SCREEN_CHUNK:
            continue
        with np.errstate(invalid="ignore", over="ignore"):
            cols = [mesh.positions[:, c] for c in range(3)]             # a column's min: 8x an axis-0 min's speed
            lo, hi = [c.min() for c in cols], [c.max() for c in cols]
            box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            inside = _inside_frame(_camera_columns(camera, transform_points(box, mesh.matrix_world)), camera, s).all()
        if inside:
            if pool is None:
                import concurrent.futures

                pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="shading_lab_closed")
            tv = _triangle_vertices(mesh)
            futures[i] = (pool.submit(_closed_outward, mesh, tv, True), tv)
    if pool is not None:
        pool.shutdown(wait=False)
    return futures


def _screen_triangles(objects, geometry: surface.SurfaceGeometry, camera: Camera, s: int,
                      closed_tests: dict | None = None) -> _Drawn:
    """Cull, clip and project every object's triangles. Vertices are carried
    to camera space and projected once each; one pass over the triangles
    (:func:`_scan`) finds their facing, the far plane and the triangles that
    can cover a sample (:data:`CULL_UNSEEN`); only the triangles with a
    vertex outside the near plane or the guard band are clipped. What a
    render holds per triangle after this grows with the triangles it sees,
    not with the mesh. ``closed_tests``: the closed-surface tests of the
    hidden back faces already started (:func:`_start_closed_tests`); the
    others run here, when needed."""
    out = {k: [] for k in ("xy", "z", "src", "back", "cut_at")}
    w_cut = []
    Ws, Hs = camera.width * s, camera.height * s
    bits, n_drawn, n_hidden, n_unseen, n_cut = MAX_SUBPIXEL_BITS, 0, 0, 0, 0
    closed_tests = closed_tests or {}
    for index, (obj, sob) in enumerate(zip(objects, geometry.objects)):
        mesh, world = obj.mesh, sob.world
        if mesh.n_triangles == 0:
            continue
        verts = _vertex_columns(camera, world.source_positions, s)
        inside_v, px, py, depth = verts.inside, verts.px, verts.py, verts.depth
        test, tv = closed_tests.get(index, (None, None))
        if tv is None:
            tv = _triangle_vertices(mesh)                                 # (t, 3)
        handed = mesh.handedness
        # The hidden back faces (see hidden_back_faces): every vertex inside, and a closed outward surface.
        hide_step = None
        if HIDE_BACK_FACES and not obj.cull_backfaces and (inside_v.all() or np.take(inside_v, tv).all()):
            hide_step = _hide_step(camera, s)
        scan = _scan(tv, verts, camera, s, handed, obj.cull_backfaces, hide_step)
        bits = min(bits, scan.bits)
        easy = scan.seen
        n_whole = int(np.count_nonzero(scan.keep & scan.whole))
        if hide_step is not None and scan.candidate.any():
            if test.result() if test is not None else _closed_outward(mesh, tv):
                hide = hidden_back_faces(tv, scan.candidate, len(inside_v))
                n_hidden += int(np.count_nonzero(hide))
                n_whole -= int(np.count_nonzero(hide))
                easy = easy[~hide[easy]]
        n_drawn += n_whole
        n_unseen += n_whole - len(easy)
        if mesh.n_triangles > SCREEN_CHUNK:
            allocator.release_for_threads()   # the whole-mesh pass's temporaries, before the bands
        cols = np.ascontiguousarray(tv[easy].T)                           # (3, m)
        xy = [np.stack([np.take(px, cols).T, np.take(py, cols).T], axis=2)]    # (m, 3, 2)
        z = [np.take(depth, cols).T]
        src = [easy]
        cut_at = [np.full(len(easy), -1, np.int64)]
        hard = np.flatnonzero(scan.keep & ~scan.whole)
        if len(hard):
            at = tv[hard]
            cam_h = np.stack(verts.camera_columns(at), axis=2)                # (h, 3, 3)
            sub, wh = clip_frame(cam_h, camera, s)
            cpos = np.einsum("mkj,mjc->mkc", wh, cam_h[sub])
            proj = camera.project_camera(cpos.reshape(-1, 3)).reshape(-1, 3, 3)
            xy_h = proj[:, :, :2] * s
            n_drawn += len(sub)
            if CULL_UNSEEN:
                got, b = cull(xy_h, Ws, Hs)
            else:
                got, b = np.arange(len(sub)), subpixel_bits(xy_h, Ws, Hs)
            bits = min(bits, b)
            n_unseen += len(sub) - len(got)
            xy.append(xy_h[got])
            z.append(proj[got, :, 2])
            src.append(hard[sub[got]])
            cut_at.append(n_cut + np.arange(len(got)))
            w_cut.append(wh[got])
            n_cut += len(got)
        src = np.concatenate(src) if len(src) > 1 else src[0]
        order = np.argsort(src, kind="stable") if len(src) > len(easy) else slice(None)  # by source triangle
        src = src[order]
        xy = (np.concatenate(xy) if len(xy) > 1 else xy[0])[order]
        z = (np.concatenate(z) if len(z) > 1 else z[0])[order]
        out["xy"].append(xy)
        out["z"].append(np.maximum(z, camera.clip_start) if not camera.orthographic else z)
        out["src"].append(src + sob.tri_offset)
        out["cut_at"].append((np.concatenate(cut_at) if len(cut_at) > 1 else cut_at[0])[order])
        out["back"].append(scan.back[src])
    counts = dict(hidden=n_hidden, unseen=n_unseen, bits=bits, key_bits=int(n_drawn + n_hidden).bit_length())
    w_cut = np.concatenate(w_cut) if w_cut else np.zeros((0, 3, 3))
    if not out["xy"]:
        return replace(_Drawn.empty(), **counts)
    return _Drawn(*(np.concatenate(out[k]) if len(out[k]) > 1 else out[k][0]       # one object: no copy
                    for k in ("xy", "z", "src", "back", "cut_at")), w_cut, **counts)


#: :attr:`_Vertices.flags`' bits.
FINITE, FAR, INSIDE = np.uint8(1), np.uint8(2), np.uint8(4)


@dataclass
class _Vertices:
    """One object's vertices after the render's per-vertex pass
    (:func:`_vertex_columns`): ``px, py`` in sample space and ``depth``,
    ``(v,) float64``; ``flags (v,) uint8``, bits of :data:`FINITE` (every
    camera-space coordinate finite), :data:`FAR` (beyond ``clip_end``) and
    :data:`INSIDE` (inside the near plane and the guard band,
    :func:`_inside_frame`), which the pass over the triangles gathers at
    once. The camera-space columns are not kept (at 7,991,928 triangles
    96 MB): :meth:`camera_columns` makes them again for the vertices asked."""

    camera: Camera
    points: np.ndarray
    px: np.ndarray
    py: np.ndarray
    depth: np.ndarray
    flags: np.ndarray

    @property
    def inside(self) -> np.ndarray:
        return (self.flags & INSIDE) != 0

    @property
    def finite(self) -> np.ndarray:
        return (self.flags & FINITE) != 0

    @property
    def far(self) -> np.ndarray:
        return (self.flags & FAR) != 0

    def camera_columns(self, verts: np.ndarray) -> tuple:
        """The camera-space ``X, Y, Z`` of the vertices ``verts`` (int, any
        shape), each of that shape: :func:`_camera_columns` of their points,
        each value of its own point, so the same bits as over them all."""
        flat = np.ravel(verts)
        cols = _camera_columns(self.camera, np.take(self.points, flat, axis=0))
        return tuple(c.reshape(np.shape(verts)) for c in cols)


def _vertex_columns(camera: Camera, points: np.ndarray, s: int) -> _Vertices:
    """The render's per-vertex pass over world ``points (v, 3)``
    (:class:`_Vertices`), in chunks of :data:`SCREEN_CHUNK` vertices: the
    camera-space columns (:func:`_camera_columns`), the frame test and the
    projection (:meth:`Camera.project_columns`, times ``s``). Every value is
    of its own vertex, so the same bits as over the whole array; the
    temporaries are one chunk's, which the memory allocator reuses (a whole
    mesh's would be fresh memory, which costs as much as the arithmetic)."""
    n = len(points)
    px, py, depth = np.empty(n), np.empty(n), np.empty(n)
    flags = np.empty(n, np.uint8)
    with np.errstate(invalid="ignore", over="ignore"):
        for a in range(0, n, SCREEN_CHUNK):
            b = min(n, a + SCREEN_CHUNK)
            cam = _camera_columns(camera, points[a:b])
            f = (np.isfinite(cam[0]) & np.isfinite(cam[1]) & np.isfinite(cam[2])).astype(np.uint8) * FINITE
            f |= (-cam[2] > camera.clip_end).astype(np.uint8) * FAR
            f |= _inside_frame(cam, camera, s).astype(np.uint8) * INSIDE
            flags[a:b] = f
            px[a:b], py[a:b], depth[a:b] = camera.project_columns(*cam)
    px *= s                                                               # sample space
    py *= s
    return _Vertices(camera, points, px, py, depth, flags)


def _camera_columns(camera: Camera, points: np.ndarray):
    """World ``(n, 3)`` -> camera space as three contiguous columns ``(X, Y,
    Z)``, ``(n,) float64`` each, as :meth:`Camera.to_camera` (one coordinate
    at a time: no BLAS call for a product with a 3 x 3 matrix, no strided
    writes)."""
    p = np.asarray(points)
    q = [np.subtract(p[:, c], camera.location[c], dtype=np.float64) for c in range(3)]   # float64 whatever p is
    r = camera.rotation
    out = []
    for c in range(3):
        col = np.multiply(q[0], r[0, c])
        col += q[1] * r[1, c]
        col += q[2] * r[2, c]
        out.append(col)
    return tuple(out)


def _inside_frame(cam, camera: Camera, s: int) -> np.ndarray:
    """``(n,) bool``: the camera-space points ``cam`` (columns ``X, Y, Z``)
    inside the near plane and the guard band: :func:`_frame_distances` all
    >= 0, plane by plane (the same bits)."""
    a, b = _clip_planes(camera, s)
    inside = np.ones(len(cam[0]), bool)
    with np.errstate(invalid="ignore", over="ignore"):
        for p in range(len(b)):
            inside &= _plane_distance(cam, a[p], b[p]) >= 0
    return inside


class _Corners:
    """Per source triangle corner values that the PHONG samples interpolate:
    ``(n, 3, 6) float64`` (world position minus the origin, then the normal;
    :func:`surface.corner_table`, as the bake's) for any global triangles,
    gathered from the objects' world geometry on demand (per band, for the
    triangles that reach it): from a per-vertex table of the object
    (:func:`surface.vertex_table`, made on first use), or, for an object of
    which fewer triangles are drawn than it has vertices (a dense mesh),
    from the rows of the corners' vertices alone (:func:`surface.vertex_rows`,
    no table: :meth:`choose`); the same values either way."""

    def __init__(self, geometry: surface.SurfaceGeometry):
        self.geometry = geometry
        self.offsets = np.array([o.tri_offset for o in geometry.objects] + [geometry.n_triangles])
        self._vertex_tables = {}         # per object, made on first use (by any band: the same values)
        self._lock = threading.Lock()    # ... by one band: the others wait for it rather than make their own
        self._by_vertex = set()          # the objects whose corners take their vertices' rows, no table

    def choose(self, src: np.ndarray) -> None:
        """Decide, per object, from the global triangles drawn ``src (n,)``:
        the objects with fewer drawn triangles than vertices take their rows
        per band (see the class)."""
        if not len(src):
            return
        objects = self.geometry.objects
        drawn = [len(src)] if len(objects) == 1 else np.bincount(self.object_of(src), minlength=len(objects))
        for k, sob in enumerate(objects):
            if 0 < drawn[k] < sob.mesh.n_vertices:
                self._by_vertex.add(k)

    def phong(self, src: np.ndarray) -> np.ndarray:
        if len(self.geometry.objects) == 1:                  # one object: its table is the answer
            return self._table(0, src - self.geometry.objects[0].tri_offset)
        out = np.zeros((len(src), 3, 6))
        obj = self.object_of(src)
        for k in np.unique(obj).tolist():
            sel = np.flatnonzero(obj == k)
            out[sel] = self._table(k, src[sel] - self.geometry.objects[k].tri_offset)
        return out

    def _vertex_table(self, k: int) -> np.ndarray:
        """Object ``k``'s per-vertex table, made by the first band that asks."""
        if k not in self._vertex_tables:
            with self._lock:
                if k not in self._vertex_tables:
                    self._vertex_tables[k] = surface.vertex_table(self.geometry.objects[k].world,
                                                                  self.geometry.origin)
        return self._vertex_tables[k]

    def _table(self, k: int, tris: np.ndarray) -> np.ndarray:
        """:func:`surface.corner_table` of object ``k``'s triangles ``tris``."""
        sob = self.geometry.objects[k]
        if k in self._by_vertex:
            return surface.corner_table(sob.mesh, surface.PHONG, sob.world, self.geometry.origin, tris,
                                        by_vertex=True)
        return surface.corner_table(sob.mesh, surface.PHONG, sob.world, self.geometry.origin, tris,
                                    self._vertex_table(k))

    def object_of(self, src: np.ndarray) -> np.ndarray:
        return np.searchsorted(self.offsets, src, side="right") - 1


def render(objects, camera: Camera, material: Material, lights, options: ShadeOptions | None = None,
           settings: RenderSettings | None = None, progress=None, *, keep: bool = False,
           threads: int | None = None, materials=None, world_color=None) -> RenderResult:
    """Render ``objects`` (a sequence of :class:`SceneObject`) seen by ``camera``.

    The viewer of the lighting model is the camera (spec 3). ``progress``, if
    given, is called with a fraction in [0, 1]; returning False cancels
    (raises :class:`ShadingError`). ``keep``: also return the visible surface
    samples (``result.surface``) for relighting. ``threads``: bands rendered
    in parallel (default: the number of CPUs, at most 8); the image does not
    depend on it. ``materials``: a :class:`materials.MaterialTable` over the
    objects' triangles (in order), or None (``material`` everywhere).
    ``world_color`` ``(3,)``: what a mirror ray that hits nothing sees
    (default black; spec 11).
    """
    settings = (settings or RenderSettings()).validate()
    material.validate()
    t0 = time.perf_counter()
    s = settings.supersample
    W, H = camera.width, camera.height
    Ws = W * s
    objects = list(objects)
    if settings.mode == MIXED:
        for obj in objects:
            try:
                if obj.face_modes is None:
                    raise ShadingError("it has none")
                pipelines.face_methods(obj.face_modes, obj.mesh.n_faces)
            except ShadingError as exc:
                raise ShadingError(f"mode MIXED needs face_modes on every object: one 0, 1 or 2 per face "
                                   f"({obj.name or 'an object'}: {exc})") from None
    # Reflected hits are PHONG whatever the mode: they need corner normals.
    mirrored = settings.reflection_depth > 0 and reflect.any_mirror(material, materials)
    normals = None if settings.mode == "FLAT" and not mirrored else settings.normals
    flat_faces = settings.mode == "FLAT" or (settings.mode == MIXED and any(
        np.any(np.asarray(o.face_modes) == surface.FLAT) for o in objects))
    threads = surface.worker_threads(threads)
    closed_tests = _start_closed_tests(objects, camera, s, threads) if settings.visibility != "RAYS" else {}
    worlds = [o.world if o.world is not None and (normals is None or o.world.has_normals)
              else pipelines.world_geometry(o.mesh, normals, need_faces=flat_faces) for o in objects]
    geometry = surface.SurfaceGeometry.build([o.mesh for o in objects], normals, worlds=worlds)
    options = pipelines._with_origin(options, geometry.origin)
    geometry.origin = options.origin
    lighting = surface.Lighting(material, list(lights), camera.viewer(), options, materials)
    tri_methods = None
    if settings.mode == MIXED:
        tri_methods = np.concatenate([pipelines.face_methods(o.face_modes, o.mesh.n_faces)[o.mesh.tri_faces]
                                      for o in objects]) if objects else np.zeros(0, np.int8)
    shader = surface.Shader(geometry, lighting, tri_methods)
    t_geometry = time.perf_counter()
    eyes = None
    corners = _Corners(geometry)
    if settings.visibility == "RAYS":
        drawn = _Drawn.empty()
    else:
        drawn = _screen_triangles(objects, geometry, camera, s, closed_tests)
        corners.choose(drawn.src)
    closed_tests.clear()                      # the triangles' vertices gathered for them go
    t1 = time.perf_counter()

    band_rows = max(1, min(H, max(BAND_SAMPLES // max(Ws * s, 1), MIN_BAND_ROWS // s)))   # pixel rows per band
    if len(drawn.src) > BAND_TRIANGLES:
        # A dense mesh: fewer rows per band, so that a band's per-triangle set-up stays small.
        band_rows = max(1, MIN_BAND_ROWS // s, min(band_rows, -(-BAND_TRIANGLES * H // len(drawn.src))))
    with np.errstate(invalid="ignore"):
        ymin = drawn.xy[:, :, 1].min(axis=1) if len(drawn.src) else np.zeros(0)
        ymax = drawn.xy[:, :, 1].max(axis=1) if len(drawn.src) else np.zeros(0)
    band_settings, band_methods = settings, tri_methods
    if tri_methods is not None and len(tri_methods) and np.all(tri_methods == tri_methods[0]):
        # Every face in one method (Auto chose one): rendered as that mode, no split by method.
        band_settings, band_methods = replace(settings, mode=MODES[int(tri_methods[0])]), None
    band = _Band(drawn, camera, band_settings, corners, band_methods)
    band.with_bc = shader.with_bc          # a varying Cd: every sample carries its weights or Cd coordinates
    band.tri_coord = shader.table.tri_coord if shader.with_bc else None
    if settings.visibility == "RAYS":
        eyes = _eye_rays(objects, geometry, camera, s, band)
    mirrors = None
    if settings.reflection_depth and reflect.tri_kr(lighting, geometry.n_triangles).any():
        every = eyes is not None and len(eyes.tree_tri) == geometry.n_triangles
        mirrors = reflect.Mirrors(geometry, band.corners.phong, settings.reflection_depth, world_color,
                                  tree=eyes.bvh if every else None, tree_tri=eyes.tree_tri if every else None,
                                  camera=camera, s=s)
        shader = reflect.ReflectingShader(shader, mirrors, lighting.viewer)
    t_tree = time.perf_counter()
    rgba = np.zeros((H, W, 4), np.float32)
    int_obj = np.zeros((H, W), bool)
    int_face = np.zeros((H, W), bool)
    kept = surface.SurfaceBuffer(geometry, Ws, H * s, [], tri_methods, _resolve_render,
                                 {"s": s, "bands": [], "size": (W, H), "mirrors": mirrors}) if keep else None
    if keep and shader.with_bc:
        kept.extra["tri_coord"] = shader.table.tri_coord
    def do_band(rows, cancelled):
        r0, r1 = rows
        if cancelled.is_set():
            return [], 0, {}
        lo, hi = r0 * s, r1 * s
        clock = surface.StageClock()
        sel = np.flatnonzero((ymax >= lo - 1.0) & (ymin <= hi + 1.0))
        if eyes is not None:
            chunks, src = eyes.visible(lo, hi, clock)
            win = src
        else:
            chunks, win = band.visible(sel, lo, hi, clock)
            src = None
        rgba[r0:r1] = _box_filter(chunks, shader, lo, hi, Ws, s, clock)
        # Interior masks: every sample of the pixel on the same object / face.
        if s == 1:
            int_obj[r0:r1] = int_face[r0:r1] = (win >= 0).reshape(r1 - r0, W)
        else:
            if src is None:
                src = np.where(win >= 0, drawn.src[sel][np.maximum(win, 0)] if len(sel) else 0, -1)
            obj_key = np.where(src >= 0, band.corners.object_of(np.maximum(src, 0)), -1)
            face_key = np.where(src >= 0, geometry.tri_face[np.maximum(src, 0)] if geometry.n_triangles else 0, -1)
            shape = (r1 - r0, s, W, s)
            for key, out in ((obj_key, int_obj), (face_key, int_face)):
                k = key.reshape(shape)
                ref = k[:, :1, :, :1]
                out[r0:r1] = np.all(k == ref, axis=(1, 3)) & (ref[:, 0, :, 0] >= 0)
        clock.lap("masks")
        # Only a kept render holds on to its bands' samples (else they go with the band).
        return (chunks if keep else None), sum(len(c) for c in chunks), clock.seconds

    # Bands depend on the image size and the drawn triangles' count alone,
    # so the image does not depend on the number of threads (nor on the bands).
    bands = [(r, min(H, r + band_rows)) for r in range(0, H, band_rows)]
    report = surface.Progress(progress, lambda: ShadingError("the render was cancelled"))
    results = surface.run_bands(bands, do_band, threads, report, lambda done: done / H, "shading_lab_render")
    covered_total = 0
    stages = {}
    for (r0, r1), (chunks, n_covered, band_seconds) in zip(bands, results):
        covered_total += n_covered
        for stage, sec in band_seconds.items():
            stages[stage] = stages.get(stage, 0.0) + sec
        if keep:
            kept.extra["bands"].append((r0, r1, len(kept.chunks), len(kept.chunks) + len(chunks)))
            kept.chunks.extend(chunks)
    t2 = time.perf_counter()
    if eyes is not None or mirrors is not None:
        stages["tree"] = t_tree - t1
    return RenderResult(rgba, int_obj, int_face, hidden=drawn.hidden, unseen=drawn.unseen,
                        triangles=len(drawn.src) + drawn.unseen if eyes is None else len(eyes.tree_tri),
                        rays=0 if eyes is None else eyes.rays,
                        reflection_rays=[] if mirrors is None else mirrors.rays.tolist(),
                        pixels=int(np.count_nonzero(rgba[..., 3])), samples=covered_total,
                        seconds={"setup": t1 - t0, "raster_shade": t2 - t1, "total": t2 - t0},
                        stages={"geometry": t_geometry - t0, "screen": t1 - t_geometry, **stages}, surface=kept)


def _eye_rays(objects, geometry, camera: Camera, s: int, band: "_Band") -> eye_rays.EyeRays:
    """Ray-cast visibility for this render: the tree over every triangle
    the rasterizer could draw (culled back faces and non-finite triangles
    left out), with the same back-face rule (:func:`_facing`) and the same
    methods and PHONG corners as the band."""
    back, keep = [], []
    for obj, sob in zip(objects, geometry.objects):
        if obj.mesh.n_triangles == 0:
            continue
        with np.errstate(invalid="ignore", over="ignore"):
            b = ~_facing(obj.mesh, sob.world, camera)
        back.append(b)
        keep.append(~b if obj.cull_backfaces else np.ones(len(b), bool))
    back = np.concatenate(back) if back else np.zeros(0, bool)
    keep = np.concatenate(keep) if keep else np.zeros(0, bool)
    return eye_rays.EyeRays(geometry, camera, s, keep, back, band.code, band.tri_methods, band.affine,
                            band.corners.phong, band.tri_coord)


_SAMPLE = np.dtype("V16")          # one RGBA float32 sample
_EMPTY = np.iinfo(np.int64).max    # the depth key of a sample nothing covers
_INF_BITS = np.array(np.inf).view(np.int64)[()]


def _box_filter(chunks, shader, lo, hi, Ws, s, clock=None) -> np.ndarray:
    """The render's resolve for one band (sample rows ``lo .. hi``): the
    chunks shaded and written into the band's samples, then averaged over
    ``s x s`` samples per pixel. Returns ``((hi - lo) / s, Ws / s, 4) float32``
    premultiplied RGBA, alpha the coverage. ``clock``: a :class:`surface.StageClock`."""
    clock = clock or surface.StageClock()
    n_band = (hi - lo) * Ws
    samples = np.zeros((n_band, 4), np.float32)
    flat = samples.reshape(-1).view(_SAMPLE)
    base = lo * Ws
    for chunk in chunks:
        clock.lap("resolve")
        rgba = shader.shade(chunk)
        clock.lap("shade")
        flat[chunk.index - base] = rgba.reshape(-1).view(_SAMPLE)
    if s == 1:
        out = samples.reshape(hi - lo, Ws, 4)
    else:
        out = samples.reshape((hi - lo) // s, s, Ws // s, s, 4).mean(axis=(1, 3), dtype=np.float32)
    if out.size and not np.isfinite(out.max()):          # the shading stage gives finite colours; a guard
        out[~np.isfinite(out)] = 0.0
    clock.lap("resolve")
    return out


def _resolve_render(buffer: surface.SurfaceBuffer, shader: surface.Shader, threads: int | None = None) -> np.ndarray:
    """The render's resolve for a kept buffer, band by band on ``threads``
    threads (:func:`surface.worker_threads`): ``(h, w, 4) float32``
    premultiplied RGBA, row 0 at the bottom."""
    W, H = buffer.extra["size"]
    s = buffer.extra["s"]
    mirrors = buffer.extra.get("mirrors")
    if mirrors is not None:
        shader = reflect.ReflectingShader(shader, mirrors, shader.lighting.viewer)
    rgba = np.zeros((H, W, 4), np.float32)
    chunks_of = {(r0, r1): (c0, c1) for r0, r1, c0, c1 in buffer.extra["bands"]}

    def band(rows, _cancelled):
        c0, c1 = chunks_of[rows]
        rgba[rows[0]:rows[1]] = _box_filter(buffer.chunks[c0:c1], shader, rows[0] * s, rows[1] * s, W * s, s)

    surface.run_bands(list(chunks_of), band, surface.worker_threads(threads), surface.Progress(None, None),
                      lambda done: done / H, "shading_lab_render")
    return rgba


class _Band:
    """Rasterizes the drawn triangles that reach one band of sample rows and
    returns its visible surface samples: a depth pass along the runs, then
    the samples of the nearest triangle interpolated and made into
    :class:`surface.SurfaceSamples` chunks."""

    def __init__(self, drawn: _Drawn, camera: Camera, settings: RenderSettings, corners: _Corners, tri_methods):
        self.drawn = drawn
        self.camera = camera
        self.persp = not camera.orthographic
        self.affine = settings.interpolation == "AFFINE" or not self.persp
        self.code = None if settings.mode == MIXED else MODES.index(settings.mode)
        self.tri_methods = tri_methods
        self.corners = corners
        self.with_bc = False
        self.tri_coord = None
        self.Ws, self.Hs = camera.width * settings.supersample, camera.height * settings.supersample

    def _methods(self, src):
        return np.full(len(src), self.code, np.int8) if self.tri_methods is None else self.tri_methods[src]

    def visible(self, sel: np.ndarray, lo: int, hi: int, clock=None):
        """``(chunks, win)``: the band's visible surface samples (list of
        :class:`surface.SurfaceSamples`) and ``win ((hi - lo) * Ws,) int64``
        the winning drawn triangle of each sample (an index into ``sel``; -1
        where none). The snap and the keys' triangle bits are the whole
        set's (``drawn.bits``, ``drawn.key_bits``). ``clock``: a :class:`surface.StageClock` that the stages' seconds are added to."""
        clock = clock or surface.StageClock()
        Ws = self.Ws
        n_band = (hi - lo) * Ws
        base = lo * Ws
        if not len(sel):
            return [], np.full(n_band, -1, np.int64)
        d = self.drawn
        # MIXED: the triangles rasterized grouped by method, so that a chunk
        # of runs (in triangle order) mostly has one method and needs no
        # split; ``rank`` maps the grouped order back to ``sel``'s, which the
        # depth test's keys keep (ties go to the earlier triangle as drawn).
        rank = None
        if self.tri_methods is not None:
            grouped = self._methods(d.src[sel])
            if np.any(grouped[1:] < grouped[:-1]):
                rank = np.argsort(grouped, kind="stable")
                sel = sel[rank]
        rast = Rasterizer(d.xy[sel], Ws, self.Hs, bits=d.bits, culled=CULL_UNSEEN)
        src = d.src[sel]
        methods = self._methods(src)
        z = d.z[sel]
        bc_planes = rast.barycentric_planes()                                # (m, 3, 3) rows A, B, C
        if self.persp:
            depth = np.einsum("mrv,mv->mr", bc_planes, 1.0 / z)              # 1/z in sample indices
        else:
            depth = np.einsum("mrv,mv->mr", bc_planes, z)
        depth = np.ascontiguousarray(depth.T)                                # (3, m)
        tb = d.key_bits
        keys = np.full(n_band, _EMPTY, np.int64)
        parts = []
        clock.lap("rasterize")
        for sp in rast.spans((lo, hi), CHUNK_SAMPLES):
            clock.lap("rasterize")
            run_method = methods[sp.tri]
            codes = np.unique(run_method).tolist()
            for code in codes:
                part = sp if len(codes) == 1 else sp.subset(run_method == code)
                sr = part.rows(Ws)
                tri = sr.spread(sr.tri if rank is None else np.take(rank, sr.tri))   # as in sel's order
                clock.lap("rasterize")
                start = depth[0:1, sr.tri] * sr.i0
                start += depth[1:2, sr.tri] * sr.j0
                start += depth[2:3, sr.tri]
                step = depth[1:2, sr.tri] if sr.vertical else depth[0:1, sr.tri]
                dv = sr.expand(start, step, np.empty((1, sr.k)))[0]
                key = self._keys(dv, tri, tb)
                pix = sr.pixel - base
                _scatter_min(keys, pix, key)
                parts.append((code, part, sr, tri, pix))
                clock.lap("depth")
        covered = keys != _EMPTY
        mask = (1 << tb) - 1
        win = np.where(covered, keys & mask, -1)
        # Samples of the nearest triangle only, interpolated and shaded;
        # triangles with no visible sample are dropped first (by runs).
        alive = np.zeros(len(sel) + 1, bool)
        alive[win] = True                                                   # win = -1 marks the spare last
        alive = alive[:-1] if rank is None else alive[rank]
        clock.lap("select")
        planes = self._planes(rast, sel, z, alive, bc_planes)
        clock.lap("interpolate")
        back = d.back[sel]
        back_any = bool(back.any())
        chunks = []
        for code, part, sr, tri, pix in parts:
            keep = alive[part.tri]
            if not keep.any():
                continue
            if not keep.all() and np.count_nonzero(keep) < PASS_AGAIN * len(keep):
                sr = part.subset(keep).rows(Ws)
                tri = sr.spread(sr.tri if rank is None else np.take(rank, sr.tri))
                pix = sr.pixel - base
            vis = np.take(win, pix) == tri
            if rank is not None:
                tri = sr.spread(sr.tri)                                     # grouped order again
            idx = np.flatnonzero(vis)
            if not len(idx):
                clock.lap("select")
                continue
            whole = len(idx) == sr.k
            index = sr.pixel if whole else sr.pixel[idx]
            t_local = tri if whole else tri[idx]
            t_src = np.take(src, t_local)
            b = np.take(back, t_local) if back_any and code != surface.PHONG else None
            clock.lap("select")
            if code == surface.FLAT and code not in planes:
                chunks.append(surface.SurfaceSamples(code, index, t_src, b))
                continue
            values = surface.interpolate(sr, planes[code])
            if not whole:
                values = np.take(values, idx, axis=1)
            ch = planes[code].ch - (0 if self.affine else 1)
            if not self.affine:
                values = np.divide(values[:ch], values[ch], out=values[:ch])
            if code == surface.PHONG:
                chunks.append(surface.phong_samples(values, index, t_src))
            else:
                chunks.append(surface.SurfaceSamples(code, index, t_src, b, bc=values))   # FLAT, GOURAUD
            clock.lap("interpolate")
        return chunks, win

    def _keys(self, dv: np.ndarray, tri: np.ndarray, tb: int) -> np.ndarray:
        """``(k,) int64`` depth-test keys, smaller nearer: the depth's float64
        bits above the low ``tb``, then the triangle (earlier wins a tie).
        Samples beyond the far plane get :data:`_EMPTY`."""
        cam = self.camera
        if self.persp:
            far = dv < 1.0 / cam.clip_end
            key = _INF_BITS - dv.view(np.int64)                  # larger 1/z is nearer
        else:
            far = dv > cam.clip_end
            dd = np.maximum(dv - cam.clip_start, 0.0)
            dd += 0.0                                            # no negative zero
            key = dd.view(np.int64).copy()
        key >>= tb
        key <<= tb
        key |= tri
        if far.any():
            key[far] = _EMPTY
        return key

    def _planes(self, rast, sel, z, alive, bc_planes):
        """``{code: surface.Planes}`` for GOURAUD and PHONG in this band (what
        the drawn triangles' corners interpolate; over ``z`` and with a
        ``1/z`` channel when perspective-correct), for the triangles
        ``alive ((m,) bool)`` (zero for the others); ``bc_planes`` the
        rasterizer's barycentric planes (:meth:`Rasterizer.barycentric_planes`)."""
        d = self.drawn
        methods = set(np.unique(self._methods(d.src[sel])).tolist())
        if not self.with_bc:
            methods -= {surface.FLAT}            # FLAT samples carry nothing unless Cd varies
        if not methods:
            return {}
        reference = surface.reference_samples(rast)
        local = surface.local_planes(bc_planes, reference)
        out, w = {}, None
        for code in methods:
            if code != surface.PHONG:
                w = d.weights(sel) if w is None else w
                corner = w if self.affine else _over_z(w, 1.0 / z)            # (m, 3, 3) weights on the source
            else:
                corner = self._phong_corners(sel, z, alive)
            out[code] = surface.Planes.build(local, reference, corner)
        return out

    def _phong_corners(self, sel, z, alive) -> np.ndarray:
        """``(m, 3, ch) float64``: what PHONG interpolates at the corners of
        the triangles ``sel`` (position, normal, then the Cd coordinates if
        they vary; over ``z`` with a ``1/z`` channel after them when
        perspective-correct), made only for those ``alive`` and placed
        straight into their rows (zero for the others, but ``1/z``); the
        clip weights (:meth:`_Drawn.weights`) only of those it needs."""
        d = self.drawn
        live = np.flatnonzero(alive)
        src_c = self.corners.phong(d.src[sel[live]])                        # (n, 3, 6)
        cut = np.flatnonzero(d.cut[sel[live]])                              # clipped: new corners
        if len(cut):
            src_c[cut] = np.einsum("mkj,mjc->mkc", d.weights(sel[live[cut]]), src_c[cut])
        src_c[np.take(d.back[sel], live), :, 3:] *= -1.0                     # back faces: normals flipped
        if self.with_bc:                                                    # the Cd coordinates after them
            coord = np.einsum("mkj,mjc->mkc", d.weights(sel[live]),
                              np.take(self.tri_coord, d.src[sel[live]], axis=0))
            src_c = np.concatenate([src_c, coord], axis=2)
        if not self.affine:
            return _over_z(src_c, 1.0 / z, live)
        if len(live) == len(sel):
            return src_c
        corner = np.zeros((len(sel), 3, src_c.shape[2]))
        corner[live] = src_c
        return corner


def _over_z(values: np.ndarray, inv: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """``(m, 3, ch + 1) float64``: corner values over ``z``, then ``1/z``, for
    perspective-correct interpolation; ``inv (m, 3)`` the corners' ``1/z``.
    ``values (m, 3, ch)``: those of all ``m`` triangles; or, with ``rows``,
    ``(n, 3, ch)`` those of the triangles ``rows`` alone, scaled in place
    (the others get zero values and their ``1/z``)."""
    if rows is None:
        out = np.empty(values.shape[:2] + (values.shape[2] + 1,))
        np.multiply(values, inv[:, :, None], out=out[:, :, :-1])
    else:
        out = np.zeros((len(inv), 3, values.shape[2] + 1))
        values *= np.take(inv, rows, axis=0)[:, :, None]
        out[rows, :, :-1] = values
    out[:, :, -1] = inv
    return out


def _scatter_min(keys: np.ndarray, at: np.ndarray, key: np.ndarray) -> None:
    """``keys[at] = min(keys[at], key)`` with repeated indices in ``at``:
    plain gathers and scatters, then ``np.minimum.at`` for the few samples
    whose write a duplicate in the chunk overwrote."""
    cur = np.take(keys, at)
    np.minimum(cur, key, out=cur)
    keys[at] = cur
    lost = np.take(keys, at) > cur
    if lost.any():
        np.minimum.at(keys, at[lost], cur[lost])


def rows_top_first(rgba: np.ndarray) -> np.ndarray:
    """``(h, w, c)`` with row 0 at the bottom -> row 0 at the top (as image files store it)."""
    return np.ascontiguousarray(np.asarray(rgba)[::-1])


# --------------------------------------------------------------------------- edge mask

def _facing(mesh: Mesh, world, camera: Camera) -> np.ndarray:
    """``(t,) bool``: True where the triangle faces the camera (spec 6 back-face rule)."""
    pw = world.positions[mesh.corner_verts[mesh.tri_corners]]
    handed = mesh.handedness
    with np.errstate(invalid="ignore", over="ignore"):
        geo = np.cross(pw[:, 1] - pw[:, 0], pw[:, 2] - pw[:, 0]) * handed
        if camera.orthographic:
            f = geo @ camera.rotation[:, 2]
        else:
            f = np.einsum("ij,ij->i", geo, camera.location - pw[:, 0])
    return f >= 0


def edge_mask(objects, camera: Camera, mode: str = "PHONG", normals: str = "BLENDER", dilate: int = 1,
              normal_tolerance: float = 1e-4) -> np.ndarray:
    """``(h, w) bool``: pixels that a silhouette or crease edge passes through
    (then dilated by ``dilate`` pixels).

    - silhouette: a mesh edge between a front- and a back-facing triangle, a
      boundary edge, or an edge of more than two triangles: every occlusion
      boundary of a mesh lies on one;
    - crease: for FLAT an edge between two faces; otherwise an edge across
      which the corner normals differ (sharp edges, flat faces).

    Used by the comparison to pick the pixels whose footprint lies on one
    smooth surface (docs/compare.md).
    """
    W, H = camera.width, camera.height
    hit = np.zeros((H, W), bool)
    for obj in objects:
        mesh = obj.mesh
        if mesh.n_triangles == 0:
            continue
        world = pipelines.world_geometry(mesh, None if mode == "FLAT" else normals)
        tc = mesh.tri_corners
        tv = mesh.corner_verts[tc]
        facing = _facing(mesh, world, camera)
        a = tv.reshape(-1)
        b = tv[:, [1, 2, 0]].reshape(-1)
        ca = tc.reshape(-1)
        cb = tc[:, [1, 2, 0]].reshape(-1)
        tri = np.repeat(np.arange(len(tv)), 3)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        # Corners at the (lo, hi) ends.
        c_lo, c_hi = np.where(a <= b, ca, cb), np.where(a <= b, cb, ca)
        key = lo * (mesh.n_vertices + 1) + hi
        order = np.argsort(key, kind="stable")
        k = key[order]
        start = np.ones(len(k), bool)
        start[1:] = k[1:] != k[:-1]
        gid = np.cumsum(start) - 1
        count = np.bincount(gid)
        first = np.nonzero(start)[0]
        mark = count != 2
        two = np.nonzero(count == 2)[0]
        e1, e2 = order[first[two]], order[first[two] + 1]
        t1, t2 = tri[e1], tri[e2]
        m2 = facing[t1] != facing[t2]
        if mode == "FLAT":
            m2 |= mesh.tri_faces[t1] != mesh.tri_faces[t2]
        else:
            n = world.corner_normals
            m2 |= np.abs(n[c_lo[e1]] - n[c_lo[e2]]).max(axis=1) > normal_tolerance
            m2 |= np.abs(n[c_hi[e1]] - n[c_hi[e2]]).max(axis=1) > normal_tolerance
        mark[two] = m2
        edges = order[first[mark]]
        p0 = camera.to_camera(world.positions[lo[edges]])
        p1 = camera.to_camera(world.positions[hi[edges]])
        _mark_segments(hit, camera, p0, p1)
    if dilate > 0:
        padded = np.pad(hit, dilate)
        out = np.zeros_like(hit)
        for dy in range(-dilate, dilate + 1):
            for dx in range(-dilate, dilate + 1):
                out |= padded[dilate + dy:dilate + dy + H, dilate + dx:dilate + dx + W]
        hit = out
    return hit


def _mark_segments(hit, camera, p0, p1, step=0.25):
    """Mark the pixels that camera-space segments p0-p1 pass through (clipped to the near plane)."""
    near = camera.clip_start
    z0, z1 = -p0[:, 2], -p1[:, 2]
    keep = (z0 >= near) | (z1 >= near)
    p0, p1, z0, z1 = p0[keep], p1[keep], z0[keep], z1[keep]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.clip((near - z0) / (z1 - z0), 0.0, 1.0)
    u = np.where(np.isfinite(u), u, 0.0)
    q0 = np.where((z0 < near)[:, None], p0 + u[:, None] * (p1 - p0), p0)
    q1 = np.where((z1 < near)[:, None], p0 + u[:, None] * (p1 - p0), p1)
    s0 = camera.project_camera(q0)[:, :2]
    s1 = camera.project_camera(q1)[:, :2]
    H, W = hit.shape
    # Clip the screen segments to the image (parametric, per segment).
    d = s1 - s0
    t_lo, t_hi = np.zeros(len(d)), np.ones(len(d))
    for axis, size in ((0, W), (1, H)):
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (-1.0 - s0[:, axis]) / d[:, axis]
            tb = (size + 1.0 - s0[:, axis]) / d[:, axis]
        lo_t, hi_t = np.minimum(ta, tb), np.maximum(ta, tb)
        par = d[:, axis] == 0
        inside = (s0[:, axis] >= -1) & (s0[:, axis] <= size + 1)
        lo_t = np.where(par, np.where(inside, -np.inf, np.inf), lo_t)
        hi_t = np.where(par, np.where(inside, np.inf, -np.inf), hi_t)
        t_lo, t_hi = np.maximum(t_lo, lo_t), np.minimum(t_hi, hi_t)
    ok = (t_lo <= t_hi) & np.all(np.isfinite(s0), axis=1) & np.all(np.isfinite(s1), axis=1)
    a = s0[ok] + t_lo[ok, None] * d[ok]
    b = s0[ok] + t_hi[ok, None] * d[ok]
    length = np.linalg.norm(b - a, axis=1)
    n = np.ceil(length / step).astype(np.int64) + 1
    seg = np.repeat(np.arange(len(a)), n)
    first = np.cumsum(n) - n
    f = (np.arange(len(seg)) - first[seg]) / np.maximum(n[seg] - 1, 1)
    pts = a[seg] + f[:, None] * (b[seg] - a[seg])
    i = np.floor(pts[:, 0]).astype(np.int64)
    j = np.floor(pts[:, 1]).astype(np.int64)
    inb = (i >= 0) & (i < W) & (j >= 0) & (j < H)
    hit[j[inb], i[inb]] = True
