"""Mesh container and face geometry: the lecture's cross-product normal.

Conventions
-----------
A mesh is stored the way Blender stores it (structure of arrays):

- ``positions``    ``(v, 3) float``    vertex positions (object space)
- ``corner_verts`` ``(c,) int32``      vertex index of each face corner (loop)
- ``face_starts``  ``(f,) int32``      first corner of each face
- ``face_sizes``   ``(f,) int32``      number of corners of each face
- ``tri_corners``  ``(t, 3) int32``    corner indices of each triangle of the
  triangulation (Blender's ``loop_triangles``)
- ``tri_faces``    ``(t,) int32``      face of each triangle

The index arrays are :data:`INDEX` (int32, as Blender keeps them: a mesh
has fewer than 2**31 corners), so a mesh read from Blender is not copied
into wider ones (at 8M triangles that would be 300 MB more). Arithmetic on
indices that may pass 2**31 (edge keys, say) widens them first.

Optional per-corner data:

- ``corner_normals`` ``(c, 3) float``  given corner normals (Blender's own)
- ``uv``             ``(c, 2) float64``  the active render UV map

The positions and the given normals (``corner_normals``,
``vertex_normals``) keep the float32 Blender reads them in, not copied into
float64 (at 8M triangles, 190 MB and 0.2 s less); other dtypes become
float64. Whatever computes with them does so in float64 (converting, as
:func:`transform_points` and :func:`face_geometry` do), so the values are
the same either way.

Nothing here raises or returns NaN for degenerate input: a face with no
well-defined normal is flagged in a validity mask instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .tolerances import DEGENERATE_AREA_REL

#: The dtype of a mesh's index arrays (see the module docstring).
INDEX = np.int32


@dataclass
class Mesh:
    """A polygon mesh in Blender's layout (see the module docstring)."""

    positions: np.ndarray
    corner_verts: np.ndarray
    face_starts: np.ndarray
    face_sizes: np.ndarray
    tri_corners: np.ndarray = None
    tri_faces: np.ndarray = None
    corner_normals: np.ndarray = None
    uv: np.ndarray = None
    matrix_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    #: Blender's own normals given per vertex instead of per corner
    #: (``Mesh.normals_domain == 'POINT'``): ``(v, 3) float``. When set, the
    #: BLENDER normal of a corner is the normal of its vertex.
    vertex_normals: np.ndarray = None
    #: Skip the triangulation (the vertex-colour target needs none).
    defer_triangles: bool = False
    #: Lazy faces: with ``face_starts = face_sizes = None``, a callable that
    #: returns ``(face_starts, face_sizes)`` on first use, and ``face_count``,
    #: the number of faces (every face has at least 3 corners, as in
    #: Blender). Reading a large mesh's faces costs more than shading it when
    #: nothing needs them (Gouraud with Blender's per-vertex normals).
    faces_loader: object = None
    face_count: int = None
    #: Blender's edges, when given: ``corner_edges (c,) int32`` the edge that
    #: runs from each corner's vertex to the next corner's (``.corner_edge``),
    #: and their count ``edge_count`` (or ``edge_verts (e, 2) int32``, their
    #: two vertices each, ``.edge_verts``, which sets it). The render's
    #: closed-surface test then needs no sort of the edges.
    corner_edges: np.ndarray = None
    edge_verts: np.ndarray = None
    edge_count: int = None

    def __post_init__(self):
        self.positions = _float(self.positions).reshape(-1, 3)
        self.corner_verts = np.asarray(self.corner_verts, dtype=INDEX).ravel()
        if self.face_starts is None and self.faces_loader is not None:
            # Unset, so that the first access goes to __getattr__, which loads them.
            del self.face_starts, self.face_sizes
            self.face_count = int(self.face_count)
        else:
            self._set_faces(self.face_starts, self.face_sizes)
        self.matrix_world = np.asarray(self.matrix_world, dtype=np.float64).reshape(4, 4)
        if self.tri_corners is None:
            if not self.defer_triangles:
                tc, tf = fan_triangulation(self.face_starts, self.face_sizes)
                self.tri_corners, self.tri_faces = tc.astype(INDEX), tf.astype(INDEX)
        else:
            self.tri_corners = np.asarray(self.tri_corners, dtype=INDEX).reshape(-1, 3)
            self.tri_faces = np.asarray(self.tri_faces, dtype=INDEX).ravel()
        if self.corner_normals is not None:
            self.corner_normals = _float(self.corner_normals).reshape(-1, 3)
        if self.uv is not None:
            self.uv = np.asarray(self.uv, dtype=np.float64).reshape(-1, 2)
        if self.vertex_normals is not None:
            self.vertex_normals = _float(self.vertex_normals).reshape(-1, 3)
        if self.edge_verts is not None:
            self.edge_verts = np.asarray(self.edge_verts, dtype=INDEX).reshape(-1, 2)
            self.edge_count = len(self.edge_verts)
        if self.corner_edges is not None and self.edge_count is not None:
            self.corner_edges = np.asarray(self.corner_edges, dtype=INDEX).ravel()
            self.edge_count = int(self.edge_count)
        else:
            self.corner_edges = self.edge_verts = self.edge_count = None

    def _set_faces(self, face_starts, face_sizes) -> None:
        self.face_starts = np.asarray(face_starts, dtype=INDEX).ravel()
        self.face_sizes = np.asarray(face_sizes, dtype=INDEX).ravel()
        self.faces_loader = None
        self.face_count = len(self.face_starts)

    def __getattr__(self, name):
        # Called only for attributes not set: the lazy face arrays.
        loader = self.__dict__.get("faces_loader")
        if name in ("face_starts", "face_sizes") and loader is not None:
            self._set_faces(*loader())
            return self.__dict__[name]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def faces_loaded(self) -> bool:
        return "face_starts" in self.__dict__

    @classmethod
    def from_faces(cls, positions, faces, **kwargs) -> "Mesh":
        """Build from a list of faces, each a sequence of vertex indices."""
        sizes = np.array([len(f) for f in faces], dtype=np.int64)
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64) if len(sizes) else np.zeros(0, np.int64)
        corner_verts = np.array([i for f in faces for i in f], dtype=np.int64)
        return cls(positions, corner_verts, starts, sizes, **kwargs)

    @property
    def n_vertices(self) -> int:
        return len(self.positions)

    @property
    def n_corners(self) -> int:
        return len(self.corner_verts)

    @property
    def n_faces(self) -> int:
        return self.face_count

    @property
    def n_triangles(self) -> int:
        if self.tri_corners is not None:
            return len(self.tri_corners)
        if not self.faces_loaded:
            return max(self.n_corners - 2 * self.face_count, 0)  # faces of 3 or more corners
        return int(np.maximum(self.face_sizes - 2, 0).sum())

    def corner_faces(self) -> np.ndarray:
        """``(c,) int64``: the face of each corner."""
        return corner_faces(self.face_starts, self.face_sizes, self.n_corners)

    def world_positions(self) -> np.ndarray:
        """``(v, 3) float64``: positions transformed by ``matrix_world``."""
        return transform_points(self.positions, self.matrix_world)

    @property
    def handedness(self) -> float:
        """-1.0 where ``matrix_world`` mirrors (a negative determinant), else
        1.0 (a singular or non-finite one included): the sign that turns the
        winding's normal into the world's front."""
        det = np.linalg.det(np.asarray(self.matrix_world, dtype=np.float64)[:3, :3])
        return -1.0 if np.isfinite(det) and det < 0 else 1.0


