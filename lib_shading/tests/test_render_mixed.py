"""lib_shading.render with mode MIXED (Auto): each face in its own
method; a sample gets what the render in its face's method gives (to REORDERED_SUM_RTOL)."""

import numpy as np
import pytest

from lib_shading.evaluation import analytic, sweep
from lib_shading.lighting import ShadingError
from lib_shading.render import MIXED, MODES, RenderSettings, SceneObject, render
from lib_shading.tolerances import REORDERED_SUM_RTOL


def _render(sc, mode, face_modes=None, size=64, supersample=1):
    cam = sweep.render_camera(sc, size)
    obj = SceneObject(sc.mesh, "sphere", face_modes=face_modes)
    return render([obj], cam, sc.material, sc.lights, None, RenderSettings(mode, supersample=supersample))


@pytest.mark.parametrize("code", [0, 1, 2])
def test_one_method_everywhere_is_that_mode(code):
    sc = analytic.make_scene("sphere", 12)
    fixed = _render(sc, MODES[code], supersample=2)
    mixed = _render(sc, MIXED, np.full(sc.mesh.n_faces, code), supersample=2)
    # Coverage is exact; colours are BLAS sums over other blocks of samples.
    np.testing.assert_array_equal(mixed.rgba[..., 3], fixed.rgba[..., 3])
    np.testing.assert_allclose(mixed.rgba, fixed.rgba, rtol=REORDERED_SUM_RTOL, atol=0)


def test_a_random_mix_takes_every_pixel_from_one_of_the_three_methods():
    sc = analytic.make_scene("sphere", 12)
    modes = np.random.default_rng(5).integers(0, 3, sc.mesh.n_faces)
    images = np.stack([_render(sc, m).rgba for m in MODES])
    mixed = _render(sc, MIXED, modes).rgba
    hit = mixed[..., 3] > 0
    same = np.all(np.isclose(images, mixed[None], rtol=REORDERED_SUM_RTOL, atol=0), axis=-1)   # (3, h, w)
    assert same[:, hit].any(axis=0).all()
    # Every method shows up, and not one image alone gives the mix.
    only = same[:, hit] & (same[:, hit].sum(axis=0) == 1)
    assert only.any(axis=1).all()


def test_mixed_without_face_modes_is_an_error():
    sc = analytic.make_scene("sphere", 8)
    with pytest.raises(ShadingError, match="needs face_modes"):
        _render(sc, MIXED)
    with pytest.raises(ShadingError, match="needs face_modes"):
        _render(sc, MIXED, np.full(sc.mesh.n_faces, 3))


def test_a_depth_tie_goes_to_the_earlier_object_whatever_the_methods():
    # Two copies of one surface, the first in PHONG and GOURAUD face by face,
    # the second in FLAT: every sample ties in depth, and the first object
    # wins each, though the render rasterizes a band's triangles grouped by
    # method (FLAT first, then GOURAUD, then PHONG).
    sc = analytic.make_scene("sphere", 12)
    cam = sweep.render_camera(sc, 64)
    modes = np.where(np.arange(sc.mesh.n_faces) % 3 == 0, 1, 2)
    first = SceneObject(sc.mesh, "first", face_modes=modes)
    second = SceneObject(sc.mesh, "second", face_modes=np.zeros(sc.mesh.n_faces, int))
    settings = RenderSettings(MIXED, supersample=2)
    both = render([first, second], cam, sc.material, sc.lights, None, settings)
    alone = render([SceneObject(sc.mesh, "alone", face_modes=modes)], cam, sc.material, sc.lights, None, settings)
    np.testing.assert_array_equal(both.rgba[..., 3], alone.rgba[..., 3])
    np.testing.assert_allclose(both.rgba, alone.rgba, rtol=REORDERED_SUM_RTOL, atol=0)
    flat = render([SceneObject(sc.mesh, "flat")], cam, sc.material, sc.lights, None, RenderSettings("FLAT", supersample=2))
    assert not np.allclose(flat.rgba, alone.rgba, rtol=0.01, atol=0.01)


def test_progress_runs_to_one_and_a_false_cancels(monkeypatch):
    from lib_shading import render as render_mod

    monkeypatch.setattr(render_mod, "BAND_SAMPLES", 1 << 12)            # a few bands at 96 x 96
    sc = analytic.make_scene("sphere", 12)
    cam = sweep.render_camera(sc, 96)
    for threads in (1, 2):
        seen = []
        render([SceneObject(sc.mesh, "s")], cam, sc.material, sc.lights, progress=seen.append, threads=threads)
        # One call per band on one thread; on two, per batch of finished bands (and every 0.1 s).
        assert len(seen) >= (3 if threads == 1 else 1) and seen[-1] == 1.0
        assert all(b >= a for a, b in zip(seen, seen[1:]))
        calls = []

        def cancel(fraction):
            calls.append(fraction)
            return fraction < 0.2

        with pytest.raises(ShadingError, match="the render was cancelled"):
            render([SceneObject(sc.mesh, "s")], cam, sc.material, sc.lights, progress=cancel, threads=threads)
        assert calls[-1] >= 0.2
