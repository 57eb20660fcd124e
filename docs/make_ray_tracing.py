"""Make docs/ray-tracing.md's measurements and pictures: forward tracing's cost
against backward tracing, with the product's own ray engine.

    .venv/blender-5.3/bin/python docs/make_ray_tracing.py      (or: make ray-tracing)

bpy-free. The scene: a UV sphere on a floor, one point light, a camera.
Lighting: diffuse only (Ka = Ks = 0, Kd = 0.8), inverse-square fall-off,
with the light's shadow, so that light carried forward from the lamp and
light gathered backward from the eye are the same quantity.

- **Backward** (the reference, one ray per pixel and one shadow ray): the
  product's render with ray-cast visibility (``lib_shading.render``,
  ``visibility="RAYS"``) gives each pixel's surface point and the lecture's
  model there; a shadow ray to the light (``trace.intersect_p``) keeps it
  or not.
- **Forward**: N photons leave the light in uniformly random directions
  (flux ``4 pi Il / N`` each); ``trace.intersect`` finds each one's first
  hit; there it scatters once, diffusely (cosine-weighted about the
  surface's geometric normal). It counts if its new direction lies within
  the solid angle of one pixel around the direction to the eye, and the
  eye is unoccluded from the hit (``trace.intersect_p``); it is then
  credited to the pixel the hit projects to, with the weight that makes
  the sum an unbiased estimate of that pixel's value in the lecture's model
  (``pi Kd phi / (Omega_pix^2 d^2)``, ``d`` the hit's distance to the eye,
  times ``max(0, Ns.L) / |Ng.L|`` for the interpolated normal the model uses).

The demo's scene (``examples/demo.py``: a UV sphere, Suzanne in her own blue
material, a checker floor) is drawn three times by the product's render:
the local model, then with the light's ray-traced shadow (where this build
has shadows), then with the floor a mirror (Kr 0.35, Reflection Depth 2).
Its meshes are made with ``bpy.ops`` as the demo makes them and read into
``lib_shading`` here (this needs the ``bpy`` module, not the extension).

Charted against N (10^4 to 10^7, cumulative): the share of the lit
pixels that any photon reached, and the image's relative RMS error against
the backward image. Every number in docs/ray-tracing.md is measured here.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "lib_shading", "tests"))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from conftest import make_uv_sphere  # noqa: E402
from lib_shading import bvh as bvh_mod, surface, trace  # noqa: E402
from lib_shading.camera import Camera  # noqa: E402
from lib_shading.geometry import Mesh  # noqa: E402
from lib_shading.lighting import Light, Material, ShadeOptions  # noqa: E402
from lib_shading.render import RenderSettings, SceneObject, render  # noqa: E402
from test_camera import look  # noqa: E402

OUT = os.path.join(HERE, "images", "ray-tracing")
PAGE = os.path.join(HERE, "ray-tracing.md")
MILESTONES = [10 ** 4, 3 * 10 ** 4, 10 ** 5, 3 * 10 ** 5, 10 ** 6, 3 * 10 ** 6, 10 ** 7]
BATCH = 1 << 18
SIZES = [(64, 48), (16, 12)]
LIGHT = np.array([2.0, -2.5, 4.0])
IL = 20.0
KD = 0.8
SEED = 7


def scene():
    sphere = make_uv_sphere(48, 24)
    sphere.matrix_world = np.eye(4)
    sphere.matrix_world[:3, 3] = (0.0, 0.0, 1.0)
    floor = Mesh.from_faces(np.array([[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]], float), [[0, 1, 2, 3]])
    floor.corner_normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    return [SceneObject(sphere, "Sphere"), SceneObject(floor, "Floor")]


def camera(w, h):
    return Camera(matrix_world=look((0.0, -7.0, 2.5), (0.0, 0.0, 0.7)), width=w, height=h, lens=35)


def world_triangles(objects):
    """``(t, 3, 3)`` world corners and ``(t, 3, 6)`` PHONG corners (position, normal) of every triangle."""
    geometry = surface.SurfaceGeometry.build([o.mesh for o in objects], "ANGLE", origin=np.zeros(3))
    tris, corners = [], []
    for sob in geometry.objects:
        m = sob.mesh
        tris.append(sob.world.positions[m.corner_verts[m.tri_corners]])
        corners.append(surface.corner_table(m, surface.PHONG, sob.world, np.zeros(3)))
    return np.concatenate(tris), np.concatenate(corners)


def pixel_solid_angle(cam, px, py):
    """Solid angle (sr) of the pixel at (px, py), seen from the eye."""
    _, d = cam.pixel_ray(px, py)                    # unit depth
    cos = 1.0 / np.linalg.norm(d, axis=1)
    return cos ** 3 * cam.ycor / cam.scale ** 2


def backward(objects, cam, tree):
    """The reference image ``(h, w)`` and its ray counts."""
    mat = Material(ka=0.0, kd=KD, ks=0.0)
    light = Light("POINT", position=LIGHT, color=(IL, IL, IL))
    opts = ShadeOptions(attenuation="INVERSE_SQUARE")
    res = render(objects, cam, mat, [light], opts, RenderSettings("PHONG", "ANGLE", visibility="RAYS"), keep=True)
    origin = res.surface.geometry.origin
    img = np.zeros(cam.width * cam.height)
    shadow_rays = 0
    for ch in res.surface.chunks:
        p = ch.position.T.astype(np.float64) + origin
        n = ch.normal.T.astype(np.float64)
        col = res.rgba.reshape(-1, 4)[ch.index, 0]
        o = trace.offset_ray_origin(trace.to_local(tree, p), np.sign(np.einsum("ij,ij->i", n, LIGHT - p))[:, None] * n)
        dirs = (LIGHT - tree.origin).astype(np.float32) - o
        blocked = trace.intersect_p(tree, o, dirs, 1.0)
        shadow_rays += len(p)
        img[ch.index] = np.where(blocked, 0.0, col)
    return img.reshape(cam.height, cam.width), res.rays, shadow_rays


def forward(objects, cam, tree, tri, corners, reference, rng):
    """Emit photons in batches; at each milestone N record the share of
    lit pixels reached and the relative RMS error. Returns rows."""
    W, H = cam.width, cam.height
    acc = np.zeros(H * W)
    reached = np.zeros(H * W, bool)
    covered = reference.reshape(-1) > 0            # lit and seen (shadowed pixels have nothing to estimate)
    rows, emitted, t0 = [], 0, time.perf_counter()
    counted_total = 0
    mean_ref = reference.reshape(-1)[covered].mean()
    for target in MILESTONES:
        while emitted < target:
            n = min(BATCH, target - emitted)
            emitted += n
            # Uniform directions on the sphere.
            z = rng.uniform(-1.0, 1.0, n)
            phi = rng.uniform(0.0, 2 * np.pi, n)
            r = np.sqrt(1 - z * z)
            d = np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)
            o = np.broadcast_to(trace.to_local(tree, LIGHT[None]), (n, 3))
            hits = trace.intersect(tree, o, d.astype(np.float32), np.inf, threads=2)
            k = np.flatnonzero(hits.hit)
            t = hits.tri[k].astype(np.int64)
            bc = np.stack([1 - hits.b1[k] - hits.b2[k], hits.b1[k], hits.b2[k]], 1).astype(np.float64)
            p = np.einsum("kv,kvc->kc", bc, tri[t])
            ns = np.einsum("kv,kvc->kc", bc, corners[t][:, :, 3:])
            ns /= np.maximum(np.linalg.norm(ns, axis=1, keepdims=True), 1e-30)
            ng = np.cross(tri[t, 1] - tri[t, 0], tri[t, 2] - tri[t, 0])
            ng /= np.linalg.norm(ng, axis=1, keepdims=True)
            to_light = LIGHT - p
            to_light /= np.linalg.norm(to_light, axis=1, keepdims=True)
            ngl = np.einsum("ij,ij->i", ng, to_light)
            ng *= np.sign(ngl)[:, None]                          # the lit side
            ngl = np.abs(ngl)
            # One diffuse bounce, cosine-weighted about the geometric normal.
            u1, u2 = rng.uniform(size=len(k)), rng.uniform(size=len(k))
            a = np.where(np.abs(ng[:, 0]) < 0.9, 1.0, 0.0)
            tx = np.cross(ng, np.stack([a, 1 - a, np.zeros_like(a)], 1))
            tx /= np.linalg.norm(tx, axis=1, keepdims=True)
            ty = np.cross(ng, tx)
            rr, th = np.sqrt(u1), 2 * np.pi * u2
            w = rr[:, None] * (np.cos(th)[:, None] * tx + np.sin(th)[:, None] * ty) + np.sqrt(1 - u1)[:, None] * ng
            # Toward the eye, within one pixel's solid angle.
            to_eye = cam.location - p
            dist = np.linalg.norm(to_eye, axis=1)
            to_eye /= dist[:, None]
            proj = cam.project(p)
            i, j = np.floor(proj[:, 0]).astype(np.int64), np.floor(proj[:, 1]).astype(np.int64)
            inside = (i >= 0) & (i < W) & (j >= 0) & (j < H) & (proj[:, 2] > cam.clip_start)
            omega = pixel_solid_angle(cam, proj[:, 0], proj[:, 1])
            cos_max = 1.0 - omega / (2 * np.pi)
            keep = inside & (np.einsum("ij,ij->i", w, to_eye) >= cos_max) & (np.einsum("ij,ij->i", ng, to_eye) > 0)
            sel = np.flatnonzero(keep)
            if len(sel):
                ps = p[sel]
                oo = trace.offset_ray_origin(trace.to_local(tree, ps), ng[sel])
                de = (cam.location - tree.origin).astype(np.float32) - oo
                seen = ~trace.intersect_p(tree, oo, de, 1.0)
                sel = sel[seen]
                # The photon's flux is 4 pi Il / N; the image is divided by N below.
                corr = np.maximum(np.einsum("ij,ij->i", ns[sel], to_light[sel]), 0) / ngl[sel]
                weight = np.pi * KD * 4 * np.pi * IL / (omega[sel] ** 2 * dist[sel] ** 2) * corr
                pix = j[sel] * W + i[sel]
                np.add.at(acc, pix, weight)
                reached[pix] = True
                counted_total += len(sel)
        image = acc / emitted
        err = np.sqrt(np.mean((image[covered] - reference.reshape(-1)[covered]) ** 2)) / mean_ref
        rows.append({"N": emitted, "counted": counted_total, "reached": float(reached[covered].mean()),
                     "rel_rms_error": float(err), "seconds": time.perf_counter() - t0})
        print(f"  {W}x{H} N={emitted:>9,}: {counted_total} photons reached the eye, "
              f"{100 * reached[covered].mean():.2f} % of pixels, error {err:.3f}", flush=True)
    return rows, image.reshape(H, W)


def demo_scene():
    """The demo's objects as ``lib_shading`` meshes, its materials as a
    table, its light and camera (the numbers of ``examples/demo.py``)."""
    import bpy

    from lib_shading.materials import CdSource, MaterialEntry, MaterialTable

    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=24, ring_count=12, location=(-1.3, 0, 0))
    bpy.ops.mesh.primitive_monkey_add(location=(1.3, 0, 0))
    bpy.ops.mesh.primitive_plane_add(size=8.0, location=(0, 1.0, -1.0))
    objects, coords = [], []
    for obj, smooth in zip(bpy.context.scene.objects, (True, True, False)):
        me = obj.data
        if smooth:
            me.shade_smooth()
        n_v, n_l, n_f = len(me.vertices), len(me.loops), len(me.polygons)
        pos = np.empty(n_v * 3)
        me.vertices.foreach_get("co", pos)
        cv = np.empty(n_l, np.int64)
        me.loops.foreach_get("vertex_index", cv)
        starts = np.empty(n_f, np.int64)
        sizes = np.empty(n_f, np.int64)
        me.polygons.foreach_get("loop_start", starts)
        me.polygons.foreach_get("loop_total", sizes)
        normals = np.empty(n_l * 3)
        me.corner_normals.foreach_get("vector", normals)
        mesh = Mesh(pos.reshape(-1, 3), cv, starts, sizes, matrix_world=np.array(obj.matrix_world))
        mesh.corner_normals = normals.reshape(-1, 3)
        uv = np.zeros(n_l * 2)
        if me.uv_layers:
            me.uv_layers[0].data.foreach_get("uv", uv)
        c = np.zeros((n_l, 3), np.float32)
        c[:, :2] = uv.reshape(-1, 2)
        objects.append(SceneObject(mesh, obj.name))
        coords.append(c)
    y, x = np.indices((64, 64))
    check = ((x // 8 + y // 8) % 2).astype(np.float32)
    checker = np.stack([0.75 - 0.5 * check, 0.65 - 0.35 * check, 0.45 + 0.1 * check], axis=2)
    scene_mat = Material()
    blue = Material(ka=0.1, kd=0.75, ks=0.6, shininess=48.0, base_color=(0.15, 0.35, 0.9))

    def table(floor_kr):
        tiles = Material(ka=0.15, kd=0.8, ks=0.2, shininess=16.0, kr=floor_kr)
        entries = [MaterialEntry(scene_mat), MaterialEntry(blue), MaterialEntry(tiles, CdSource("IMAGE", checker))]
        return MaterialTable.build(entries, [np.full(o.mesh.n_faces, k) for k, o in enumerate(objects)],
                                   [o.mesh.tri_faces for o in objects], coords, [o.mesh.tri_corners for o in objects])

    light = Light("POINT", position=(2.0, -3.0, 3.0))
    cam = Camera(matrix_world=look((0.0, -7.0, 1.5), (0.0, 0.0, 0.0)), width=480, height=270)
    return objects, scene_mat, table, light, cam


def demo_pictures():
    """The three pictures of the demo's scene; returns what each shows and its rays."""
    try:
        objects, scene_mat, table, light, cam = demo_scene()
    except ImportError:
        print("  no bpy: the demo pictures are left as they are")
        return None
    options = ShadeOptions()
    has_shadows = "shadows" in ShadeOptions.__dataclass_fields__
    out = []
    steps = [("local", "the local model", 0.0, False)]
    if has_shadows:
        steps.append(("shadows", "+ ray-traced shadows", 0.0, True))
    steps.append(("reflections", "+ a mirror floor (Kr 0.35, depth 2)" + (", shadows" if has_shadows else ""),
                  0.35, has_shadows))
    for name, what, kr, shadows_on in steps:
        opts = ShadeOptions()
        if shadows_on:
            from lib_shading import shadows as shadows_mod

            tris = np.concatenate([np.take(pipelines_world(o), o.mesh.corner_verts[o.mesh.tri_corners], axis=0)
                                   for o in objects])
            opts.shadows = shadows_mod.Shadows(tris)
        res = render(objects, cam, scene_mat, [light], opts, RenderSettings("PHONG", supersample=2),
                     materials=table(kr))
        rgb = np.clip(res.rgba[..., :3], 0, 1)
        srgb = np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * rgb ** (1 / 2.4) - 0.055)
        plt.imsave(os.path.join(OUT, f"demo_{name}.png"), srgb[::-1])
        out.append({"name": name, "what": what, "reflection_rays": res.reflection_rays})
        print(f"  demo {name}: {res.reflection_rays} mirror rays", flush=True)
    del options
    return out


