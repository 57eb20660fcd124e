"""The speed-against-accuracy sweep: the product's own bake and render, timed,
against the analytic truth.

For every scene of :mod:`.analytic`, tessellation and mode (FLAT, GOURAUD,
PHONG, and AUTO at one or more tolerances) it measures the wall time of the
pipeline a user runs and the error of its result against the truth.

What is timed (each point: the best of ``repeats`` runs, ``time.perf_counter``)
--------------------------------------------------------------------------
The modes of one scene, tessellation and size take turns: each round runs
every mode once (:func:`best_interleaved`), so that Auto and Phong at a point
are timed under the same conditions of the machine, not minutes apart.

- target ``texture``: :func:`lib_shading.bake.bake_texture` at N x N with the
  product's default margin (:data:`bake.DEFAULT_MARGIN`) and thread count.
  AUTO is what the add-on's texture target runs: :func:`auto.choose` with
  :func:`auto.expected_texels`, then one MIXED bake with ``face_modes``.
- target ``render``: :func:`lib_shading.render.render` at S x S with one
  sample per pixel (the product's default). AUTO: :func:`auto.choose` with
  :func:`auto.expected_pixels` over :func:`auto.facing_faces`, the render's
  gate (``target="RENDER"``), then one MIXED render (the add-on's render).
  Sphere, plane and cube (the torus's ray intersection needs a quartic).
- target ``texture-scaling``: the bake of the 64-segment sphere from 512^2 to
  4096^2 texels (time only).

Not timed: the truth, a second bake or render with the specular part alone
(for the highlight share; the texture's covered texels are those with alpha 1
in that margin-free bake, which covers exactly the texels the timed one
does), and the metrics of :mod:`.metrics`.

Compared texels and pixels
--------------------------
- texture: the covered texels (alpha 1 before the margin), against the model
  at the exact surface point and normal of the texel centre's ``(u, v)``.
- render: the pixels fully covered by an interior of one object (no
  silhouette) whose ray hits the true surface; the truth is the model at the
  ray-surface intersection.

Auto's cost: every AUTO row gets ``vs_phong_seconds``, its time over the
PHONG row's time at the same point; :data:`AUTO_COST_GOAL` is the goal.

Convergence orders are fitted by least squares of ``log(rmse)`` against
``log(h)``, ``h = 1 / segments``, over the segments >= :data:`FIT_MIN_SEGMENTS`
where the error is above :data:`ERROR_FLOOR`: ``rmse ~ C h^p``, which is
``C' T^(-p/2)`` in the triangle count ``T``.

An evaluation tool (bpy-free): the shader never imports it.
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time

import numpy as np

from .. import auto, bake
from ..camera import Camera
from ..lighting import ShadeOptions, shade_points
from . import analytic, metrics

MODES = ("FLAT", "GOURAUD", "PHONG")
FIT_MIN_SEGMENTS = 32
#: An RMSE at or below this is float32 rounding: the result is exact.
ERROR_FLOOR = 1e-6
#: Auto's time may be at most this many times the Phong time of the same point.
AUTO_COST_GOAL = 1.15

FULL = dict(segments=(8, 16, 32, 64, 128, 256, 512), resolution=1024, tolerances=(0.005, 0.02, 0.05),
            scaling=(512, 1024, 2048, 4096), scaling_segments=64, render_size=384,
            render_segments=(8, 16, 32, 64, 128, 256), repeats=5)
QUICK = dict(segments=(8, 16, 32, 64, 128), resolution=512, tolerances=(0.02,),
             scaling=(512, 1024), scaling_segments=32, render_size=160, render_segments=(8, 32, 128), repeats=1)


def machine() -> dict:
    model = ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        model = platform.processor()
    return {"nproc": os.cpu_count(), "cpu": model, "python": sys.version.split()[0], "numpy": np.__version__,
            "platform": platform.platform(), "load_average": load_average()}


def load_average() -> list | None:
    """The 1, 5 and 15 minute load averages (None where the OS has none):
    other work on the machine shows in every timing."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except (AttributeError, OSError):
        return None


def best_interleaved(jobs: dict, repeats: int) -> dict:
    """``{name: (output, seconds)}`` for ``jobs`` ``{name: fn}``: the fastest of
    ``repeats`` calls of each ``fn()``, the jobs taking turns (round ``r``
    calls every job once, in order), and the output of its last call (the
    jobs are deterministic)."""
    best = {name: math.inf for name in jobs}
    out = {}
    for _ in range(max(1, int(repeats))):
        for name, fn in jobs.items():
            out.pop(name, None)                     # the previous output is freed before the next run
            t0 = time.perf_counter()
            out[name] = fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    return {name: (out[name], best[name]) for name in jobs}


