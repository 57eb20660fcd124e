"""Side-by-side comparison with Eevee and Cycles.

    blender --command shading_lab compare SCENE.blend --engines eevee,cycles \\
        --modes flat,gouraud,phong --output DIR

For each mode it renders our image (the render target), and for each engine
the same camera view with the reference material (reference_material.py):
same size, Standard view transform, transparent film, box pixel filter of
1 px. The size is ``--size WxH``, ``--size full`` (the scene's own), or by
default the scene's size scaled down to DEFAULT_LONG_SIDE px on its longer
side. It writes into DIR:

- ``ours_<mode>.exr``, ``<engine>_<mode>.exr``: the linear float images;
- ``diff_<engine>_<mode>.png``: a heat map of the largest channel difference
  (black 0, through red and yellow, white at 4x the threshold);
- ``sheet.png``: the labelled side-by-side sheet (sheet.py: text by Blender's
  ``blf``, composed with OpenImageIO), with the figures of every pair and one
  colour bar;
- ``compare.json``: for each pair, RMSE, PSNR, max error and the fraction of
  compared object pixels over 0.016, from ``ImageBufAlgo.compare``, and the
  seconds of every render; ``size`` and ``scene_size`` (w, h) and
  ``sheet_layout`` (the sheet's boxes, see sheet.compose).

Pixel filtering (see docs/compare.md): Cycles jitters its samples over the
pixel, so silhouettes and creases are noisy at any sample count. The metrics
are computed on the *interior* object pixels: pixels whose sampled footprint
(and that of their 8 neighbours) lies on one object, and for FLAT on one face.
The same metrics over all object pixels are reported too (``all_pixels``).
"""

from __future__ import annotations

import json
import os
import tempfile
import time

import numpy as np

import bpy

from ..lib_shading.lighting import ShadingError
from ..lib_shading.render import edge_mask
from . import images, sheet
from .availability import NeedsSceneCamera
from .reference_material import ReferenceSetup

THRESHOLD = 0.016
ENGINES = ("cycles", "eevee")
DEFAULT_SAMPLES = {"cycles": 64, "eevee": 16}
#: Ours is supersampled s x s to the same box integral as the engines' 1 px box (docs/compare.md).
DEFAULT_SUPERSAMPLE = 4
#: The heat map's white: 4 x the threshold.
HEAT_TOP = 4 * THRESHOLD
ENGINE_LABELS = {"cycles": "Cycles", "eevee": "Eevee"}
#: Without --size, compare renders the scene's size scaled down to this longer side (docs/compare.md).
DEFAULT_LONG_SIDE = 640
MAX_SIZE = 16384


def engine_id(name: str) -> str:
    name = name.lower()
    if name == "cycles":
        return "CYCLES"
    if name in ("eevee", "blender_eevee", "blender_eevee_next"):
        ids = {e.identifier for e in bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items}
        return "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in ids else "BLENDER_EEVEE"
    if name.upper() in ("CYCLES", "BLENDER_EEVEE", "BLENDER_EEVEE_NEXT", "BLENDER_WORKBENCH"):
        return name.upper()
    raise ShadingError(f"unknown engine {name!r}: use cycles or eevee")


class _Saved:
    """Set attributes and put them back."""

    def __init__(self):
        self.items = []

    def set(self, owner, attr, value):
        if owner is None or not hasattr(owner, attr):
            return
        self.items.append((owner, attr, getattr(owner, attr)))
        setattr(owner, attr, value)

    def restore(self):
        for owner, attr, value in reversed(self.items):
            try:
                setattr(owner, attr, value)
            except (AttributeError, TypeError, ReferenceError):
                pass
        self.items.clear()


