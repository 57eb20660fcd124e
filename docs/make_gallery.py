"""Make the failure-mode gallery: docs/images/gallery/*.png and docs/failure-modes.md.

    .venv/blender-5.3/bin/python docs/make_gallery.py      (or: make gallery)

bpy-free: lib_shading computes the colours (FLAT and GOURAUD vertex colours
from lib_shading.pipelines, the lighting model from lib_shading.lighting);
this script only rasterises them with a small barycentric rasteriser of its
own (orthographic views), except the affine-warping entry, which is drawn by
the project's own camera renderer (lib_shading.render); each is compared with
the analytic truth (the model evaluated in
float64 at the exact surface point with the exact normal). Every number in
failure-modes.md is measured here, on the images shown.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "lib_shading", "tests"))

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from lib_shading import pipelines  # noqa: E402
from lib_shading.geometry import Mesh  # noqa: E402
from lib_shading.lighting import Light, Material, ShadeOptions, Viewer, shade_points  # noqa: E402

OUT = os.path.join(HERE, "images", "gallery")
SIZE = 160          # pixels per panel side
F64 = ShadeOptions(dtype=np.float64)


# --------------------------------------------------------------------------- rasteriser

def rasterize(xy, depth, attrs, w, h):
    """Barycentric rasteriser. ``xy (t, 3, 2)`` pixel coordinates (pixel
    centres at +0.5), ``depth (t, 3)`` (smaller is nearer), ``attrs`` a list
    of ``(t, 3, k)`` per-corner values, interpolated in screen space (the
    gallery's views are orthographic, where that is exact).
    Returns ``(list of (h, w, k) images, covered (h, w) bool, tri (h, w))``."""
    zbuf = np.full((h, w), np.inf)
    tri_of = np.full((h, w), -1)
    bary = np.zeros((h, w, 3))
    for t in range(len(xy)):
        a, b, c = xy[t]
        x0, x1 = int(max(math.floor(min(a[0], b[0], c[0])), 0)), int(min(math.ceil(max(a[0], b[0], c[0])), w))
        y0, y1 = int(max(math.floor(min(a[1], b[1], c[1])), 0)), int(min(math.ceil(max(a[1], b[1], c[1])), h))
        if x1 <= x0 or y1 <= y0:
            continue
        px, py = np.meshgrid(np.arange(x0, x1) + 0.5, np.arange(y0, y1) + 0.5)
        area = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
        if abs(area) < 1e-12:
            continue
        l0 = ((b[0] - px) * (c[1] - py) - (b[1] - py) * (c[0] - px)) / area
        l1 = ((c[0] - px) * (a[1] - py) - (c[1] - py) * (a[0] - px)) / area
        l2 = 1.0 - l0 - l1
        inside = (l0 >= 0) & (l1 >= 0) & (l2 >= 0)
        lam = np.stack([l0, l1, l2], axis=-1)
        z = lam @ depth[t]
        sub = zbuf[y0:y1, x0:x1]
        win = inside & (z < sub)
        sub[win] = z[win]
        tri_of[y0:y1, x0:x1][win] = t
        bary[y0:y1, x0:x1][win] = lam[win]
    covered = tri_of >= 0
    images = []
    for a in attrs:
        img = np.zeros((h, w, a.shape[-1]))
        tt = tri_of[covered]
        img[covered] = np.einsum("nj,njk->nk", bary[covered], a[tt])
        images.append(img)
    return images, covered, tri_of


def ortho_xy(points, extent):
    """World x, y in [-extent, extent] -> pixel coordinates (row 0 at the bottom)."""
    return (points[..., :2] + extent) / (2 * extent) * SIZE


def pixel_points(extent):
    """World x, y of every pixel centre ``(SIZE, SIZE, 2)``."""
    c = (np.arange(SIZE) + 0.5) / SIZE * 2 * extent - extent
    x, y = np.meshgrid(c, c)
    return np.stack([x, y], axis=-1)


def tris_of(mesh):
    return mesh.tri_corners


def shade_img(points, normals, mask, material, lights, viewer):
    out = np.zeros(points.shape[:2] + (3,))
    p = points[mask]
    n = normals[mask]
    out[mask] = shade_points(p, n, None, material, lights, viewer, F64)
    return out


def gouraud_img(mesh, corner_rgb, extent):
    wp = mesh.world_positions()
    tc = tris_of(mesh)
    pos = wp[mesh.corner_verts[tc]]
    (img,), cov, _ = rasterize(ortho_xy(pos, extent), -pos[..., 2], [corner_rgb[tc]], SIZE, SIZE)
    return img, cov


def phong_img(mesh, corner_normals, material, lights, viewer, extent):
    """Positions and normals interpolated per pixel, the normal renormalised."""
    wp = mesh.world_positions()
    tc = tris_of(mesh)
    pos = wp[mesh.corner_verts[tc]]
    (p, n), cov, _ = rasterize(ortho_xy(pos, extent), -pos[..., 2], [pos, corner_normals[tc]], SIZE, SIZE)
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-300)
    return shade_img(p, n, cov, material, lights, viewer), cov


# --------------------------------------------------------------------------- meshes

def uv_sphere(segments, rings):
    pos = [(0.0, 0.0, 1.0)]
    for r in range(1, rings):
        th = math.pi * r / rings
        for s in range(segments):
            ph = 2 * math.pi * s / segments
            pos.append((math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)))
    pos.append((0.0, 0.0, -1.0))
    south = len(pos) - 1

    def ring(r, s):
        return 1 + (r - 1) * segments + s % segments

    faces = [(0, ring(1, s), ring(1, s + 1)) for s in range(segments)]
    for r in range(1, rings - 1):
        faces += [(ring(r, s), ring(r + 1, s), ring(r + 1, s + 1), ring(r, s + 1)) for s in range(segments)]
    faces += [(south, ring(rings - 1, s + 1), ring(rings - 1, s)) for s in range(segments)]
    pos = np.array(pos)
    out = []
    for f in faces:  # outward winding
        p = pos[list(f)]
        nrm = np.cross(p[1] - p[0], p[2] - p[0])
        out.append(list(f) if nrm @ p.mean(axis=0) > 0 else list(f)[::-1])
    return Mesh.from_faces(pos, out)


def sphere_truth(extent, material, lights, viewer):
    xy = pixel_points(extent)
    r2 = (xy ** 2).sum(-1)
    mask = r2 < 1
    z = np.sqrt(np.clip(1 - r2, 0, None))
    p = np.concatenate([xy, z[..., None]], axis=-1)
    return shade_img(p, p, mask, material, lights, viewer), mask


# --------------------------------------------------------------------------- figures

def to_display(img):
    """Linear -> sRGB for display, clamped (the PNG convention of spec 6)."""
    x = np.clip(img, 0, 1)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def save(name, panels, titles, extra=None):
    n = len(panels) + (1 if extra is not None else 0)
    fig, axes = plt.subplots(1, n, figsize=(2.3 * n, 2.5), dpi=80)
    for ax, img, title in zip(axes, panels, titles):
        if img.ndim == 2:
            ax.imshow(img, origin="lower", cmap="magma", vmin=0)
        else:
            ax.imshow(to_display(img), origin="lower", interpolation="nearest")
        ax.set_title(title, fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])
    if extra is not None:
        extra(axes[-1])
    fig.tight_layout()
    os.makedirs(OUT, exist_ok=True)
    path = os.path.join(OUT, name)
    fig.savefig(path)
    plt.close(fig)
    return os.path.relpath(path, HERE)


def err_map(a, b, mask):
    e = np.abs(a - b).max(axis=-1)
    e[~mask] = 0
    return e


ENTRIES = []


def entry(fn):
    ENTRIES.append(fn)
    return fn


@entry
def gouraud_loses_highlight():
    """Two triangles, a sharp highlight at the middle of one of them."""
    mesh = Mesh.from_faces(np.array([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], float), [[0, 1, 2, 3]])
    material = Material(ka=0.1, kd=0.5, ks=0.6, shininess=60.0)
    lights = [Light("POINT", position=(0.35, -0.3, 1.5))]
    viewer = Viewer("ORTHOGRAPHIC", direction=(0, 0, 1))
    corners = pipelines.shade_gouraud(mesh, material, lights, viewer, "MEAN", F64)
    g, cov = gouraud_img(mesh, corners, 1.0)
    up = np.tile([0.0, 0.0, 1.0], (mesh.n_corners, 1))
    ph, _ = phong_img(mesh, up, material, lights, viewer, 1.0)
    xy = pixel_points(1.0)
    truth = shade_img(np.concatenate([xy, np.zeros(xy.shape[:2] + (1,))], -1),
                      np.broadcast_to([0.0, 0.0, 1.0], xy.shape[:2] + (3,)), cov, material, lights, viewer)
    eg, ep = np.abs(g - truth)[cov].max(), np.abs(ph - truth)[cov].max()
    img = save("gouraud_highlight.png", [truth, g, ph, err_map(g, truth, cov)],
               ["truth", "Gouraud", "Phong", "|Gouraud - truth|"])
    return dict(
        title="Gouraud loses a highlight inside a face", image=img,
        text=("A square of two triangles under a point light, seen from above (orthographic), Ks = 0.6, "
              "n = 60. The mirror highlight falls in the middle of a triangle, far from every vertex, so "
              "the four vertex colours hold almost none of it and Gouraud interpolates it away. Phong "
              "interpolates the normal (here constant) and the position, and evaluates the model per pixel."),
        errors=[("Gouraud, largest error", eg), ("Phong, largest error", ep),
                ("peak of the truth", truth[cov].max()), ("peak of Gouraud", g[cov].max())])


def _sphere_setup():
    material = Material(ka=0.1, kd=0.7, ks=0.3, shininess=12.0)
    lights = [Light("SUN", axis=(0.55, 0.35, -0.75))]
    viewer = Viewer("ORTHOGRAPHIC", direction=(0, 0, 1))
    return material, lights, viewer


@entry
def mach_bands():
    mesh = uv_sphere(12, 6)
    # Turn the sphere so its rings run across the view.
    rot = _rot((1, 0, 0), math.pi / 2)
    mesh.matrix_world[:3, :3] = rot
    material, lights, viewer = _sphere_setup()
    material = Material(ka=0.1, kd=0.8, ks=0.0)
    corners = pipelines.shade_gouraud(mesh, material, lights, viewer, "MEAN", F64)
    g, cov = gouraud_img(mesh, corners, 1.05)
    truth, tmask = sphere_truth(1.05, material, lights, viewer)
    both = cov & tmask
    row = SIZE // 2 + 8
    x = pixel_points(1.05)[row, :, 0]
    lum_g, lum_t = g[row, :, 0], truth[row, :, 0]
    ok = both[row] & (np.abs(pixel_points(1.05)[row, :, 0]) < 0.75)  # away from the silhouette

    def profile(ax):
        ax.plot(x[ok], lum_t[ok], "k-", lw=1, label="truth")
        ax.plot(x[ok], lum_g[ok], "r-", lw=1, label="Gouraud")
        d = np.gradient(lum_g[ok], x[ok])
        ax2 = ax.twinx()
        ax2.plot(x[ok], d, "b:", lw=0.8)
        ax2.set_yticks([])
        ax.set_title("row profile; dotted: slope", fontsize=8)
        ax.legend(fontsize=6, loc="lower center")
        ax.tick_params(labelsize=6)

    slope = np.gradient(lum_g[ok], x[ok])
    slope_t = np.gradient(lum_t[ok], x[ok])
    jump = np.abs(np.diff(slope)).max()
    jump_t = np.abs(np.diff(slope_t)).max()
    e = np.abs(g - truth)[both].max()
    img = save("mach_bands.png", [truth, g, err_map(g, truth, both)], ["truth", "Gouraud (12 x 6)", "|error|"],
               extra=profile)
    return dict(
        title="Mach bands", image=img,
        text=("A 12 x 6 UV sphere, diffuse only, Gouraud with MEAN normals. The colour is continuous across "
              "edges but its slope is not: the eye exaggerates each kink into a light or dark line along the "
              "edges (Mach bands). The profile is one row of pixels; the dotted line is its slope, which jumps "
              "at every edge crossing while the truth's slope is smooth."),
        errors=[("Gouraud, largest error", e),
                ("largest slope jump between neighbouring pixels, Gouraud (per unit x)", jump),
                ("the same for the truth", jump_t)])


@entry
def flat_faceting():
    mesh = uv_sphere(12, 6)
    mesh.matrix_world[:3, :3] = _rot((1, 0, 0), math.pi / 2)
    material, lights, viewer = _sphere_setup()
    flat = pipelines.shade_flat(mesh, material, lights, viewer, F64)
    f_img, cov = gouraud_img(mesh, flat[mesh.corner_faces()], 1.05)
    truth, tmask = sphere_truth(1.05, material, lights, viewer)
    both = cov & tmask
    err = np.abs(f_img - truth)[both]
    img = save("flat_faceting.png", [truth, f_img, err_map(f_img, truth, both)], ["truth", "Flat (12 x 6)", "|error|"])
    return dict(
        title="Flat faceting", image=img,
        text=("The same sphere with FLAT: one colour per face, at the face centre with the face normal. "
              "Every edge is a step, and a highlight is either a whole face or nothing."),
        errors=[("Flat, largest error", err.max()), ("Flat, mean error", err.mean())])


@entry
def averaged_normals_on_cube():
    from corpus import cube_mesh

    mesh = cube_mesh()
    mesh.matrix_world[:3, :3] = _rot((1, 0, 0), -0.6) @ _rot((0, 0, 1), 0.7)
    material = Material(ka=0.1, kd=0.7, ks=0.4, shininess=20.0)
    lights = [Light("SUN", axis=(0.3, 0.5, -0.8))]
    viewer = Viewer("ORTHOGRAPHIC", direction=(0, 0, 1))
    mean = pipelines.shade_gouraud(mesh, material, lights, viewer, "MEAN", F64)
    g, cov = gouraud_img(mesh, mean, 1.9)
    world = pipelines.world_geometry(mesh)
    face_n = world.face_normals[mesh.corner_faces()]
    truth, _ = phong_img(mesh, face_n, material, lights, viewer, 1.9)   # planar faces: exact
    smooth, _ = phong_img(mesh, _world_vertex_normals(mesh), material, lights, viewer, 1.9)
    e, ep = np.abs(g - truth)[cov], np.abs(smooth - truth)[cov]
    img = save("averaged_normals_cube.png", [truth, g, smooth, err_map(g, truth, cov)],
               ["truth (face normals)", "Gouraud, MEAN normals", "Phong, MEAN normals", "|Gouraud - truth|"])
    return dict(
        title="Averaged normals on a cube", image=img,
        text=("The lecture's vertex normal, the mean of the face normals around a vertex, turns a cube's "
              "corner normals 54.7 degrees away from every face: the cube shades like a blob, with its edges "
              "washed out, by Gouraud and by Phong alike. Blender's own normals (the default, BLENDER) keep "
              "sharp edges: with them Gouraud equals Flat on a cube under a sun."),
        errors=[("Gouraud (MEAN), largest error", e.max()), ("Gouraud (MEAN), mean error", e.mean()),
                ("Phong (MEAN), largest error", ep.max())])


def _world_vertex_normals(mesh):
    from lib_shading import geometry, normals

    faces = geometry.face_geometry(mesh.positions, mesh)
    vn, ok = normals.vertex_normals(mesh.positions, mesh, "MEAN", faces)
    vn, ok = normals.transform_normals(vn, mesh.matrix_world, ok)
    return vn[mesh.corner_verts]


@entry
def normals_that_cancel():
    """A sheet folded flat: its top and bottom halves share the fold's
    vertices, where the face normals are exactly opposite."""
    pos = np.array([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0),      # top sheet (+z)
                    (-1, -1, 0), (-1, 1, 0)], float)                      # bottom half, folded flat under it
    # Folded along x = 1: vertices 1, 2 are the fold. Bottom face faces -z.
    top = [0, 1, 2, 3]
    bottom = [4, 5, 2, 1]
    material = Material(ka=0.1, kd=0.8, ks=0.0)
    lights = [Light("SUN", axis=(-0.3, 0.2, -0.9))]
    viewer = Viewer("ORTHOGRAPHIC", direction=(0, 0, 1))
    bottom_first = Mesh.from_faces(pos, [bottom, top])
    top_first = Mesh.from_faces(pos, [top, bottom])
    # Only the top face is seen from above: draw it alone.
    imgs, errs = [], []
    xy = pixel_points(1.0)
    flat_truth = None
    for mesh in (top_first, bottom_first):
        corners = pipelines.shade_gouraud(mesh, material, lights, viewer, "MEAN", F64)
        ft = mesh.corner_faces() == (0 if mesh is top_first else 1)
        sub = Mesh.from_faces(pos, [top])
        g, cov = gouraud_img(sub, corners[ft], 1.0)
        if flat_truth is None:
            flat_truth = shade_img(np.concatenate([xy, np.zeros(xy.shape[:2] + (1,))], -1),
                                   np.broadcast_to([0.0, 0.0, 1.0], xy.shape[:2] + (3,)), cov, material, lights,
                                   viewer)
        imgs.append(g)
        errs.append(np.abs(g - flat_truth)[cov].max())
    # The lecture's formula, N = (N1 + N2) / |N1 + N2|, copied blindly: 0/0 at the fold.
    with np.errstate(all="ignore"):
        n_top, n_bot = np.array([0, 0, 1.0]), np.array([0, 0, -1.0])
        s = n_top + n_bot
        naive_n = s / np.linalg.norm(s)
    naive_vertex = {0: n_top, 3: n_top, 1: naive_n, 2: naive_n}
    sub = Mesh.from_faces(pos, [top])
    cn = np.array([naive_vertex[v] for v in top])
    with np.errstate(all="ignore"):
        vals = shade_points(pos[top], cn, None, material, lights, viewer, F64)  # lib sanitises...
        # ...so evaluate the naive way by hand: NaN in, NaN out.
        ndl = cn @ (-lights[0].axis)
        naive = (material.ka + material.kd * np.maximum(ndl, 0))[:, None] * np.ones(3)
        naive[np.isnan(ndl)] = np.nan
    nimg, cov = gouraud_img(sub, naive, 1.0)
    nan_frac = np.isnan(nimg[cov]).any(axis=-1).mean()
    show = np.where(np.isnan(nimg), np.array([1.0, 0.0, 1.0]), nimg)
    img = save("normals_cancel.png", [flat_truth, show, imgs[0], imgs[1]],
               ["truth", "lecture's mean: NaN (magenta)", "fallback, top face first", "fallback, bottom first"])
    assert np.all(np.isfinite(vals))
    return dict(
        title="Normals that cancel", image=img,
        text=("A sheet folded flat along its right edge: at the fold's two vertices the face normals are "
              "exactly opposite and their mean is the zero vector. The lecture's formula divides by its "
              "length, 0, and the NaN spreads over every pixel the fold's vertices touch. lib_shading falls "
              "back (spec 4) to the area-weighted normal (also zero here), then to the first non-degenerate "
              "face around the vertex: correct when the visible face comes first, a dark band when the "
              "hidden one does. No NaN reaches the output either way; a model with thickness (Solidify) "
              "or split normals (Blender's default, sharp edges) avoids the problem."),
        errors=[("lecture's formula: share of pixels that are NaN", nan_frac),
                ("fallback, top face first: largest error", errs[0]),
                ("fallback, bottom face first: largest error", errs[1])])


@entry
def affine_warping():
    """A plane receding from a perspective camera, Phong, rendered by the
    project's own camera renderer (lib_shading.render) with interpolation
    AFFINE (the lecture's screen space) and PERSPECTIVE (the default)."""
    from lib_shading.camera import Camera
    from lib_shading.render import RenderSettings, SceneObject, render

    # Camera at the origin looking down -z (identity matrix); the plane y = -1, from z = -1.2 to z = -12.
    quad = np.array([(-2.5, -1, -1.2), (2.5, -1, -1.2), (2.5, -1, -12.0), (-2.5, -1, -12.0)])
    mesh = Mesh.from_faces(quad, [[0, 1, 2, 3]])
    material = Material(ka=0.05, kd=0.6, ks=0.7, shininess=40.0)
    lights = [Light("POINT", position=(1.0, 0.0, -3.5))]
    # A 32.4 mm lens on a 36 mm sensor: 144 px per unit of X / depth; the horizon shifted up to 3/4 height.
    lens, sensor, shift_y = 32.4, 36.0, -0.25
    camera = Camera(np.eye(4), "PERSPECTIVE", lens=lens, sensor_width=sensor, shift_y=shift_y,
                    clip_start=0.1, clip_end=100.0, width=SIZE, height=SIZE)
    normal = np.array([0.0, 1.0, 0.0])
    out = {}
    for name in ("AFFINE", "PERSPECTIVE"):
        res = render([SceneObject(mesh, "Floor")], camera, material, lights, F64,
                     RenderSettings(mode="PHONG", normals="MEAN", interpolation=name))
        out[name] = res.rgba.astype(np.float64)
    cov = out["PERSPECTIVE"][..., 3] == 1.0
    assert np.array_equal(cov, out["AFFINE"][..., 3] == 1.0)
    # Truth, computed here from the lens alone: the ray through each pixel centre meets the plane y = -1.
    focal = lens * SIZE / sensor
    px, py = np.meshgrid(np.arange(SIZE) + 0.5, np.arange(SIZE) + 0.5)
    d = np.stack([(px - SIZE / 2) / focal, (py - (SIZE / 2 - shift_y * SIZE)) / focal, -np.ones_like(px)], axis=-1)
    with np.errstate(all="ignore"):
        t = -1.0 / d[..., 1]
    hit = d * t[..., None]
    truth = shade_img(hit, np.broadcast_to(normal, hit.shape), cov, material, lights,
                      Viewer("PERSPECTIVE", position=(0, 0, 0)))
    aff, per = out["AFFINE"][..., :3], out["PERSPECTIVE"][..., :3]
    ea, ep = np.abs(aff - truth)[cov].max(), np.abs(per - truth)[cov].max()
    ma = np.abs(aff - truth)[cov].mean()

    def peak(img):
        lum = np.where(cov, img.sum(axis=-1), -np.inf)
        return np.array(np.unravel_index(np.argmax(lum), lum.shape), float)

    shift = np.linalg.norm(peak(aff) - peak(truth))
    img = save("affine_warping.png", [truth, aff, per, err_map(aff, truth, cov)],
               ["truth", "AFFINE (screen space)", "PERSPECTIVE", "|affine - truth|"])
    return dict(
        title="Affine warping in a camera render", image=img,
        text=("A floor of two triangles receding from a perspective camera, Phong shading, rendered by "
              "Shading Lab's own camera renderer (`lib_shading.render`, the render target) with "
              "`interpolation=AFFINE` and with the default `PERSPECTIVE`. The lecture's scanline formulas "
              "interpolate linearly in screen space (AFFINE): the interpolated positions slide towards the far "
              "end, so the highlight is drawn in the wrong place, and the two triangles disagree along their "
              "shared diagonal. Perspective-correct interpolation divides by depth and matches the truth, "
              "computed here from the lens alone: the model at the point where each pixel's ray meets the "
              "floor. The renderer writes float32, so PERSPECTIVE is exact to float32 rounding."),
        errors=[("AFFINE, largest error", ea), ("AFFINE, mean error", ma), ("PERSPECTIVE, largest error", ep),
                ("AFFINE: distance of the brightest pixel from the truth's (pixels)", shift),
                ("peak of the truth", truth[cov].max())])


def _rot(axis, angle):
    from corpus import rotation

    return rotation(axis, angle)


# --------------------------------------------------------------------------- shadows

def _lit_map(mask_lit, cov):
    """Lit (white) / shadowed (dark grey) picture of a boolean map."""
    img = np.zeros(cov.shape + (3,))
    img[cov] = 0.12
    img[cov & mask_lit] = 1.0
    return img


@entry
def shadow_acne():
    """A plane far from the world origin under a low sun: fixed epsilon against the robust offset."""
    from lib_shading import bvh, trace

    c = np.array([3000.0, -2000.0, 1000.0])
    e1 = np.array([math.cos(0.4), math.sin(0.4), 0.3])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross([0.2, -0.3, 1.0], e1)
    e2 /= np.linalg.norm(e2)
    n = np.cross(e1, e2)
    quad = [c + 2 * (a * e1 + b * e2) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    tri = np.array([[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]])
    b = bvh.build(tri, origin=np.zeros(3))          # world coordinates, as a renderer without an origin has them
    xy = pixel_points(1.9)
    p = (c + xy[..., :1] * e1 + xy[..., 1:] * e2).reshape(-1, 3).astype(np.float32)
    L = np.cos(np.radians(10)) * e1 + np.sin(np.radians(10)) * n      # the sun 10 degrees over the plane
    d = np.broadcast_to(L.astype(np.float32), p.shape)
    nf = np.broadcast_to(n.astype(np.float32), p.shape)
    cov = np.ones((SIZE, SIZE), bool)
    maps, rates = [], []
    for origin in (p, (p + np.float32(1e-4) * nf).astype(np.float32), trace.offset_ray_origin(p, nf)):
        occ = trace.intersect_p(b, origin, d, np.inf).reshape(SIZE, SIZE)
        maps.append(_lit_map(~occ, cov))
        rates.append(occ.mean())
    img = save("shadow_acne.png", maps, ["no offset", "fixed epsilon 1e-4", "robust offset"])
    return dict(
        title="Shadow acne", image=img,
        text=("A flat square around (3000, -2000, 1000) in world coordinates (float32, as a renderer "
              "without a local origin holds them), a sun 10 degrees above it. Nothing can shadow the "
              "square, yet a shadow ray that starts on it can hit it again: a float32 point lies up to half "
              "a step (1.2e-4 here) off its plane, on either side. A fixed epsilon smaller than that step "
              "leaves the speckles (acne); one large enough for these coordinates is far too large near 0. "
              "The robust offset (Wachter and Binder; `trace.offset_ray_origin`) moves the origin by 256 "
              "float32 steps of its own coordinates along the normal, so it scales with them."),
        errors=[("points wrongly in shadow, no offset", rates[0]),
                ("points wrongly in shadow, fixed epsilon 1e-4", rates[1]),
                ("points wrongly in shadow, robust offset", rates[2])])


@entry
def shadow_terminator():
    """A coarse smooth sphere under a side sun, PHONG with ray-traced shadows."""
    from lib_shading import shadows

    mesh = uv_sphere(12, 6)
    material = Material(ka=0.1, kd=0.8, ks=0.0)
    lights = [Light("SUN", axis=(-0.9, -0.1, -0.4))]
    viewer = Viewer("ORTHOGRAPHIC", direction=(0, 0, 1))
    wp = mesh.world_positions()
    tc = mesh.tri_corners
    pos = wp[mesh.corner_verts[tc]]
    normals = _world_vertex_normals(mesh)
    (p, nn), cov, _ = rasterize(ortho_xy(pos, 1.1), -pos[..., 2], [pos, normals[tc]], SIZE, SIZE)
    nn = nn / np.maximum(np.linalg.norm(nn, axis=-1, keepdims=True), 1e-300)
    # A floor far below keeps the sphere from being a convex mesh alone (which traces no ray).
    floor = np.array([[[-9, -9, -5.0], [9, -9, -5.0], [9, 9, -5.0]], [[-9, -9, -5.0], [9, 9, -5.0], [-9, 9, -5.0]]])
    sh = shadows.Shadows(np.concatenate([pos, floor]))
    opts = ShadeOptions(dtype=np.float64, shadows=sh)
    off = np.zeros(cov.shape + (3,))
    on = np.zeros(cov.shape + (3,))
    off[cov] = shade_points(p[cov], nn[cov], None, material, lights, viewer, F64)
    on[cov] = shade_points(p[cov], nn[cov], None, material, lights, viewer, opts)
    truth, tmask = sphere_truth(1.1, material, lights, viewer)
    both = cov & tmask
    facing = (nn @ -np.asarray(lights[0].axis)) > 0
    self_shadowed = both & facing & (np.abs(on - off).max(-1) > 1e-9)
    img = save("shadow_terminator.png", [off, on, err_map(on, truth, both)],
               ["Phong, shadows off", "Phong, ray traced", "|ray traced - truth|"])
    return dict(
        title="The shadow terminator", image=img,
        text=("A 12 x 6 UV sphere with smooth (MEAN) normals, PHONG, a sun from the side. The smooth normal "
              "faces the light a little past the edge where the flat triangles turn away from it, so there "
              "the shadow ray meets the sphere's own next triangle: the light is cut off in the triangles' "
              "jagged outline instead of the smooth terminator. Cycles offers *Shadow Terminator* settings "
              "(a geometry offset) for this; Shading Lab traces the mesh as it is (here with a floor far below; a "
              "closed convex mesh alone traces no ray, so it shows no terminator)."),
        errors=[("pixels facing the light by their normal but self-shadowed", float(self_shadowed.mean())),
                ("largest error against the exact sphere, shadows off", np.abs(off - truth)[both].max()),
                ("largest error against the exact sphere, ray traced", np.abs(on - truth)[both].max())])


def _loose_any_hit(tri, o, d):
    """Any hit in (0, 1) by Moller-Trumbore in float32 with the edges left out (u > 0, v > 0, u + v < 1)."""
    f = np.float32
    v0, v1, v2 = tri[:, 0].astype(f), tri[:, 1].astype(f), tri[:, 2].astype(f)
    e1, e2 = v1 - v0, v2 - v0
    pv = np.cross(d[:, None], e2[None])
    det = (e1[None] * pv).sum(-1)
    with np.errstate(all="ignore"):
        tv = o[:, None] - v0[None]
        u = (tv * pv).sum(-1) / det
        qv = np.cross(tv, e1[None])
        v = (d[:, None] * qv).sum(-1) / det
        t = (e2[None] * qv).sum(-1) / det
    return ((u > 0) & (v > 0) & (u + v < 1) & (t > 0) & (t < 1)).any(axis=1)


@entry
def light_leak():
    """A light inside a closed box; a plane outside: no light may reach it."""
    from lib_shading import bvh, trace

    x = np.array([[-1, -1, -1], [1, -1, -1], [1, 1, -1], [-1, 1, -1], [-1, -1, 1], [1, -1, 1], [1, 1, 1],
                  [-1, 1, 1]], float)
    f = [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7],
         [2, 7, 6], [3, 0, 4], [3, 4, 7]]
    tri = x[f] * [1.0, 1.0, 1.0]
    light = np.array([0.0, 0.0, 0.0])
    xy = pixel_points(3.0)
    p = np.concatenate([xy, np.full(xy.shape[:2] + (1,), -2.5)], -1).reshape(-1, 3).astype(np.float32)
    d = (light - p).astype(np.float32)
    cov = np.ones((SIZE, SIZE), bool)
    loose = ~_loose_any_hit(tri, p, d).reshape(SIZE, SIZE)
    b = bvh.build(tri)
    o = trace.to_local(b, p)
    tight = ~trace.intersect_p(b, o, (trace.to_local(b, light[None])[0] - o).astype(np.float32),
                               np.float32(1.0)).reshape(SIZE, SIZE)
    # Rays aimed at the box's edges and corners from outside.
    rng = np.random.default_rng(0)
    edges = [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7),
             (0, 2), (4, 6), (0, 5), (1, 6), (2, 7), (3, 4)]
    s = rng.random((4000, 1))
    k = rng.integers(0, len(edges), 4000)
    a, bb = x[[edges[i][0] for i in k]], x[[edges[i][1] for i in k]]
    targets = np.concatenate([a + s * (bb - a), x])
    outside = (light + rng.uniform(1.5, 3.0, (len(targets), 1)) * (targets - light)).astype(np.float32)
    dd = (light - outside).astype(np.float32)
    leak_loose = (~_loose_any_hit(tri, outside, dd)).mean()
    oo = trace.to_local(b, outside)
    leak_tight = (~trace.intersect_p(b, oo, (trace.to_local(b, light[None])[0] - oo).astype(np.float32),
                                     np.float32(1.0))).mean()
    img = save("light_leak.png", [_lit_map(loose, cov), _lit_map(tight, cov)],
               ["edges left out", "watertight"])
    return dict(
        title="Light leaking through a closed box", image=img,
        text=("A point light at the centre of a closed cube (12 triangles), and a plane below it: every "
              "point of the plane is in the dark. The view from above shows which plane points a shadow ray "
              "reaches the light from. A ray/triangle test that leaves out the triangle's edges (a common "
              "strict u > 0, v > 0, u + v < 1) lets rays slip between two triangles that share an edge: "
              "the face diagonals and the cube's edges show as lines of light. The watertight test (Woop, "
              "Benthin and Wald; `lib_shading/trace.py`) gives every ray through a shared edge to at least "
              "one of its triangles."),
        errors=[("plane points lit, edges left out", float(loose.mean())),
                ("plane points lit, watertight", float(tight.mean())),
                ("rays aimed at edges and corners that leak, edges left out", float(leak_loose)),
                ("rays aimed at edges and corners that leak, watertight", float(leak_tight))])


# --------------------------------------------------------------------------- precision and document

def precision_section():
    import corpus

    rows = corpus.precision_table()
    lines = ["| corpus case | largest \\|float32 - float64\\| | largest value |", "|---|---|---|"]
    for name, diff, top in rows:
        lines.append(f"| `{name}` | {diff:.2e} | {top:.3g} |")
    worst = max(rows, key=lambda r: r[1] / max(r[2], 1.0))
    # The origin trick, measured as in test_corpus.py.
    near, far = corpus._unit_scene(), corpus.huge_coordinates()
    w_far, w_near = pipelines.world_geometry(far.mesh), pipelines.world_geometry(near.mesh)
    want = shade_points(w_near.face_centers, w_near.face_normals, w_near.face_valid, near.material,
                        near.lights, near.viewer, F64)
    errs = []
    for origin in (w_far.origin, np.zeros(3)):
        got = shade_points(w_far.face_centers, w_far.face_normals, w_far.face_valid, far.material, far.lights,
                           far.viewer, ShadeOptions(origin=origin))
        errs.append(np.abs(got - want).max())
    return lines, worst, errs


def main():
    results = [fn() for fn in ENTRIES]
    lines, worst, (e_origin, e_world) = precision_section()
    doc = ["# Failure modes of the shading methods", "",
           "Made by `make gallery` (`.venv/blender-5.3/bin/python docs/make_gallery.py`), which writes the images",
           "in `docs/images/gallery/` and this page. The colours come from lib_shading (bpy-free); the errors",
           "are measured against the analytic truth, the lighting model evaluated in float64 at the exact",
           "surface point with the exact normal. Colours are linear; the images are clamped to [0, 1] and",
           "sRGB-encoded for display. Error maps show the largest channel error per pixel.", ""]
    for r in results:
        doc += [f"## {r['title']}", "", f"![{r['title']}]({r['image']})", "", r["text"], "",
                "| measured | value |", "|---|---|"]
        doc += [f"| {k} | {v:.4g} |" for k, v in r["errors"]]
        doc.append("")
    doc += ["## Precision: float32 against float64", "",
            "The lighting kernel runs in float32 by default (`ShadeOptions.dtype`). The table gives the",
            "largest difference from the same run in float64, over every output (FLAT, and GOURAUD with",
            "each normal method) of every case of the corpus (`lib_shading/tests/corpus.py`).", ""]
    doc += lines
    doc += ["", f"The worst relative to the value's size is `{worst[0]}` ({worst[1]:.2e}): with n = 10000,",
            "float32's rounding of R.V near 1 (one step is 6e-8) is raised to the 10000th power",
            "(`(1 - 6e-8)^10000 = 0.9994`). `light_nearly_on_surface` has values of 7e11 (inverse-square",
            "at 1e-6); its difference is 3e-8 of that.", "",
            "Large coordinates: the kernel subtracts an origin near the mesh (its bounding-box centre) in",
            "float64 before it rounds to float32. A turned unit cube with its lights and camera moved",
            f"to (1234567.891, -2345678.123, 987654.321) shades within {e_origin:.1e} of the same scene at",
            f"the world origin; without the origin (relative to the world origin) the error is {e_world:.1e},",
            "because a float32 step there is 0.125 units. (`test_huge_coordinates_*` in",
            "`lib_shading/tests/test_corpus.py`.)", ""]
    with open(os.path.join(HERE, "failure-modes.md"), "w", encoding="utf-8") as f:
        f.write("\n".join(doc))
    for r in results:
        print(r["title"], {k: float(f"{v:.4g}") for k, v in r["errors"]})


if __name__ == "__main__":
    main()
