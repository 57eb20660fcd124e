"""Auto mode: model no more than the scene needs.

Given an error tolerance ``tol`` (the worst channel's absolute error, in the
linear units of the result), Auto picks for every face the cheapest method,
FLAT < GOURAUD < PHONG, whose estimated error is at most ``tol``. The error
of a method is estimated against Phong on the same mesh, which is the most
that any method can do with this mesh's geometry and normals; the remaining
error against the true surface is the mesh's own (the sweep measures both).

The estimate, per triangle of the face:

- Phong is evaluated at sample points: a barycentric lattice (level 2: the
  three edge midpoints; finer where the triangles cover many texels, at
  most one sample per 8 texels, and as fine as the cost budget below allows), the centroid, and, where the highlight can peak inside the triangle, at the
  peak itself. The peak is where the interpolated normal points along the
  half vector ``H = normalize(L + V)`` (there ``R.V`` and ``N.H`` are 1):
  solving ``w0 n0 + w1 n1 + w2 n2 = t H`` for barycentric ``w``; it is a
  sample when all ``w >= -0.25`` (clamped into the triangle). This is what catches a highlight narrower
  than the face that no corner sees (the lobe's angular width against the
  spread of the face's normals).
- FLAT error: the largest difference between the face's flat colour and
  Phong at the corners and samples.
- GOURAUD error: the largest difference between the interpolated corner
  colours and Phong at the samples (it is zero at the corners).

Each estimate is multiplied by :data:`SAFETY` (the samples can miss the
worst point in between). A face is FLAT if its flat estimate is within
``tol``, else GOURAUD if its Gouraud estimate is, else PHONG. The report
counts faces (and texels, for a texture) per method and says why.

Cost: the estimate shades the lattice and the peaks of every triangle; with
its set-up, interpolation and comparisons it costs a fixed part, a part per
triangle and a part per sample (:data:`ESTIMATE_COST`, in shaded PHONG
samples of the target). Auto may add at most :data:`AUTO_BUDGET` of the
PHONG cost (an Auto result never costs more than 1.15x PHONG, even where
every face needs Phong), so the estimate takes at most
:data:`ESTIMATE_BUDGET` of it (the texels or pixels the result will have):
:func:`estimate_level` takes the finest lattice within that, and where even
the coarsest is not (few texels per triangle, or a small image where the
fixed part dominates) Auto takes
Phong everywhere at no cost and says so. bpy-free.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from . import pipelines
from .geometry import Mesh
from .lighting import Material, ShadeOptions, Viewer, normalize_rows, shade_rows
from .normals import normalize
from .tolerances import MIN_NORMAL_LENGTH

METHODS = ("FLAT", "GOURAUD", "PHONG")
FLAT, GOURAUD, PHONG = 0, 1, 2
#: Estimates are multiplied by this before they are compared with the tolerance.
SAFETY = 2.0
#: The estimate's cost, in shaded samples of the target (one PHONG texel of
#: the bake, one PHONG screen sample of the render): a fixed part
#: (``fixed``: the per-mesh set-up and the calls, which dominate small
#: meshes), a part per triangle (``triangle``) and one per sample the
#: estimate shades in a triangle (``sample``: the lattice and the highlight
#: peaks). Fitted by least squares to ``auto.choose`` on 48 to 16,128
#: triangles at lattice levels 2, 4 and 8 against the PHONG bake of a
#: 1024^2 texture in the same process, 2 cores (about 1.6 ms fixed, 1.5 us
#: per triangle and 0.18 us per sample against 0.074 us per texel); the
#: render's the same times against the PHONG render of the sweep's scenes
#: from 384^2 to 1024^2, 0.17 to 0.37 us per pixel that
#: :func:`expected_pixels` counts (taken at the cheaper end, so the gate is
#: conservative).
ESTIMATE_COST = {"TEXTURE": {"fixed": 22000.0, "triangle": 20.0, "sample": 2.5},
                 "RENDER": {"fixed": 10000.0, "triangle": 9.0, "sample": 1.0}}
#: The share of the PHONG cost that Auto may add in all (its goal: never more
#: than 1.15x PHONG, even where every face needs Phong).
AUTO_BUDGET = 0.15
#: The share of the PHONG cost the estimate may take: below AUTO_BUDGET, which
#: also has to cover the MIXED result's own overhead and the timing noise.
ESTIMATE_BUDGET = 0.10


def estimate_cost(n_triangles: int, samples: int, target: str = "TEXTURE") -> float:
    """The estimate's cost in shaded samples of the target (see
    :data:`ESTIMATE_COST`) for ``n_triangles`` with ``samples`` each."""
    c = ESTIMATE_COST[str(target).upper()]
    return c["fixed"] + n_triangles * (c["triangle"] + c["sample"] * samples)


def min_texels_per_triangle(target: str = "TEXTURE") -> float:
    """Texels (or pixels, for ``target="RENDER"``) per triangle below which
    Auto takes Phong everywhere on a large mesh (the fixed part of the
    estimate aside; see :func:`estimate_level`): the cost of the coarsest
    estimate per triangle over :data:`ESTIMATE_BUDGET`."""
    c = ESTIMATE_COST[str(target).upper()]
    return (c["triangle"] + c["sample"] * (lattice_size(LEVELS[0]) + 1)) / ESTIMATE_BUDGET


DEFAULT_TOLERANCE = 0.02
#: A highlight peak this far outside a triangle (in barycentrics) is still sampled, clamped to it.
PEAK_SLACK = 0.25

#: Lattice levels the estimate may use (level k: barycentrics (i, j, l) / k).
LEVELS = (2, 3, 4, 6, 8, 12)
#: The estimate shades at most one sample per this many texels of a triangle.
TEXELS_PER_SAMPLE = 8.0


def lattice(level: int) -> np.ndarray:
    """Barycentric samples of a triangle: the points ``(i, j, l) / level`` with
    ``i + j + l = level`` except the corners, plus the centroid."""
    pts = [(i / level, j / level, (level - i - j) / level)
           for i in range(level + 1) for j in range(level + 1 - i)
           if max(i, j, level - i - j) < level]
    pts.append((1 / 3, 1 / 3, 1 / 3))
    return np.array(pts, dtype=np.float64)


def lattice_size(level: int) -> int:
    """``len(lattice(level))``: the points of the level-``level`` lattice
    without the corners, plus the centroid."""
    return (level + 1) * (level + 2) // 2 - 2


def sample_level(texels_per_triangle: float | None) -> int:
    """The finest lattice with at most one sample per :data:`TEXELS_PER_SAMPLE`
    texels (level 4 for vertex colours, level 2 at least)."""
    if texels_per_triangle is None:
        return 4
    best = LEVELS[0]
    for k in LEVELS:
        if lattice_size(k) * TEXELS_PER_SAMPLE <= texels_per_triangle:
            best = k
    return best


def estimate_level(n_triangles: int, texels: float, target: str = "TEXTURE", peaks: int = 0) -> int:
    """The lattice level of the estimate for ``n_triangles`` that will cover
    ``texels`` texels (or pixels) in all, with ``peaks`` highlight samples
    per triangle: the finest of :func:`sample_level` whose cost
    (:func:`estimate_cost`) is within :data:`ESTIMATE_BUDGET` of the PHONG
    cost (``texels`` shaded samples); 0 where even the coarsest is not
    (Auto then takes Phong everywhere)."""
    budget = ESTIMATE_BUDGET * float(texels)
    finest = sample_level(float(texels) / max(n_triangles, 1))
    best = 0
    for k in LEVELS:
        if k <= finest and estimate_cost(n_triangles, lattice_size(k) + peaks, target) <= budget:
            best = k
    return best


@dataclass
class AutoReport:
    """What Auto chose and why (the ``auto`` field of a report)."""

    tolerance: float
    faces: int
    counts: dict
    texels: dict = field(default_factory=dict)
    max_estimate: dict = field(default_factory=dict)
    highlight_half_width_deg: float = 0.0
    median_normal_spread_deg: float = 0.0
    peak_faces: int = 0
    sample_level: int = 0
    object_method: str = ""
    reason: str = ""
    reasons: dict = field(default_factory=dict)
    seconds: float = 0.0
    #: Vertex colours only: faces left GOURAUD although its estimate exceeds the tolerance.
    over_tolerance: int = 0

    def to_dict(self) -> dict:
        return asdict(self)

    def summary(self) -> str:
        c = self.counts
        return (f"Auto (tolerance {self.tolerance:g}): {c.get('FLAT', 0)} flat, {c.get('GOURAUD', 0)} Gouraud, "
                f"{c.get('PHONG', 0)} Phong faces. {self.reason}")


@dataclass
class AutoChoice:
    """``face_method (f,) int8`` (0 FLAT, 1 GOURAUD, 2 PHONG), the estimates
    ``flat_error``/``gouraud_error`` ``(f,)`` (with the safety factor), and the report."""

    face_method: np.ndarray
    flat_error: np.ndarray
    gouraud_error: np.ndarray
    report: AutoReport
    face_colors: np.ndarray = None
    corner_colors: np.ndarray = None
    world: pipelines.WorldGeometry = None


def highlight_half_width(material: Material) -> float:
    """Half-width at half maximum of the specular lobe, in radians of the
    normal's angle from the peak (for Phong, R turns twice as fast as N)."""
    n = float(material.shininess)
    if material.ks <= 0 or n <= 0:
        return math.pi / 2
    half = math.acos(0.5 ** (1.0 / n))
    return half / 2.0 if material.specular_model == "PHONG" else half


