"""The texture target (spec 6): FLAT, GOURAUD or PHONG shading baked in UV space.

One pipeline with the camera render (:mod:`lib_shading.surface`):

    mesh + UV map --raster.uv_to_pixel--> UV triangles in pixel space
    --raster.Rasterizer, band by band--> covered texels, as runs along rows or columns
    --interpolation along each run (raster.SampleRows)--> surface samples (texels)
    --surface.Shader (one lighting stage)--> RGBA --scatter into the image, fill_margin--> RGBA image

Conventions (spec 6)
--------------------
- The image is ``(N, N, 4) float32``, linear RGBA, rows bottom-up:
  ``image[j, i]`` is texel ``(i, j)``, whose centre is at
  ``u = (i + 0.5) / N``, ``v = (j + 0.5) / N``. ``image.reshape(-1)`` is the
  order of Blender's ``Image.pixels``.
- A texel is covered when its centre lies in a UV triangle (the top-left rule
  of :mod:`lib_shading.raster`; an edge shared by two triangles gives each
  texel to exactly one). Covered texels have alpha 1.
- Where UV triangles overlap, the later one (in ``mesh.tri_corners`` order,
  Blender's ``loop_triangles``) wins; the stats count the overlapping texels
  and carry a warning.
- Margin: an uncovered texel whose centre lies within ``margin`` px
  (Euclidean distance between texel centres, ``<= margin``) of a covered
  texel's centre takes the RGBA of the nearest covered texel (ties: the lower
  row, then the lower column), so alpha 1. Every other uncovered texel is
  (0, 0, 0, 0).

Modes (spec 5)
--------------
- FLAT: each texel gets its face's colour (one evaluation per face).
- GOURAUD: the corner colours (one evaluation per corner), interpolated with
  the texel's barycentrics.
- PHONG: the world position and the world corner normal, interpolated with
  the texel's barycentrics; the normal is renormalised and the model
  (:func:`lighting.shade_rows`) is evaluated per texel. A texel whose
  interpolated normal has zero length gets the ambient term only.
- MIXED (Auto mode, ``face_modes``): each face in its own method of the
  three; a texel gets exactly what the bake in its face's method gives it.

The barycentrics are those of :mod:`lib_shading.raster` (of the UV triangle
snapped to 2**-16 texel). What a triangle's corners carry (PHONG: position
and normal; GOURAUD: the corner colours, or the corner weights where the
surface samples are kept, ``keep=True``) is folded into one plane per
triangle and channel, and interpolation runs along each run the way the
lecture's scanline does: the value at the run's first texel, then a constant
step added per texel. Runs are cut into pieces of at most 16 texels and
filled offset by offset, all pieces of a chunk at once
(:class:`raster.SampleRows`), so the steps cost one NumPy call per offset
and no gather per texel; FLAT gathers its face colour once per piece
(:meth:`surface.Shader.shade_runs`). A MIXED bake splits each chunk by
method, unless all its faces have one.

Performance and memory
----------------------
The image is cut into bands of rows (by the resolution alone, so the result
does not depend on the number of threads) that are baked independently, in
parallel by ``threads`` threads (NumPy releases the GIL in its loops). Each
band sets up the rasterizer and the interpolation planes for the triangles
that reach it, on its own thread, so the per-triangle set-up (about 0.6 kB
per triangle) is held for one band per thread, not for the whole mesh, and
runs in parallel; every band snaps with the precision of the whole UV map.
Within a band, triangles are taken tile by tile (memory locality) in chunks
of about ``chunk_samples`` candidate texels, large enough that the Python
overhead stays small. The image and the coverage mask are anonymous memory
maps from 4 MB up (:func:`_zeros`). Extra memory beyond the image (16 bytes
per texel): 1 byte per texel for the coverage mask, an int32 owner map only
for bands where UVs overlap, the bands each triangle reaches (two small
integers per triangle; each band makes its triangles' pixel coordinates
from the UV map again, so the whole map's ``(t, 3, 2) float64`` is held only
while the cull runs), the mesh's world geometry (for PHONG with Blender's
normals given per vertex, as for a smooth mesh, only a ``(v, 6) float64``
table of position and normal per vertex that each band's corners gather,
48 bytes per vertex, unless surface samples are kept, or reflections or a
material table need more), the set-up of the bands in flight, O(chunk)
(about 30 MB per thread) and, in the margin fill, O(block of rows) per
thread (``benchmarks/bench_raster.py`` measures it).
"""

