"""The evaluation tools: they stand apart from the shader, the sweep measures
the product's own bake and render, and the charts keep their rules."""

import ast
import os

import numpy as np
import pytest

from lib_shading import auto, bake
from lib_shading.evaluation import analytic, metrics, sweep

LIB = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = dict(segments=(8, 16, 32), resolution=64, tolerances=(0.02,), scaling=(32, 64), scaling_segments=8,
            render_size=48, render_segments=(8, 32), repeats=1)


def _imports(path):
    tree = ast.parse(open(path, encoding="utf-8").read())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = "." * node.level + (node.module or "")
            yield base
            yield from (f"{base}.{a.name}" for a in node.names)


def test_the_shader_never_imports_the_evaluation_tools():
    shader = sorted(f for f in os.listdir(LIB) if f.endswith(".py"))
    assert "bake.py" in shader and "render.py" in shader
    for name in shader:
        bad = [m for m in _imports(os.path.join(LIB, name)) if "evaluation" in m.split(".")]
        assert not bad, (name, bad)
    # The evaluation tools are not modules of the shader.
    for tool in ("analytic", "metrics", "scanline", "bench_sweep", "bench_charts", "texels"):
        assert f"{tool}.py" not in shader, tool


@pytest.fixture(scope="module")
def tiny():
    return sweep.run(config=TINY)


def _covered_truth(sc, res):
    """Covered texels of the margin-free PHONG bake, and the truth there."""
    covered = bake.bake_texture(sc.mesh, "PHONG", sc.material, sc.lights, sc.viewer, resolution=res,
                                margin=0).image[..., 3] == 1.0
    return covered, sc.truth_texture(res)[covered]


@pytest.mark.parametrize("mode", ["FLAT", "GOURAUD", "PHONG", "AUTO"])
def test_a_texture_point_measures_the_products_bake(mode):
    sc = analytic.make_scene("torus", 16)
    res = 96
    row, rgb = sweep.texture_point(sc, res, mode, 0.02 if mode == "AUTO" else None, sweep.scene_truth(sc, res))
    # The product, run here as the add-on's texture target does, default margin.
    face_modes = None
    if mode == "AUTO":
        face_modes = auto.choose(sc.mesh, sc.material, sc.lights, sc.viewer, 0.02,
                                 texels=auto.expected_texels(sc.mesh, res)).face_method
    image = bake.bake_texture(sc.mesh, bake.MIXED if face_modes is not None else mode, sc.material, sc.lights,
                              sc.viewer, resolution=res, face_modes=face_modes).image
    covered, truth = _covered_truth(sc, res)
    assert row["texels"] == int(covered.sum()) == len(rgb)
    np.testing.assert_allclose(rgb, image[covered][:, :3], rtol=0, atol=1e-6)
    assert row["rmse"] == pytest.approx(metrics.rmse(image[covered][:, :3], truth), rel=1e-6, abs=1e-9)
    assert row["max"] == pytest.approx(metrics.max_error(image[covered][:, :3], truth), rel=1e-6, abs=1e-9)
    assert row["seconds"] > 0
    if mode == "AUTO":
        assert 0 < row["seconds_choose"] < row["seconds"]
        assert sum(row["auto"]["texels"].values()) == row["texels"]


def test_a_render_point_measures_the_products_render():
    from lib_shading import render

    sc = analytic.make_scene("sphere", 16)
    cam = sweep.render_camera(sc, 48)
    truth = sweep.render_truth(sc, cam)
    row, rgb = sweep.render_point(sc, 48, "PHONG", truth)
    result = render.render([render.SceneObject(sc.mesh, sc.name)], cam, sc.material, sc.lights, None,
                           render.RenderSettings(mode="PHONG"))
    np.testing.assert_allclose(rgb, result.rgba[..., :3].reshape(-1, 3), rtol=0, atol=1e-6)
    use = result.interior_object.ravel() & (result.rgba[..., 3].ravel() >= 0.999)
    t = np.where(use[:, None], truth[0], np.nan)
    assert row["rmse"] == pytest.approx(metrics.rmse(rgb, t), rel=1e-6, abs=1e-9)
    assert row["compared"] == int(np.sum(use & np.all(np.isfinite(truth[0]), axis=1))) > 0