def best_of(fn, repeats: int):
    """``(output, seconds)``: the output of the fastest of ``repeats`` calls of ``fn()``."""
    best, out = math.inf, None
    for _ in range(max(1, int(repeats))):
        t0 = time.perf_counter()
        out_k = fn()
        dt = time.perf_counter() - t0
        if dt < best:
            best, out = dt, out_k
        del out_k
    return out, best


# ------------------------------------------------------------------ texture

def bake_job(scene, resolution: int, mode: str, tolerance=None, material=None, margin: int = bake.DEFAULT_MARGIN,
             face_modes=None):
    """The texture target as the add-on runs it: ``(BakeResult, AutoChoice or None)``.

    AUTO: :func:`auto.choose` with the expected texel count, then one MIXED
    bake; ``face_modes`` given: a MIXED bake with those (no choice made)."""
    mesh, lights, viewer = scene.mesh, scene.lights, scene.viewer
    material = material or scene.material
    choice = None
    if mode == "AUTO" and face_modes is None:
        choice = auto.choose(mesh, material, lights, viewer, tolerance,
                             texels=auto.expected_texels(mesh, resolution))
        face_modes = choice.face_method
    if face_modes is not None:
        baked = bake.bake_texture(mesh, bake.MIXED, material, lights, viewer, resolution=resolution, margin=margin,
                                  face_modes=face_modes)
    else:
        baked = bake.bake_texture(mesh, mode, material, lights, viewer, resolution=resolution, margin=margin)
    return baked, choice


def _without_image(job):
    """A :func:`bake_job` output without its image (the scaling rows keep
    only the statistics), so that the interleaved runs hold no image each."""
    baked, choice = job
    baked.image = None
    return baked, choice


def scene_truth(scene, resolution: int):
    """``(rgb, spec)``: ``(N * N, 3) float64`` truth at every texel centre, rows
    bottom-up (NaN off the surface), with the full material and with the
    specular part alone."""
    u, v = analytic.texel_uv(resolution)
    return scene.truth_at_uv(u, v), scene.truth_at_uv(u, v, analytic.specular_only(scene.material))


def texture_point(scene, resolution: int, mode: str, tolerance=None, truth=None, repeats: int = 1,
                  phong_rgb=None, timed=None) -> tuple[dict, np.ndarray | None]:
    """One texture point: ``(row, rgb)``. ``row`` holds the time and, with
    ``truth`` (from :func:`scene_truth`), the errors; ``rgb (k, 3) float32`` is
    the colour at the covered texels (None without ``truth``). AUTO compares
    with ``phong_rgb``, the PHONG point's ``rgb``, when it is given.
    ``timed``: ``(bake_job output, seconds)`` already measured (by
    :func:`best_interleaved`); else the best of ``repeats`` runs here."""
    (baked, choice), dt = timed or best_of(lambda: bake_job(scene, resolution, mode, tolerance), repeats)
    st = baked.stats
    row = {"scene": scene.name, "segments": scene.segments, "triangles": scene.mesh.n_triangles,
           "faces": scene.mesh.n_faces, "target": "texture", "resolution": resolution, "mode": mode,
           "tolerance": tolerance, "texels": int(st.covered), "seconds": dt,
           "seconds_setup": st.seconds.get("setup"), "seconds_shade": st.seconds.get("shade"),
           "seconds_margin": st.seconds.get("margin"), "repeats": int(repeats)}
    if choice is not None:
        choice.report.texels = dict(st.mode_texels)
        row["auto"] = choice.report.to_dict()
        row["seconds_choose"] = choice.report.seconds
    if truth is None:
        return row, None
    # Untimed: the specular part alone, margin-free; its alpha marks the covered texels.
    spec_mat = analytic.specular_only(scene.material)
    spec_bake, _ = bake_job(scene, resolution, mode, material=spec_mat, margin=0,
                            face_modes=None if choice is None else choice.face_method)
    flat_spec = spec_bake.image.reshape(-1, 4)
    covered = np.nonzero(flat_spec[:, 3] == 1.0)[0]
    rgb = baked.image.reshape(-1, 4)[covered, :3]
    spec = flat_spec[covered, :3]
    del baked, spec_bake
    truth_rgb, truth_spec = truth
    t_rgb, t_spec = truth_rgb[covered], truth_spec[covered]
    row["compared"] = int(np.count_nonzero(np.all(np.isfinite(t_rgb), axis=1)))
    if mode == "AUTO" and phong_rgb is not None:
        row["vs_phong_max"] = metrics.max_error(rgb, phong_rgb)
        row["vs_phong_p99"] = metrics.p99(rgb, phong_rgb)
        row["phong_max"] = metrics.max_error(phong_rgb, t_rgb)
        row["phong_rmse"] = metrics.rmse(phong_rgb, t_rgb)
    row.update(metrics.all_metrics(rgb, t_rgb, spec, t_spec))
    return row, rgb


