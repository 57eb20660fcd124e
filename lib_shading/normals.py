"""Vertex and corner normals (spec 4).

Methods:

- ``MEAN``:  the lecture's mean of the unit normals of the faces around a vertex.
- ``AREA``:  the sum of the unnormalised cross products (area weighted).
- ``ANGLE``: unit face normals weighted by the corner angle.
- ``BLENDER``: pass-through of given corner normals (Blender's own).

Fallbacks for a zero vertex normal (opposite faces cancel): the area-weighted
normal, then the normal of the vertex's first non-degenerate face. A vertex
with no valid face is flagged invalid (it gets the ambient term only).
"""

from __future__ import annotations

import numpy as np

from .geometry import FaceGeometry, Mesh, _local_corner_index, apply_matrix3
from .tolerances import MIN_NORMAL_LENGTH, ZERO_NORMAL_REL

METHODS = ("BLENDER", "MEAN", "AREA", "ANGLE")


def _accumulate(index: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Sum rows of ``values (k, 3)`` into ``(n, 3) float64`` bins by ``index (k,)``."""
    if len(index) == 0:
        return np.zeros((n, 3))
    return np.stack([np.bincount(index, weights=values[:, i], minlength=n) for i in range(3)], axis=1)


def normalize(vectors: np.ndarray, eps: float = MIN_NORMAL_LENGTH, in_place: bool = False):
    """Unit vectors and a validity mask.

    ``(n, 3) float`` -> ``((n, 3) float64, (n,) bool)``; invalid rows (zero,
    NaN or Inf) are returned as zero vectors. ``in_place``: a float64
    ``vectors`` is overwritten with the result (the same values, no new
    ``(n, 3)`` array); any other is converted, and the result written over
    the conversion.
    """
    v = np.asarray(vectors, dtype=np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        length = np.sqrt(np.einsum("...i,...i->...", v, v))
        valid = np.isfinite(length) & (length > eps)
        inv = np.zeros(length.shape)
        np.divide(1.0, length, out=inv, where=valid)
        converted = v is not vectors and v.base is None                  # a new array: ours to overwrite
        out = np.multiply(v, inv[..., None], out=v if in_place or converted else None)
        if not valid.all():
            out[~valid] = 0.0  # NaN * 0 stays NaN: clear invalid rows outright
    return out, valid


def corner_angles(positions: np.ndarray, mesh: Mesh) -> np.ndarray:
    """``(c,) float64``: the interior angle at every corner, in radians
    (0 where an adjacent edge has zero length)."""
    sizes, starts, cv = mesh.face_sizes, mesh.face_starts, mesh.corner_verts
    local = _local_corner_index(sizes)
    base = np.repeat(starts, sizes)
    n = np.maximum(np.repeat(sizes, sizes), 1)
    c = base + local
    nxt = base + (local + 1) % n
    prv = base + (local - 1) % n
    positions = np.asarray(positions, dtype=np.float64)       # a float32 mesh's too: the differences in float64
    p = positions[cv[c]]
    with np.errstate(invalid="ignore", over="ignore"):
        a, va = normalize(positions[cv[nxt]] - p)
        b, vb = normalize(positions[cv[prv]] - p)
    # atan2(|a x b|, a.b), not arccos(a.b): arccos is ill-conditioned near 0
    # and pi (arccos(1 - 1 ulp) = 2e-8), which made a zero angle depend on
    # rounding, so the ANGLE normal would change under a rotation.
    ang = np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.einsum("ij,ij->i", a, b))
    ang = np.where(va & vb, ang, 0.0)
    out = np.zeros(mesh.n_corners)
    out[c] = ang
    return out


def _first_valid_face_normal(mesh: Mesh, faces: FaceGeometry) -> tuple[np.ndarray, np.ndarray]:
    """For each vertex, the unit normal of the first non-degenerate face (in
    corner order) that uses it. ``((v, 3) float64, (v,) bool)``."""
    n_v = mesh.n_vertices
    cf = mesh.corner_faces()
    ok = (cf >= 0)
    ok[ok] = faces.valid[cf[ok]]
    corners = np.nonzero(ok)[0]
    verts = mesh.corner_verts[corners]
    # np.unique returns the first occurrence of each vertex in corner order.
    uniq, first = np.unique(verts, return_index=True)
    out = np.zeros((n_v, 3))
    has = np.zeros(n_v, dtype=bool)
    out[uniq] = faces.normals[cf[corners[first]]]
    has[uniq] = True
    return out, has


def vertex_normals(positions: np.ndarray, mesh: Mesh, method: str, faces: FaceGeometry):
    """Vertex normals by ``method`` in ``MEAN``, ``AREA``, ``ANGLE``.

    ``positions (v, 3) float`` (object space), ``faces`` from
    :func:`lib_shading.geometry.face_geometry` on the same positions.
    Returns ``(normals (v, 3) float64 unit, valid (v,) bool)``.
    """
    method = method.upper()
    if method not in ("MEAN", "AREA", "ANGLE"):
        raise ValueError(f"unknown vertex normal method {method!r}; use MEAN, AREA or ANGLE")
    n_v = mesh.n_vertices
    cf = mesh.corner_faces()
    good = cf >= 0
    good[good] = faces.valid[cf[good]]
    cv = mesh.corner_verts[good]
    fidx = cf[good]

    area_terms = faces.area_vectors[fidx]
    area_sum = _accumulate(cv, area_terms, n_v)
    area_mag = np.bincount(cv, weights=np.linalg.norm(area_terms, axis=1), minlength=n_v) if len(cv) else np.zeros(n_v)

    if method == "AREA":
        summed, magnitude = area_sum, area_mag
    else:
        weights = np.ones(len(cv)) if method == "MEAN" else corner_angles(positions, mesh)[good]
        terms = faces.normals[fidx] * weights[:, None]
        summed = _accumulate(cv, terms, n_v)
        magnitude = np.bincount(cv, weights=weights, minlength=n_v) if len(cv) else np.zeros(n_v)

    def nonzero(vec, mag):
        return np.linalg.norm(vec, axis=1) > ZERO_NORMAL_REL * np.maximum(mag, MIN_NORMAL_LENGTH)

    out, valid = normalize(summed)
    valid &= nonzero(summed, magnitude)

    # Fallback 1: the area-weighted normal.
    need = ~valid
    if need.any():
        a_n, a_ok = normalize(area_sum)
        a_ok &= nonzero(area_sum, area_mag)
        use = need & a_ok
        out[use] = a_n[use]
        valid |= use
    # Fallback 2: the first non-degenerate face's normal.
    need = ~valid
    if need.any():
        f_n, f_ok = _first_valid_face_normal(mesh, faces)
        use = need & f_ok
        out[use] = f_n[use]
        valid |= use
    out[~valid] = 0.0
    return out, valid


def corner_normals(positions: np.ndarray, mesh: Mesh, method: str, faces: FaceGeometry):
    """Corner normals in object space for any ``method`` in :data:`METHODS`.

    ``BLENDER`` passes ``mesh.corner_normals`` through (renormalised; a zero or
    non-finite one falls back to its face's normal). The others use the
    vertex normal of each corner's vertex.
    Returns ``(normals (c, 3) float64, valid (c,) bool)``.
    """
    method = method.upper()
    if method == "BLENDER":
        if mesh.corner_normals is None and mesh.vertex_normals is None:
            raise ValueError("BLENDER normals need the mesh's corner (or vertex) normals")
        given = mesh.corner_normals if mesh.corner_normals is not None else mesh.vertex_normals[mesh.corner_verts]
        out, valid = normalize(given)
        need = ~valid
        if need.any():
            if faces is None:  # computed only when a fallback is needed
                from .geometry import face_geometry

                faces = face_geometry(positions, mesh)
            cf = mesh.corner_faces()
            has_face = need & (cf >= 0)
            fix = np.zeros_like(need)
            fix[has_face] = faces.valid[cf[has_face]]
            out[fix] = faces.normals[cf[fix]]
            valid |= fix
        return out, valid
    vn, vvalid = vertex_normals(positions, mesh, method, faces)
    return vn[mesh.corner_verts], vvalid[mesh.corner_verts]


def normal_matrix(matrix_world: np.ndarray):
    """The inverse transpose of the 3x3 part of ``matrix_world (4, 4)``.

    Returns ``((3, 3) float64, ok bool)``; ``ok`` is False for a singular
    matrix (for example a zero scale) or a non-finite one, in which case
    normals are undefined.
    """
    m3 = np.asarray(matrix_world, dtype=np.float64)[:3, :3]
    if not np.all(np.isfinite(m3)):
        return np.zeros((3, 3)), False
    det = np.linalg.det(m3)
    scale = max(np.abs(m3).max(), MIN_NORMAL_LENGTH)
    if not np.isfinite(det) or abs(det) <= 1e-30 * scale**3:
        return np.zeros((3, 3)), False
    return np.linalg.inv(m3).T, True


def transform_normals(normals: np.ndarray, matrix_world: np.ndarray, valid: np.ndarray | None = None,
                      in_place: bool = False):
    """Object-space normals ``(n, 3)`` to world space by the inverse transpose
    of the 3x3 part of ``matrix_world``, renormalised (spec 4). ``in_place``:
    ``normals`` (float64) may be overwritten with the result.

    Returns ``((n, 3) float64, (n,) bool)``.
    """
    nm, ok = normal_matrix(matrix_world)
    same = np.array_equal(nm, np.eye(3))  # no rotation or scale: only renormalise
    out, v = normalize(normals if same else apply_matrix3(normals, nm), in_place=in_place or not same)
    if valid is not None:
        v &= valid
    if not ok:
        v[:] = False
    out[~v] = 0.0
    return out, v
