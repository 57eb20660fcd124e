"""The camera-view render target (spec 6, "Render"): a screen rasterizer.

    world triangles --camera--> camera space --near-plane clip--> pixel space
        --rasterize (top-left rule, s x s samples per pixel)--> covered samples
        --depth test (nearest wins)--> one (triangle, barycentrics) per sample
        --shade (FLAT / GOURAUD / PHONG)--> box filter --> RGBA, row 0 at the bottom

Conventions
-----------
- Pixel (i, j) has its centre at (i + 0.5, j + 0.5), row 0 at the bottom.
  With supersampling ``s`` the samples of pixel (i, j) are at
  ``(i + (a + 0.5)/s, j + (b + 0.5)/s)`` for a, b in 0..s-1 and are averaged
  with a box filter.
- Colours are premultiplied by coverage (as Blender's transparent film):
  RGB = sum of the colours of the covered samples / s^2, alpha = the covered
  fraction of the samples.
- Near plane: triangles are clipped against ``depth = clip_start`` in camera
  space (a triangle that crosses it becomes one or two triangles); samples
  deeper than ``clip_end`` are dropped. Nothing behind the camera is drawn.
- Depth: the nearest surface wins (``1/z`` is interpolated linearly in
  screen space for perspective cameras, ``z`` for orthographic ones); ties
  go to the earlier object and triangle.
- Interpolation: perspective-correct by default (barycentrics weighted by
  ``1/z``), or ``AFFINE``, the lecture's screen-space interpolation.
- Back faces (spec 6): a triangle whose geometric normal (in world space,
  with the sign of the object's handedness) points away from the viewer is
  shaded with its normals flipped, as Cycles and Eevee do; with
  ``cull_backfaces`` on its object it is not drawn.

Memory is bounded: the image is processed in bands of rows, and each band's
covered samples in chunks of :data:`CHUNK_SAMPLES`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import pipelines
from .camera import Camera
from .geometry import Mesh
from .lighting import Material, ShadeOptions, ShadingError, shade_points
from .normals import normalize

MODES = ("FLAT", "GOURAUD", "PHONG")
#: Each face in its own method (Auto): ``SceneObject.face_modes``.
MIXED = "MIXED"
INTERPOLATIONS = ("PERSPECTIVE", "AFFINE")

#: Candidate samples (bounding-box samples of triangles) tested per chunk.
CHUNK_SAMPLES = 1 << 21
#: Samples per band of rows (all per-sample buffers are band-sized).
BAND_SAMPLES = 1 << 22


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


@dataclass
class RenderSettings:
    mode: str = "PHONG"
    normals: str = "BLENDER"
    interpolation: str = "PERSPECTIVE"
    supersample: int = 1

    def validate(self) -> "RenderSettings":
        self.mode = str(self.mode).upper()
        self.interpolation = str(self.interpolation).upper()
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
      pixels with any coverage; ``samples``: covered samples.
    """

    rgba: np.ndarray
    interior_object: np.ndarray
    interior_face: np.ndarray
    triangles: int = 0
    pixels: int = 0
    samples: int = 0
    seconds: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)


# --------------------------------------------------------------------------- clipping

def clip_near(cam_tris: np.ndarray, near: float):
    """Clip camera-space triangles ``(t, 3, 3)`` against the plane depth = ``near``
    (depth = -Z), keeping the part with depth >= near.

    Returns ``(src (m,) int64, weights (m, 3, 3) float64)``: each output
    triangle's source triangle and, for each of its three vertices, the
    barycentric weights of that vertex on the source triangle. Winding is kept.
    """
    cam_tris = np.asarray(cam_tris, dtype=np.float64)
    t = len(cam_tris)
    z = -cam_tris[:, :, 2]
    inside = z >= near
    n_in = inside.sum(axis=1)
    eye = np.eye(3)
    srcs = [np.nonzero(n_in == 3)[0]]
    weights = [np.broadcast_to(eye, (len(srcs[0]), 3, 3))]

    def cut(rows, a, b):
        """Weights of the point on edge a->b at depth near (rows, a, b index arrays)."""
        za, zb = z[rows, a], z[rows, b]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.clip((near - za) / (zb - za), 0.0, 1.0)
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
    src = np.concatenate(srcs).astype(np.int64) if t else np.zeros(0, np.int64)
    w = np.concatenate(weights, axis=0) if t else np.zeros((0, 3, 3))
    return src, np.ascontiguousarray(w)


