"""Build the extension zip with Blender's own blender_ext.py and install it
the way a user does, into the user folder named by BLENDER_USER_RESOURCES.

Usage: python tools/install_extension.py DIST_DIR   (with a venv that has bpy)
"""

import glob
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(dist_dir):
    if not os.environ.get("BLENDER_USER_RESOURCES"):
        sys.exit("install_extension: set BLENDER_USER_RESOURCES to the user folder to install into")
    import bpy

    tool = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
    os.makedirs(dist_dir, exist_ok=True)
    for old in glob.glob(os.path.join(dist_dir, "shading_lab-*.zip")):
        os.remove(old)
    subprocess.run([sys.executable, tool, "validate", ROOT], check=True)
    subprocess.run([sys.executable, tool, "build", "--source-dir", ROOT, "--output-dir", dist_dir], check=True)
    (zip_path,) = glob.glob(os.path.join(dist_dir, "shading_lab-*.zip"))
    result = bpy.ops.extensions.package_install_files(
        filepath=zip_path, repo="user_default", enable_on_install=True, overwrite=True)
    if result != {"FINISHED"}:
        sys.exit(f"install_extension: installing {zip_path} failed: {result}")
    bpy.ops.wm.save_userpref()
    print(f"install_extension: installed {zip_path} into {os.environ['BLENDER_USER_RESOURCES']}")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.join(ROOT, "dist"))
