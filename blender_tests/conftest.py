"""Fixtures for the tests that need Blender (the bpy module).

The extension is built with Blender's own ``blender_ext.py build`` and
installed from the zip into an isolated user folder, as a user does
(``bpy.ops.extensions.package_install_files``). The user folder
(``BLENDER_USER_RESOURCES``) is a fresh temporary folder, never the home
directory; it must be set before bpy is imported.
"""

import glob
import importlib
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STANDIN = os.path.join(ROOT, "blender_tests", "blender")
USER_DIR = tempfile.mkdtemp(prefix="shading_lab_user_")
os.environ["BLENDER_USER_RESOURCES"] = USER_DIR

import bpy  # noqa: E402  (after BLENDER_USER_RESOURCES)

EXTENSION_MODULE = "bl_ext.user_default.shading_lab"


def blender_ext_script() -> str:
    """Blender's own extension tool, inside the installed bpy package."""
    path = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
    if not os.path.isfile(path):
        raise RuntimeError(f"blender_ext.py not found at {path}")
    return path


def build_zip(out_dir: str) -> str:
    proc = subprocess.run(
        [sys.executable, blender_ext_script(), "build", "--source-dir", ROOT, "--output-dir", out_dir],
        capture_output=True, text=True,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    zips = glob.glob(os.path.join(out_dir, "shading_lab-*.zip"))
    assert len(zips) == 1, zips
    return zips[0]


@pytest.fixture(scope="session")
def built_zip(tmp_path_factory):
    return build_zip(str(tmp_path_factory.mktemp("dist")))


@pytest.fixture(scope="session")
def extension(built_zip):
    """The installed, enabled extension's root package."""
    result = bpy.ops.extensions.package_install_files(
        filepath=built_zip, repo="user_default", enable_on_install=True, overwrite=True)
    assert result == {"FINISHED"}
    assert EXTENSION_MODULE in bpy.context.preferences.addons
    bpy.ops.wm.save_userpref()
    yield importlib.import_module(EXTENSION_MODULE)


@pytest.fixture
def empty_scene(extension):
    """A new empty file (the add-on stays enabled)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    return scene


def run_blender(*args, timeout=600, env=None, umask=None):
    """Run the ``blender`` stand-in with the test run's user folder (and,
    if given, the file-creation mask ``umask`` in the child only)."""
    full_env = dict(os.environ)
    full_env["BLENDER_USER_RESOURCES"] = USER_DIR
    full_env["BLENDER_PYTHON"] = sys.executable
    full_env.update(env or {})
    return subprocess.run([STANDIN, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=full_env,
                          preexec_fn=None if umask is None else (lambda: os.umask(umask)))


def read_attribute(me, name="ShadingLab"):
    """The FLOAT_COLOR corner attribute ``name`` of ``me`` as ``(c, 4) float32``."""
    attr = me.attributes[name]
    assert attr.domain == "CORNER" and attr.data_type == "FLOAT_COLOR"
    buf = np.empty(len(me.loops) * 4, dtype=np.float32)
    if len(me.loops):  # an empty mesh has nothing to read
        attr.data.foreach_get("color", buf)
    return buf.reshape(-1, 4)


def image_pixels(name):
    """The pixels of the Blender image ``name`` as ``(h, w, 4) float32``, row 0 at the bottom."""
    img = bpy.data.images[name]
    w, h = img.size
    buf = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(buf)
    return buf.reshape(h, w, 4)


def read_json(path):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def error_lines(stderr: str):
    return [line for line in stderr.splitlines() if line.startswith("shading_lab: error:")]


def pytest_sessionfinish(session, exitstatus):
    shutil.rmtree(USER_DIR, ignore_errors=True)