def _setup_engine(scene, engine: str, samples: int, saved: _Saved, physical: bool):
    r = scene.render
    saved.set(r, "engine", engine)
    saved.set(r, "film_transparent", True)
    saved.set(r, "use_compositing", False)
    saved.set(r, "use_sequencer", False)
    saved.set(r, "filter_size", 0.01 if engine != "CYCLES" else r.filter_size)
    vs = scene.view_settings
    saved.set(vs, "view_transform", "Standard")
    saved.set(vs, "look", "None")
    saved.set(vs, "exposure", 0.0)
    saved.set(vs, "gamma", 1.0)
    saved.set(vs, "use_curve_mapping", False)
    if engine == "CYCLES":
        c = scene.cycles
        saved.set(c, "device", "CPU")
        saved.set(c, "samples", int(samples))
        saved.set(c, "use_adaptive_sampling", False)
        saved.set(c, "use_denoising", False)
        saved.set(c, "pixel_filter_type", "BOX")
        saved.set(c, "filter_width", 1.0)
        saved.set(c, "seed", 0)
        saved.set(c, "use_light_tree", False)
        for name in ("max_bounces", "diffuse_bounces", "glossy_bounces", "transmission_bounces",
                     "volume_bounces", "transparent_max_bounces"):
            saved.set(c, name, 0)
        saved.set(c, "sample_clamp_direct", 0.0)
        saved.set(c, "sample_clamp_indirect", 0.0)
        saved.set(c, "caustics_reflective", False)
        saved.set(c, "caustics_refractive", False)
        saved.set(c, "blur_glossy", 0.0)
    else:
        e = scene.eevee
        saved.set(e, "taa_render_samples", int(samples))
        saved.set(e, "use_shadows", False)
        saved.set(e, "use_raytracing", False)
        saved.set(e, "use_gtao", False)
        saved.set(e, "use_bloom", False)


def _render_to_array(scene) -> np.ndarray:
    bpy.ops.render.render(write_still=False)
    img = bpy.data.images["Render Result"]
    fd, path = tempfile.mkstemp(prefix="shading_lab_ref_", suffix=".exr")
    os.close(fd)
    try:
        s = scene.render.image_settings
        saved = _Saved()
        saved.set(s, "file_format", "OPEN_EXR")
        saved.set(s, "color_depth", "32")
        saved.set(s, "color_mode", "RGBA")
        saved.set(s, "exr_codec", "ZIP")
        try:
            img.save_render(path, scene=scene)
        finally:
            saved.restore()
        return images.read_rgba(path)
    finally:
        os.remove(path)


def engine_render(context, params, engine: str = "cycles", kind: str = "FORMULA", samples: int | None = None,
                  per_light: bool | None = None):
    """Render the camera view with ``engine`` and the reference material.

    Returns ``(rgba (h, w, 4) float32 row 0 at the bottom, seconds)``. The
    scene is put back as it was. For ``PHYSICAL``, each light is rendered on
    its own and the images summed (exact for delta lights: Cycles picks one
    light per sample, which is noisy with several).
    """
    scene = context.scene
    eng = engine_id(engine)
    if samples is None:
        samples = DEFAULT_SAMPLES["cycles" if eng == "CYCLES" else "eevee"]
    kind = kind.upper()
    if per_light is None:
        per_light = kind == "PHYSICAL"
    saved = _Saved()
    t0 = time.perf_counter()
    try:
        _setup_engine(scene, eng, samples, saved, kind == "PHYSICAL")
        depth = int(getattr(params, "reflection_depth", 0))
        if eng == "CYCLES" and kind == "FORMULA" and depth > 1:
            # Mirrors (spec 11): Cycles counts the light that the last mirror
            # ray meets (an emitting surface, the World) as direct light, so
            # a Reflection Depth of d is d - 1 glossy bounces (measured between
            # two facing mirrors: 0 and 1 bounces give one reflection, 2 and 3
            # give three).
            saved.set(scene.cycles, "max_bounces", depth - 1)
            saved.set(scene.cycles, "glossy_bounces", depth - 1)
        with ReferenceSetup(context, params, kind):
            if not per_light:
                rgba = _render_to_array(scene)
            else:
                from .reference_material import light_objects

                lights = light_objects(scene, context.evaluated_depsgraph_get(), params.lights)
                rgba = None
                for keep in lights:
                    for other in lights:
                        saved.set(other, "hide_render", other is not keep)
                    part = _render_to_array(scene)
                    if rgba is None:
                        rgba = part
                    else:
                        rgba[..., :3] += part[..., :3]
                        rgba[..., 3] = np.maximum(rgba[..., 3], part[..., 3])
                if rgba is None:
                    rgba = _render_to_array(scene)
    finally:
        saved.restore()
    return rgba, time.perf_counter() - t0


