"""A shade's memory: estimated before it starts (lib_shading.memory), within
its tolerance of the measured peak, and refused where the estimate exceeds
what the machine has free, changing nothing."""

import json
import os

import pytest

import bpy
from conftest import ROOT, error_lines, run_blender
import scenes

PROBE = os.path.join(ROOT, "blender_tests", "memory_probe.py")
MB = 1 << 20


def probe(segments, rings, target, mode, size, supersample=1):
    """One shade in a child process: its estimate and the peak RSS it added (memory_probe.py)."""
    proc = run_blender("-b", "--python-exit-code", "1", "--python", PROBE, "--",
                       segments, rings, target, mode, size, supersample)
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


# Three sizes per target, from 90k to 2M triangles; the texture and render sizes vary with them.
SIZES = [
    ("VERTEX_COLORS", "GOURAUD", [(640, 321, 0, 1), (1000, 501, 0, 1), (1400, 701, 0, 1)]),
    ("TEXTURE", "PHONG", [(300, 151, 4096, 1), (700, 351, 2048, 1), (1100, 551, 1024, 1)]),
    ("RENDER", "PHONG", [(300, 151, 1920, 2), (700, 351, 1280, 1), (1100, 551, 1920, 1)]),
]


@pytest.mark.parametrize("target, mode, sizes", SIZES, ids=[s[0].lower() for s in SIZES])
def test_estimate_is_within_its_tolerance_of_the_measured_peak(extension, target, mode, sizes):
    from importlib import import_module

    memory = import_module("bl_ext.user_default.shading_lab.lib_shading.memory")
    for segments, rings, size, ss in sizes:
        r = probe(segments, rings, target, mode, size, ss)
        ratio = r["estimate"] / r["added"]
        print(f"{target} {mode} {r['triangles']} triangles, size {size}, {ss}x{ss}: estimate "
              f"{r['estimate'] / MB:.0f} MB, measured {r['added'] / MB:.0f} MB over a baseline of "
              f"{r['baseline'] / MB:.0f} MB ({ratio:.2f})")
        assert r["added"] > 50 * MB                      # large enough that the estimate is what is measured
        assert abs(ratio - 1) <= memory.TOLERANCE, r


@pytest.fixture
def limited(monkeypatch):
    """A forced limit of 100 kB available (below any shade's estimate), in this process and its children."""
    monkeypatch.setenv("SHADING_LAB_MEMORY_AVAILABLE", "100K")
    return {"SHADING_LAB_MEMORY_AVAILABLE": "100K"}


def _state():
    me = bpy.data.objects["Sphere"].data
    return (sorted(me.attributes.keys()), sorted(i.name for i in bpy.data.images),
            sorted(m.name for m in bpy.data.meshes), sorted(o.name for o in bpy.data.objects))


@pytest.mark.parametrize("target, mode", [("VERTEX_COLORS", "GOURAUD"), ("TEXTURE", "PHONG"), ("RENDER", "PHONG")])
def test_the_operator_refuses_a_shade_over_the_limit_and_changes_nothing(empty_scene, limited, target, mode):
    scenes.sphere_scene()
    s = empty_scene.shading_lab
    s.target, s.mode = target, mode
    before = _state()
    with pytest.raises(RuntimeError, match=r"needs about .* but 0.1 MB is available.*Decimate"):
        bpy.ops.shading_lab.shade()
    assert _state() == before
    assert "No Memory Limit" in s.last_error
    s.ignore_memory_limit = True                          # the user knows better: it shades
    assert bpy.ops.shading_lab.shade() == {"FINISHED"}
    assert _state() != before


def test_python_shade_is_refused_the_same_way(extension, empty_scene, limited):
    sphere = scenes.sphere_scene()
    shade = __import__(extension.__name__ + ".addon.shade", fromlist=["shade"])
    params = empty_scene.shading_lab.to_params().with_overrides(target="RENDER", mode="PHONG")
    with pytest.raises(Exception, match="needs about") as err:
        shade.shade_object(bpy.context, sphere, params)
    assert type(err.value).__name__ == "MemoryLimitError"
    assert "ShadingLab Render" not in bpy.data.images


def test_the_command_line_refuses_and_writes_nothing(empty_scene, tmp_path, limited):
    scenes.sphere_scene()
    r = empty_scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = 64, 32, 100
    scene_file = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(scene_file), copy=True)
    data = scene_file.read_bytes()
    out = tmp_path / "out"
    out.mkdir()
    writes = ["--output", out / "r.exr", "--report", out / "REPORT.json", "--save", out / "out.blend"]
    proc = run_blender("--command", "shading_lab", "shade", scene_file, "--target", "render", "--mode", "phong",
                       *writes, env=limited)
    assert proc.returncode == 1
    line, = error_lines(proc.stderr)
    assert "a 64x32 render of" in line and "needs about" in line and "0.1 MB is available" in line, line
    assert "resolution" in line and "supersampling" in line and "Decimate" in line, line
    assert os.listdir(out) == [] and scene_file.read_bytes() == data
    proc = run_blender("--command", "shading_lab", "shade", scene_file, "--target", "render", "--mode", "phong",
                       *writes, "--ignore-memory-limit", env=limited)
    assert proc.returncode == 0, proc.stderr
    report = json.loads((out / "REPORT.json").read_text())
    assert report["memory"]["available"] == 100 << 10 and report["memory"]["estimate"] > 100 << 10
    assert sorted(os.listdir(out)) == ["REPORT.json", "out.blend", "r.exr"]


def test_a_live_rebuild_counts_its_kept_buffer_and_frees_the_old_one_first(extension, empty_scene, monkeypatch):
    from importlib import import_module

    live = import_module(extension.__name__ + ".addon.live")
    relight = import_module(extension.__name__ + ".addon.relight")
    shade = import_module(extension.__name__ + ".addon.shade")
    memory = import_module(extension.__name__ + ".lib_shading.memory")
    live.cancel()
    live.free()
    obj = scenes.sphere_scene(segments=12, rings=6)
    s = empty_scene.shading_lab
    s.target, s.mode = "RENDER", "PHONG"
    r = empty_scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = 40, 30, 100
    live.cancel()
    try:
        assert relight.live_shade(bpy.context, obj, s.to_params())[1] == "rebuild"
        assert relight.kept_bytes() > 0
        r.resolution_x = 44                                  # a rebuild: the kept samples no longer fit
        params = s.to_params()
        plain = shade.estimate_memory(bpy.context, obj, params).total
        params.extra["keep"] = print
        kept = shade.estimate_memory(bpy.context, obj, params)
        assert kept.total > plain and kept.parts["kept for relighting"] > 0
        monkeypatch.setenv(memory.ENV_AVAILABLE, str((plain + kept.total) // 2))
        with pytest.raises(memory.MemoryLimitError):
            relight.live_shade(bpy.context, obj, s.to_params())
        assert relight.kept_bytes() == 0                     # freed before the new estimate was checked
        shade.shade_object(bpy.context, obj, s.to_params())  # the same shade keeping nothing fits
    finally:
        live.cancel()
        live.free()
