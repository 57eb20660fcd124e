"""Ray-cast visibility through Blender: the CLI's ``--visibility rays`` and the
scene setting, on the render tests' Blender scenes, against the rasterized
render of the same scene (the same image but for shared-edge ties)."""

import json

import numpy as np
import pytest

import bpy
from conftest import error_lines, run_blender
import scenes
from test_render_compare import _size, _suzanne_scene, mods  # noqa: F401  (fixture)


def _render(mods, visibility, supersample=2, mode="PHONG"):
    params = bpy.context.scene.shading_lab.to_params().with_overrides(
        target="RENDER", mode=mode, supersample=supersample, visibility=visibility).validate()
    res, camera, *_ = mods.render.render_arrays(bpy.context, params)
    return res, camera


def _agree(a, b):
    """Share of pixels whose colour differs by more than float32 interpolation can."""
    d = np.abs(a - b).max(axis=2)
    return float(np.mean(d > 5e-5))


@pytest.mark.parametrize("build", ["sphere", "suzanne"])
@pytest.mark.parametrize("mode", ["PHONG", "GOURAUD", "FLAT"])
def test_ray_cast_render_is_the_rasterized_one(mods, empty_scene, build, mode):
    scenes.sphere_scene() if build == "sphere" else _suzanne_scene()
    _size(empty_scene, 64, 48)
    raster, camera = _render(mods, "RASTER", mode=mode)
    rays, _ = _render(mods, "RAYS", mode=mode)
    assert rays.rays == 64 * 48 * 4 and raster.rays == 0
    assert raster.pixels > 500
    share = _agree(raster.rgba, rays.rgba)
    print(f"{build} {mode}: {100 * share:.3f} % of pixels differ")
    assert share <= 0.005                   # shared-edge ties only (each worth 1/4 of a pixel here)


def test_cli_visibility_rays_writes_the_render_and_reports_its_rays(mods, empty_scene, tmp_path):
    scenes.sphere_scene()
    _size(empty_scene, 40, 30)
    scene_file = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(scene_file), copy=True)
    exr, report = tmp_path / "r.exr", tmp_path / "REPORT.json"
    proc = run_blender("--command", "shading_lab", "shade", scene_file, "--target", "render", "--mode", "phong",
                       "--visibility", "rays", "--supersample", "2", "--output", exr, "--report", report)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(report.read_text())
    assert data["settings"]["visibility"] == "RAYS"
    assert data["rays"] == {"eye": 40 * 30 * 4}
    got = mods.images.read_rgba(str(exr))
    raster, _ = _render(mods, "RASTER")
    assert _agree(got, raster.rgba) <= 0.005
    proc = run_blender("--command", "shading_lab", "shade", scene_file, "--target", "render",
                       "--visibility", "scanline", "--output", tmp_path / "x.exr")
    assert proc.returncode == 1
    lines = error_lines(proc.stderr)
    assert len(lines) == 1 and "raster" in lines[0] and "rays" in lines[0], proc.stderr
    assert not (tmp_path / "x.exr").exists()


def test_scene_setting_is_used_and_rasterized_by_default(mods, empty_scene):
    scenes.sphere_scene()
    _size(empty_scene, 32, 24)
    s = empty_scene.shading_lab
    assert s.visibility == "RASTER"
    s.visibility = "RAYS"
    params = s.to_params().with_overrides(target="RENDER", mode="PHONG").validate()
    res, *_ = mods.render.render_arrays(bpy.context, params)
    assert res.rays == 32 * 24 * params.supersample ** 2