# ------------------------------------------------------------------ render

def _look_at(eye, target=(0.0, 0.0, 0.0), up=(0.0, 0.0, 1.0)) -> np.ndarray:
    eye, target, up = (np.asarray(x, dtype=np.float64) for x in (eye, target, up))
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    right /= np.linalg.norm(right)
    true_up = np.cross(back, right)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, true_up, back, eye
    return m


def render_camera(scene, size: int):
    if scene.viewer.kind == "PERSPECTIVE":
        return Camera(matrix_world=_look_at(scene.viewer.position), kind="PERSPECTIVE", lens=50.0,
                      width=size, height=size)
    d = scene.viewer.direction
    return Camera(matrix_world=_look_at(d * 10.0), kind="ORTHOGRAPHIC", ortho_scale=4.0, width=size, height=size)


def _intersect(name, origin, direction):
    """Nearest hit of rays with the true surface: ``(points, normals, hit)``."""
    n = len(origin)
    pts = np.zeros((n, 3))
    nrm = np.zeros((n, 3))
    if name == "sphere":
        b = np.einsum("ij,ij->i", origin, direction)
        a = np.einsum("ij,ij->i", direction, direction)
        c = np.einsum("ij,ij->i", origin, origin) - 1.0
        disc = b * b - a * c
        hit = disc > 0
        t = (-b - np.sqrt(np.where(hit, disc, 0.0))) / a
        hit &= t > 0
        pts = origin + t[:, None] * direction
        nrm = pts / np.maximum(np.linalg.norm(pts, axis=1, keepdims=True), 1e-300)
        return pts, nrm, hit
    if name == "plane":
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -origin[:, 2] / direction[:, 2]
        pts = origin + np.nan_to_num(t)[:, None] * direction
        hit = np.isfinite(t) & (t > 0) & (np.abs(pts[:, 0]) <= 1) & (np.abs(pts[:, 1]) <= 1)
        nrm[:, 2] = 1.0
        return pts, nrm, hit
    if name == "cube":
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / direction
            t1, t2 = (-1.0 - origin) * inv, (1.0 - origin) * inv
        tmin = np.minimum(t1, t2)
        tnear = tmin.max(axis=1)
        tfar = np.maximum(t1, t2).min(axis=1)
        hit = (tnear <= tfar) & (tnear > 0)
        axis = tmin.argmax(axis=1)
        pts = origin + np.where(hit, tnear, 0.0)[:, None] * direction
        nrm[np.arange(n), axis] = np.sign(pts[np.arange(n), axis])
        return pts, nrm, hit
    raise ValueError(name)


RENDER_SCENES = ("sphere", "plane", "cube")


def render_truth(scene, camera):
    h, w = camera.height, camera.width
    jj, ii = np.meshgrid(np.arange(h) + 0.5, np.arange(w) + 0.5, indexing="ij")
    origin, direction = camera.pixel_ray(ii.ravel(), jj.ravel())
    pts, nrm, hit = _intersect(scene.name, origin, direction)
    rgb = shade_points(pts, nrm, hit, scene.material, scene.lights, scene.viewer, ShadeOptions(dtype=np.float64))
    spec = shade_points(pts, nrm, hit, analytic.specular_only(scene.material), scene.lights, scene.viewer,
                        ShadeOptions(dtype=np.float64))
    rgb[~hit] = np.nan
    spec[~hit] = np.nan
    return rgb, spec


