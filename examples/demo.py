"""Shading Lab demo: the main job on a built-in default scene.

Run by `make demo` (through the `blender` stand-in, or a real Blender):

    blender -b --python examples/demo.py -- OUT_DIR

It builds a scene (a UV sphere and Suzanne, a point light, a camera), shades
both objects Flat and Gouraud into vertex colours, and writes under OUT_DIR:
demo.blend (the scene with the results) and demo-report.json (what was done).
"""

import importlib
import json
import math
import os
import sys

import bpy
from mathutils import Vector

ext = importlib.import_module("bl_ext.user_default.shading_lab")
shade = importlib.import_module(ext.__name__ + ".addon.shade")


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
    light = bpy.data.objects.new("Point", bpy.data.lights.new("Point", "POINT"))
    scene.collection.objects.link(light)
    light.location = (2.0, -3.0, 3.0)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, -7.0, 1.5)
    cam.rotation_euler = (Vector((0, 0, 0)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    return scene, [sphere, monkey]


def main(out_dir):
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
    bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
    report = os.path.abspath(os.path.join(out_dir, "demo-report.json"))
    with open(report, "w", encoding="utf-8") as f:
        json.dump({"blender_version": bpy.app.version_string, "runs": runs}, f, indent=2)
    print(f"demo: wrote {blend}")
    print(f"demo: wrote {report}")


if __name__ == "__main__":
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    main(argv[0] if argv else "out")
