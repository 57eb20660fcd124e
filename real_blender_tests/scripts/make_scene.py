"""In the real program: save blender_tests/scenes.py's sphere scene.

blender -b --python make_scene.py -- OUT.blend WIDTH HEIGHT
"""

import os
import sys

import bpy

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "blender_tests"))
import scenes  # noqa: E402

out, width, height = sys.argv[sys.argv.index("--") + 1:][:3]
bpy.ops.wm.read_homefile(use_empty=True)
scene = bpy.context.scene
scene.render.engine = "CYCLES"
scenes.sphere_scene()
scene.render.resolution_x, scene.render.resolution_y = int(width), int(height)
scene.render.resolution_percentage = 100
bpy.ops.wm.save_as_mainfile(filepath=out, copy=True)