def render_job(scene, camera, mode: str, tolerance=None, material=None, face_modes=None):
    """The render target as the add-on runs it: ``(RenderResult, AutoChoice or None)``
    (AUTO: :func:`auto.choose` with the expected pixel count, then one MIXED render)."""
    from .. import render as render_mod

    material = material or scene.material
    choice = None
    if mode == "AUTO" and face_modes is None:
        choice = auto.choose(scene.mesh, material, scene.lights, camera.viewer(), tolerance,
                             texels=auto.expected_pixels(scene.mesh, camera), target="RENDER",
                             faces=auto.facing_faces(scene.mesh, camera))
        face_modes = choice.face_method
    if face_modes is not None:
        objects = [render_mod.SceneObject(scene.mesh, scene.name, face_modes=face_modes)]
        settings = render_mod.RenderSettings(mode=render_mod.MIXED)
    else:
        objects = [render_mod.SceneObject(scene.mesh, scene.name)]
        settings = render_mod.RenderSettings(mode=mode)
    return render_mod.render(objects, camera, material, scene.lights, None, settings), choice


def render_point(scene, size, mode, truth, tolerance=None, repeats: int = 1, phong_rgb=None, timed=None):
    """One render point: ``(row, rgb (h * w, 3) float32)``; AUTO compares with
    ``phong_rgb``, the PHONG point's ``rgb``, on the fully covered pixels.
    ``timed``: as for :func:`texture_point`."""
    camera = render_camera(scene, size)
    (result, choice), dt = timed or best_of(lambda: render_job(scene, camera, mode, tolerance), repeats)
    spec, _ = render_job(scene, camera, mode, analytic.specular_only(scene.material),
                         face_modes=None if choice is None else choice.face_method)
    full = result.rgba[..., 3].ravel() >= 0.999
    use = result.interior_object.ravel() & full
    t_rgb, t_spec = (np.where(use[:, None], t, np.nan) for t in truth)
    rgb = rgb_of(result)
    row = {"scene": scene.name, "segments": scene.segments, "triangles": scene.mesh.n_triangles,
           "faces": scene.mesh.n_faces, "target": "render", "resolution": size, "mode": mode, "tolerance": tolerance,
           "texels": int(result.pixels), "compared": int(np.sum(use & np.all(np.isfinite(truth[0]), axis=1))),
           "seconds": dt, "repeats": int(repeats)}
    if choice is not None:
        row["auto"] = choice.report.to_dict()
        row["seconds_choose"] = choice.report.seconds
        if phong_rgb is not None:
            row["vs_phong_max"] = metrics.max_error(rgb[full], phong_rgb[full]) if full.any() else 0.0
    row.update(metrics.all_metrics(rgb, t_rgb, rgb_of(spec), t_spec))
    return row, rgb


def rgb_of(result) -> np.ndarray:
    """``(h * w, 3)`` the colour of a render result, row by row from the bottom."""
    return result.rgba[..., :3].reshape(-1, 3)


def render_available() -> bool:
    try:
        from .. import render  # noqa: F401
    except Exception:  # pragma: no cover - the render module is optional
        return False
    return True


# ------------------------------------------------------------------ fits

def fit_order(segments, errors):
    """Least-squares slope of log(error) on log(h = 1/segments) over the points
    with segments >= FIT_MIN_SEGMENTS and error > ERROR_FLOOR.
    Returns ``{"order", "constant", "r2", "points"}`` or None with < 2 points."""
    s = np.asarray(segments, dtype=np.float64)
    e = np.asarray(errors, dtype=np.float64)
    ok = (s >= FIT_MIN_SEGMENTS) & np.isfinite(e) & (e > ERROR_FLOOR)
    if ok.sum() < 2:
        return None
    x, y = np.log(1.0 / s[ok]), np.log(e[ok])
    p, c = np.polyfit(x, y, 1)
    resid = y - (p * x + c)
    ss = np.sum((y - y.mean()) ** 2)
    r2 = float(1 - np.sum(resid ** 2) / ss) if ss > 0 else 1.0
    return {"order": float(p), "constant": float(math.exp(c)), "r2": r2,
            "points": [int(v) for v in s[ok]], "metric": "rmse"}


def convergence_fits(rows, target="texture"):
    fits = {}
    for name in sorted({r["scene"] for r in rows if r["target"] == target}):
        for mode in MODES:
            pts = sorted((r["segments"], r["rmse"]) for r in rows
                         if r["target"] == target and r["scene"] == name and r["mode"] == mode and "rmse" in r)
            if pts:
                fit = fit_order([p[0] for p in pts], [p[1] for p in pts])
                if fit:
                    fits[f"{name}/{mode}"] = fit
    return fits


