"""`blender --command shading_lab bench --quick` through the stand-in: the
sweep of the product's bake and render, its files, and Auto's cost printed."""

import csv
import os
import time

from conftest import error_lines, read_json, run_blender


def test_bench_quick_writes_files_and_auto_stays_within_tolerance(extension, tmp_path):
    out = tmp_path / "bench"
    t0 = time.perf_counter()
    proc = run_blender("--command", "shading_lab", "bench", "--quick", "--output", out, timeout=300)
    elapsed = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert elapsed < 120, elapsed
    progress = [line for line in proc.stderr.splitlines() if line.startswith("shading_lab: bench: [")]
    assert len(progress) > 20
    data = read_json(out / "bench.json")
    assert {"machine", "rows", "fits", "auto_within_tolerance", "definitions"} <= set(data)
    assert data["machine"]["nproc"] >= 1
    rows = data["rows"]
    with open(out / "bench.csv", newline="", encoding="utf-8") as f:
        assert len(list(csv.DictReader(f))) == len(rows)
    for name in ("time_vs_error_texture.png", "convergence_texture.png", "scaling_texture.png", "auto_cost.png"):
        assert os.path.getsize(out / name) > 10_000, name
    scenes = {r["scene"] for r in rows if r["target"] == "texture"}
    assert scenes == {"sphere", "torus", "plane", "cube"}
    autos = [r for r in rows if r["mode"] == "AUTO" and r["target"] == "texture"]
    assert {r["scene"] for r in autos} == scenes
    for r in autos:
        assert r["vs_phong_max"] <= r["tolerance"], r
        assert r["max"] <= r["phong_max"] + r["tolerance"] + 1e-6, r
    assert data["auto_within_tolerance"] is True
    # Auto's time against Phong's at every point, for the bake and the render, and said on stderr.
    for r in (r for r in rows if r["mode"] == "AUTO"):
        assert r["vs_phong_seconds"] > 0, r
    assert {"texture", "render"} <= set(data["auto_cost"])
    assert "Auto / Phong time, texture" in proc.stderr and "Auto / Phong time, render" in proc.stderr
    fits = data["fits"]["texture"]
    assert 0.7 <= fits["sphere/FLAT"]["order"] <= 1.3
    assert 1.6 <= fits["sphere/PHONG"]["order"] <= 2.4
    assert "order sphere/PHONG" in proc.stderr


def test_bench_needs_an_existing_parent_folder(extension, tmp_path):
    proc = run_blender("--command", "shading_lab", "bench", "--quick", "--output", tmp_path / "no" / "such")
    assert proc.returncode == 1
    lines = error_lines(proc.stderr)
    assert len(lines) == 1 and "does not exist" in lines[0]
