"""`make demo`'s script (examples/demo.py), run as the Makefile runs it: through the `blender` stand-in
with the installed extension. It must leave the scene, the report and the comparison sheet."""

import json
import os

import numpy as np

from conftest import ROOT, run_blender


def test_demo_writes_the_blend_the_report_and_the_sheet(extension, tmp_path):
    import importlib

    images = importlib.import_module(f"{extension.__name__}.addon.images")
    out = tmp_path / "out"
    # A small comparison size keeps the test short; `make demo` uses compare's default.
    proc = run_blender("-b", "--python-exit-code", "1", "--python", os.path.join(ROOT, "examples", "demo.py"),
                       "--", out, "--size", "96x54")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert (out / "demo.blend").is_file()
    report = json.loads((out / "demo-report.json").read_text())
    assert report["compare"]["size"] == [96, 54] and len(report["runs"]) == 4
    sheet = out / "demo-sheet.png"
    assert sheet.is_file() and str(sheet) in proc.stdout
    cmp = json.loads((out / "demo-compare" / "compare.json").read_text())
    assert set(cmp["modes"]) == {"FLAT", "GOURAUD", "PHONG"}
    assert all(set(engines) == {"cycles"} for engines in cmp["modes"].values())
    px = images.read_rgba(str(sheet))
    assert [px.shape[1], px.shape[0]] == cmp["sheet_layout"]["size"]
    assert len(cmp["sheet_layout"]["tiles"]) == 9
    # The sheet is the comparison's own, and it is not blank: the tiles show the two objects.
    np.testing.assert_array_equal(px, images.read_rgba(str(out / "demo-compare" / "sheet.png")))
    x, y, w, h = cmp["sheet_layout"]["tiles"]["2,0"]
    tile = px[::-1][y:y + h, x:x + w, :3]
    assert tile.max() - tile.min() > 0.3
    assert any("demo.blend" in t["text"] for t in cmp["sheet_layout"]["texts"])


def test_demo_scene_has_its_three_materials(extension, tmp_path):
    """The floor's image texture and Suzanne's colour are in the scene the demo saves, and PHONG
    with them still matches Cycles."""
    out = tmp_path / "out"
    proc = run_blender("-b", "--python-exit-code", "1", "--python", os.path.join(ROOT, "examples", "demo.py"),
                       "--", out, "--size", "128x72")
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    cmp = json.loads((out / "demo-compare" / "compare.json").read_text())
    phong = cmp["modes"]["PHONG"]["cycles"]
    assert phong["fraction_over"] <= 0.01, phong
    script = tmp_path / "check.py"
    script.write_text("import bpy\n"
                      "f = bpy.data.objects['Floor'].active_material.shading_lab\n"
                      "s = bpy.data.objects['Suzanne'].active_material.shading_lab\n"
                      "assert f.base_color_from == 'IMAGE' and not f.use_scene_settings\n"
                      "assert not s.use_scene_settings and bpy.data.images['Checker'].packed_file\n")
    proc = run_blender("-b", out / "demo.blend", "--python-exit-code", "1", "--python", script)
    assert proc.returncode == 0, proc.stdout[-1000:] + proc.stderr[-1000:]