def _interp_rows(values, tc, bary):
    """``values (c, k)`` at corners ``tc (t, 3)`` with ``bary (3, s, t)`` ->
    ``(k, s, t) float64``."""
    corners = [np.ascontiguousarray(tc[:, k]) for k in range(3)]
    out = np.empty((values.shape[1], bary.shape[1], len(tc)))
    for c in range(values.shape[1]):
        column = np.ascontiguousarray(values[:, c])
        row = out[c]
        np.multiply(bary[0], np.take(column, corners[0]), out=row)
        row += bary[1] * np.take(column, corners[1])
        row += bary[2] * np.take(column, corners[2])
    return out


def _max_rows(a: np.ndarray) -> np.ndarray:
    """``a (3, ...)`` -> ``(...)`` the maximum over the first axis."""
    return np.maximum(np.maximum(a[0], a[1]), a[2])


def _max3(a: np.ndarray) -> np.ndarray:
    """``a (..., 3)`` -> ``(...)`` the maximum over the last axis (faster than
    a reduction over an axis of length 3)."""
    return np.maximum(np.maximum(a[..., 0], a[..., 1]), a[..., 2])


def choose(mesh: Mesh, material: Material, lights, viewer: Viewer | None, tolerance: float = DEFAULT_TOLERANCE,
           normals_method: str = "BLENDER", options: ShadeOptions | None = None,
           texels: int | None = None, target: str = "TEXTURE", faces=None) -> AutoChoice:
    """Pick a method per face (see the module docstring). ``texels``: the number
    of texels or pixels the result will have (None for vertex colours, where
    PHONG is not possible and the choice is FLAT or GOURAUD); ``target``:
    ``TEXTURE`` or ``RENDER``, whose cost sets the gate; ``faces`` ``(f,)
    bool`` or None: estimate only these faces (a render: those that face the
    camera, :func:`facing_faces`), the others take PHONG, which is exact, at
    no estimate (the gate then counts texels per estimated triangle)."""
    import time

    t0 = time.perf_counter()
    tolerance = float(tolerance)
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"the tolerance must be a positive number, got {tolerance!r}")
    material.validate()
    n_faces = mesh.n_faces
    half_width = highlight_half_width(material)
    tc, tri_faces = mesh.tri_corners, mesh.tri_faces
    picked = None if faces is None else np.take(np.asarray(faces, dtype=bool), tri_faces)
    n_tris = len(tc) if picked is None else int(np.count_nonzero(picked))
    peaks = len(lights) if material.ks > 0 and viewer is not None else 0
    level = 4 if texels is None else estimate_level(n_tris, texels, target, peaks)
    if picked is not None and (texels is None or (n_tris and level)):      # estimated: gather those only
        pick = np.flatnonzero(picked)
        tc, tri_faces = tc[pick], tri_faces[pick]
    if texels is not None and (not n_tris or not level):
        method = np.full(n_faces, PHONG, dtype=np.int8)
        inf = np.full(n_faces, np.inf)
        report = AutoReport(
            tolerance, n_faces, {"FLAT": 0, "GOURAUD": 0, "PHONG": n_faces},
            highlight_half_width_deg=math.degrees(half_width), object_method="PHONG",
            reason=(f"the triangles cover {texels / max(n_tris, 1):.1f} texels each on average ({texels} in all): "
                    f"estimating per face would cost more than {ESTIMATE_BUDGET:.0%} of the Phong result, more "
                    "than Auto could save, so Phong everywhere"),
            reasons={"PHONG": "estimation would cost more than Auto could save"})
        report.seconds = time.perf_counter() - t0
        return AutoChoice(method, inf, inf, report, None, None, None)
    world = pipelines.world_geometry(mesh, normals_method)
    options = pipelines._with_origin(options, world.origin)
    face_colors = pipelines.shade_flat(mesh, material, lights, viewer, options, world)
    corner_colors = pipelines.shade_gouraud(mesh, material, lights, viewer, normals_method, options, world)
    cpos = world.positions[mesh.corner_verts]
    cnrm = world.corner_normals
    cn = cnrm[tc]  # (t, 3, 3): corner, xyz
    spread = _normal_spread(cn)
    samples = lattice(level)

    # Fixed samples plus, per light, the highlight's peak where it lies inside.
    # Structure of arrays throughout: (3, s, t), one contiguous row per
    # coordinate and sample, so every operation runs along the triangles.
    peak_b, peak_ok = _highlight_peaks(cpos[tc].mean(axis=1), cn, lights, viewer, material)
    bary = np.broadcast_to(samples.T[:, :, None], (3, len(samples), n_tris))
    if peak_b is not None:
        bary = np.concatenate([bary, np.transpose(peak_b, (2, 1, 0))], axis=1)
    s = bary.shape[1]
    dt = options.dtype
    pts = _interp_rows(cpos - options.origin, tc, bary).reshape(3, -1).astype(dt)
    nrm = _interp_rows(cnrm, tc, bary).reshape(3, -1).astype(dt)
    _, _, zero = normalize_rows(nrm, dt, MIN_NORMAL_LENGTH)
    nvalid = np.broadcast_to(world.corner_valid[tc].all(axis=1), (s, n_tris)).reshape(-1).copy()
    if zero is not None:
        nvalid &= ~zero
    phong = shade_rows(pts, nrm, nvalid, material, lights, viewer, options).reshape(3, s, n_tris)
    gour = _interp_rows(corner_colors.astype(np.float64), tc, bary)
    use = np.ones((s, n_tris), dtype=bool)
    if peak_ok is not None:
        use[len(samples):] = peak_ok.T
    g_err = np.where(use, _max_rows(np.abs(phong - gour)), 0.0).max(axis=0)
    tri_flat = face_colors[tri_faces].astype(np.float64).T[:, None, :]  # (3, 1, t)
    f_err = np.where(use, _max_rows(np.abs(phong - tri_flat)), 0.0).max(axis=0)
    corner_dev = _max3(_max3(np.abs(corner_colors[tc].astype(np.float64) - tri_flat[:, 0].T[:, None, :])))
    f_err = np.maximum(f_err, corner_dev)

    flat_error = np.zeros(n_faces)
    gouraud_error = np.zeros(n_faces)
    if faces is not None:                 # faces not estimated: PHONG
        flat_error[~np.asarray(faces, dtype=bool)] = np.inf
        gouraud_error[~np.asarray(faces, dtype=bool)] = np.inf
    np.maximum.at(flat_error, tri_faces, SAFETY * f_err)
    np.maximum.at(gouraud_error, tri_faces, SAFETY * g_err)
    face_peak = np.zeros(n_faces, dtype=bool)
    if peak_ok is not None:
        np.logical_or.at(face_peak, tri_faces, peak_ok.any(axis=1))

    method = np.full(n_faces, PHONG, dtype=np.int8)
    method[gouraud_error <= tolerance] = GOURAUD
    method[flat_error <= tolerance] = FLAT
    over = 0
    if texels is None:  # vertex colours: Phong is not possible
        over = int(np.count_nonzero(method == PHONG))
        method[method == PHONG] = GOURAUD
    report = _report(tolerance, method, flat_error, gouraud_error, face_peak, spread, mesh, half_width, texels)
    if over:
        report.over_tolerance = over
        report.reasons["GOURAUD"] += (
            f"; but {over} of these faces would need Phong (Gouraud estimated off by up to "
            f"{float(gouraud_error[method == GOURAUD].max()):.3g} > {tolerance:g}), which vertex colours "
            "cannot store: use the texture target to stay within the tolerance")
    report.sample_level = level
    report.seconds = time.perf_counter() - t0
    return AutoChoice(method, flat_error, gouraud_error, report, face_colors, corner_colors, world)