# --------------------------------------------------------------------------- metrics

def erode(mask: np.ndarray, radius: int = 1) -> np.ndarray:
    """Pixels whose (2r+1)^2 neighbourhood is all in ``mask``."""
    out = mask.copy()
    h, w = mask.shape
    padded = np.pad(mask, radius, constant_values=False)
    for dy in range(-radius, radius + 1):
        for dx in range(-radius, radius + 1):
            out &= padded[radius + dy:radius + dy + h, radius + dx:radius + dx + w]
    return out


def compare_arrays(ours: np.ndarray, ref: np.ndarray, mask: np.ndarray, threshold: float = THRESHOLD) -> dict:
    """Metrics of RGB over ``mask`` pixels, by ``ImageBufAlgo.compare``.

    Outside the mask both images are set to 0, so OpenImageIO's counts are
    the masked pixels' counts; its RMSE over all pixels is rescaled to the
    masked pixels."""
    import OpenImageIO as oiio
    from OpenImageIO import ImageBufAlgo

    n = int(np.count_nonzero(mask))
    h, w = mask.shape
    if n == 0:
        return {"pixels": 0, "rmse": 0.0, "psnr": float("inf"), "max_error": 0.0, "mean_error": 0.0,
                "fraction_over": 0.0, "over": 0, "threshold": threshold}
    bufs = []
    for img in (ours, ref):
        rgb = np.where(mask[..., None], np.asarray(img[..., :3], np.float32), 0.0).astype(np.float32)
        buf = oiio.ImageBuf(oiio.ImageSpec(w, h, 3, oiio.FLOAT))
        buf.set_pixels(oiio.ROI(0, w, 0, h, 0, 1, 0, 3), np.ascontiguousarray(rgb[::-1]))
        bufs.append(buf)
    res = ImageBufAlgo.compare(bufs[0], bufs[1], threshold, 1e30)
    total = w * h
    rmse = float(res.rms_error) * float(np.sqrt(total / n))
    return {
        "pixels": n,
        "rmse": rmse,
        "psnr": float(20 * np.log10(1.0 / rmse)) if rmse > 0 else float("inf"),
        "max_error": float(res.maxerror),
        "mean_error": float(res.meanerror) * total / n,
        "over": int(res.nfail),
        "fraction_over": int(res.nfail) / n,
        "threshold": threshold,
    }


def compared_mask(ours_result, ref: np.ndarray, mode: str, edges: np.ndarray | None = None) -> np.ndarray:
    """Interior object pixels (see the module docstring): fully covered in
    both images, every sample on one object (FLAT: one face), and no
    silhouette or crease edge through the pixel or its neighbours (``edges``,
    from ``lib_shading.render.edge_mask``)."""
    interior = ours_result.interior_face if mode == "FLAT" else ours_result.interior_object
    mask = erode(interior, 1) & (ref[..., 3] > 0.999) & (ours_result.rgba[..., 3] > 0.999)
    if edges is not None:
        mask &= ~edges
    return mask


def heat_map(ours: np.ndarray, ref: np.ndarray, threshold: float = THRESHOLD) -> np.ndarray:
    """``(h, w, 4)`` display-ready (sRGB-encoded) heat map of the largest channel error."""
    err = np.abs(np.asarray(ours[..., :3], np.float64) - np.asarray(ref[..., :3], np.float64)).max(axis=2)
    rgb = sheet.heat_colours(err / (4 * threshold))
    cover = np.maximum(ours[..., 3], ref[..., 3]) > 0
    out = np.zeros(err.shape + (4,), np.float32)
    out[..., :3] = np.where(cover[..., None], rgb, 0.12)
    out[..., 3] = 1.0
    return out


# --------------------------------------------------------------------------- the sheet

def _display(rgba: np.ndarray, background=0.18) -> np.ndarray:
    """Linear premultiplied (row 0 at the bottom) -> sRGB over grey, row 0 at the top."""
    a = np.clip(rgba[..., 3:4], 0, 1)
    lin = rgba[..., :3] + (1 - a) * background
    out = np.ones(rgba.shape[:2] + (4,), np.float32)
    out[..., :3] = images.srgb_encode(lin)
    return out[::-1]