def pareto(rows):
    """Indices of the rows not dominated in (seconds, rmse) (both lower is better)."""
    idx = []
    for i, r in enumerate(rows):
        if not any(o["seconds"] <= r["seconds"] and o["rmse"] <= r["rmse"]
                   and (o["seconds"] < r["seconds"] or o["rmse"] < r["rmse"]) for o in rows):
            idx.append(i)
    return idx


def auto_cost(rows) -> dict:
    """Set ``vs_phong_seconds`` (Auto's time / Phong's at the same point) on
    every AUTO row that has a PHONG row, and summarise it per target:
    ``{target: {"points", "max", "median", "over_goal", "goal"}}``."""
    phong = {(r["target"], r["scene"], r["segments"], r["resolution"]): r["seconds"]
             for r in rows if r["mode"] == "PHONG"}
    out = {}
    for r in rows:
        if r["mode"] != "AUTO":
            continue
        p = phong.get((r["target"], r["scene"], r["segments"], r["resolution"]))
        if p:
            r["vs_phong_seconds"] = r["seconds"] / p
            out.setdefault(r["target"], []).append(r["vs_phong_seconds"])
    return {t: {"points": len(v), "max": float(max(v)), "median": float(np.median(v)),
                "over_goal": int(sum(x > AUTO_COST_GOAL for x in v)), "goal": AUTO_COST_GOAL}
            for t, v in out.items()}


def exact_series(rows, target) -> list[tuple[str, str]]:
    """``[(scene, mode)]`` whose RMSE is at most :data:`ERROR_FLOOR` at every
    tessellation of ``target`` (float32 rounding only: exact)."""
    series = {}
    for r in rows:
        if r["target"] == target and "rmse" in r:
            key = (r["scene"], _mode_name(r))
            series[key] = series.get(key, True) and r["rmse"] <= ERROR_FLOOR
    return [k for k, exact in series.items() if exact]


# ------------------------------------------------------------------ the sweep