def _normal_spread(cn: np.ndarray) -> np.ndarray:
    """``(t,)`` the largest angle between two corner normals of each triangle."""
    if not len(cn):
        return np.zeros(0)
    d = np.minimum.reduce([np.einsum("ij,ij->i", cn[:, a], cn[:, b]) for a, b in ((0, 1), (1, 2), (2, 0))])
    return np.arccos(np.clip(d, -1.0, 1.0))


def _highlight_peaks(centroids, cn, lights, viewer, material):
    """Barycentric peaks ``(t, n_lights, 3)`` and ``inside (t, n_lights)``, or (None, None)."""
    if material.ks <= 0 or viewer is None or not lights:
        return None, None
    if viewer.kind == "PERSPECTIVE":
        v, _ = normalize(viewer.position - centroids)
    else:
        v = np.broadcast_to(viewer.direction, centroids.shape)
    # Columns of M are the corner normals: M w = h by Cramer's rule, with the
    # cofactors (cross products of the corner normals) computed once.
    n0, n1, n2 = cn[:, 0], cn[:, 1], cn[:, 2]
    c12, c20, c01 = np.cross(n1, n2), np.cross(n2, n0), np.cross(n0, n1)
    det = np.einsum("ij,ij->i", n0, c12)
    solvable = np.abs(det) > 1e-12
    inv_det = 1.0 / np.where(solvable, det, 1.0)
    peaks, inside = [], []
    for light in lights:
        if light.kind == "SUN":
            l = np.broadcast_to(-light.axis, centroids.shape)
        else:
            l, _ = normalize(light.position - centroids)
        h, hv = normalize(l + v)
        w = np.stack([np.einsum("ij,ij->i", h, c) for c in (c12, c20, c01)], axis=1) * inv_det[:, None]
        w[~solvable] = h[~solvable]                  # not used (not ok below); finite
        total = w.sum(axis=1)
        ok = solvable & hv & (total > 0)
        b = w / np.where(ok, total, 1.0)[:, None]
        # H is taken at each triangle's centroid, so a peak near an edge can
        # fall just outside both neighbours: accept slightly outside, clamped.
        ok &= np.all(b >= -PEAK_SLACK, axis=1)
        b = np.clip(b, 0.0, None)
        b /= np.maximum(b.sum(axis=1, keepdims=True), 1e-300)
        peaks.append(np.where(ok[:, None], b, 1 / 3))
        inside.append(ok)
    return np.stack(peaks, axis=1), np.stack(inside, axis=1)