def pipelines_world(obj):
    from lib_shading import pipelines

    return pipelines.world_geometry(obj.mesh, None).positions


def main():
    os.makedirs(OUT, exist_ok=True)
    objects = scene()
    tri, corners = world_triangles(objects)
    tree = bvh_mod.build(tri)
    rng = np.random.default_rng(SEED)
    results = {"load_average": os.getloadavg(), "triangles": len(tri), "sizes": {}}
    for w, h in SIZES:
        cam = camera(w, h)
        t0 = time.perf_counter()
        ref, eye, shadow = backward(objects, cam, tree)
        t_back = time.perf_counter() - t0
        rows, fwd = forward(objects, cam, tree, tri, corners, ref, rng)
        covered = int((ref > 0).sum())
        lit = ref[ref > 0]
        black = float(np.sqrt(np.mean(lit ** 2)) / lit.mean())          # the error of a black image
        results["sizes"][f"{w}x{h}"] = {"backward": {"eye_rays": eye, "shadow_rays": shadow, "seconds": t_back,
                                                     "covered": covered, "black_error": black}, "forward": rows}
        vmax = np.percentile(ref[ref > 0], 99)
        for name, img in (("backward", ref), ("forward", fwd)):
            plt.imsave(os.path.join(OUT, f"{name}_{w}x{h}.png"), np.clip(img / vmax, 0, 1)[::-1], cmap="gray",
                       vmin=0, vmax=1)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for key, res in results["sizes"].items():
        n = [r["N"] for r in res["forward"]]
        b = res["backward"]
        axes[0].semilogx(n, [100 * r["reached"] for r in res["forward"]], "o-", label=f"forward, {key}")
        axes[1].loglog(n, [r["rel_rms_error"] for r in res["forward"]], "o-", label=f"forward, {key}")
        nb = b["eye_rays"] + b["shadow_rays"]
        axes[0].semilogx([nb], [100.0], "s", label=f"backward, {key} ({nb:,} rays)")
    n_ref = np.array([1e4, 1e7])
    some = results["sizes"]["16x12"]["forward"][-1]
    axes[1].loglog(n_ref, some["rel_rms_error"] * np.sqrt(some["N"] / n_ref), "k:", lw=1, label="1 / sqrt(N)")
    axes[0].set_xlabel("rays traced (forward: photons from the light)")
    axes[0].set_ylabel("lit pixels reached (%)")
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("photons from the light, N")
    axes[1].set_ylabel("relative RMS error against backward tracing")
    axes[1].legend(fontsize=8)
    axes[1].set_title("backward tracing: exact (error 0)", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(OUT, "forward_vs_backward.png"), dpi=110)
    results["demo"] = demo_pictures()
    with open(os.path.join(OUT, "forward.json"), "w") as f:
        json.dump(results, f, indent=1)
    write_page(results)