from __future__ import annotations

import math
import mmap
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from . import pipelines, reflect, surface
from .geometry import Mesh
from .lighting import Material, ShadeOptions, ShadingError, Viewer, needs_viewer
from .margin import TEXEL, fill_margin
from .raster import Rasterizer, cull, uv_to_pixel
from .relight import LiveTexture

MODES = ("FLAT", "GOURAUD", "PHONG")
#: ``mode`` of a bake whose method is chosen per face (``face_modes``).
MIXED = "MIXED"
MIN_RESOLUTION = 1
MAX_RESOLUTION = 16384
DEFAULT_RESOLUTION = 1024
DEFAULT_MARGIN = 16
MAX_MARGIN = 4096

#: Texels (candidate bounding-box samples) per work chunk. Large chunks keep
#: the share of time in Python (which holds the GIL) small, so that threads
#: scale; measured best at 2**18 on a 2-core machine (2**15 is ~10% faster
#: with one thread and no faster with two).
CHUNK_SAMPLES = 1 << 18

#: Buffers of at least this many bytes (the image, the coverage mask) are
#: anonymous memory maps, not NumPy allocations (see :func:`_zeros`).
MAPPED_BYTES = 1 << 22

#: Texels per band of rows (the unit of parallel work), for bands of at
#: least MIN_BAND_ROWS rows.
BAND_TEXELS = 1 << 19
MIN_BAND_ROWS = 64


class Cancelled(Exception):
    """The bake was cancelled: its progress callback returned False."""


@dataclass
class BakeStats:
    """What one bake did.

    - ``covered``: texels covered by a UV triangle (alpha 1, shaded).
    - ``overlapping``: texels covered by more than one UV triangle.
    - ``margin_filled``: uncovered texels given a colour by the margin.
    - ``samples``: covered texels counted with multiplicity (>= covered).
    - ``seconds``: ``setup`` (normals, corner shading, raster set-up),
      ``shade`` (rasterize, interpolate, shade), ``margin``, ``total``.
    - ``stages``: where the bands' time went, in seconds summed over the
      bands' threads: ``setup`` (a band's rasterizer, interpolation planes
      and corner tables, for the triangles that reach it), ``rasterize``
      (runs), ``shade`` (interpolated and shaded from the runs),
      ``interpolate`` (the kept surface samples, ``keep=True``), ``write``
      (into the image), ``overlap`` (overlapping UVs resolved).
    - ``warnings``: messages for the user (overlapping UVs).
    - ``mode_texels``: with ``face_modes``, the covered texels shaded by
      each method (``{"FLAT": n, "GOURAUD": n, "PHONG": n}``); else empty.
    """

    resolution: int
    mode: str
    triangles: int
    covered: int = 0
    overlapping: int = 0
    margin_filled: int = 0
    samples: int = 0
    seconds: dict = field(default_factory=dict)
    stages: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    subpixel_bits: int = 0
    threads: int = 1
    mode_texels: dict = field(default_factory=dict)
    #: Mirror rays traced per bounce (empty without reflections).
    reflection_rays: list = field(default_factory=list)


@dataclass
class BakeResult:
    """``image (N, N, 4) float32`` (rows bottom-up) and :class:`BakeStats`.
    Unpacks as ``image, stats = bake_texture(...)``. ``surface``: the kept
    :class:`surface.SurfaceBuffer` (``keep=True``), else None."""

    image: np.ndarray
    stats: BakeStats
    surface: object = None

    def __iter__(self):
        yield self.image
        yield self.stats