def reference_for(params, engine: str, lights) -> tuple[str, str]:
    """The reference to compare with and what it lacks: ``(kind, lacks)``.

    With ray-traced shadows Cycles' Diffuse BSDF (``PHYSICAL``: direct light,
    radius 0, which traces shadows) is exact where the model is its diffuse
    term alone: PHYSICAL units, Ka = Ks = 0, no area light. Elsewhere the
    node-tree reference (``FORMULA``) is used; it casts no shadows, and
    ``lacks`` says so ("" when nothing is missing)."""
    if getattr(params, "shadows", "OFF") != "RAY_TRACED":
        return "FORMULA", ""
    exact = (engine_id(engine) == "CYCLES" and params.units == "PHYSICAL" and params.ka == 0 and params.ks == 0
             and all(light.kind in ("POINT", "SUN", "SPOT") for light in lights))
    if exact:
        return "PHYSICAL", ""
    return "FORMULA", ("shadows: the reference casts none (exact only in Cycles with Physical units, "
                       "Ka = Ks = 0 and no area light)")


def _figures(m: dict, engine_label: str) -> list:
    """The lines of figures under one difference tile."""
    a = m["all_pixels"]
    lacks = [f"reference lacks {m['reference_lacks']}"] if m.get("reference_lacks") else []
    return lacks + [
        f"over {m['threshold']:g}: {100 * m['fraction_over']:.2f} % ({m['over']} of {m['pixels']} px)",
        f"RMSE {m['rmse']:.3g}   max {m['max_error']:.3g}",
        f"pixels compared: {m['pixels']} interior of {a['pixels']} all",
        f"all pixels: {100 * a['fraction_over']:.2f} % over, RMSE {a['rmse']:.3g}",
        f"seconds: Shading Lab {m['seconds_ours']:.1f}, {engine_label} {m['seconds_engine']:.1f}",
    ]


def _title(scene, params, objects, engines, samples, size, blend_path) -> list:
    """The title block: what was compared, with which settings, on which Blender."""
    p = params
    names = [o.name for o in objects]
    shown = ", ".join(names[:6]) + (f" and {len(names) - 6} more" if len(names) > 6 else "")
    scene_name = os.path.basename(blend_path) if blend_path else f"scene {scene.name}"
    engine_text = " and ".join(f"{ENGINE_LABELS[e]} ({samples[e]} samples)" for e in engines)
    rgb = lambda c: "(" + ", ".join(f"{v:.2g}" for v in c) + ")"   # noqa: E731
    settings = [
        f"Ka {p.ka:g}, Kd {p.kd:g}, Ks {p.ks:g}, n {p.shininess:g}",
        f"Cd {rgb(p.base_color)}, Cs {rgb(p.specular_color)}, Ia {rgb(p.ambient_color)}",
        f"{p.specular_model.title()} specular", f"{p.normals.lower()} normals",
        f"attenuation {p.attenuation.lower().replace('_', '-')}", f"{p.units.lower()} units",
        f"{p.interpolation.lower()} interpolation", f"ours {p.supersample}x{p.supersample} supersampled",
        f"shadows {getattr(p, 'shadows', 'OFF').lower().replace('_', '-')}",
        f"Kr {p.kr:g}, reflection depth {p.reflection_depth}", f"{p.visibility.lower()} visibility",
        f"{size[0]}x{size[1]} px", f"Blender {bpy.app.version_string}",
    ]
    return [
        f"Shading Lab against {engine_text} · {scene_name} · object{'s' if len(names) != 1 else ''} {shown}",
        settings,
        [f"Figures over the interior object pixels (no silhouette or crease; FLAT: one face), "
         f"\"all\" over every object pixel; threshold {THRESHOLD:g} on the largest channel difference"],
    ]


def colour_bar() -> "sheet.ColourBar":
    return sheet.ColourBar(
        top=HEAT_TOP, ticks=[k * THRESHOLD for k in range(int(round(HEAT_TOP / THRESHOLD)) + 1)],
        caption=[f"Difference tiles: the largest channel difference |ours - reference| (linear), one scale "
                 f"for the whole sheet, black 0 to white {HEAT_TOP:g} (4 x the threshold {THRESHOLD:g}) "
                 f"and above; grey: no object"])


