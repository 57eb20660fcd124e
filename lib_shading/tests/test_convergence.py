"""Convergence of the bake against the analytic truth: Phong on a finely
tessellated sphere converges toward zero error, and the measured orders in
h = 1 / segments lie in sane bands (flat about 1, Phong about 2)."""

import numpy as np
import pytest

from lib_shading import bake
from lib_shading.evaluation import analytic, metrics, sweep

SEGMENTS = (16, 32, 64, 128, 256)
RES = 512


def _baked(sc, mode, res):
    """``(rgb (k, 3), covered (N, N) bool)``: the margin-free bake at its covered texels."""
    image = bake.bake_texture(sc.mesh, mode, sc.material, sc.lights, sc.viewer, resolution=res, margin=0).image
    covered = image[..., 3] == 1.0
    return image[covered][:, :3], covered


@pytest.fixture(scope="module")
def sphere_errors():
    out = {m: [] for m in ("FLAT", "GOURAUD", "PHONG")}
    truth = None
    for seg in SEGMENTS:
        sc = analytic.make_scene("sphere", seg)
        if truth is None:
            truth = sc.truth_texture(RES)
        for m in out:
            rgb, covered = _baked(sc, m, RES)
            out[m].append(metrics.all_metrics(rgb, truth[covered]))
    return out


def test_phong_converges_toward_zero(sphere_errors):
    rmse = [e["rmse"] for e in sphere_errors["PHONG"]]
    mx = [e["max"] for e in sphere_errors["PHONG"]]
    assert all(b < a for a, b in zip(rmse, rmse[1:])), rmse
    assert all(b < a for a, b in zip(mx[1:], mx[2:])), mx
    assert rmse[-1] < 1e-4 and rmse[-1] < rmse[0] / 100


def test_measured_orders(sphere_errors):
    fits = {m: sweep.fit_order(SEGMENTS, [e["rmse"] for e in errs]) for m, errs in sphere_errors.items()}
    assert 0.8 <= fits["FLAT"]["order"] <= 1.2, fits["FLAT"]
    assert 1.7 <= fits["PHONG"]["order"] <= 2.3, fits["PHONG"]
    assert fits["PHONG"]["r2"] > 0.99
    # Gouraud sits in between before its asymptotic order 2 (the sharp highlight).
    assert 0.8 <= fits["GOURAUD"]["order"] <= 2.3, fits["GOURAUD"]


def test_phong_is_exact_on_the_plane_and_every_mode_on_the_cube():
    for name, modes in (("plane", ("PHONG",)), ("cube", ("FLAT", "GOURAUD", "PHONG"))):
        sc = analytic.make_scene(name, 16)
        full_truth = sc.truth_texture(256)
        for m in modes:
            rgb, covered = _baked(sc, m, 256)
            truth = full_truth[covered]
            assert np.all(np.isfinite(truth))
            assert metrics.max_error(rgb, truth) < 1e-5, (name, m)


def test_fit_order_recovers_a_known_slope():
    seg = np.array([32, 64, 128, 256])
    fit = sweep.fit_order(seg, 3.0 * (1.0 / seg) ** 1.5)
    assert fit["order"] == pytest.approx(1.5) and fit["constant"] == pytest.approx(3.0) and fit["r2"] == pytest.approx(1.0)