def run(quick: bool = False, progress=None, scenes=analytic.SCENES, with_render: bool | None = None,
        config: dict | None = None) -> dict:
    """Run the sweep; ``progress(message)`` is called before every point.
    ``config`` overrides entries of :data:`QUICK` or :data:`FULL`."""
    cfg = dict(QUICK if quick else FULL, **(config or {}))
    say = progress or (lambda msg: None)
    host = machine()                    # before the sweep: its load average is the one before
    t_start = time.perf_counter()
    rows = []
    res, reps = cfg["resolution"], cfg["repeats"]
    with_render = render_available() if with_render is None else with_render
    texture_modes = [(m, None) for m in MODES] + [("AUTO", t) for t in cfg["tolerances"]]
    render_scenes = [s for s in scenes if s in RENDER_SCENES]
    jobs = len(scenes) * len(cfg["segments"]) * (1 + len(texture_modes)) + len(cfg["scaling"])
    if with_render:
        jobs += len(render_scenes) * len(cfg["render_segments"]) * (2 + len(MODES))
    done = 0

    def tell(text):
        nonlocal done
        done += 1
        say(f"[{done}/{jobs}] {text}")

    for name in scenes:
        truth = None
        for seg in cfg["segments"]:
            scene = analytic.make_scene(name, seg)
            if truth is None:
                truth = scene_truth(scene, res)
            tell(f"texture {res}: {name} {seg} segments, timing "
                 + ", ".join(m.lower() + (f" {t:g}" if t else "") for m, t in texture_modes))
            timed = best_interleaved({(m, t): (lambda m=m, t=t: bake_job(scene, res, m, t))
                                      for m, t in texture_modes}, reps)
            phong_rgb = None
            for mode, tol in texture_modes:
                tell(f"texture {res}: {name} {seg} segments, {mode.lower()}" + (f" (tolerance {tol:g})" if tol else ""))
                row, rgb = texture_point(scene, res, mode, tol, truth, reps, phong_rgb, timed.pop((mode, tol)))
                if mode == "PHONG":
                    phong_rgb = rgb
                rows.append(row)
            del phong_rgb
        del truth
    scale_scene = analytic.make_scene("sphere", cfg["scaling_segments"])
    for r in cfg["scaling"]:
        tell(f"scaling: sphere {cfg['scaling_segments']} segments, texture {r}")
        tolerance_of = {m: auto.DEFAULT_TOLERANCE if m == "AUTO" else None for m in MODES + ("AUTO",)}
        timed = best_interleaved({m: (lambda m=m: _without_image(bake_job(scale_scene, r, m, tolerance_of[m])))
                                  for m in tolerance_of}, reps)
        for mode in tolerance_of:
            row, _ = texture_point(scale_scene, r, mode, tolerance_of[mode], repeats=reps, timed=timed.pop(mode))
            row["target"] = "texture-scaling"
            rows.append(row)
    if with_render:
        size = cfg["render_size"]
        for name in render_scenes:
            truth = None
            for seg in cfg["render_segments"]:
                scene = analytic.make_scene(name, seg)
                if truth is None:
                    truth = render_truth(scene, render_camera(scene, size))
                tolerance_of = {m: auto.DEFAULT_TOLERANCE if m == "AUTO" else None for m in MODES + ("AUTO",)}
                camera = render_camera(scene, size)
                tell(f"render {size}x{size}: {name} {seg} segments, timing flat, gouraud, phong, auto")
                timed = best_interleaved({m: (lambda m=m: render_job(scene, camera, m, tolerance_of[m]))
                                          for m in tolerance_of}, reps)
                phong_rgb = None
                for mode in tolerance_of:
                    tell(f"render {size}x{size}: {name} {seg} segments, {mode.lower()}")
                    row, rgb = render_point(scene, size, mode, truth, tolerance_of[mode], reps, phong_rgb,
                                            timed.pop(mode))
                    if mode == "PHONG":
                        phong_rgb = rgb
                    rows.append(row)
    fits = {"texture": convergence_fits(rows, "texture")}
    if with_render:
        fits["render"] = convergence_fits(rows, "render")
    autos = [r for r in rows if r["mode"] == "AUTO" and r["target"] == "texture"]
    auto_ok = all(r["vs_phong_max"] <= r["tolerance"] + 1e-6 for r in autos)
    return {"quick": quick, "machine": host, "config": {k: list(v) if isinstance(v, tuple) else v
                                                              for k, v in cfg.items()},
            "load_average_after": load_average(), "render": with_render, "rows": rows, "fits": fits,
            "auto_within_tolerance": auto_ok, "auto_cost": auto_cost(rows),
            "exact": {t: [list(k) for k in exact_series(rows, t)] for t in ("texture", "render")},
            "seconds": time.perf_counter() - t_start,
            "definitions": {
                "seconds": (f"best of {reps} wall-clock runs of the product's pipeline: bake.bake_texture (default "
                            "margin) or render.render (1 sample per pixel); AUTO includes auto.choose"),
                "error": "per texel, the worst RGB channel's absolute difference to the analytic truth",
                "rmse": "over all compared texels and channels",
                "highlight_share": ("sum of the specular part over texels where the truth's specular exceeds "
                                    f"{metrics.HIGHLIGHT_FRACTION:g} of its peak, result / truth"),
                "order": "p in rmse ~ C h^p, h = 1/segments (rmse ~ T^(-p/2) in triangles T)",
                "auto_tolerance": "max over texels of |auto - phong| (worst channel) on the same mesh",
                "vs_phong_seconds": f"Auto's seconds / Phong's seconds at the same point (goal <= {AUTO_COST_GOAL:g})",
                "exact": f"RMSE <= {ERROR_FLOOR:g} at every tessellation (float32 rounding)",
            }}


CSV_FIELDS = ("scene", "segments", "triangles", "faces", "target", "resolution", "mode", "tolerance", "texels",
              "compared", "repeats", "seconds", "seconds_choose", "seconds_setup", "seconds_shade", "seconds_margin",
              "vs_phong_seconds", "rmse", "max", "p99", "highlight_share", "vs_phong_max", "vs_phong_p99",
              "auto_flat", "auto_gouraud", "auto_phong")


def csv_text(result: dict) -> str:
    lines = [",".join(CSV_FIELDS)]
    for r in result["rows"]:
        a = r.get("auto", {}).get("counts", {})
        vals = dict(r, auto_flat=a.get("FLAT", ""), auto_gouraud=a.get("GOURAUD", ""), auto_phong=a.get("PHONG", ""))
        out = []
        for k in CSV_FIELDS:
            v = vals.get(k, "")
            out.append("" if v is None else (f"{v:.6g}" if isinstance(v, float) else str(v)))
        lines.append(",".join(out))
    return "\n".join(lines) + "\n"


def _rmse_text(r) -> str:
    return "exact" if r["rmse"] <= ERROR_FLOOR else f"{r['rmse']:.3g}"


