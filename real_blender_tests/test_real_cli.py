"""The README's command lines on the real Blender program, checked as the
stand-in's tests check them (blender_tests/test_cli.py, test_texture.py,
test_render_compare.py, test_bench.py)."""

import csv
import json
import os

import pytest

from conftest import error_lines, run_real, run_script, script_json

REPORT_FIELDS = {"object", "mode", "target", "vertices", "triangles", "pixels", "seconds", "warnings",
                 "blender_version"}


def test_the_program_is_blender_5_2_on_python_3_14(real_blender):
    assert real_blender.startswith("Blender 5.2"), real_blender
    proc = run_real("-b", "--factory-startup", "--python-expr",
                    "import sys, numpy; print('PY', sys.version_info[:2], numpy.__version__)", check=True)
    assert "PY (3, 14)" in proc.stdout, proc.stdout


def test_shade_vertex_colours_report_and_saved_scene(sphere_blend, tmp_path):
    report, saved = tmp_path / "REPORT.json", tmp_path / "out.blend"
    proc = run_real("--command", "shading_lab", "shade", sphere_blend, "--mode", "gouraud",
                    "--kd", "0.6", "--base-color", "0.9,0.5,0.3", "--specular", "blinn",
                    "--report", report, "--save", saved)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(report.read_text())
    assert REPORT_FIELDS <= set(data)
    assert data["object"] == "Sphere" and data["mode"] == "GOURAUD" and data["target"] == "VERTEX_COLORS"
    assert data["vertices"] == 32 * 15 + 2 and data["triangles"] == 32 * 14 * 2 + 64
    assert data["pixels"] == 0 and data["blender_version"].startswith("5.2")
    # The saved scene holds the result, equal to the independent evaluation.
    check = script_json(run_script("check_result.py", "vertex", "0.6", "0.9,0.5,0.3", "blinn", blend=saved))
    assert check["corners"] == 32 * 16 * 4 - 2 * 32 and check["max_error"] <= 1e-4
    assert check["alpha"] == [1.0]


@pytest.mark.parametrize("args, pattern", [
    (["--mode", "phong"], "cannot be stored in vertex colours"),
    (["--kd", "-0.1"], "Kd must lie in [0, 1]"),
])
def test_bad_input_fails_with_one_line_and_no_output(sphere_blend, tmp_path, args, pattern):
    proc = run_real("--command", "shading_lab", "shade", sphere_blend, *args,
                    "--report", tmp_path / "REPORT.json", "--save", tmp_path / "out.blend")
    assert proc.returncode == 1, (proc.stdout, proc.stderr)
    lines = error_lines(proc.stderr)
    assert len(lines) == 1 and pattern in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not os.listdir(tmp_path)


def test_shade_texture_png_and_exr(sphere_blend, tmp_path):
    exr, png, report = tmp_path / "s.exr", tmp_path / "s.png", tmp_path / "r.json"
    for out in (exr, png):
        proc = run_real("--command", "shading_lab", "shade", sphere_blend, "--mode", "phong", "--target",
                        "texture", "--resolution", "64", "--output", out, "--report", report)
        assert proc.returncode == 0, proc.stderr
    data = json.loads(report.read_text())
    assert data["target"] == "TEXTURE" and data["mode"] == "PHONG" and data["pixels"] > 0
    got = script_json(run_script("check_result.py", "pair", exr, png))
    assert got["shape"] == [64, 64, 4]
    # A UV sphere's map covers most of the square; the margin fills the rest.
    assert got["covered"] > 0.5 * 64 * 64
    bad = run_real("--command", "shading_lab", "shade", sphere_blend, "--mode", "phong", "--target", "texture",
                   "--output", tmp_path / "s.jpg")
    assert bad.returncode == 1 and len(error_lines(bad.stderr)) == 1
    assert not (tmp_path / "s.jpg").exists()