# --------------------------------------------------------------------------- rasterizing

def _edge(ax, ay, bx, by, px, py):
    """Edge function of a->b at p, computed from the endpoint that sorts first
    so that two triangles sharing an edge get exactly opposite values."""
    swap = (ax > bx) | ((ax == bx) & (ay > by))
    ox, oy = np.where(swap, bx, ax), np.where(swap, by, ay)
    ex, ey = np.where(swap, ax - bx, bx - ax), np.where(swap, ay - by, by - ay)
    e = ex * (py - oy) - ey * (px - ox)
    return np.where(swap, -e, e)


def raster_samples(tri_xy: np.ndarray, width: int, y_lo: int, y_hi: int, chunk: int = CHUNK_SAMPLES):
    """Covered samples of pixel-space triangles, in chunks.

    ``tri_xy (t, 3, 2)`` in sample units; samples have centres at
    (i + 0.5, j + 0.5) for 0 <= i < width and y_lo <= j < y_hi. A sample is
    covered if it is inside the triangle; on an edge, only if the edge is a
    top or left edge (top-left rule), so a sample on an edge shared by two
    triangles is covered once. Either winding is accepted; zero-area
    triangles cover nothing.

    Yields ``(sample (k,) int64 = (j - y_lo) * width + i, tri (k,) int64,
    bary (k, 3) float64)`` with screen-space barycentrics.
    """
    tri_xy = np.asarray(tri_xy, dtype=np.float64)
    if len(tri_xy) == 0:
        return
    x, y = tri_xy[:, :, 0], tri_xy[:, :, 1]
    area = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0])
    with np.errstate(invalid="ignore"):
        x0 = np.ceil(np.nanmin(x, axis=1) - 0.5)
        x1 = np.floor(np.nanmax(x, axis=1) - 0.5)
        y0 = np.ceil(np.nanmin(y, axis=1) - 0.5)
        y1 = np.floor(np.nanmax(y, axis=1) - 0.5)
        ok = np.isfinite(area) & (area != 0) & np.all(np.isfinite(tri_xy), axis=(1, 2))
    x0 = np.clip(np.where(ok, x0, 0), 0, width)
    x1 = np.clip(np.where(ok, x1, -1), -1, width - 1)
    y0 = np.clip(np.where(ok, y0, y_lo), y_lo, y_hi)
    y1 = np.clip(np.where(ok, y1, y_lo - 1), y_lo - 1, y_hi - 1)
    nx = np.maximum(x1 - x0 + 1, 0).astype(np.int64)
    ny = np.maximum(y1 - y0 + 1, 0).astype(np.int64)
    ny[nx == 0] = 0
    tris = np.nonzero(ny)[0]
    if len(tris) == 0:
        return
    # Work items: one row of one triangle's bounding box.
    item_tri = np.repeat(tris, ny[tris])
    starts = np.cumsum(ny[tris]) - ny[tris]
    item_row = y0[item_tri].astype(np.int64) + (np.arange(len(item_tri)) - np.repeat(starts, ny[tris]))
    item_n = nx[item_tri]
    cum = np.cumsum(item_n)
    sign = np.sign(area)
    # Per-triangle orientation-normalised vertices (counter-clockwise, y up).
    begin = 0
    while begin < len(item_tri):
        base = cum[begin] - item_n[begin]
        end = int(np.searchsorted(cum, base + chunk, side="right"))
        end = max(end, begin + 1)
        it, ir, inn = item_tri[begin:end], item_row[begin:end], item_n[begin:end]
        st = np.cumsum(inn) - inn
        tri = np.repeat(it, inn)
        local = np.arange(len(tri)) - np.repeat(st, inn)
        px = x0[tri] + local + 0.5
        py = np.repeat(ir, inn) + 0.5
        tx, ty = x[tri], y[tri]
        sg = sign[tri]
        w0 = _edge(tx[:, 1], ty[:, 1], tx[:, 2], ty[:, 2], px, py) * sg
        w1 = _edge(tx[:, 2], ty[:, 2], tx[:, 0], ty[:, 0], px, py) * sg
        w2 = _edge(tx[:, 0], ty[:, 0], tx[:, 1], ty[:, 1], px, py) * sg
        cov = np.ones(len(tri), dtype=bool)
        for w, (a, b) in ((w0, (1, 2)), (w1, (2, 0)), (w2, (0, 1))):
            dx = (tx[:, b] - tx[:, a]) * sg
            dy = (ty[:, b] - ty[:, a]) * sg
            top_left = (dy < 0) | ((dy == 0) & (dx < 0))
            cov &= (w > 0) | ((w == 0) & top_left)
        idx = np.nonzero(cov)[0]
        if len(idx):
            inv = 1.0 / (area[tri[idx]] * sg[idx])
            bary = np.stack([w0[idx], w1[idx], w2[idx]], axis=1) * inv[:, None]
            sample = (np.repeat(ir, inn)[idx] - y_lo) * width + (x0[tri[idx]].astype(np.int64) + local[idx])
            yield sample.astype(np.int64), tri[idx], bary
        begin = end