def validate_resolution(resolution) -> int:
    """An int in [1, 16384], else :class:`ShadingError`."""
    if isinstance(resolution, (bool, np.bool_)) or not isinstance(resolution, (int, np.integer)):
        if not (isinstance(resolution, (float, np.floating)) and float(resolution).is_integer()):
            raise ShadingError(f"texture resolution must be a whole number of texels, got {resolution!r}")
    value = int(resolution)
    if not MIN_RESOLUTION <= value <= MAX_RESOLUTION:
        raise ShadingError(
            f"texture resolution must lie in [{MIN_RESOLUTION}, {MAX_RESOLUTION}], got {value}")
    return value


def validate_margin(margin) -> int:
    """An int in [0, 4096], else :class:`ShadingError`."""
    if isinstance(margin, (bool, np.bool_)) or not isinstance(margin, (int, np.integer)):
        if not (isinstance(margin, (float, np.floating)) and float(margin).is_integer()):
            raise ShadingError(f"margin must be a whole number of texels, got {margin!r}")
    value = int(margin)
    if not 0 <= value <= MAX_MARGIN:
        raise ShadingError(f"margin must lie in [0, {MAX_MARGIN}] texels, got {value}")
    return value


def _check_inputs(mesh: Mesh, mode: str, material: Material, viewer, mixed: bool = False, needs_viewer_=None):
    mode = str(mode).upper()
    if mixed:
        mode = MIXED
    elif mode == MIXED:
        raise ShadingError("mode MIXED needs face_modes, the method of each face")
    if mode not in MODES and mode != MIXED:
        raise ShadingError(f"unknown mode {mode!r}; use FLAT, GOURAUD or PHONG")
    if mesh.uv is None:
        raise ShadingError(
            "the mesh has no UV map, which the texture target needs: add one "
            "(in Edit Mode: UV > Smart UV Project) or use the vertex-colour or render target")
    if len(mesh.uv) != mesh.n_corners:
        raise ShadingError(f"the UV map has {len(mesh.uv)} entries for {mesh.n_corners} face corners")
    material.validate()
    if (needs_viewer(material) if needs_viewer_ is None else needs_viewer_) and viewer is None:
        raise ShadingError("Ks > 0 needs a viewer: add a camera to the scene (or set Ks to 0)")
    return mode


def _tri_modes(mesh: Mesh, face_modes) -> np.ndarray:
    """``face_modes (f,)`` (0 FLAT, 1 GOURAUD, 2 PHONG) -> ``(t,) int8`` per triangle."""
    return pipelines.face_methods(face_modes, mesh.n_faces)[mesh.tri_faces]


# --------------------------------------------------------------------------
# The bake