def _float(values) -> np.ndarray:
    """``values`` as a float32 or float64 array: float32 kept as it is (no
    copy), anything else as float64."""
    values = np.asarray(values)
    return values if values.dtype == np.float32 else np.asarray(values, dtype=np.float64)


def transform_points(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """Apply a 4x4 affine matrix. ``(n, 3) float`` -> ``(n, 3) float64``.
    Non-finite points stay non-finite (no floating-point warning)."""
    m = np.asarray(matrix, dtype=np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        if np.array_equal(m[:3, :3], np.eye(3)):  # identity or a pure translation
            out = np.asarray(points, dtype=np.float64)
            if np.any(m[:3, 3]):
                return out + m[:3, 3]
            return out.copy() if out is points or out.base is not None else out   # a new array, never a view
        return apply_matrix3(points, m[:3, :3]) + m[:3, 3]


def apply_matrix3(vectors: np.ndarray, m3: np.ndarray) -> np.ndarray:
    """``vectors (n, 3) float`` times the 3x3 matrix ``m3``: ``(n, 3) float64``.

    einsum rather than ``@``: for a 3x3 matrix the BLAS call of ``@`` is
    several times slower and erratic (thread start-up) on large n.
    """
    return np.einsum("ij,kj->ik", np.asarray(vectors, dtype=np.float64), np.asarray(m3, dtype=np.float64))


def affine_rows(points: np.ndarray, m3: np.ndarray, translation, dtype=np.float32,
                work_dtype=np.float64) -> np.ndarray:
    """``m3 @ p + translation`` for every row ``p`` of ``points (n, 3) float``,
    as stacked rows ``(3, n)`` of ``dtype`` (the lighting kernel's layout).

    The arithmetic is in ``work_dtype``: float64 for positions, so that a
    large translation (the working origin subtracted from coordinates far
    from zero) cancels before anything is rounded to ``dtype``; float32 is
    enough for directions. Each output row is three multiply-adds on
    contiguous columns, several times faster than a float64 matrix product
    followed by a transpose; the identity ``m3`` is only the translation.
    """
    m3 = np.asarray(m3, dtype=np.float64)
    tr = np.asarray(translation, dtype=np.float64).reshape(3)
    points = np.asarray(points).reshape(-1, 3)
    wt = work_dtype
    with np.errstate(invalid="ignore", over="ignore"):
        cols = np.array(points.T, dtype=wt, order="C")             # (3, n), a copy, in one pass
        if np.array_equal(m3, np.eye(3)):
            rows = cols
        else:
            rows = np.empty_like(cols)
            for i in range(3):
                row = rows[i]
                np.multiply(cols[0], wt(m3[i, 0]), out=row)
                row += cols[1] * wt(m3[i, 1])
                row += cols[2] * wt(m3[i, 2])
        for i in range(3):
            if tr[i]:
                rows[i] += wt(tr[i])
        return rows if rows.dtype == dtype else rows.astype(dtype)


def corner_faces(face_starts: np.ndarray, face_sizes: np.ndarray, n_corners: int) -> np.ndarray:
    """``(c,) int64``: the face index of each corner (corners that belong to no
    face, which Blender never produces, get -1)."""
    out = np.full(n_corners, -1, dtype=np.int64)
    f_idx = np.repeat(np.arange(len(face_starts), dtype=np.int64), face_sizes)
    c_idx = np.repeat(face_starts, face_sizes) + _local_corner_index(face_sizes)
    out[c_idx] = f_idx
    return out


def _local_corner_index(face_sizes: np.ndarray) -> np.ndarray:
    """``(sum(face_sizes),) int64``: 0, 1, ... n-1 within each face, concatenated."""
    total = int(face_sizes.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    offsets = np.concatenate([[0], np.cumsum(face_sizes)[:-1]])
    return np.arange(total, dtype=np.int64) - np.repeat(offsets, face_sizes)


def fan_triangulation(face_starts: np.ndarray, face_sizes: np.ndarray):
    """Triangulate every face as a fan from its first corner.

    Returns ``(tri_corners (t, 3) int64, tri_faces (t,) int64)``. Used where no
    Blender triangulation is given; convex faces only are triangulated well.
    """
    face_starts = np.asarray(face_starts, dtype=np.int64)
    face_sizes = np.asarray(face_sizes, dtype=np.int64)
    n_tris = np.maximum(face_sizes - 2, 0)
    tri_faces = np.repeat(np.arange(len(face_starts), dtype=np.int64), n_tris)
    k = _local_corner_index(n_tris) + 1
    first = face_starts[tri_faces]
    tri_corners = np.stack([first, first + k, first + k + 1], axis=1)
    return tri_corners.reshape(-1, 3), tri_faces


def triangle_cross(p1: np.ndarray, p2: np.ndarray, p3: np.ndarray) -> np.ndarray:
    """The lecture's normal of triangles (p1, p2, p3): the cross product of
    the edges p2 - p1 and p3 - p1, written out component by component.

    ``(n, 3) float`` each -> ``(n, 3) float64``, unnormalised (length = 2 * area).
    Non-finite input (or overflow) gives non-finite rows, silently; callers
    flag those faces invalid.
    """
    with np.errstate(invalid="ignore", over="ignore"):
        p1 = np.asarray(p1, dtype=np.float64)
        a = np.asarray(p2, dtype=np.float64) - p1
        b = np.asarray(p3, dtype=np.float64) - p1
        xn = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
        yn = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
        zn = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return np.stack([xn, yn, zn], axis=-1)


@dataclass
class FaceGeometry:
    """Per-face results of :func:`face_geometry`.

    - ``area_vectors`` ``(f, 3) float64``: sum of the cross products of the
      face's fan triangles (Newell's vector): direction = normal, length = 2 * area.
    - ``normals``      ``(f, 3) float64``: unit normals; zero where invalid.
    - ``valid``        ``(f,) bool``: False for degenerate faces.
    - ``centers``      ``(f, 3) float64``: mean of the face's vertex positions.
    """

    area_vectors: np.ndarray
    normals: np.ndarray
    valid: np.ndarray
    centers: np.ndarray


def face_geometry(positions: np.ndarray, mesh: Mesh) -> FaceGeometry:
    """Face normals by the lecture's cross product (n-gons through the sum of
    their fan triangles, which equals Newell's method), with the degeneracy
    rule of spec 4, and face centres.

    ``positions`` ``(v, 3) float`` are the vertex positions to use (object or
    world space).
    """
    positions = np.asarray(positions, dtype=np.float64)
    n_faces = mesh.n_faces
    sizes = mesh.face_sizes
    starts = mesh.face_starts
    cv = mesh.corner_verts

    # Fan triangles (first corner, k, k + 1) of every face.
    fan_corners, fan_faces = fan_triangulation(starts, sizes)
    p = positions[cv[fan_corners]] if len(fan_corners) else np.zeros((0, 3, 3))
    cross = triangle_cross(p[:, 0], p[:, 1], p[:, 2]) if len(fan_corners) else np.zeros((0, 3))
    area_vectors = np.stack(
        [np.bincount(fan_faces, weights=cross[:, i], minlength=n_faces) for i in range(3)], axis=1
    ) if n_faces else np.zeros((0, 3))

    # Mean edge length of each face.
    local = _local_corner_index(sizes)
    c_idx = np.repeat(starts, sizes) + local
    nxt = np.repeat(starts, sizes) + (local + 1) % np.maximum(np.repeat(sizes, sizes), 1)
    f_of_c = np.repeat(np.arange(n_faces), sizes)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        edge_len = np.linalg.norm(positions[cv[nxt]] - positions[cv[c_idx]], axis=1) if len(c_idx) else np.zeros(0)
        mean_edge = np.bincount(f_of_c, weights=edge_len, minlength=n_faces) / np.maximum(sizes, 1)
        length = np.linalg.norm(area_vectors, axis=1)
        area = 0.5 * length
        valid = (
            (sizes >= 3)
            & np.isfinite(length)
            & np.isfinite(mean_edge)
            & (mean_edge > 0)
            & (area > DEGENERATE_AREA_REL * mean_edge * mean_edge)
        )
        normals = np.where(valid[:, None], area_vectors / np.where(valid, length, 1.0)[:, None], 0.0)
        centers = np.stack(
            [np.bincount(f_of_c, weights=positions[cv[c_idx], i], minlength=n_faces) for i in range(3)], axis=1
        ) / np.maximum(sizes, 1)[:, None] if n_faces else np.zeros((0, 3))
    area_vectors = np.where(np.isfinite(area_vectors), area_vectors, 0.0)
    return FaceGeometry(area_vectors, normals, valid, centers)