def _shared_rasterizer(tri_xy, width, height):
    """The exact fixed-point rasterizer of :mod:`lib_shading.raster` (shared
    with the texture target), or None where it cannot take these triangles
    (coordinates far outside the image), in which case the float64 core
    :func:`raster_samples` is used."""
    try:
        from .raster import Rasterizer
    except ImportError:  # pragma: no cover
        return None
    try:
        return Rasterizer(tri_xy, width, height)
    except ValueError:
        return None


def _fragments(rast, tri_xy, sel, width, height, lo, hi):
    """Covered samples of sample rows [lo, hi): ``(band sample index, triangle, barycentrics)``."""
    if rast is not None:
        for fr in rast.fragments((lo, hi), CHUNK_SAMPLES, barycentrics=True):
            yield fr.pixel - lo * width, fr.tri, fr.bc.astype(np.float64)
        return
    for sample, t_local, b in raster_samples(tri_xy[sel], width, lo, hi):
        yield sample, sel[t_local], b


# --------------------------------------------------------------------------- the renderer

@dataclass
class _Prepared:
    """Per-object shading data, built once."""

    mesh: Mesh
    world: pipelines.WorldGeometry
    tri_offset: int
    face_offset: int


def _prepare(objects, settings):
    prepared, tri_off, face_off = [], 0, 0
    for obj in objects:
        method = None if settings.mode == "FLAT" else settings.normals
        world = pipelines.world_geometry(obj.mesh, method)
        prepared.append(_Prepared(obj.mesh, world, tri_off, face_off))
        tri_off += obj.mesh.n_triangles
        face_off += obj.mesh.n_faces
    return prepared