def _report(tol, method, f_err, g_err, face_peak, spread, mesh, half_width, texels) -> AutoReport:
    counts = {name: int(np.sum(method == i)) for i, name in enumerate(METHODS)}
    max_est = {}
    for i, (name, err) in enumerate((("FLAT", f_err), ("GOURAUD", g_err), ("PHONG", np.zeros_like(f_err)))):
        sel = method == i
        max_est[name] = float(err[sel].max()) if sel.any() else 0.0
    median_spread = float(np.degrees(np.median(spread))) if len(spread) else 0.0
    hw = math.degrees(half_width)
    reasons = {}
    if counts["FLAT"]:
        reasons["FLAT"] = f"the lighting varies by at most {max_est['FLAT']:.3g} across these faces"
    if counts["GOURAUD"]:
        reasons["GOURAUD"] = (f"linear interpolation of the corners is within {max_est['GOURAUD']:.3g}: "
                              f"the light changes slowly (highlight half-width {hw:.1f} deg, faces' normal "
                              f"spread {median_spread:.1f} deg median)")
    n_peak_phong = int(np.sum(face_peak & (method == PHONG)))
    if counts["PHONG"]:
        reasons["PHONG"] = (f"Gouraud would be off by up to {float(g_err[method == PHONG].max()):.3g} > {tol:g}: "
                            f"the highlight (half-width {hw:.1f} deg) is narrow against these faces; "
                            f"its peak lies inside {n_peak_phong} of them")
    used = [name for name in METHODS if counts[name]]
    object_method = used[0] if len(used) == 1 else "MIXED"
    if object_method == "FLAT":
        reason = "the lighting is near-constant on every face: flat is enough"
    elif object_method == "GOURAUD":
        reason = "the highlight is wide compared with the faces: Gouraud is enough everywhere"
    elif object_method == "PHONG":
        reason = "the highlight is narrow compared with every face: Phong everywhere"
    else:
        reason = "; ".join(f"{name.lower()} where {reasons[name]}" for name in used)
    report = AutoReport(tol, len(method), counts, max_estimate=max_est, highlight_half_width_deg=hw,
                        median_normal_spread_deg=median_spread, peak_faces=int(face_peak.sum()),
                        object_method=object_method, reason=reason, reasons=reasons)
    return report