def bake_texture(mesh: Mesh, mode: str, material: Material, lights, viewer: Viewer | None,
                 normals_method: str = "BLENDER", options: ShadeOptions | None = None,
                 resolution: int = DEFAULT_RESOLUTION, margin: int = DEFAULT_MARGIN, *,
                 progress=None, threads: int | None = None, margin_filler=None,
                 chunk_samples: int = CHUNK_SAMPLES, face_modes=None, keep: bool = False,
                 materials=None, mirror_scene=None) -> BakeResult:
    """Bake ``mesh`` shaded in ``mode`` into an ``(N, N, 4) float32`` texture.

    - ``mesh``: a :class:`Mesh` with ``uv (c, 2)`` per corner (the active
      render UV map) and, for ``normals_method="BLENDER"``, ``corner_normals``.
    - ``mode``: ``FLAT``, ``GOURAUD`` or ``PHONG``.
    - ``material``, ``lights``, ``viewer``, ``options``: as for
      :func:`lighting.shade_points`.
    - ``resolution`` N in [1, 16384]; ``margin`` in texels, in [0, 4096].
    - ``progress(fraction)``: called from the calling thread with a fraction
      in [0, 1]; if it returns ``False`` the bake stops and raises
      :class:`Cancelled`.
    - ``threads``: worker threads (default: the number of CPUs, at most 8).
    - ``margin_filler(image, covered, margin) -> int``: replaces
      :func:`fill_margin` (for example an OpenImageIO push-pull fill); it
      fills ``image (N, N, 4)`` in place given ``covered (N, N) bool`` and
      returns the number of texels it filled.
    - ``face_modes``: ``(f,)`` integers, the method of each face (0 FLAT,
      1 GOURAUD, 2 PHONG; Auto mode). It replaces ``mode`` (which may then be
      ``MIXED``; ``stats.mode`` is ``MIXED``); each texel is shaded exactly
      as the bake in its face's method would shade it, and
      ``stats.mode_texels`` counts the covered texels per method.
    - ``keep``: also return the surface samples (``result.surface``, a
      :class:`surface.SurfaceBuffer`), so that the texture can be relit
      (``result.surface.relight(material, lights, viewer, options)`` gives a
      new image) without rasterizing again. They take 40 bytes per covered
      texel for PHONG, 28 for GOURAUD, 16 for FLAT.
    - ``materials``: a :class:`materials.MaterialTable` over the mesh's
      triangles (spec 10), or None (``material`` everywhere). With more than
      one material, or a varying Cd, texels are shaded as surface-sample
      chunks (as with ``keep``), with their corner weights where Cd varies.

    Returns a :class:`BakeResult` ``(image, stats)``. Raises
    :class:`ShadingError` for a bad resolution, margin or mode, a mesh with no
    UV map, bad coefficients or a missing viewer.
    """
    t_start = time.perf_counter()
    n = validate_resolution(resolution)
    margin = validate_margin(margin)
    mode = _check_inputs(mesh, mode, material, viewer, mixed=face_modes is not None,
                         needs_viewer_=None if materials is None else materials.needs_viewer())
    tri_modes = _tri_modes(mesh, face_modes) if face_modes is not None else None
    options = options or ShadeOptions()
    threads = surface.worker_threads(threads)
    report = surface.Progress(progress, lambda: Cancelled("the bake was cancelled"))
    report(0.0)

    # Bands depend on the resolution only, so that the image does not depend
    # on the number of threads (column runs start at band edges).
    band_rows = min(n, max(MIN_BAND_ROWS, BAND_TEXELS // n))
    bands = [(r, min(r + band_rows, n)) for r in range(0, n, band_rows)]
    pixel_tris = _pixel_triangles(mesh, None, n)                             # (t, 3, 2) float64
    codes = np.unique(tri_modes).tolist() if tri_modes is not None else [MODES.index(mode)]
    try:
        candidates, bits = cull(pixel_tris, n, n)       # once, and one precision for every band
    except ValueError as exc:
        raise ShadingError(f"the UV map cannot be baked: {exc}") from exc
    # What a band needs of the whole UV map: which triangles reach it. Each
    # band makes its own triangles' pixel coordinates again (the same bits),
    # so the (t, 3, 2) float64 array is not held while the image fills.
    band_lo, band_hi = _band_spans(pixel_tris, candidates, bands)
    del pixel_tris
    # Corner normals for PHONG (GOURAUD's corner shading finds its own).
    world = pipelines.world_geometry(mesh, normals_method if surface.PHONG in codes else None,
                                     need_faces=surface.FLAT in codes)
    geometry = surface.SurfaceGeometry.build([mesh], normals_method, world.origin, [world])
    lighting = surface.Lighting(material, list(lights), viewer, pipelines._with_origin(options, world.origin),
                                materials)
    shader = surface.Shader(geometry, lighting, tri_modes)
    mirrors = None
    if mirror_scene is not None and mirror_scene.depth > 0:
        mirrors, hit_lighting = reflect.scene_mirrors(mirror_scene, mesh, world, normals_method, lighting)
        if reflect.tri_kr(hit_lighting, mirrors.geometry.n_triangles)[:mesh.n_triangles].any():
            if viewer is None:
                raise ShadingError("mirror reflections need a viewer: add a camera to the scene (or set Kr to 0)")
            shader = reflect.ReflectingShader(shader, mirrors, viewer, hit_lighting)
        else:
            mirrors = None
    stats = BakeStats(resolution=n, mode=mode, triangles=mesh.n_triangles, subpixel_bits=bits, threads=threads)
    t_setup = time.perf_counter()

    image = _zeros((n, n, 4), np.float32)
    covered = _zeros((n, n), bool)                                       # alpha == 1, set band by band
    baker = _BandBaker(mesh, (bands, band_lo, band_hi), bits, codes, world, mode, shader, image, covered,
                       max(int(chunk_samples), 1), tri_modes, keep)
    del band_lo, band_hi, candidates
    if (baker.vertex_table is not None and codes == [surface.PHONG] and not keep and mirrors is None
            and shader.table is None):
        # Only PHONG, no kept samples, reflections or material table: nothing
        # but the bands' corner tables reads the world geometry, and they
        # gather the vertex table alone. What it was made of (the per-corner
        # normals, (c, 3) float64, the largest array of the set-up; the
        # vertex positions and normals) and FLAT's face of each triangle go
        # before the image fills.
        world.corner_normals = world.corner_valid = None
        world.positions = world.vertex_normals = world.vertex_valid = world.object_positions = None
        geometry.tri_face = None
    results = surface.run_bands(bands, baker, threads, report, lambda done: 0.9 * done / n, "shading_lab_bake")
    stats.samples = sum(r[0] for r in results)
    for r in results:
        for stage, sec in r[4].items():
            stats.stages[stage] = stats.stages.get(stage, 0.0) + sec
    stats.overlapping = sum(r[1] for r in results)
    stats.covered = int(np.count_nonzero(covered))
    if tri_modes is not None:
        per_mode = np.sum([r[2] for r in results], axis=0) if results else np.zeros(3, np.int64)
        stats.mode_texels = {name: int(c) for name, c in zip(MODES, per_mode)}
    t_shade = time.perf_counter()
    kept = None
    if keep:
        kept = surface.SurfaceBuffer(geometry, n, n, [c for r in results for c in r[3]], tri_modes,
                                     _resolve_texture, {"margin": margin, "threads": threads})
        if shader.with_bc:
            kept.extra["tri_coord"] = shader.table.tri_coord       # what the PHONG samples' coordinates are from

    report.check(0.9)
    if margin > 0:
        if margin_filler is not None:
            stats.margin_filled = int(margin_filler(image, covered, margin))
        else:
            stats.margin_filled = fill_margin(image, covered, margin, threads=threads,
                                              progress=lambda f: report.check(0.9 + 0.1 * f))
    t_end = time.perf_counter()
    if mirrors is not None:
        stats.reflection_rays = mirrors.rays.tolist()
        mirror_scene.rays = mirrors.rays.copy()
    if stats.overlapping:
        stats.warnings.append(
            f"{stats.overlapping} texels are covered by more than one UV triangle (overlapping UVs); "
            "the later triangle wins there")
    stats.seconds = {"setup": t_setup - t_start, "shade": t_shade - t_setup,
                     "margin": t_end - t_shade, "total": t_end - t_start}
    report(1.0)
    return BakeResult(image, stats, kept)


def _zeros(shape: tuple, dtype) -> np.ndarray:
    """``np.zeros(shape, dtype)`` for the bake's image-sized buffers.

    From MAPPED_BYTES up, the array lives in an anonymous memory map, which
    the OS zeroes page by page on the first write, and frees with the array
    (:func:`is_mapped` tells; ``tracemalloc`` does not see it). NumPy 2
    (Blender 5) advises transparent huge pages for its large arrays; where
    the kernel then compacts memory on the first touch of each huge page
    (its ``defrag`` setting ``madvise``, a common default), a fresh 4096^2
    image cost up to a second of kernel time per bake on the 2-core
    benchmark machine (median bake 1.04 s with NumPy's allocation, 0.84 s
    with the map).

    The map is Python's default, a shared one, which measured faster here
    than a private one (``MAP_PRIVATE``): 4096^2 bake and image write 0.850 s
    against 0.914 s (medians of 10). A private map reads pages never written
    faster (0.042 s against 0.12 s for Blender's ``pixels.foreach_set`` of a
    4096^2 image written every 7th row), but the bake writes nearly all.
    """
    dtype = np.dtype(dtype)
    nbytes = math.prod(shape) * dtype.itemsize
    if nbytes < MAPPED_BYTES:
        return np.zeros(shape, dtype)
    return np.frombuffer(mmap.mmap(-1, nbytes), dtype=dtype).reshape(shape)


def is_mapped(array: np.ndarray) -> bool:
    """Whether the data of ``array`` (a bake's image, or a view of it) lives
    in a memory map of :func:`_zeros`, which ``tracemalloc`` does not see."""
    base = array
    while isinstance(base, np.ndarray):
        base = base.base
    return isinstance(base, memoryview) and isinstance(base.obj, mmap.mmap)


class _BandBaker:
    """Bakes one band of rows: sets up the rasterizer and the interpolation
    planes for the triangles that reach the band (so the per-triangle set-up
    is held per band, on the band's thread), rasterizes the band into
    surface samples, shades them (:class:`surface.Shader`) and writes them
    into the image (the texture's resolve, before the margin); where UV
    triangles overlap, resolves the coverage and does the owned texels
    again."""

    def __init__(self, mesh, band_spans, bits, codes, world, mode, shader, image, covered, chunk_samples,
                 tri_modes=None, keep=False):
        self.mesh = mesh
        # (bands, lo, hi) of _band_spans: triangle k reaches bands lo[k] .. hi[k].
        bands, self.band_lo, self.band_hi = band_spans
        self.band_index = {rows: k for k, rows in enumerate(bands)}
        self.bits = bits
        self.codes = codes
        self.world = world
        # One method for every triangle (a MIXED bake whose faces all chose
        # one, too): no split of the chunks by method.
        self.code = codes[0] if len(codes) == 1 else None
        self.shader = shader
        self.tri_modes = tri_modes
        self.image = image
        self.covered = covered
        self.chunk = chunk_samples
        self.keep = keep
        # Shaded as surface-sample chunks (not straight from the runs): kept
        # ones, or with a material table (the general path of the Shader).
        # Reflections too (:class:`reflect.ReflectingShader` shades chunks).
        self.chunked = keep or shader.table is not None or isinstance(shader, reflect.ReflectingShader)
        self.with_bc = shader.with_bc
        self.vertex_table = surface.vertex_table(world, world.origin) if surface.PHONG in codes else None

    def _setup(self, rows):
        """``(rast, sel, planes)`` for rows ``rows``: the triangles ``sel``
        ``(m,) int64`` whose rows reach the band, their
        :class:`raster.Rasterizer` (local triangle ``i`` is ``sel[i]``) and
        ``{method code: surface.Planes}`` for GOURAUD and PHONG."""
        n = self.image.shape[0]
        k = self.band_index[tuple(rows)]
        sel = np.flatnonzero((self.band_lo <= k) & (self.band_hi >= k))
        # Only candidates of raster.cull reach a band (none other can cover a
        # texel), whose rasterizer then skips its own cull.
        rast = Rasterizer(_pixel_triangles(self.mesh, sel, n), n, n, "tiles", bits=self.bits, culled=True)
        planes = {}
        smooth = [c for c in self.codes if c != surface.FLAT or self.with_bc]
        if smooth:
            reference = surface.reference_samples(rast)
            local = surface.local_planes(rast.barycentric_planes(), reference)
            for c in smooth:
                if c == surface.GOURAUD and not self.chunked:    # the colours themselves along the runs
                    corner = self.shader.corner_colors(sel).astype(np.float64)
                    planes[c] = surface.colour_planes(local, reference, corner)
                    continue
                # FLAT (with a varying Cd) interpolates the corner weights, as GOURAUD.
                corner = surface.corner_table(self.mesh, surface.GOURAUD if c == surface.FLAT else c, self.world,
                                              self.world.origin, sel, self.vertex_table)
                if c == surface.PHONG and self.with_bc:                 # the Cd coordinates after them
                    coord = np.take(self.shader.table.tri_coord, sel, axis=0)
                    corner = np.concatenate([corner, coord], axis=2)
                planes[c] = surface.Planes.build(local, reference, corner)
        return rast, sel, planes

    def __call__(self, rows, cancelled: threading.Event):
        """Bake rows ``r0 <= j < r1``. Returns ``(samples, overlapping texels,
        (3,) covered texels per method, kept chunks)`` (the per-method count
        only with ``tri_modes``; the chunks only with ``keep``)."""
        r0, r1 = rows
        clock = surface.StageClock()
        setup = self._setup(rows)
        clock.lap("setup")
        # One pass that shades every sample. Where UV triangles overlap, its
        # writes have no defined winner (tile order, duplicate indices);
        # overlaps show as fewer covered texels (alpha 1) than samples, and
        # send the band through a careful pass: the coverage resolved (later
        # triangle wins), then the owned texels shaded again.
        samples, per_mode, kept = self._pass(rows, cancelled, setup, clock=clock)
        if cancelled.is_set():
            return samples, 0, per_mode, kept, clock.seconds
        overlap = 0
        covered = np.equal(self.image[r0:r1, :, 3], 1.0, out=self.covered[r0:r1])
        if int(np.count_nonzero(covered)) != samples:
            rast = setup[0]
            owner = np.full((r1 - r0, rast.width), -1, dtype=np.int32)   # this band only
            cov = rast.coverage(rows, owner=owner, max_samples=self.chunk)
            overlap = cov.overlap
            clock.lap("overlap")
            _, per_mode, kept = self._pass(rows, cancelled, setup, owner, clock)
        return samples, overlap, per_mode, kept, clock.seconds

    def _pass(self, rows, cancelled, setup, owner=None, clock=None):
        """Shade the samples of rows ``rows``; only those of the triangle in
        ``owner ((r1 - r0, W) int32``, local triangles) if given. Returns the
        number of samples, ``(3,)`` the texels written per method (with
        ``tri_modes``) and the chunks of surface samples written (with
        ``keep``). ``clock``: a :class:`surface.StageClock`."""
        clock = clock or surface.StageClock()
        rast, sel, planes = setup
        n = rast.width
        base = rows[0] * n
        owner_flat = None if owner is None else owner.reshape(-1)
        # RGBA texels as 16-byte items: a 1-D scatter of those is several times
        # faster than a scatter of (k, 4) rows.
        texels = self.image.reshape(-1).view(TEXEL)
        samples = 0
        per_mode = np.zeros(3, dtype=np.int64)
        kept = []
        for sp in rast.spans(rows, self.chunk):
            if cancelled.is_set():
                break
            for code, part in self._parts(sp, sel):
                sr = part.rows(n)
                samples += sr.k
                clock.lap("rasterize")
                if not self.chunked:
                    per_mode[code] += self._shade_runs(sr, code, sel, planes.get(code), texels, owner_flat, base,
                                                       clock)
                    continue
                chunk = texture_samples(sr, code, planes.get(code))           # local triangles
                if owner_flat is not None:
                    keep = owner_flat[chunk.index - base] == chunk.tri
                    chunk = _select(chunk, keep)
                chunk.tri = np.take(sel, chunk.tri)                           # global triangles
                clock.lap("interpolate")
                rgba = self.shader.shade(chunk)
                clock.lap("shade")
                texels[chunk.index] = rgba.reshape(-1).view(TEXEL)
                clock.lap("write")
                if self.tri_modes is not None:
                    per_mode[code] += len(chunk)
                if self.keep:
                    kept.append(chunk)
        return samples, per_mode, kept

    def _shade_runs(self, sr, code, sel, planes, texels, owner_flat, base, clock) -> int:
        """Shade the samples of ``sr`` straight from the runs
        (:meth:`surface.Shader.shade_runs`) and write them into ``texels``;
        with ``owner_flat``, only those of the owning triangle. Returns the
        number of texels written."""
        rgba = self.shader.shade_runs(sr, code, np.take(sel, sr.tri), planes).reshape(-1).view(TEXEL)
        clock.lap("shade")
        index = sr.pixel
        if owner_flat is not None:
            mine = owner_flat[index - base] == sr.spread(sr.tri)
            index, rgba = index[mine], rgba[mine]
        texels[index] = rgba
        clock.lap("write")
        return len(index)

    def _parts(self, sp, sel):
        """``(method code, Spans)``: the chunk as one part, or with
        ``tri_modes`` one part per method (a run's triangle, ``sel[sp.tri]``,
        has one)."""
        if self.code is not None:
            return ((self.code, sp),)
        run_mode = self.tri_modes[np.take(sel, sp.tri)]
        codes = np.unique(run_mode).tolist()
        if len(codes) == 1:
            return ((codes[0], sp),)
        return [(code, sp.subset(run_mode == code)) for code in codes]


def _pixel_triangles(mesh: Mesh, tris, n: int) -> np.ndarray:
    """``(m, 3, 2) float64``: the UV triangles ``tris`` (indices ``(m,)``;
    all if None) of ``mesh`` in the pixel space of an ``n x n`` texture
    (:func:`raster.uv_to_pixel`), elementwise, so a band's triangles have
    the same bits as the whole map's."""
    corners = mesh.tri_corners if tris is None else np.take(mesh.tri_corners, tris, axis=0)
    return uv_to_pixel(np.take(mesh.uv, corners, axis=0), n, n)


def _band_spans(pixel_tris: np.ndarray, candidates: np.ndarray, bands: list):
    """``(lo, hi)``, ``(t,)`` small ints: triangle ``k`` of ``pixel_tris
    (t, 3, 2)`` reaches the bands ``lo[k] <= b <= hi[k]`` of ``bands``
    (``(r0, r1)`` rows, in order), those with ``ymax >= r0`` and ``ymin <=
    r1``; a triangle that is not one of ``candidates`` (:func:`raster.cull`)
    reaches none (``lo`` past the last band)."""
    dtype = np.int16 if len(bands) < np.iinfo(np.int16).max else np.int32
    starts = np.array([b[0] for b in bands], dtype=np.float64)
    ends = np.array([b[1] for b in bands], dtype=np.float64)
    y = [pixel_tris[:, v, 1] for v in range(3)]
    with np.errstate(invalid="ignore"):           # (NaN: past the last band)
        ymin = np.minimum(np.minimum(y[0], y[1]), y[2])
        lo = np.searchsorted(ends, ymin, side="left").astype(dtype)           # the first band with r1 >= ymin
        ymax = np.maximum(np.maximum(y[0], y[1]), y[2], out=ymin)
        hi = (np.searchsorted(starts, ymax, side="right") - 1).astype(dtype)  # the last with r0 <= ymax
    if len(candidates) < len(pixel_tris):
        far = np.ones(len(pixel_tris), dtype=bool)
        far[candidates] = False
        lo[far] = len(bands)
    return lo, hi


def texture_samples(sr, code: int, planes) -> surface.SurfaceSamples:
    """The surface samples (texels) of ``sr`` (:class:`raster.SampleRows`)
    in method ``code``, interpolated with ``planes`` (:class:`surface.Planes`;
    None for FLAT)."""
    tri = sr.spread(sr.tri)
    if code == surface.FLAT:
        bc = None if planes is None else surface.interpolate(sr, planes)    # a varying Cd: the corner weights
        return surface.SurfaceSamples(code, sr.pixel, tri, bc=bc)
    values = surface.interpolate(sr, planes)
    if code == surface.PHONG:
        return surface.phong_samples(values, sr.pixel, tri)
    return surface.SurfaceSamples(code, sr.pixel, tri, bc=values)


def _select(chunk: surface.SurfaceSamples, keep: np.ndarray) -> surface.SurfaceSamples:
    """The samples ``keep`` (a mask) of a chunk."""
    def pick(a, axis=0):
        return None if a is None else np.compress(keep, a, axis=axis)
    return surface.SurfaceSamples(chunk.method, pick(chunk.index), pick(chunk.tri), pick(chunk.back),
                                  pick(chunk.position, 1), pick(chunk.normal, 1), pick(chunk.bc, 1),
                                  pick(chunk.coord, 1))


def _resolve_texture(buffer: surface.SurfaceBuffer, shader: surface.Shader) -> np.ndarray:
    """The texture's resolve for a kept buffer (``buffer.relight``): the one of
    live relighting (:meth:`relight.LiveTexture.resolve`, made on first use
    and kept in ``buffer.extra``), into a new ``(N, N, 4) float32`` image."""
    live = buffer.extra.get("live")
    if live is None:
        live = buffer.extra["live"] = LiveTexture.from_buffer(buffer, buffer.extra.get("margin", 0),
                                                              buffer.extra.get("threads", 1))
    return live.resolve(shader).copy()