def test_shade_render_writes_the_scene_size(sphere_blend, tmp_path):
    exr, png, report = tmp_path / "r.exr", tmp_path / "r.png", tmp_path / "REPORT.json"
    for out in (exr, png):
        proc = run_real("--command", "shading_lab", "shade", sphere_blend, "--target", "render", "--mode",
                        "phong", "--output", out, "--report", report)
        assert proc.returncode == 0, proc.stderr
    data = json.loads(report.read_text())
    assert data["target"] == "RENDER" and data["pixels"] == 40 * 30
    assert data["settings"]["objects"] == ["Sphere"] and data["settings"]["size"] == [40, 30]
    got = script_json(run_script("check_result.py", "pair", exr, png))
    assert got["shape"] == [30, 40, 4] and 50 < got["covered"] < 40 * 30


def test_compare_with_cycles_at_a_small_size(sphere_blend, tmp_path):
    out = tmp_path / "cmp"
    proc = run_real("--command", "shading_lab", "compare", sphere_blend, "--engines", "cycles",
                    "--modes", "flat,phong", "--size", "40x30", "--output", out)
    assert proc.returncode == 0, proc.stderr
    assert "comparing at 40x30 px (--size)" in proc.stderr
    data = json.loads((out / "compare.json").read_text())
    assert data["size"] == [40, 30]
    for mode in ("flat", "phong"):
        m = data["modes"][mode.upper()]["cycles"]
        assert {"rmse", "psnr", "max_error", "fraction_over", "pixels", "all_pixels"} <= set(m)
        # Ours and Cycles (the same model as a node material) agree on the interior
        # pixels (at 40x30 every pixel of a flat sphere touches a facet's edge).
        assert m["all_pixels"]["pixels"] > 200 and m["fraction_over"] <= 0.01, m
        if mode == "phong":
            assert m["pixels"] > 50, m
    names = [f"{what}_{mode}.exr" for what in ("ours", "cycles") for mode in ("flat", "phong")]
    got = script_json(run_script("check_result.py", "file", *[out / n for n in names]))
    for name in names:
        assert got[name]["shape"] == [30, 40, 4], (name, got)
        assert got[name]["max_rgb"] > 0.05 and 0.1 < got[name]["covered"] < 0.5, (name, got)
    for mode in ("flat", "phong"):
        assert (out / f"diff_cycles_{mode}.png").stat().st_size > 100
    assert (out / "sheet.png").stat().st_size > 5_000
    assert all(r["seconds"] > 0 for r in data["renders"]) and len(data["renders"]) == 4


def test_bench_quick_writes_files(real_blender, tmp_path):
    out = tmp_path / "bench"
    proc = run_real("--command", "shading_lab", "bench", "--quick", "--output", out, timeout=400)
    assert proc.returncode == 0, proc.stderr[-3000:]
    progress = [line for line in proc.stderr.splitlines() if line.startswith("shading_lab: bench: [")]
    assert len(progress) > 20
    data = json.loads((out / "bench.json").read_text())
    assert {"machine", "rows", "fits", "auto_within_tolerance", "definitions"} <= set(data)
    rows = data["rows"]
    with open(out / "bench.csv", newline="", encoding="utf-8") as f:
        assert len(list(csv.DictReader(f))) == len(rows)
    for name in ("time_vs_error_texture.png", "convergence_texture.png", "scaling_texture.png", "auto_cost.png"):
        assert os.path.getsize(out / name) > 10_000, name
    autos = [r for r in rows if r["mode"] == "AUTO" and r["target"] == "texture"]
    assert {r["scene"] for r in autos} == {"sphere", "torus", "plane", "cube"}
    for r in autos:
        assert r["vs_phong_max"] <= r["tolerance"], r
    assert data["auto_within_tolerance"] is True
    fits = data["fits"]["texture"]
    assert 0.7 <= fits["sphere/FLAT"]["order"] <= 1.3
    assert 1.6 <= fits["sphere/PHONG"]["order"] <= 2.4
