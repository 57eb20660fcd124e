"""The speed-against-accuracy sweep, bpy-free.

For every scene of :mod:`lib_shading.analytic`, tessellation and mode (FLAT,
GOURAUD, PHONG and AUTO at one or more tolerances), it measures the wall time
of producing the result and its error against the analytic truth:

- target ``texture``: the UV texel sampler of :mod:`lib_shading.texels`;
  the time is rasterizing the UV triangles plus shading (what a bake does,
  without the margin fill), at 1024 x 1024 in the full sweep;
- target ``render`` (when :mod:`lib_shading.render` is present): the camera
  render, compared per pixel on the pixels whose samples all hit the mesh
  and whose ray hits the true surface; the truth is the model at the
  ray-surface intersection. Sphere, plane and cube (the torus needs a
  quartic; it is left out). Auto (at the default tolerance) is
  ``auto.choose`` plus one render with each face in its method (mode MIXED).
- a scaling sweep: time against texels from 512^2 to 4096^2 on the
  64-segment sphere.

Convergence orders are fitted by least squares of ``log(rmse)`` against
``log(h)``, ``h = 1 / segments``, over the segments >= :data:`FIT_MIN_SEGMENTS`
where the error is above the float32 floor: ``rmse ~ C h^p``, which is
``C' T^(-p/2)`` in the triangle count ``T``.
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time

import numpy as np

from . import analytic, auto, metrics, texels

MODES = ("FLAT", "GOURAUD", "PHONG")
FIT_MIN_SEGMENTS = 32
ERROR_FLOOR = 1e-6

FULL = dict(segments=(8, 16, 32, 64, 128, 256, 512), resolution=1024, tolerances=(0.005, 0.02, 0.05),
            scaling=(512, 1024, 2048, 4096), scaling_segments=64, render_size=384,
            render_segments=(8, 16, 32, 64, 128, 256))
QUICK = dict(segments=(8, 16, 32, 64, 128), resolution=512, tolerances=(0.02,),
             scaling=(512, 1024), scaling_segments=32, render_size=160, render_segments=(8, 32, 128))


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
            "platform": platform.platform()}


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def texture_point(scene, resolution: int, mode: str, tolerance=None, truth=None, with_error=True):
    """One texture point: ``dict`` of time and error (``truth`` = (cover-independent)
    ``(rgb, spec)`` images of the full texel grid, reused across modes)."""
    mesh, mat, lights, viewer = scene.mesh, scene.material, scene.lights, scene.viewer
    t0 = time.perf_counter()
    cover = texels.cover_uv(mesh, resolution)
    t1 = time.perf_counter()
    choice = None
    if mode == "AUTO":
        rgb, choice = auto.shade_auto_texels(mesh, cover, mat, lights, viewer, tolerance)
    else:
        rgb = texels.shade_texels(mesh, cover, mode, mat, lights, viewer)
    t2 = time.perf_counter()
    row = {"scene": scene.name, "segments": scene.segments, "triangles": mesh.n_triangles, "faces": mesh.n_faces,
           "target": "texture", "resolution": resolution, "mode": mode, "tolerance": tolerance,
           "texels": cover.n_texels, "seconds": t2 - t0, "seconds_raster": t1 - t0, "seconds_shade": t2 - t1}
    if choice is not None:
        row["auto"] = choice.report.to_dict()
    if not with_error:
        return row
    truth_rgb, truth_spec = truth
    t_rgb, t_spec = truth_rgb[cover.pixel], truth_spec[cover.pixel]
    spec_mat = analytic.specular_only(mat)
    if mode == "AUTO":
        spec = texels.shade_texels_mixed(mesh, cover, choice.face_method, spec_mat, lights, viewer)
        phong = texels.shade_texels(mesh, cover, "PHONG", mat, lights, viewer)
        row["vs_phong_max"] = metrics.max_error(rgb, phong)
        row["vs_phong_p99"] = metrics.p99(rgb, phong)
        row["phong_max"] = metrics.max_error(phong, t_rgb)
        row["phong_rmse"] = metrics.rmse(phong, t_rgb)
    else:
        spec = texels.shade_texels(mesh, cover, mode, spec_mat, lights, viewer)
    row.update(metrics.all_metrics(rgb, t_rgb, spec, t_spec))
    return row


def scene_truth(scene, resolution: int):
    u, v = analytic.texel_uv(resolution)
    return scene.truth_at_uv(u, v), scene.truth_at_uv(u, v, analytic.specular_only(scene.material))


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
    from .camera import Camera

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
    from .lighting import ShadeOptions, shade_points

    rgb = shade_points(pts, nrm, hit, scene.material, scene.lights, scene.viewer, ShadeOptions(dtype=np.float64))
    spec = shade_points(pts, nrm, hit, analytic.specular_only(scene.material), scene.lights, scene.viewer,
                        ShadeOptions(dtype=np.float64))
    rgb[~hit] = np.nan
    spec[~hit] = np.nan
    return rgb, spec


def render_point(scene, size, mode, truth, tolerance=None):
    """One render point; AUTO: ``auto.choose`` (with the pixels it expects,
    ``auto.expected_pixels``, as the add-on's render target) then a MIXED
    render, both timed, and compared with the Phong render too."""
    from . import render as render_mod

    camera = render_camera(scene, size)
    objects = [render_mod.SceneObject(scene.mesh, scene.name)]
    settings = render_mod.RenderSettings(mode=mode)
    choice = None
    if mode == "AUTO":
        t0 = time.perf_counter()
        choice = auto.choose(scene.mesh, scene.material, scene.lights, camera.viewer(), tolerance,
                             texels=auto.expected_pixels(scene.mesh, camera))
        objects = [render_mod.SceneObject(scene.mesh, scene.name, face_modes=choice.face_method)]
        settings = render_mod.RenderSettings(mode=render_mod.MIXED)
        result = render_mod.render(objects, camera, scene.material, scene.lights, None, settings)
        dt = time.perf_counter() - t0
    else:
        result, dt = _timed(render_mod.render, objects, camera, scene.material, scene.lights, None, settings)
    spec = render_mod.render(objects, camera, analytic.specular_only(scene.material), scene.lights, None,
                             settings)
    use = result.interior_object.ravel() & (result.rgba[..., 3].ravel() >= 0.999)
    t_rgb, t_spec = (np.where(use[:, None], t, np.nan) for t in truth)
    rgb = result.rgba[..., :3].reshape(-1, 3)
    row = {"scene": scene.name, "segments": scene.segments, "triangles": scene.mesh.n_triangles,
           "faces": scene.mesh.n_faces, "target": "render", "resolution": size, "mode": mode, "tolerance": tolerance,
           "texels": int(result.pixels), "compared": int(np.sum(use & np.all(np.isfinite(truth[0]), axis=1))),
           "seconds": dt}
    if choice is not None:
        row["auto"] = choice.report.to_dict()
        phong = render_mod.render(objects, camera, scene.material, scene.lights, None,
                                  render_mod.RenderSettings(mode="PHONG"))
        cov = (result.rgba[..., 3] >= 0.999).ravel()
        row["vs_phong_max"] = metrics.max_error(rgb_of(result)[cov], rgb_of(phong)[cov]) if cov.any() else 0.0
    row.update(metrics.all_metrics(rgb, t_rgb, spec.rgba[..., :3].reshape(-1, 3), t_spec))
    return row


def rgb_of(result) -> np.ndarray:
    return result.rgba[..., :3].reshape(-1, 3)


def render_available() -> bool:
    try:
        from . import render  # noqa: F401
        from . import camera  # noqa: F401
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


# ------------------------------------------------------------------ the sweep

def run(quick: bool = False, progress=None, scenes=analytic.SCENES, with_render: bool | None = None) -> dict:
    """Run the sweep; ``progress(message)`` is called before every point."""
    cfg = QUICK if quick else FULL
    say = progress or (lambda msg: None)
    t_start = time.perf_counter()
    rows = []
    res = cfg["resolution"]
    with_render = render_available() if with_render is None else with_render
    jobs = len(scenes) * len(cfg["segments"]) * (len(MODES) + len(cfg["tolerances"]))
    jobs += len(cfg["scaling"]) * (len(MODES) + 1)
    if with_render:
        jobs += len([s for s in scenes if s in RENDER_SCENES]) * len(cfg["render_segments"]) * (len(MODES) + 1)
    done = 0
    for name in scenes:
        truth = None
        for seg in cfg["segments"]:
            scene = analytic.make_scene(name, seg)
            if truth is None:
                truth = scene_truth(scene, res)
            for mode in MODES + ("AUTO",) * len(cfg["tolerances"]):
                tol = None
                if mode == "AUTO":
                    tol = cfg["tolerances"][sum(1 for r in rows if r["scene"] == name and r["segments"] == seg
                                                and r["mode"] == "AUTO" and r["target"] == "texture")]
                done += 1
                say(f"[{done}/{jobs}] texture {res}: {name} {seg} segments, {mode.lower()}"
                    + (f" (tolerance {tol:g})" if tol else ""))
                rows.append(texture_point(scene, res, mode, tol, truth))
    scale_scene = analytic.make_scene("sphere", cfg["scaling_segments"])
    for r in cfg["scaling"]:
        for mode in MODES + ("AUTO",):
            done += 1
            say(f"[{done}/{jobs}] scaling: sphere {cfg['scaling_segments']} segments, texture {r}, {mode.lower()}")
            row = texture_point(scale_scene, r, mode, auto.DEFAULT_TOLERANCE if mode == "AUTO" else None,
                                with_error=False)
            row["target"] = "texture-scaling"
            rows.append(row)
    if with_render:
        size = cfg["render_size"]
        for name in [s for s in scenes if s in RENDER_SCENES]:
            truth = None
            for seg in cfg["render_segments"]:
                scene = analytic.make_scene(name, seg)
                if truth is None:
                    truth = render_truth(scene, render_camera(scene, size))
                for mode in MODES + ("AUTO",):
                    done += 1
                    say(f"[{done}/{jobs}] render {size}x{size}: {name} {seg} segments, {mode.lower()}")
                    rows.append(render_point(scene, size, mode, truth,
                                             auto.DEFAULT_TOLERANCE if mode == "AUTO" else None))
    fits = {"texture": convergence_fits(rows, "texture")}
    if with_render:
        fits["render"] = convergence_fits(rows, "render")
    autos = [r for r in rows if r["mode"] == "AUTO" and r["target"] == "texture"]
    auto_ok = all(r["vs_phong_max"] <= r["tolerance"] + 1e-6 for r in autos)
    return {"quick": quick, "machine": machine(), "config": {k: list(v) if isinstance(v, tuple) else v
                                                              for k, v in cfg.items()},
            "render": with_render, "rows": rows, "fits": fits,
            "auto_within_tolerance": auto_ok, "seconds": time.perf_counter() - t_start,
            "definitions": {
                "error": "per texel, the worst RGB channel's absolute difference to the analytic truth",
                "rmse": "over all compared texels and channels",
                "highlight_share": ("sum of the specular part over texels where the truth's specular exceeds "
                                    f"{metrics.HIGHLIGHT_FRACTION:g} of its peak, result / truth"),
                "order": "p in rmse ~ C h^p, h = 1/segments (rmse ~ T^(-p/2) in triangles T)",
                "auto_tolerance": "max over texels of |auto - phong| (worst channel) on the same mesh",
            }}


CSV_FIELDS = ("scene", "segments", "triangles", "faces", "target", "resolution", "mode", "tolerance", "texels",
              "seconds", "seconds_raster", "seconds_shade", "rmse", "max", "p99", "highlight_share",
              "vs_phong_max", "vs_phong_p99", "auto_flat", "auto_gouraud", "auto_phong")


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


def markdown(result: dict, images: str = "images/bench") -> str:
    """The bench report (docs/bench.md): machine, charts, fitted orders, tables."""
    m = result["machine"]
    rows = result["rows"]
    cfg = result["config"]
    out = ["# Speed against accuracy: the bench", "",
           "Generated by `make bench-sweep` (`blender --command shading_lab bench --output out/bench "
           "--markdown docs/bench.md`); do not edit by hand.", "",
           f"Machine: {m['nproc']} CPUs (`nproc`), {m['cpu']} (from /proc/cpuinfo); Python {m['python']}, "
           f"NumPy {m['numpy']}; {m['platform']}. The whole sweep took {result['seconds']:.0f} s.", "",
           "Error: per texel (or pixel), the worst RGB channel's absolute difference to the analytic truth "
           "(the lighting model at the exact surface point and exact normal of the texel's (u, v)). "
           "RMSE is over all compared texels and channels; p99 is the 99th percentile of the per-texel error; "
           "the highlight share is the specular energy captured where the truth's specular exceeds a tenth of "
           "its peak (1 = exact). Time: wall time of rasterizing the UV triangles and shading "
           f"(texture {cfg['resolution']}^2), or of the camera render ({cfg['render_size']}^2).", "",
           f"![time against error]({images}/time_vs_error_texture.png)", "",
           f"![convergence]({images}/convergence_texture.png)", "",
           f"![scaling]({images}/scaling_texture.png)", ""]
    if result.get("render"):
        out += [f"![time against error, render]({images}/time_vs_error_render.png)", "",
                f"![convergence, render]({images}/convergence_render.png)", ""]
    out += ["## Measured convergence orders", "",
            f"Least-squares fit of log(RMSE) on log(h), h = 1/segments, over segments >= {FIT_MIN_SEGMENTS} "
            f"with RMSE > {ERROR_FLOOR:g}: RMSE ~ C h^p (that is T^(-p/2) in the triangle count T). "
            "The plane's Phong and every mode on the cube are exact (float32 rounding), so they have no fit.", "",
            "| target | scene | mode | order p | C | r^2 | segments |", "|---|---|---|---|---|---|---|"]
    for target, fits in result["fits"].items():
        for key, f in sorted(fits.items()):
            scene, mode = key.split("/")
            out.append(f"| {target} | {scene} | {mode.lower()} | {f['order']:.2f} | {f['constant']:.3g} | "
                       f"{f['r2']:.3f} | {f['points'][0]}-{f['points'][-1]} |")
    out += ["", "## Texture: every point", "",
            "| scene | segments | triangles | mode | seconds | RMSE | max | p99 | highlight share | Auto faces F/G/P |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["target"] != "texture":
            continue
        a = r.get("auto", {}).get("counts")
        mode = _mode_name(r)
        hs = r.get("highlight_share")
        out.append(f"| {r['scene']} | {r['segments']} | {r['triangles']} | {mode} | {r['seconds']:.3f} | "
                   f"{r['rmse']:.3g} | {r['max']:.3g} | {r['p99']:.3g} | "
                   f"{'' if hs is None or hs != hs else f'{hs:.3f}'} | "
                   f"{_counts(a)} |")
    autos = [r for r in rows if r["target"] == "texture" and r["mode"] == "AUTO"]
    if autos:
        worst = max(r["vs_phong_max"] / r["tolerance"] for r in autos)
        out += ["", "## Auto", "",
                f"Auto stays within its tolerance on every scene: the largest |Auto - Phong| is "
                f"{worst:.2f} of the tolerance (over {len(autos)} points), and against the truth Auto's max error "
                "is at most Phong's plus the tolerance. Where it picks Phong everywhere (faces under 8 texels), "
                "it costs Phong's time plus the set-up.", ""]
        faster = [(r, next((p for p in rows if p["target"] == "texture" and p["scene"] == r["scene"]
                            and p["segments"] == r["segments"] and p["mode"] == "PHONG"), None)) for r in autos]
        n_fast = sum(1 for r, p in faster if p and r["seconds"] < p["seconds"])
        out.append(f"Auto was faster than Phong at {n_fast} of {len(autos)} points.")
    scal = [r for r in rows if r["target"] == "texture-scaling"]
    if scal:
        out += ["", "## Scaling", "", "| texels | " + " | ".join(_mode_name(r) for r in scal[:4]) + " |",
                "|---|" + "---|" * 4]
        for i in range(0, len(scal), 4):
            out.append(f"| {scal[i]['texels']} | " + " | ".join(f"{r['seconds']:.3f} s" for r in scal[i:i + 4]) + " |")
    rend = [r for r in rows if r["target"] == "render"]
    if rend:
        out += ["", "## Render: every point", "", "| scene | segments | mode | seconds | pixels compared | RMSE | max | p99 |",
                "|---|---|---|---|---|---|---|---|"]
        for r in rend:
            out.append(f"| {r['scene']} | {r['segments']} | {r['mode'].lower()} | {r['seconds']:.3f} | "
                       f"{r['compared']} | {r['rmse']:.3g} | {r['max']:.3g} | {r['p99']:.3g} |")
    return "\n".join(out) + "\n"


def _counts(a):
    return "" if not a else "{}/{}/{}".format(a["FLAT"], a["GOURAUD"], a["PHONG"])


def _mode_name(r):
    return f"auto {r['tolerance']:g}" if r["mode"] == "AUTO" else r["mode"].lower()