# --------------------------------------------------------------------------- the job

def scene_size(scene) -> tuple[int, int]:
    """The scene's render size in pixels (resolution times percentage, as the render target uses it)."""
    from ..lib_shading import camera as camera_mod

    r = scene.render
    return tuple(camera_mod.render_size(r.resolution_x, r.resolution_y, r.resolution_percentage))


def default_size(full: tuple[int, int], long_side: int = DEFAULT_LONG_SIDE) -> tuple[int, int]:
    """``full`` scaled down (aspect kept, never up) so that its longer side is at most ``long_side``."""
    w, h = full
    k = min(1.0, long_side / max(w, h))
    return max(1, round(w * k)), max(1, round(h * k))


def run_compare(context, params, engines, modes, out_dir, samples=None, supersample=None,
                progress=None, write_atomic=None, log=None, size=None) -> dict:
    """Render ours and each engine's reference for each mode at ``size`` ((w, h) px; None: the scene's);
    write the files; return compare.json's data (with ``sheet_layout``: sheet.compose's boxes)."""
    scene = context.scene
    saved = _Saved()
    full = scene_size(scene)
    if size is not None and tuple(size) != full:
        saved.set(scene.render, "resolution_x", int(size[0]))
        saved.set(scene.render, "resolution_y", int(size[1]))
        saved.set(scene.render, "resolution_percentage", 100)
    try:
        return _run_compare(context, params, engines, modes, out_dir, samples or {}, supersample,
                            progress, write_atomic, log, full)
    finally:
        saved.restore()


def _run_compare(context, params, engines, modes, out_dir, samples, supersample, progress, write_atomic, log,
                 full) -> dict:
    from . import render as render_target

    write = write_atomic or (lambda p, f: f(p))
    samples = {e: int(samples.get(e, DEFAULT_SAMPLES[e])) for e in engines}
    size = scene_size(context.scene)
    report = {"blender_version": bpy.app.version_string, "threshold": THRESHOLD, "modes": {}, "renders": [],
              "mask": "interior object pixels (1 px eroded); FLAT: interior face pixels",
              "scene": bpy.data.filepath, "size": list(size), "scene_size": list(full)}
    sheet_rows = []
    steps = len(modes) * (1 + len(engines))
    done = 0
    p = objs = None
    for mode in modes:
        p = params.with_overrides(mode=mode, target="RENDER")
        p = p.with_overrides(supersample=int(supersample or DEFAULT_SUPERSAMPLE))
        p.validate()
        t0 = time.perf_counter()
        ours, camera, objs, lights, *_ = render_target.render_arrays(context, p)
        t_ours = time.perf_counter() - t0
        report["renders"].append({"what": f"ours_{mode.lower()}", "seconds": t_ours,
                                  "supersample": p.supersample})
        path = os.path.join(out_dir, f"ours_{mode.lower()}.exr")
        write(path, lambda tmp, a=ours.rgba: images.write_rgba(tmp, a))
        done += 1
        if progress:
            progress(done / steps)
        edges = edge_mask(objs, camera, p.mode, p.normals)
        cells = [sheet.Cell(_display(ours.rgba))]
        entry = {}
        for engine in engines:
            n = samples[engine]
            kind, lacks = reference_for(p, engine, lights)
            ref, secs = engine_render(context, p, engine, kind, n)
            report["renders"].append({"what": f"{engine}_{mode.lower()}", "seconds": secs, "samples": n})
            write(os.path.join(out_dir, f"{engine}_{mode.lower()}.exr"), lambda tmp, a=ref: images.write_rgba(tmp, a))
            mask = compared_mask(ours, ref, p.mode, edges)
            objects = (ours.rgba[..., 3] > 0) | (ref[..., 3] > 0)
            metrics = compare_arrays(ours.rgba, ref, mask)
            metrics["all_pixels"] = compare_arrays(ours.rgba, ref, objects)
            metrics["seconds_ours"] = t_ours
            metrics["seconds_engine"] = secs
            metrics["reference"] = "diffuse BSDF" if kind == "PHYSICAL" else "node tree"
            metrics["reference_lacks"] = lacks
            entry[engine] = metrics
            heat = heat_map(ours.rgba, ref)
            write(os.path.join(out_dir, f"diff_{engine}_{mode.lower()}.png"),
                  lambda tmp, a=heat: images.write_rgba(tmp, a, 8))
            cells.append(sheet.Cell(_display(ref)))
            cells.append(sheet.Cell(heat[::-1], _figures(metrics, ENGINE_LABELS[engine])))
            done += 1
            if progress:
                progress(done / steps)
            if log:
                log(f"{mode.lower()} vs {engine}: {100 * metrics['fraction_over']:.2f}% over {THRESHOLD}, "
                    f"RMSE {metrics['rmse']:.4g}, {secs:.2f} s")
        report["modes"][mode] = entry
        sheet_rows.append((mode.title(), cells))
    heads = ["Shading Lab"]
    for engine in engines:
        heads += [ENGINE_LABELS[engine], f"difference ({ENGINE_LABELS[engine]})"]
    title = _title(context.scene, p, objs, engines, samples, size, bpy.data.filepath)
    sheet_path = os.path.join(out_dir, "sheet.png")
    report["sheet_layout"] = sheet.compose(sheet_path, title, heads, sheet_rows, colour_bar(), write_atomic)
    report["sheet"] = sheet_path
    data = json.dumps(report, indent=2)

    def write_json(tmp):
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(data + "\n")
    write(os.path.join(out_dir, "compare.json"), write_json)
    return report