def _screen_triangles(objects, prepared, camera: Camera, s: int):
    """Clip and project every object's triangles. Returns arrays over the
    drawn (clipped) triangles: sample-space xy ``(m, 3, 2)``, depth ``(m, 3)``,
    global source triangle ``(m,)``, weights ``(m, 3, 3)``, back-facing ``(m,)``."""
    xy, zs, src_all, w_all, back_all = [], [], [], [], []
    for obj, prep in zip(objects, prepared):
        mesh, world = obj.mesh, prep.world
        if mesh.n_triangles == 0:
            continue
        corners = mesh.tri_corners
        pw = world.positions[mesh.corner_verts[corners]]                 # (t, 3, 3) world
        finite = np.all(np.isfinite(pw), axis=(1, 2))
        det = np.linalg.det(mesh.matrix_world[:3, :3])
        handed = 1.0 if not np.isfinite(det) or det >= 0 else -1.0
        with np.errstate(invalid="ignore", over="ignore"):
            geo = np.cross(pw[:, 1] - pw[:, 0], pw[:, 2] - pw[:, 0]) * handed
            if camera.orthographic:
                facing = geo @ camera.rotation[:, 2]
            else:
                facing = np.einsum("ij,ij->i", geo, camera.location - pw[:, 0])
        back = facing < 0
        keep = finite & (~back if obj.cull_backfaces else True)
        idx = np.nonzero(keep)[0]
        cam = camera.to_camera(pw[idx].reshape(-1, 3)).reshape(-1, 3, 3)
        # Quick reject: entirely beyond the far plane.
        depth = -cam[:, :, 2]
        near_ok = ~np.all(depth > camera.clip_end, axis=1)
        idx, cam = idx[near_ok], cam[near_ok]
        sub, w = clip_near(cam, camera.clip_start)
        cpos = np.einsum("mkj,mjc->mkc", w, cam[sub])                      # (m, 3, 3) camera space
        proj = camera.project_camera(cpos.reshape(-1, 3)).reshape(-1, 3, 3)
        xy.append(proj[:, :, :2] * s)
        zs.append(np.maximum(proj[:, :, 2], camera.clip_start if not camera.orthographic else -np.inf))
        src_all.append(idx[sub] + prep.tri_offset)
        w_all.append(w)
        back_all.append(back[idx[sub]])
    if not xy:
        return np.zeros((0, 3, 2)), np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros((0, 3, 3)), np.zeros(0, bool)
    return (np.concatenate(xy), np.concatenate(zs), np.concatenate(src_all), np.concatenate(w_all),
            np.concatenate(back_all))