def _exact_text(result, target) -> str:
    by_scene = {}
    for scene, mode in result.get("exact", {}).get(target, []):
        by_scene.setdefault(scene, []).append(mode)
    return "; ".join(f"{scene}: {', '.join(modes)}" for scene, modes in by_scene.items()) or "none"


def markdown(result: dict, images: str = "images/bench") -> str:
    """The bench report (docs/bench.md): machine, what is timed, Auto's cost,
    charts, fitted orders, every point."""
    m = result["machine"]
    rows = result["rows"]
    cfg = result["config"]
    reps = cfg.get("repeats", 1)
    out = ["# Speed against accuracy: the bench", "",
           "Generated by `make bench-sweep` (`blender --command shading_lab bench --output docs/images/bench "
           "--markdown docs/bench.md`); do not edit by hand.", "",
           f"Machine: {m['nproc']} CPUs (`nproc`), {m['cpu']} (from /proc/cpuinfo); Python {m['python']}, "
           f"NumPy {m['numpy']}; {m['platform']}. The whole sweep took {result['seconds']:.0f} s. "
           f"Load average (1, 5, 15 min) {_load(m.get('load_average'))} before, "
           f"{_load(result.get('load_average_after'))} after (the sweep itself keeps up to {m['nproc']} CPUs busy; "
           "more than that is other work sharing the machine, and it lengthens every time).", "",
           "**Time** is the wall time of the pipeline a user runs, the best of "
           f"{reps} run{'s' if reps != 1 else ''} per point, the modes of a scene, tessellation and size taking "
           "turns (each round runs every mode once, so Auto and Phong are timed under the same conditions): "
           "the texture target's bake "
           f"(`bake.bake_texture`, {cfg['resolution']}^2, the default margin of {bake.DEFAULT_MARGIN} texels, "
           "default threads) or the camera render (`render.render`, "
           f"{cfg['render_size']}^2, 1 sample per pixel). Auto includes its choice (`auto.choose`) and then one "
           "bake or render with each face in its method, as the add-on runs it. The truth, the second shading "
           "with the specular part alone (for the highlight share) and the metrics are not timed.", "",
           "**Error**: per texel (or pixel), the worst RGB channel's absolute difference to the analytic truth "
           "(the lighting model at the exact surface point and exact normal of the texel's (u, v), or at the "
           "ray's hit on the true surface), in linear RGB (0 to 1). RMSE is over all compared texels and "
           "channels; p99 is the 99th percentile of the per-texel error; the highlight share is the specular "
           "energy captured where the truth's specular exceeds a tenth of its peak (1 = exact). Textures compare "
           "the covered texels; renders the pixels inside the object (no silhouette) whose ray hits the true "
           f"surface. An RMSE at most {ERROR_FLOOR:g} is float32 rounding and is written \"exact\"; the charts "
           "leave exact series out.", "",
           f"Exact at every tessellation, texture: {_exact_text(result, 'texture')}.", ""]
    if result.get("render"):
        out += [f"Exact at every tessellation, render: {_exact_text(result, 'render')}.", ""]
    out += _auto_cost_md(result, images)
    out += [f"![time against error, texture]({images}/time_vs_error_texture.png)", "",
            f"![convergence, texture]({images}/convergence_texture.png)", "",
            f"![time against texels]({images}/scaling_texture.png)", ""]
    if result.get("render"):
        out += [f"![time against error, render]({images}/time_vs_error_render.png)", "",
                f"![convergence, render]({images}/convergence_render.png)", ""]
    out += ["## Measured convergence orders", "",
            f"Least-squares fit of log(RMSE) on log(h), h = 1/segments, over segments >= {FIT_MIN_SEGMENTS} "
            f"with RMSE > {ERROR_FLOOR:g}: RMSE ~ C h^p (that is T^(-p/2) in the triangle count T). "
            "Exact series have no fit.", "",
            "| target | scene | mode | order p | C | r^2 | segments |", "|---|---|---|---|---|---|---|"]
    for target, fits in result["fits"].items():
        for key, f in sorted(fits.items()):
            scene, mode = key.split("/")
            out.append(f"| {target} | {scene} | {mode.lower()} | {f['order']:.2f} | {f['constant']:.3g} | "
                       f"{f['r2']:.3f} | {f['points'][0]}-{f['points'][-1]} |")
    out += ["", "## Texture: every point", "",
            "| scene | segments | triangles | mode | seconds | Auto / Phong time | RMSE | max | p99 | highlight share "
            "| Auto faces F/G/P |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["target"] != "texture":
            continue
        hs = r.get("highlight_share")
        out.append(f"| {r['scene']} | {r['segments']} | {r['triangles']} | {_mode_name(r)} | {r['seconds']:.3f} | "
                   f"{_ratio(r)} | {_rmse_text(r)} | {r['max']:.3g} | {r['p99']:.3g} | "
                   f"{'' if hs is None or hs != hs else f'{hs:.3f}'} | {_counts(r.get('auto', {}).get('counts'))} |")
    autos = [r for r in rows if r["target"] == "texture" and r["mode"] == "AUTO" and "vs_phong_max" in r]
    if autos:
        worst = max(r["vs_phong_max"] / r["tolerance"] for r in autos)
        within = all(r["vs_phong_max"] <= r["tolerance"] + 1e-6 for r in autos)
        truth_ok = all(r["max"] <= r["phong_max"] + r["tolerance"] + 1e-6 for r in autos)
        out += ["", "## Auto's accuracy", "",
                f"Largest |Auto - Phong| over the covered texels: {worst:.2f} of the tolerance (over {len(autos)} "
                f"texture points); {'within' if within else 'NOT within'} the tolerance everywhere. Against the "
                f"truth, Auto's max error is {'at most' if truth_ok else 'NOT always at most'} Phong's plus the "
                "tolerance."]
    scal = [r for r in rows if r["target"] == "texture-scaling"]
    if scal:
        modes = list(dict.fromkeys(_mode_name(r) for r in scal))
        by_res = {}
        for r in scal:
            by_res.setdefault(r["resolution"], {})[_mode_name(r)] = r
        out += ["", "## Time against texels", "",
                f"The bake of the {scal[0]['segments']}-segment sphere, {scal[0]['triangles']} triangles.", "",
                "| resolution | covered texels | " + " | ".join(modes) + " | Auto / Phong time |",
                "|---|---|" + "---|" * (len(modes) + 1)]
        for res_, cells in sorted(by_res.items()):
            any_row = next(iter(cells.values()))
            auto_row = next((c for c in cells.values() if c["mode"] == "AUTO"), None)
            out.append(f"| {res_}^2 | {any_row['texels']} | "
                       + " | ".join(f"{cells[k]['seconds']:.3f} s" if k in cells else "" for k in modes)
                       + f" | {_ratio(auto_row) if auto_row else ''} |")
    rend = [r for r in rows if r["target"] == "render"]
    if rend:
        out += ["", "## Render: every point", "",
                "| scene | segments | mode | seconds | Auto / Phong time | pixels compared | RMSE | max | p99 |",
                "|---|---|---|---|---|---|---|---|---|"]
        for r in rend:
            out.append(f"| {r['scene']} | {r['segments']} | {r['mode'].lower()} | {r['seconds']:.3f} | {_ratio(r)} | "
                       f"{r['compared']} | {_rmse_text(r)} | {r['max']:.3g} | {r['p99']:.3g} |")
    return "\n".join(out) + "\n"


def _auto_cost_md(result, images) -> list[str]:
    cost = result.get("auto_cost") or {}
    if not cost:
        return []
    out = ["## Auto's cost against Phong", "",
           f"Auto's time over Phong's at the same point (same scene, tessellation and size); the goal is at most "
           f"{AUTO_COST_GOAL:g}. Timings on a shared machine are noisy: one point over the goal by a few percent "
           "may be noise, a pattern is not.", "",
           "| target | points | median | max | points over the goal |", "|---|---|---|---|---|"]
    for target, c in cost.items():
        out.append(f"| {target} | {c['points']} | {c['median']:.2f} | {c['max']:.2f} | {c['over_goal']} |")
    out += ["", f"![Auto's cost]({images}/auto_cost.png)", ""]
    return out


def _load(values) -> str:
    return "n/a" if not values else " / ".join(f"{v:.2f}" for v in values)


def _ratio(r) -> str:
    v = r.get("vs_phong_seconds")
    return "" if v is None else f"{v:.2f}"


def _counts(a):
    return "" if not a else "{}/{}/{}".format(a["FLAT"], a["GOURAUD"], a["PHONG"])


def _mode_name(r):
    return f"auto {r['tolerance']:g}" if r["mode"] == "AUTO" else r["mode"].lower()
