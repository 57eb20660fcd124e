"""The command line of spec 8, through the `blender` stand-in."""

import os

import numpy as np
import pytest

import bpy
from conftest import error_lines, read_attribute, read_json, run_blender
import reference
import scenes

REPORT_FIELDS = {"object", "mode", "target", "vertices", "triangles", "pixels", "seconds", "warnings",
                 "blender_version"}


@pytest.fixture
def scene_file(empty_scene, tmp_path):
    """A .blend with a sphere (active), two lights, a camera, and an empty."""
    scenes.sphere_scene()
    bpy.data.objects.new("Empty", None)
    empty_scene.collection.objects.link(bpy.data.objects["Empty"])
    path = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return path


def test_shade_writes_report_and_saved_scene(scene_file, tmp_path):
    report, saved = tmp_path / "REPORT.json", tmp_path / "out.blend"
    proc = run_blender("--command", "shading_lab", "shade", scene_file, "--mode", "gouraud",
                       "--kd", "0.6", "--base-color", "0.9,0.5,0.3", "--specular", "blinn",
                       "--report", report, "--save", saved)
    assert proc.returncode == 0, proc.stderr
    data = read_json(report)
    assert REPORT_FIELDS <= set(data)
    assert data["object"] == "Sphere" and data["mode"] == "GOURAUD" and data["target"] == "VERTEX_COLORS"
    assert data["vertices"] == 32 * 15 + 2 and data["triangles"] == 32 * 14 * 2 + 64
    assert data["pixels"] == 0
    assert {"read", "shade", "write", "total"} <= set(data["seconds"])
    assert data["blender_version"] == bpy.app.version_string
    # The saved scene holds the result, equal to the independent evaluation
    # with the command line's coefficients.
    bpy.ops.wm.open_mainfile(filepath=str(saved))
    scene = bpy.context.scene
    s = scene.shading_lab
    s.kd, s.base_color, s.specular_model = 0.6, (0.9, 0.5, 0.3), "BLINN"
    sphere = scene.objects["Sphere"]
    want = np.array([list(c) for c in reference.corner_reference(sphere, scene, s)])
    np.testing.assert_allclose(read_attribute(sphere.data)[:, :3], want, atol=1e-4)


def _assert_fails(proc, tmp_path, pattern):
    assert proc.returncode == 1, (proc.returncode, proc.stdout, proc.stderr)
    lines = error_lines(proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert pattern in lines[0], lines[0]
    assert "Traceback" not in proc.stderr
    assert not [p for p in os.listdir(tmp_path) if p.startswith(("REPORT", "out", ".shading_lab"))]


@pytest.mark.parametrize("args, pattern", [
    (["--object", "Nope"], "no object named 'Nope'"),
    (["--object", "Empty"], "not a mesh"),
    (["--mode", "phong"], "cannot be stored in vertex colours"),
    (["--kd", "-0.1"], "Kd must lie in [0, 1]"),
    (["--shininess", "20000"], "shininess must lie in [0, 10000]"),
    (["--mode", "shiny"], "choose from flat, gouraud, phong"),
    (["--base-color", "1,2"], "expected three numbers"),
])
def test_bad_input_fails_with_one_line_and_no_output(scene_file, tmp_path, args, pattern):
    proc = run_blender("--command", "shading_lab", "shade", scene_file, *args,
                       "--report", tmp_path / "REPORT.json", "--save", tmp_path / "out.blend")
    _assert_fails(proc, tmp_path, pattern)


def test_missing_blend(tmp_path):
    proc = run_blender("--command", "shading_lab", "shade", tmp_path / "missing.blend",
                       "--report", tmp_path / "REPORT.json")
    _assert_fails(proc, tmp_path, "no such file")


def test_ks_without_camera(empty_scene, tmp_path):
    scenes.add_uv_sphere()
    scenes.add_light("POINT", location=(2, 2, 2))
    path = tmp_path / "nocam.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    proc = run_blender("--command", "shading_lab", "shade", path, "--ks", "0.5",
                       "--report", tmp_path / "REPORT.json")
    _assert_fails(proc, tmp_path, "add a camera")
    ok = run_blender("--command", "shading_lab", "shade", path, "--ks", "0", "--report", tmp_path / "r.json")
    assert ok.returncode == 0, ok.stderr


def test_python_script_mode(scene_file, tmp_path):
    """`blender -b FILE --python SCRIPT -- ARGS` runs the operator with no UI context."""
    script = tmp_path / "job.py"
    script.write_text(
        "import sys, bpy\n"
        "args = sys.argv[sys.argv.index('--') + 1:]\n"
        "assert bpy.ops.shading_lab.shade(mode=args[0].upper()) == {'FINISHED'}\n"
        "bpy.ops.wm.save_as_mainfile(filepath=args[1], copy=True)\n"
    )
    out = tmp_path / "job_out.blend"
    proc = run_blender("-b", scene_file, "--python-exit-code", "1", "--python", script, "--", "flat", out)
    assert proc.returncode == 0, proc.stderr
    assert out.exists()


def _listing_and_modes(folder):
    return {p: os.stat(os.path.join(folder, p)).st_mode & 0o777 for p in sorted(os.listdir(folder))}


@pytest.mark.parametrize("umask", [0o022, 0o077])
def test_written_files_get_the_umask_mode_and_nothing_else_is_left(empty_scene, tmp_path, umask):
    """--output, --report and --save each leave exactly their file, with the mode a plain open()
    gives (0666 minus the umask, set in the child process), and no hidden temporary or backup."""
    scenes.sphere_scene()
    r = empty_scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = 24, 16, 100
    scene_file = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(scene_file), copy=True)
    want = 0o666 & ~umask
    for option, name, extra in (("--output", "render.png", ["--target", "render", "--mode", "phong"]),
                                ("--report", "REPORT.json", []),
                                ("--save", "out.blend", [])):
        out = tmp_path / option[2:]
        out.mkdir()
        proc = run_blender("--command", "shading_lab", "shade", scene_file, *extra, option, out / name,
                           umask=umask)
        assert proc.returncode == 0, proc.stderr
        assert _listing_and_modes(out) == {name: want}, option
    # Saving over an existing file (Blender would back it up as out.blend1): still the one file,
    # and it keeps the mode it had, as open() over an existing file does.
    os.chmod(tmp_path / "save" / "out.blend", 0o640)
    proc = run_blender("--command", "shading_lab", "shade", scene_file, "--save", tmp_path / "save" / "out.blend",
                       umask=umask)
    assert proc.returncode == 0, proc.stderr
    assert _listing_and_modes(tmp_path / "save") == {"out.blend": 0o640}


def test_compare_folder_holds_its_files_only_with_the_umask_mode(empty_scene, tmp_path):
    scenes.sphere_scene()
    scene_file = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(scene_file), copy=True)
    out = tmp_path / "cmp"
    proc = run_blender("--command", "shading_lab", "compare", scene_file, "--engines", "cycles", "--samples", "1",
                       "--supersample", "1", "--modes", "flat", "--size", "16x12", "--output", out, umask=0o027)
    assert proc.returncode == 0, proc.stderr
    names = ["compare.json", "cycles_flat.exr", "diff_cycles_flat.png", "ours_flat.exr", "sheet.png"]
    assert _listing_and_modes(out) == {n: 0o640 for n in names}