# --------------------------------------------------------------------------- the command line

def add_arguments(p):
    from .cli_common import add_shade_arguments

    p.add_argument("scene", metavar="SCENE.blend", help="the .blend file to open (it is not changed)")
    # The camera view of every visible mesh, in each mode of --modes (not Auto), into files only: the options
    # of one object, one target, Auto or one Blender datablock do not apply; supersampling has its own default.
    add_shade_arguments(p, leave_out=("object", "mode", "tolerance", "target", "supersample", "resolution",
                                      "margin", "attribute_name", "image_name", "overwrite"))
    p.add_argument("--engines", default="eevee,cycles", metavar="{eevee,cycles}[,...]",
                   help="the engines to compare with, comma-separated; default: eevee,cycles")
    p.add_argument("--modes", default="flat,gouraud,phong", metavar="{flat,gouraud,phong}[,...]",
                   help="the modes to render, comma-separated; default: flat,gouraud,phong")
    p.add_argument("--supersample", type=int, metavar="S",
                   help=f"our render's S x S samples per pixel, 1-16; default: {DEFAULT_SUPERSAMPLE} "
                        "(the same box integral as the engines' 1 px box filter)")
    p.add_argument("--samples", type=int, metavar="N",
                   help=f"Cycles samples per pixel; default: {DEFAULT_SAMPLES['cycles']}")
    p.add_argument("--eevee-samples", type=int, metavar="N",
                   help=f"Eevee samples per pixel; default: {DEFAULT_SAMPLES['eevee']}")
    p.add_argument("--size", type=parse_size, metavar="WxH|full",
                   help=f"render size for every renderer: WxH pixels, or 'full' for the scene's own size "
                        f"(resolution x percentage); default: the scene's size scaled down to "
                        f"{DEFAULT_LONG_SIDE} px on its longer side (docs/compare.md)")
    p.add_argument("--output", required=True, metavar="DIR",
                   help="the folder for the sheet, the images and compare.json (required)")


