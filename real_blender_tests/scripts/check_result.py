"""In the real program: check what a `shade` command line wrote, as the
stand-in's tests check it (blender_tests/test_cli.py, test_texture.py,
test_render_compare.py). Exits 1 (an AssertionError) when a check fails;
prints ``RESULT {json}`` with what it measured.

blender -b SAVED.blend --python check_result.py -- KIND [ARGS]
  vertex  KD R,G,B SPECULAR   the attribute against the independent evaluation
  file    PATH...              image files' size and alpha, read with OpenImageIO
  pair    EXR PNG              a PNG equals its EXR, clamped and sRGB encoded
"""

import json
import os
import sys

import numpy as np

import bpy

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "blender_tests"))
import reference  # noqa: E402

args = sys.argv[sys.argv.index("--") + 1:]
kind = args[0]
result = {"blender_version": bpy.app.version_string}


def read(path):
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(path)
    spec = buf.spec()
    px = buf.get_pixels(oiio.FLOAT).reshape(spec.height, spec.width, spec.nchannels)
    return px


if kind == "vertex":
    kd, color, specular = float(args[1]), [float(x) for x in args[2].split(",")], args[3].upper()
    scene = bpy.context.scene
    s = scene.shading_lab
    s.kd, s.base_color, s.specular_model = kd, color, specular
    obj = scene.objects["Sphere"]
    attr = obj.data.attributes["ShadingLab"]
    assert attr.domain == "CORNER" and attr.data_type == "FLOAT_COLOR", (attr.domain, attr.data_type)
    got = np.empty(len(obj.data.loops) * 4, np.float32)
    attr.data.foreach_get("color", got)
    got = got.reshape(-1, 4)
    want = np.array([list(c) for c in reference.corner_reference(obj, scene, s)])
    err = float(np.abs(got[:, :3] - want).max())
    result.update(corners=len(got), max_error=err, alpha=sorted(set(got[:, 3].tolist())))
    assert err <= 1e-4, err
elif kind == "file":
    for path in args[1:]:
        px = read(path)
        result[os.path.basename(path)] = dict(shape=list(px.shape), covered=float((px[..., 3] == 1).mean()),
                                              max_rgb=float(px[..., :3].max()))
elif kind == "pair":
    a, p = read(args[1]), read(args[2])
    assert a.shape[:2] == p.shape[:2], (a.shape, p.shape)
    c = np.clip(a[..., :3], 0, 1)
    enc = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)
    full = a[..., 3] == 1
    err = float(np.abs(enc[full] - p[..., :3][full]).max())
    result.update(shape=list(a.shape), covered=int(full.sum()), max_error=err)
    assert full.sum() > 0 and err <= 1.0 / 255 + 1e-6, err
else:
    raise SystemExit(f"unknown check {kind!r}")
print("RESULT " + json.dumps(result))