def write_page(results):
    big = results["sizes"]["64x48"]
    small = results["sizes"]["16x12"]
    last, last_s = big["forward"][-1], small["forward"][-1]
    per_photon = last["counted"] / last["N"]
    need = 100 * big["backward"]["covered"] / max(per_photon, 1e-300)
    rows = "\n".join(
        f"| {r['N']:,} | {r['counted']:,} | {100 * r['reached']:.2f} % | {r['rel_rms_error']:.3f} | "
        f"{rs['counted']:,} | {100 * rs['reached']:.2f} % | {rs['rel_rms_error']:.3f} |"
        for r, rs in zip(big["forward"], small["forward"]))
    la = ", ".join(f"{x:.2f}" for x in results["load_average"])
    demo = results.get("demo") or []
    demo_md = ""
    if demo:
        head = " | ".join(d["what"] for d in demo)
        demo_md = ("## What backward tracing adds\n\nThe demo's scene (`make demo`), rendered PHONG at 480 x 270 "
                   "by the product: " + ", then ".join(d["what"] for d in demo) + ". The mirror's rays per bounce: "
                   + ", ".join(f"{n:,}" for n in demo[-1]["reflection_rays"]) + ".\n\n| " + head + " |\n|"
                   + "---|" * len(demo) + "\n| " + " | ".join(f"![](images/ray-tracing/demo_{d['name']}.png)"
                                                            for d in demo) + " |\n\n")
    with open(PAGE, "w", encoding="utf-8") as f:
        f.write(f"""# Ray tracing: why backward, not forward

Shading Lab traces rays *backward*: from the eye into the scene (ray-cast
visibility, the render's *Visibility: Ray cast*), and from each surface point
toward the lights. Light itself travels the other way, *forward*, from the
lamp to the surfaces to the eye. This page measures why nobody renders that
way, with the product's own ray engine (`lib_shading/trace.py`). It is made by
`docs/make_ray_tracing.py` (`make ray-tracing`); every number below comes from
its last run.

{demo_md}## Forward tracing: the experiment

A UV sphere ({results['triangles']} triangles with the floor) on a floor, one
point light, a perspective camera; diffuse only (Kd = {KD}, Ka = Ks = 0),
inverse-square fall-off and the light's shadow, so the two directions compute
the same quantity.

- **Backward**: one ray from the eye per pixel (the render with ray-cast
  visibility), then, where it meets a surface, one shadow ray to the light:
  every pixel is exact (it is the lecture's model at the pixel centre), with
  {big['backward']['eye_rays']:,} + {big['backward']['shadow_rays']:,} rays at 64 x 48.
- **Forward**: N photons leave the light in random directions; each finds its
  first hit and scatters once, diffusely. It reaches the image only if its new
  direction falls within the solid angle of one pixel around the direction to
  the eye (and nothing is in the way); it then adds its share to that pixel.
  The sum is an unbiased estimate of the backward image.

![forward against backward](images/ray-tracing/forward_vs_backward.png)

| N photons | 64 x 48: reached the eye | lit pixels reached | error | 16 x 12: reached the eye | lit pixels reached | error |
|---|---|---|---|---|---|---|
{rows}

(The lit pixels are those whose centre sees a surface in the light; the
error is the RMS error over them against the backward
image, divided by the backward image's mean; a black image scores
{big['backward']['black_error']:.3f}. With a handful of photons the error is
worse than black: each one that arrives carries the whole pixel's expected
light, and more.)

At 64 x 48, {last['N']:,} photons took {last['seconds']:.1f} s and
{last['counted']:,} of them ({100 * per_photon:.4f} %) reached the eye. The
rate is fixed by geometry: a diffusely scattered photon heads into one
pixel's solid angle around the eye direction with a probability of about
`cos(theta) * Omega_pixel / pi`. To give each of the
{big['backward']['covered']:,} lit pixels about 100 photons (about 10 %
noise) would take about {need:.1e} photons at this rate, an extrapolation from
the measured rate, not a run; and at 1920 x 1080, with pixels some 900 times
smaller in solid angle and 675 times more of them, about 6e5 times as many.
Backward tracing gets the exact image with at most two rays per pixel. At
16 x 12 (pixels 16 times larger in solid angle) forward tracing does
converge visibly: error {small['forward'][-3]['rel_rms_error']:.3f} at {small['forward'][-3]['N']:,} photons,
{last_s['rel_rms_error']:.3f} at {last_s['N']:,}, {small['forward'][-3]['rel_rms_error'] / last_s['rel_rms_error']:.1f} times less for 10 times
the photons, about the `1 / sqrt(N)` of a Monte Carlo estimate
(sqrt(10) = 3.2).

| | backward (exact) | forward, {last['N']:,} photons |
|---|---|---|
| 64 x 48 | ![](images/ray-tracing/backward_64x48.png) | ![](images/ray-tracing/forward_64x48.png) |
| 16 x 12 | ![](images/ray-tracing/backward_16x12.png) | ![](images/ray-tracing/forward_16x12.png) |

Measured on a shared machine (load average {la} at the start); the times are
for orientation only, the counts do not depend on the load.
""")


if __name__ == "__main__":
    main()
