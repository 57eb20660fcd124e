"""Small mesh builders for the lib_shading tests (bpy-free).

Every builder returns a :class:`lib_shading.geometry.Mesh` whose faces are
wound counter-clockwise seen from outside (outward normals), checked here
with ``np.cross`` so that the builders do not lean on the library under test.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest

# The tests import ``lib_shading`` as a package from the repository root.
_ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if _ROOT not in sys.path:
    sys.path.insert(0, _ROOT)

from lib_shading.geometry import Mesh  # noqa: E402
from corpus import affine, rotation  # noqa: E402,F401  (one definition, shared with the corpus)


def _orient_outward(positions, faces, center=(0.0, 0.0, 0.0)):
    """Reverse any face whose Newell normal points towards ``center``."""
    pos = np.asarray(positions, dtype=np.float64)
    c = np.asarray(center, dtype=np.float64)
    out = []
    for f in faces:
        p = pos[list(f)]
        n = np.zeros(3)
        for i in range(len(f)):
            n += np.cross(p[i], p[(i + 1) % len(f)])
        out.append(list(f) if np.dot(n, p.mean(axis=0) - c) > 0 else list(f)[::-1])
    return out


def make_cube(half=1.0, center=(0.0, 0.0, 0.0), matrix_world=None) -> Mesh:
    """An axis-aligned cube of half-size ``half``: 8 vertices, 6 quads.

    Vertex ``i`` has coordinates ``(±half)`` with bit 0 -> x, bit 1 -> y,
    bit 2 -> z (set bit = +half)."""
    c = np.asarray(center, dtype=np.float64)
    pos = np.array([[(1 if i & 1 else -1), (1 if i & 2 else -1), (1 if i & 4 else -1)]
                    for i in range(8)], dtype=np.float64) * half + c
    faces = [
        [0, 2, 6, 4],  # -x
        [1, 3, 7, 5],  # +x
        [0, 1, 5, 4],  # -y
        [2, 3, 7, 6],  # +y
        [0, 1, 3, 2],  # -z
        [4, 5, 7, 6],  # +z
    ]
    faces = _orient_outward(pos, faces, c)
    kwargs = {} if matrix_world is None else {"matrix_world": matrix_world}
    return Mesh.from_faces(pos, faces, **kwargs)


def make_icosphere(subdivisions=3, radius=1.0) -> Mesh:
    """An icosphere: the icosahedron, each triangle split in four (at its edge
    midpoints) ``subdivisions`` times, every new vertex projected to the
    sphere. Vectorised, so that fine levels (7: 163842 vertices) build fast."""
    t = (1.0 + math.sqrt(5.0)) / 2.0
    verts = np.array([(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0),
                      (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
                      (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)], dtype=np.float64)
    verts /= np.linalg.norm(verts, axis=1, keepdims=True)
    faces = np.array([(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11),
                      (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
                      (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
                      (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)], dtype=np.int64)
    for _ in range(subdivisions):
        a, b, c = faces[:, 0], faces[:, 1], faces[:, 2]
        edges = np.concatenate([np.stack([a, b], 1), np.stack([b, c], 1), np.stack([c, a], 1)])
        lo, hi = edges.min(axis=1), edges.max(axis=1)
        uniq, inverse = np.unique(lo * len(verts) + hi, return_inverse=True)
        mid = verts[uniq // len(verts)] + verts[uniq % len(verts)]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = len(verts) + inverse.ravel().reshape(3, -1)  # midpoints of ab, bc, ca
        ab, bc, ca = m[0], m[1], m[2]
        verts = np.concatenate([verts, mid])
        faces = np.concatenate([np.stack(f, 1) for f in
                                ((a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca))])
    # Wind every triangle outward (checked with np.cross, not with the library).
    p = verts[faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    inward = np.einsum("ij,ij->i", n, p.mean(axis=1)) < 0
    faces[inward] = faces[inward][:, ::-1]
    return Mesh(verts * radius, faces.ravel(), np.arange(len(faces)) * 3, np.full(len(faces), 3))


def make_uv_sphere(segments=32, rings=16, radius=1.0) -> Mesh:
    """A UV sphere: two pole vertices, ``rings - 1`` rings of ``segments``
    vertices, triangles at the poles and quads elsewhere."""
    pos = [(0.0, 0.0, radius)]
    for r in range(1, rings):
        theta = math.pi * r / rings
        for s in range(segments):
            phi = 2.0 * math.pi * s / segments
            pos.append((radius * math.sin(theta) * math.cos(phi),
                        radius * math.sin(theta) * math.sin(phi),
                        radius * math.cos(theta)))
    pos.append((0.0, 0.0, -radius))
    pos = np.array(pos)
    south = len(pos) - 1

    def ring(r, s):
        return 1 + (r - 1) * segments + (s % segments)

    faces = [(0, ring(1, s), ring(1, s + 1)) for s in range(segments)]
    for r in range(1, rings - 1):
        for s in range(segments):
            faces.append((ring(r, s), ring(r + 1, s), ring(r + 1, s + 1), ring(r, s + 1)))
    faces += [(south, ring(rings - 1, s + 1), ring(rings - 1, s)) for s in range(segments)]
    return Mesh.from_faces(pos, _orient_outward(pos, faces))


@pytest.fixture
def cube():
    return make_cube()


@pytest.fixture(scope="session")
def icosphere():
    """Level 7 (163842 vertices): fine enough that every smooth vertex-normal
    method is within 1e-3 of the radial direction (the error is O(edge length),
    about halving per level, because the subdivided rings are not symmetric)."""
    return make_icosphere(7)


@pytest.fixture(scope="session")
def uv_sphere():
    return make_uv_sphere(32, 16)
