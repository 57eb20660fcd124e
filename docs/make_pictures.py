"""Make the README's picture of the result: docs/images/first-five-minutes.png.

    blender_tests/blender -b --python docs/make_pictures.py
    (or, with a real Blender:  blender -b --python docs/make_pictures.py)

Three low-poly UV spheres lit by one point light, shaded by the installed
Shading Lab extension exactly as a user does from the panel (the Shade
operator, then Show Result with the preview material):

- left:   Flat, vertex colours;
- middle: Gouraud, vertex colours;
- right:  Phong, baked into a texture.

Cycles renders them through the add-on's preview material (emission only,
so Cycles adds nothing of its own), with the Standard view transform, so
the picture shows the values Shading Lab computed, sRGB-encoded.

The extension must be installed and enabled. If it is not, the script
builds it with Blender's own ``blender_ext.py build``, and runs itself again
in a child process whose ``BLENDER_USER_RESOURCES`` is a new temporary
folder, installing the zip there as a user would (the user folder must be
set before Blender starts, so the child is needed). Your own Blender user
folder is never touched.
"""

import glob
import os
import subprocess
import sys
import tempfile

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
OUT = os.path.join(HERE, "images", "first-five-minutes.png")
MODULE = "bl_ext.user_default.shading_lab"
CHILD = "SHADING_LAB_PICTURES_CHILD"


def enabled() -> bool:
    return MODULE in bpy.context.preferences.addons


def build_zip(out_dir: str) -> str:
    tool = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
    subprocess.run([sys.executable, tool, "build", "--source-dir", ROOT, "--output-dir", out_dir],
                   check=True, capture_output=True, text=True)
    return glob.glob(os.path.join(out_dir, "shading_lab-*.zip"))[0]


def install(zip_path: str) -> None:
    result = bpy.ops.extensions.package_install_files(
        filepath=zip_path, repo="user_default", enable_on_install=True, overwrite=True)
    assert result == {"FINISHED"} and enabled(), "could not install the extension"


def run_in_child() -> int:
    """Run this script again with a fresh, temporary Blender user folder."""
    with tempfile.TemporaryDirectory(prefix="shading_lab_pictures_") as tmp:
        env = dict(os.environ, BLENDER_USER_RESOURCES=os.path.join(tmp, "user"), **{CHILD: "1"})
        env.setdefault("BLENDER_PYTHON", sys.executable)  # the stand-in: stay on this Blender
        # A real Blender knows its program; the bpy module (the stand-in) does not.
        blender = bpy.app.binary_path or os.path.join(ROOT, "blender_tests", "blender")
        cmd = [blender, "-b", "--python-exit-code", "1", "--python", os.path.abspath(__file__)]
        return subprocess.run(cmd, env=env).returncode


def scene_setup():
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    spheres = []
    for i, (name, smooth) in enumerate((("Flat", False), ("Gouraud", True), ("Phong", True))):
        bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8, radius=1.0, location=((i - 1) * 2.4, 0, 0))
        obj = bpy.context.active_object
        obj.name = name
        if smooth:
            bpy.ops.object.shade_smooth()
        spheres.append(obj)
        bpy.ops.object.text_add(location=((i - 1) * 2.4, 0, -1.55), rotation=(1.5708, 0, 0))
        label = bpy.context.active_object
        label.data.body = name
        label.data.align_x = "CENTER"
        label.data.size = 0.38
        label.data.materials.append(label_material())
    bpy.ops.object.light_add(type="POINT", location=(-3.0, -4.0, 4.0))
    bpy.ops.object.camera_add(location=(0, -11.5, 0.35), rotation=(1.5708, 0, 0))
    cam = bpy.context.active_object
    cam.data.lens = 50
    scene.camera = cam

    s = scene.shading_lab
    s.ka, s.kd, s.ks, s.shininess = 0.1, 0.65, 0.6, 60.0
    s.base_color = (0.8, 0.12, 0.06)
    s.resolution = 512

    r = scene.render
    r.engine = "CYCLES"
    r.resolution_x, r.resolution_y, r.resolution_percentage = 480, 270, 100
    r.film_transparent = False
    scene.cycles.samples = 16
    scene.cycles.use_denoising = False
    scene.cycles.device = "CPU"
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    world = bpy.data.worlds.new("Backdrop")
    world.color = (0.02, 0.02, 0.025)
    scene.world = world
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    bg = world.node_tree.nodes.get("Background")
    if bg is not None:
        bg.inputs["Color"].default_value = (0.02, 0.02, 0.025, 1.0)
    r.image_settings.file_format = "PNG"
    r.image_settings.color_depth = "8"
    return scene, spheres


def label_material():
    mat = bpy.data.materials.get("Label") or bpy.data.materials.new("Label")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    emission = nodes.new("ShaderNodeEmission")
    emission.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    mat.node_tree.links.new(emission.outputs["Emission"], out.inputs["Surface"])
    return mat


def select_only(obj):
    for o in bpy.context.scene.objects:
        o.select_set(o == obj)
    bpy.context.view_layer.objects.active = obj


def make_picture():
    import importlib

    addon = importlib.import_module(MODULE).addon
    scene, (flat, gouraud, phong) = scene_setup()
    for obj, mode, target in ((flat, "FLAT", "VERTEX_COLORS"), (gouraud, "GOURAUD", "VERTEX_COLORS"),
                              (phong, "PHONG", "TEXTURE")):
        select_only(obj)
        assert bpy.ops.shading_lab.shade(mode=mode, target=target) == {"FINISHED"}
        params = scene.shading_lab.to_params().with_overrides(mode=mode, target=target)
        addon.viewport.show_result(bpy.context, obj, "MATERIAL", params)
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    scene.render.filepath = OUT
    bpy.ops.render.render(write_still=True)
    print(f"make_pictures: wrote {os.path.relpath(OUT, ROOT)}")


def main() -> int:
    if not enabled():
        if os.environ.get(CHILD):
            install(build_zip(tempfile.mkdtemp(prefix="shading_lab_dist_")))
        else:
            return run_in_child()
    make_picture()
    return 0


if __name__ == "__main__":
    code = main()
    if code:
        sys.exit(code)