def render(objects, camera: Camera, material: Material, lights, options: ShadeOptions | None = None,
           settings: RenderSettings | None = None, progress=None) -> RenderResult:
    """Render ``objects`` (a sequence of :class:`SceneObject`) seen by ``camera``.

    The viewer of the lighting model is the camera (spec 3). ``progress``, if
    given, is called with a fraction in [0, 1]; returning False cancels
    (raises :class:`ShadingError`).
    """
    settings = (settings or RenderSettings()).validate()
    material.validate()
    options = options or ShadeOptions()
    t0 = time.perf_counter()
    s = settings.supersample
    W, H = camera.width, camera.height
    Ws, Hs = W * s, H * s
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
    prepared = _prepare(objects, settings)
    if not np.any(options.origin):
        origins = [p.world.origin for p in prepared if p.world.origin is not None]
        options = pipelines._with_origin(options, np.mean(origins, axis=0) if origins else None)
    viewer = camera.viewer()
    tri_xy, tri_z, tri_src, tri_w, tri_back = _screen_triangles(objects, prepared, camera, s)
    t1 = time.perf_counter()

    # Global lookup tables over all objects' triangles.
    n_tris_total = sum(o.mesh.n_triangles for o in objects)
    tri_obj = np.zeros(n_tris_total, np.int64)
    tri_face = np.zeros(n_tris_total, np.int64)
    for k, (o, p) in enumerate(zip(objects, prepared)):
        tri_obj[p.tri_offset:p.tri_offset + o.mesh.n_triangles] = k
        tri_face[p.tri_offset:p.tri_offset + o.mesh.n_triangles] = o.mesh.tri_faces + p.face_offset
    shader = _Shader(objects, prepared, settings, material, lights, viewer, options)

    rgba = np.zeros((H, W, 4), np.float32)
    int_obj = np.zeros((H, W), bool)
    int_face = np.zeros((H, W), bool)
    band_rows = max(1, min(H, BAND_SAMPLES // max(Ws * s, 1)))      # pixel rows per band
    # Triangles' sample-space y range, to bucket them into bands.
    with np.errstate(invalid="ignore"):
        ymin = np.nanmin(tri_xy[:, :, 1], axis=1) if len(tri_xy) else np.zeros(0)
        ymax = np.nanmax(tri_xy[:, :, 1], axis=1) if len(tri_xy) else np.zeros(0)
    persp = not camera.orthographic
    affine = settings.interpolation == "AFFINE"
    covered_total = 0
    rast = _shared_rasterizer(tri_xy, Ws, Hs)
    for r0 in range(0, H, band_rows):
        r1 = min(H, r0 + band_rows)
        lo, hi = r0 * s, r1 * s
        sel = np.nonzero((ymax >= lo - 0.5) & (ymin <= hi + 0.5))[0]
        n_band = (hi - lo) * Ws
        depth = np.full(n_band, np.inf)
        win = np.full(n_band, -1, np.int64)
        bary = np.zeros((n_band, 3))
        for sample, t, b in _fragments(rast, tri_xy, sel, Ws, Hs, lo, hi):
            z = tri_z[t]
            if persp:
                inv_z = b[:, 0] / z[:, 0] + b[:, 1] / z[:, 1] + b[:, 2] / z[:, 2]
                d = 1.0 / inv_z
                bc = b if affine else b / z * d[:, None]
            else:
                d = np.einsum("ij,ij->i", b, z)
                bc = b
            keep = d <= camera.clip_end
            if not keep.all():
                sample, t, bc, d = sample[keep], t[keep], bc[keep], d[keep]
            # Nearest per sample inside the chunk, then against the band buffer.
            order = np.lexsort((d, sample))
            first = np.ones(len(order), bool)
            first[1:] = sample[order][1:] != sample[order][:-1]
            o = order[first]
            better = d[o] < depth[sample[o]]
            o = o[better]
            depth[sample[o]] = d[o]
            win[sample[o]] = t[o]
            # Weights on the source triangle.
            bary[sample[o]] = np.einsum("ik,ikj->ij", bc[o], tri_w[t[o]])
        hit = np.nonzero(win >= 0)[0]
        covered_total += len(hit)
        colors = np.zeros((n_band, 3), np.float32)
        if len(hit):
            colors[hit] = shader.shade(tri_src[win[hit]], bary[hit], tri_back[win[hit]])
        # Box filter s x s -> pixels.
        cov = (win >= 0).astype(np.float32)
        shape = (r1 - r0, s, W, s)
        band = np.empty((r1 - r0, W, 4), np.float32)
        band[..., :3] = colors.reshape(*shape, 3).mean(axis=(1, 3))
        band[..., 3] = cov.reshape(shape).mean(axis=(1, 3))
        rgba[r0:r1] = band
        src = np.where(win >= 0, tri_src[np.maximum(win, 0)], -1) if len(tri_src) else np.full(n_band, -1)
        obj_key = np.where(src >= 0, tri_obj[np.maximum(src, 0)], -1) if n_tris_total else src
        face_key = np.where(src >= 0, tri_face[np.maximum(src, 0)], -1) if n_tris_total else src
        for key, out in ((obj_key, int_obj), (face_key, int_face)):
            k = key.reshape(shape)
            ref = k[:, :1, :, :1]
            out[r0:r1] = np.all(k == ref, axis=(1, 3)) & (ref[:, 0, :, 0] >= 0)
        if progress is not None and progress(r1 / H) is False:
            raise ShadingError("the render was cancelled")
    rgba[~np.isfinite(rgba)] = 0.0
    t2 = time.perf_counter()
    return RenderResult(rgba, int_obj, int_face, triangles=len(tri_src), pixels=int(np.count_nonzero(rgba[..., 3])),
                        samples=covered_total, seconds={"setup": t1 - t0, "raster_shade": t2 - t1, "total": t2 - t0})


class _Shader:
    """Shades samples given (global source triangle, weights, back-facing)."""

    def __init__(self, objects, prepared, settings, material, lights, viewer, options):
        self.objects, self.prepared, self.settings = objects, prepared, settings
        self.material, self.lights, self.viewer, self.options = material, lights, viewer, options
        self.offsets = np.array([p.tri_offset for p in prepared] + [sum(o.mesh.n_triangles for o in objects)])
        self._cache = {}

    def _per_object(self, k, back: bool, mode: str):
        """FLAT: face colours; GOURAUD: corner colours (normals flipped for back faces)."""
        key = (k, back, mode)
        if key not in self._cache:
            w = self.prepared[k].world
            sign = -1.0 if back else 1.0
            if mode == "FLAT":
                c = shade_points(w.face_centers, sign * w.face_normals, w.face_valid, self.material,
                                 self.lights, self.viewer, self.options)
            else:
                mesh = self.objects[k].mesh
                c = shade_points(w.positions[mesh.corner_verts], sign * w.corner_normals, w.corner_valid,
                                 self.material, self.lights, self.viewer, self.options)
            self._cache[key] = c
        return self._cache[key]

    def shade(self, src, bary, back):
        out = np.zeros((len(src), 3), np.float32)
        obj = np.searchsorted(self.offsets, src, side="right") - 1
        for k in np.unique(obj):
            sel = np.nonzero(obj == k)[0]
            mesh = self.objects[k].mesh
            t = src[sel] - self.prepared[k].tri_offset
            if self.settings.mode != MIXED:
                self._shade_part(self.settings.mode, k, sel, t, bary[sel], back[sel], out)
                continue
            method = np.asarray(self.objects[k].face_modes)[mesh.tri_faces[t]]
            for code in np.unique(method).tolist():
                m = np.nonzero(method == code)[0]
                self._shade_part(MODES[code], k, sel[m], t[m], bary[sel[m]], back[sel[m]], out)
        return out

    def _shade_part(self, mode, k, sel, t, b, bk, out):
        """Samples ``sel`` of object ``k`` (triangles ``t``, weights ``b``,
        back-facing ``bk``) in ``mode``, written to ``out[sel]``."""
        mesh, prep = self.objects[k].mesh, self.prepared[k]
        if mode == "FLAT":
            face = mesh.tri_faces[t]
            for flag in (False, True):
                m = bk == flag
                if m.any():
                    out[sel[m]] = self._per_object(k, flag, mode)[face[m]]
        elif mode == "GOURAUD":
            corners = mesh.tri_corners[t]
            for flag in (False, True):
                m = bk == flag
                if m.any():
                    c = self._per_object(k, flag, mode)[corners[m]]           # (n, 3, 3)
                    out[sel[m]] = np.einsum("ik,ikc->ic", b[m], c)
        else:
            w = prep.world
            corners = mesh.tri_corners[t]
            p = np.einsum("ik,ikc->ic", b, w.positions[mesh.corner_verts[corners]])
            n, valid = normalize(np.einsum("ik,ikc->ic", b, w.corner_normals[corners]))
            valid &= np.all(w.corner_valid[corners], axis=1)
            n[bk] *= -1.0
            out[sel] = shade_points(p, n, valid, self.material, self.lights, self.viewer, self.options)
        return out


def rows_top_first(rgba: np.ndarray) -> np.ndarray:
    """``(h, w, c)`` with row 0 at the bottom -> row 0 at the top (as image files store it)."""
    return np.ascontiguousarray(np.asarray(rgba)[::-1])


# --------------------------------------------------------------------------- edge mask

def _facing(mesh: Mesh, world, camera: Camera) -> np.ndarray:
    """``(t,) bool``: True where the triangle faces the camera (spec 6 back-face rule)."""
    pw = world.positions[mesh.corner_verts[mesh.tri_corners]]
    det = np.linalg.det(mesh.matrix_world[:3, :3])
    handed = -1.0 if np.isfinite(det) and det < 0 else 1.0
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
