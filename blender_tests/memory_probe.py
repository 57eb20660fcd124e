"""A child process that measures one shade's peak memory (run by
``test_memory.py`` through the ``blender`` stand-in):

    blender -b --python blender_tests/memory_probe.py -- SEGMENTS RINGS TARGET MODE SIZE [SUPERSAMPLE]

It builds a smooth UV-mapped sphere of ``2 SEGMENTS (RINGS - 1)`` triangles
in bulk, with two point lights and a camera (render: SIZE x SIZE/2 pixels;
texture: SIZE² texels), lets the garbage go (``gc``, ``malloc_trim``), then
resets the kernel's peak-RSS mark (``/proc/self/clear_refs``, Linux) and
takes the resident set as the baseline. It shades through the installed
extension's ``shade.shade_object``, as the panel and the command line do,
and prints ``RESULT {json}``: the estimate the shade made before it started
(``ShadeResult.memory``), the baseline, the peak (``VmHWM``) and their
difference, the memory the shade added at its peak.
"""

import ctypes
import gc
import importlib
import json
import math
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "benchmarks"))

import _scene  # noqa: E402

EXT = "bl_ext.user_default.shading_lab"


def status_kb(field):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise RuntimeError(field)


def main(argv):
    segments, rings, target, mode, size = int(argv[0]), int(argv[1]), argv[2], argv[3], int(argv[4])
    supersample = int(argv[5]) if len(argv) > 5 else 1
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    me = _scene.uv_sphere_mesh(segments, rings)
    obj = bpy.data.objects.new("Sphere", me)
    scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    _scene.add_point_light_and_camera(scene, (2.0, -2.0, 3.0), (0.0, -4.0, 0.0), (math.radians(90), 0.0, 0.0))
    light2 = bpy.data.objects.new("Point2", bpy.data.lights.new("Point2", "POINT"))
    light2.location = (-3.0, -2.0, 1.0)
    scene.collection.objects.link(light2)
    scene.render.resolution_x, scene.render.resolution_y = size, max(1, size // 2)
    scene.render.resolution_percentage = 100
    shade = importlib.import_module(f"{EXT}.addon.shade")
    params = scene.shading_lab.to_params().with_overrides(
        mode=mode, target=target, resolution=max(size, 1), supersample=supersample, ks=0.5).validate()
    bpy.context.evaluated_depsgraph_get()                  # the evaluated mesh exists before the baseline
    gc.collect()
    ctypes.CDLL("libc.so.6").malloc_trim(0)
    with open("/proc/self/clear_refs", "w") as f:
        f.write("5")
    base = status_kb("VmRSS")
    result = shade.shade_object(bpy.context, obj, params)
    peak = status_kb("VmHWM")
    print("RESULT " + json.dumps({
        "triangles": result.triangles or len(me.loops) - 2 * len(me.polygons), "target": target, "mode": mode,
        "size": size, "supersample": supersample, "estimate": result.memory["estimate"], "parts": result.memory["parts"],
        "baseline": base * 1024, "peak": peak * 1024, "added": (peak - base) * 1024}))


main(sys.argv[sys.argv.index("--") + 1:])
