"""Shading Lab demo: the main job on a built-in default scene.

Run by `make demo` (through the `blender` stand-in, or a real Blender):

    blender -b --python examples/demo.py -- OUT_DIR

It builds a scene (a UV sphere on the scene's settings, a blue Suzanne with a
material of its own, a floor whose material takes its base colour from an
image texture, a point light, a camera), shades the sphere and Suzanne Flat
and Gouraud into vertex colours, then compares the camera view in Flat,
Gouraud and Phong with Cycles, and writes under OUT_DIR:

- demo-sheet.png: the comparison sheet (open this first);
- demo.blend: the scene with the results;
- demo-report.json: what was done;
- demo-compare/: the comparison's images and compare.json.

    blender -b --python examples/demo.py -- OUT_DIR [--size WxH|full]

``--size`` is the comparison's render size, as for ``compare``: by default the
scene's 1920x1080 scaled down to compare's default (640x360).
"""

import importlib
import json
import math
import os
import shutil
import sys
import time

import bpy
import numpy as np
from mathutils import Vector

ext = importlib.import_module("bl_ext.user_default.shading_lab")
shade = importlib.import_module(ext.__name__ + ".addon.shade")
compare = importlib.import_module(ext.__name__ + ".addon.compare")


def build_scene():
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_uv_sphere_add(segments=24, ring_count=12, location=(-1.3, 0, 0))
    sphere = bpy.context.active_object
    sphere.name = "Sphere"
    bpy.ops.mesh.primitive_monkey_add(location=(1.3, 0, 0))
    monkey = bpy.context.active_object
    monkey.name = "Suzanne"
    for obj in (sphere, monkey):
        obj.data.shade_smooth()
    # A coloured object: Suzanne's own material (Ka, Kd, Ks, n, Cd).
    blue = bpy.data.materials.new("Blue")
    s = blue.shading_lab
    s.use_scene_settings = False
    s.ka, s.kd, s.ks, s.shininess = 0.1, 0.75, 0.6, 48.0
    s.base_color = (0.15, 0.35, 0.9)
    monkey.data.materials.append(blue)
    # A floor with an image texture: a checker (a float image, linear, packed into the .blend).
    bpy.ops.mesh.primitive_plane_add(size=8.0, location=(0, 1.0, -1.0))
    floor = bpy.context.active_object
    floor.name = "Floor"
    img = bpy.data.images.new("Checker", 64, 64, float_buffer=True)
    y, x = np.indices((64, 64))
    check = ((x // 8 + y // 8) % 2).astype(np.float32)
    rgba = np.stack([0.75 - 0.5 * check, 0.65 - 0.35 * check, 0.45 + 0.1 * check, np.ones_like(check)], axis=2)
    img.pixels.foreach_set(rgba.ravel())
    img.pack()
    tiles = bpy.data.materials.new("Tiles")
    if tiles.node_tree is None:          # Blender 4.5; from 5.0 a material always has its node tree
        tiles.use_nodes = True
    nodes = tiles.node_tree.nodes
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = img
    tiles.node_tree.links.new(tex.outputs["Color"], nodes["Principled BSDF"].inputs["Base Color"])
    t = tiles.shading_lab
    t.use_scene_settings = False
    t.ka, t.kd, t.ks, t.shininess = 0.15, 0.8, 0.2, 16.0
    t.base_color_from = "IMAGE"
    floor.data.materials.append(tiles)
    light = bpy.data.objects.new("Point", bpy.data.lights.new("Point", "POINT"))
    scene.collection.objects.link(light)
    light.location = (2.0, -3.0, 3.0)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, -7.0, 1.5)
    cam.rotation_euler = (Vector((0, 0, 0)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    return scene, [sphere, monkey]


def compare_sheet(scene, out_dir, size_arg):
    """Flat, Gouraud and Phong against Cycles; returns (sheet path, compare.json data)."""
    full = compare.scene_size(scene)
    size = full if size_arg == "full" else (size_arg or compare.default_size(full))
    folder = os.path.abspath(os.path.join(out_dir, "demo-compare"))
    os.makedirs(folder, exist_ok=True)
    print(f"demo: comparing flat, gouraud, phong with Cycles at {size[0]}x{size[1]} px "
          f"(the scene is {full[0]}x{full[1]}; --size full for that)")
    t0 = time.perf_counter()
    report = compare.run_compare(bpy.context, scene.shading_lab.to_params(), ["cycles"],
                                 ["FLAT", "GOURAUD", "PHONG"], folder, size=size,
                                 log=lambda msg: print(f"demo: {msg}"))
    sheet = os.path.abspath(os.path.join(out_dir, "demo-sheet.png"))
    shutil.copyfile(report["sheet"], sheet)
    print(f"demo: comparison took {time.perf_counter() - t0:.1f} s")
    return sheet, report


def main(out_dir, size_arg=None):
    os.makedirs(out_dir, exist_ok=True)
    scene, objects = build_scene()
    runs = []
    for obj in objects:
        for mode in ("FLAT", "GOURAUD"):
            params = scene.shading_lab.to_params().with_overrides(
                mode=mode, attribute_name=f"ShadingLab {mode.title()}")
            result = shade.shade_object(bpy.context, obj, params)
            runs.append(result.to_dict())
            print(f"demo: {obj.name:8s} {mode:8s} {result.triangles:6d} triangles "
                  f"{result.seconds['total'] * 1000:7.1f} ms -> {result.output}")
    blend = os.path.abspath(os.path.join(out_dir, "demo.blend"))
    bpy.ops.wm.save_as_mainfile(filepath=blend)   # not a copy: the sheet's title names demo.blend
    sheet, cmp = compare_sheet(scene, out_dir, size_arg)
    report = os.path.abspath(os.path.join(out_dir, "demo-report.json"))
    with open(report, "w", encoding="utf-8") as f:
        json.dump({"blender_version": bpy.app.version_string, "runs": runs,
                   "compare": {"size": cmp["size"], "sheet": sheet,
                               "report": os.path.join(os.path.dirname(cmp["sheet"]), "compare.json")}},
                  f, indent=2)
    print(f"demo: wrote {blend}")
    print(f"demo: wrote {report}")
    print(f"demo: wrote {sheet}   <- open this first")


if __name__ == "__main__":
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    size = None
    if "--size" in argv:
        k = argv.index("--size")
        size = compare.parse_size(argv[k + 1])
        del argv[k:k + 2]
    main(argv[0] if argv else "out", size)