def test_every_auto_point_has_its_cost_against_phong(tiny):
    rows = tiny["rows"]
    phong = {(r["target"], r["scene"], r["segments"], r["resolution"]): r["seconds"]
             for r in rows if r["mode"] == "PHONG"}
    autos = [r for r in rows if r["mode"] == "AUTO"]
    assert {r["target"] for r in autos} == {"texture", "texture-scaling", "render"}
    for r in autos:
        p = phong[(r["target"], r["scene"], r["segments"], r["resolution"])]
        assert r["vs_phong_seconds"] == pytest.approx(r["seconds"] / p)
    for target, c in tiny["auto_cost"].items():
        ratios = [r["vs_phong_seconds"] for r in autos if r["target"] == target]
        assert c["points"] == len(ratios) and c["max"] == pytest.approx(max(ratios))
        assert c["over_goal"] == sum(x > sweep.AUTO_COST_GOAL for x in ratios)


def test_exact_series_are_those_at_float32_rounding(tiny):
    exact = {tuple(k) for k in tiny["exact"]["texture"]}
    # The cube is lit constantly per face and the plane is flat: Phong is exact on both.
    assert ("cube", "flat") in exact and ("plane", "phong") in exact
    assert ("sphere", "phong") not in exact and ("plane", "flat") not in exact


def test_the_report_says_exact_and_gives_auto_cost(tiny):
    md = sweep.markdown(tiny)
    assert "Auto's cost against Phong" in md and "auto_cost.png" in md
    assert "| cube | 8 | 12 | flat |" in md
    cube_rows = [line for line in md.splitlines() if line.startswith("| cube | 8 | 12 | flat |")]
    assert "| exact |" in cube_rows[0]


def test_the_charts_keep_their_rules(tiny):
    pytest.importorskip("matplotlib")
    from lib_shading.evaluation import charts

    figs = charts.figures(tiny)
    assert set(figs) == {"time_vs_error_texture.png", "convergence_texture.png", "scaling_texture.png",
                         "auto_cost.png", "time_vs_error_render.png", "convergence_render.png"}
    for name, fig in figs.items():
        assert charts.check_figure(fig) == [], name
        if name.startswith(("time_vs_error", "convergence")):
            titles = [ax.get_title() for ax in fig.axes]
            assert not any(t.startswith("cube") for t in titles), (name, titles)   # every mode exact
            for ax in fig.axes:
                for line in ax.get_lines():
                    y = np.asarray(line.get_ydata(), dtype=float)
                    assert np.all(y > sweep.ERROR_FLOOR), (name, ax.get_title(), line.get_label())


def test_the_chart_check_finds_overlapping_labels_missing_units_and_cut_text():
    pytest.importorskip("matplotlib")
    from lib_shading.evaluation import charts

    plt = charts._plt()
    fig, ax = plt.subplots(figsize=(3, 3))
    ax.plot([1.0, 1.1], [1.0, 2.0])
    ax.set_xticks([1.0, 1.01, 1.02, 1.03])
    ax.set_xlabel("time")
    ax.set_ylabel("error [linear RGB]")
    ax.text(1.6, 0.5, "beyond the edge", transform=ax.transAxes)
    problems = charts.check_figure(fig)
    plt.close(fig)
    assert any("x tick labels overlap" in p for p in problems)
    assert any("x axis has no label with a unit" in p for p in problems)
    assert any("'beyond the edge' is cut off" in p for p in problems)
    assert not any("y axis" in p for p in problems)


def test_the_modes_of_a_point_take_turns_and_each_keeps_its_fastest_run(monkeypatch):
    # A clock that each job advances by its own scripted duration.
    now = [0.0]
    monkeypatch.setattr(sweep.time, "perf_counter", lambda: now[0])
    calls = []
    durations = {"PHONG": iter([0.30, 0.10, 0.20]), "AUTO": iter([0.05, 0.40, 0.25])}

    def job(name):
        def run():
            calls.append(name)
            now[0] += next(durations[name])
            return f"{name} output {calls.count(name)}"
        return run

    timed = sweep.best_interleaved({"PHONG": job("PHONG"), "AUTO": job("AUTO")}, 3)
    assert calls == ["PHONG", "AUTO"] * 3
    assert timed["PHONG"] == ("PHONG output 3", pytest.approx(0.10))
    assert timed["AUTO"] == ("AUTO output 3", pytest.approx(0.05))
