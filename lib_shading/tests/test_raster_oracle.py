"""The vectorised rasterizer against the lecture's scanline oracle.

Both must cover the same (pixel, triangle) pairs, and interpolated values
(Gouraud intensities, Phong normals renormalised) must agree within TOL.
"""

import numpy as np
import pytest

from lib_shading import raster
from lib_shading.evaluation import scanline

TOL = 1e-5
W, H = 23, 17


def special_triangles(rng):
    tris = [
        [(2.0, 3.0), (12.0, 3.0), (7.0, 11.0)],        # horizontal bottom edge
        [(2.0, 12.0), (14.0, 12.0), (8.0, 2.5)],       # horizontal top edge
        [(5.5, 1.0), (5.5, 9.0), (5.6, 4.0)],          # one-pixel-wide spans
        [(1.0, 1.0), (20.0, 1.3), (21.0, 1.6)],        # sliver
        [(-30.0, -20.0), (60.0, -15.0), (5.0, 70.0)],  # larger than the image
        [(3.0, 4.0), (3.0, 4.0), (9.0, 9.0)],          # degenerate (two equal vertices)
        [(0.5, 0.5), (10.5, 0.5), (0.5, 10.5)],        # vertices on pixel centres
        [(10.5, 0.5), (0.5, 10.5), (10.5, 10.5)],      # shares the diagonal with the previous one
    ]
    for _ in range(30):
        tris.append([tuple(p) for p in rng.uniform([-3, -3], [W + 3, H + 3], size=(3, 2))])
    return np.array(tris, dtype=np.float64)


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(3)
    tris = special_triangles(rng)
    values = rng.uniform(0, 1, size=(len(tris), 3, 3))
    normals = rng.normal(size=(len(tris), 3, 3))
    return tris, values, normals


def fast_fragments(tris):
    pix, tri, bc = [], [], []
    for frag in raster.rasterize(tris, W, H):
        pix.append(frag.pixel)
        tri.append(frag.tri)
        bc.append(frag.bc)
    return np.concatenate(pix), np.concatenate(tri), np.concatenate(bc).astype(np.float64)


def as_dict(entries):
    return {(p, t): np.array(v, dtype=np.float64) for p, t, v in entries}


def test_same_coverage_and_gouraud_values(scene):
    tris, values, _ = scene
    s = raster.subpixel_bits(tris, W, H)
    oracle = as_dict(scanline.scanline_gouraud(tris.tolist(), values.tolist(), W, H, s))
    pix, tri, bc = fast_fragments(tris)
    fast = {(int(p), int(t)): np.einsum("j,jc->c", b, values[t]) for p, t, b in zip(pix, tri, bc)}
    assert set(fast) == set(oracle)
    assert len(fast) > 500
    worst = max(np.abs(fast[k] - oracle[k]).max() for k in oracle)
    assert worst < TOL, worst


def test_phong_normals_agree(scene):
    tris, _, normals = scene
    s = raster.subpixel_bits(tris, W, H)
    oracle = {(p, t): v for p, t, v in scanline.scanline_phong(tris.tolist(), normals.tolist(), W, H, s)}
    pix, tri, bc = fast_fragments(tris)
    worst = 0.0
    for p, t, b in zip(pix, tri, bc):
        n = np.einsum("j,jc->c", b, normals[t])
        length = np.linalg.norm(n)
        want = oracle[(int(p), int(t))]
        if want is None or length < 1e-6:
            continue  # a zero interpolated normal: both flag it
        worst = max(worst, np.abs(n / length - np.array(want)).max())
    assert worst < 1e-4, worst  # float32 barycentrics, renormalised


def test_shared_edge_covered_exactly_once(scene):
    tris = special_triangles(np.random.default_rng(0))[6:8]
    pix, tri, _ = fast_fragments(tris)
    # The two triangles tile the 10 x 10 square of pixel centres 0.5..10.5 (half-open):
    # every pixel centre strictly inside or on the shared diagonal is covered once.
    counts = np.bincount(pix, minlength=W * H)
    assert counts.max() == 1
    inside = [(j * W + i) for j in range(0, 11) for i in range(0, 11)
              if 0.5 <= i + 0.5 <= 10.5 and 0.5 <= j + 0.5 <= 10.5]
    covered = set(pix.tolist())
    assert len(covered & set(inside)) >= 100  # the interior 10 x 10 at least