def _screen_triangles(mesh: Mesh, camera):
    """``(signed, ok)``: each triangle's signed screen area ``(t,) float64``
    (> 0: counter-clockwise on screen) and ``ok (t,) bool``, finite and
    wholly in front of the camera. Coordinates are gathered one row at a
    time (structure of arrays), several times faster than a gather of
    ``(t, 3, 3)`` points."""
    screen = np.ascontiguousarray(camera.project(mesh.world_positions()).T)     # (3, v): px, py, depth
    corner = np.take(mesh.corner_verts, mesh.tri_corners)                      # (t, 3) vertex per corner
    x, y, z = (np.take(row, corner) for row in screen)                         # (t, 3) each
    with np.errstate(invalid="ignore", over="ignore"):
        signed = 0.5 * ((x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (y[:, 1] - y[:, 0]) * (x[:, 2] - x[:, 0]))
        ok = np.isfinite(signed) & (np.minimum(np.minimum(z[:, 0], z[:, 1]), z[:, 2]) >= camera.clip_start)
    return signed, ok


def facing_faces(mesh: Mesh, camera) -> np.ndarray:
    """``(f,) bool``: the faces of which some triangle faces ``camera`` (a
    :class:`lib_shading.camera.Camera`) and lies wholly in front of it, the
    ones a render shows from the front. Auto estimates only these for a
    render; a face seen from behind is shaded with its normals flipped,
    which the estimate (made with the front normals) does not model, so it
    takes Phong."""
    if not mesh.n_triangles:
        return np.zeros(mesh.n_faces, dtype=bool)
    signed, ok = _screen_triangles(mesh, camera)
    ok &= signed * mesh.handedness > 0
    out = np.zeros(mesh.n_faces, dtype=bool)
    out[mesh.tri_faces[ok]] = True
    return out


def expected_texels(mesh: Mesh, resolution: int) -> int:
    """About how many texels a ``resolution``-square bake of ``mesh`` covers:
    the UV area of its triangles (inside [0, 1]^2 at most) times N^2. Auto's
    estimate for a texture uses it before the bake (0 without a UV map)."""
    if mesh.uv is None or not mesh.n_triangles:
        return 0
    corners = np.ascontiguousarray(mesh.tri_corners.T)                       # (3, t): one row per corner
    u, v = (np.take(np.ascontiguousarray(mesh.uv[:, c]), corners) for c in range(2))
    with np.errstate(invalid="ignore", over="ignore"):
        twice = np.abs((u[1] - u[0]) * (v[2] - v[0]) - (v[1] - v[0]) * (u[2] - u[0]))
    area = 0.5 * float(np.sum(twice[np.isfinite(twice)]))
    return int(round(min(area, 1.0) * int(resolution) ** 2))


def expected_pixels(mesh: Mesh, camera) -> int:
    """About how many pixels a render through ``camera`` (a
    :class:`lib_shading.camera.Camera`) gives ``mesh``: the screen area of
    its triangles that lie wholly in front of the camera, those of one
    facing only (the larger of the two sums: a closed surface shows about
    half of its triangles, an open one seen from behind shows its back
    faces), at most the frame. Auto's estimate for a render, made before the
    render (overlaps and the frame's edge are not subtracted)."""
    if not mesh.n_triangles:
        return 0
    signed, ok = _screen_triangles(mesh, camera)
    signed = signed[ok]
    total = max(float(signed[signed > 0].sum()), float(-signed[signed < 0].sum()))
    return int(round(min(total, float(camera.width * camera.height))))


def shade_auto_corners(mesh: Mesh, material: Material, lights, viewer: Viewer | None,
                       tolerance: float = DEFAULT_TOLERANCE, normals_method: str = "BLENDER",
                       options: ShadeOptions | None = None):
    """Auto for vertex colours (FLAT or GOURAUD per face): ``((c, 3) float32, AutoChoice)``."""
    choice = choose(mesh, material, lights, viewer, tolerance, normals_method, options, texels=None)
    flat_corner = choice.face_colors[mesh.corner_faces()]
    is_flat = (choice.face_method == FLAT)[mesh.corner_faces()]
    rgb = np.where(is_flat[:, None], flat_corner, choice.corner_colors).astype(np.float32)
    return rgb, choice