def parse_size(text: str):
    """``--size``: 'full' -> "full"; 'WxH' -> (w, h) in pixels."""
    import argparse

    value = text.strip().lower()
    if value == "full":
        return "full"
    try:
        w, h = (int(v) for v in value.replace("×", "x").split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH (for example 640x360) or full, got {text!r}") from None
    if not (1 <= w <= MAX_SIZE and 1 <= h <= MAX_SIZE):
        raise argparse.ArgumentTypeError(f"width and height must be 1 to {MAX_SIZE} pixels, got {text!r}")
    return w, h


def run(args) -> int:
    import sys

    from . import cli_common as cli

    engines = [e.strip().lower() for e in args.engines.split(",") if e.strip()]
    modes = [m.strip().upper() for m in args.modes.split(",") if m.strip()]
    for e in engines:
        if e not in ENGINES:
            raise cli.CliError(f"--engines: unknown engine {e!r}: use eevee, cycles")
    for m in modes:
        if m not in ("FLAT", "GOURAUD", "PHONG"):
            raise cli.CliError(f"--modes: unknown mode {m.lower()!r}: use flat, gouraud, phong")
    if not engines or not modes:
        raise cli.CliError("name at least one engine and one mode")
    out_dir = os.path.abspath(args.output)
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise cli.CliError(f"--output {args.output}: exists and is not a folder")
    if not os.path.isdir(os.path.dirname(out_dir)):
        raise cli.CliError(f"--output {args.output}: the folder {os.path.dirname(out_dir)} does not exist")
    scene = cli.open_scene(args.scene)
    params = cli.params_from_args(scene, args)
    if scene.camera is None:
        raise cli.CliError("the scene has no camera: compare renders the camera view")
    full = scene_size(scene)
    if args.size == "full":
        size, why = full, "the scene's size"
    elif args.size is not None:
        size, why = args.size, "--size"
    else:
        size = default_size(full)
        why = (f"the scene's {full[0]}x{full[1]} scaled to {DEFAULT_LONG_SIDE} px; --size full for the scene's size"
               if size != full else "the scene's size")
    print(f"shading_lab: comparing at {size[0]}x{size[1]} px ({why})", file=sys.stderr)
    os.makedirs(out_dir, exist_ok=True)
    samples = {}
    if args.samples:
        samples["cycles"] = args.samples
    if args.eevee_samples:
        samples["eevee"] = args.eevee_samples
    report = run_compare(bpy.context, params, engines, modes, out_dir, samples, args.supersample,
                         progress=cli.progress_printer(), write_atomic=cli.write_atomic,
                         log=lambda msg: print(f"shading_lab: {msg}", file=sys.stderr), size=size)
    print(f"shading_lab: compared {', '.join(m.lower() for m in modes)} with {', '.join(engines)} "
          f"at {size[0]}x{size[1]} px -> {report['sheet']}")
    return 0


# --------------------------------------------------------------------------- the UI button

class SHADINGLAB_OT_compare(NeedsSceneCamera, bpy.types.Operator):
    """Render the camera view with Shading Lab and with Eevee and Cycles (reference
    material), and open the side-by-side sheet"""

    bl_idname = "shading_lab.compare"
    bl_label = "Compare with Eevee/Cycles"
    bl_options = {"REGISTER"}

    directory: bpy.props.StringProperty(name="Folder", subtype="DIR_PATH",
                                        description="Where the sheet, images and compare.json go")
    engines: bpy.props.StringProperty(name="Engines", default="eevee,cycles")
    modes: bpy.props.StringProperty(name="Modes", default="flat,gouraud,phong")
    full_size: bpy.props.BoolProperty(
        name="Full Size", default=False,
        description=f"Render at the scene's own size; off: scaled down to {DEFAULT_LONG_SIDE} px on the longer side")

    def invoke(self, context, event):
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        if not self.directory:
            self.report({"ERROR"}, "Choose a folder for the comparison")
            return {"CANCELLED"}
        wm = context.window_manager
        wm.progress_begin(0, 100)
        try:
            params = context.scene.shading_lab.to_params()
            engines = [e.strip() for e in self.engines.split(",") if e.strip()]
            modes = [m.strip().upper() for m in self.modes.split(",") if m.strip()]
            os.makedirs(bpy.path.abspath(self.directory), exist_ok=True)
            full = scene_size(context.scene)
            report = run_compare(context, params, engines, modes, bpy.path.abspath(self.directory),
                                 progress=lambda f: wm.progress_update(int(100 * f)),
                                 size=full if self.full_size else default_size(full))
        except ShadingError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        img = bpy.data.images.load(report["sheet"], check_existing=True)
        img.reload()
        from .image_store import show_in_image_editor

        show_in_image_editor(context, img)
        self.report({"INFO"}, f"Comparison written to {report['sheet']}")
        return {"FINISHED"}


classes = (SHADINGLAB_OT_compare,)
register, unregister = bpy.utils.register_classes_factory(classes)
