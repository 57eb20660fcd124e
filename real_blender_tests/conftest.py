"""Fixtures for the tests on the real Blender program (blender_tests/real_blender).

The program is Debian unstable's ``blender`` in the root that
tools/debian_root.sh makes (tools/test.sh makes it first). These tests do not
import bpy: what needs Blender's data runs inside the real program, in the
scripts of ``real_blender_tests/scripts/`` (``blender -b FILE --python
SCRIPT -- ARGS``), which exit 1 with the reason when a check fails.

The extension is installed by the wrapper itself, from this checkout, into a
fresh user folder (``BLENDER_USER_RESOURCES``) made for the test run.

Without the root the tests fail (they do not skip): a machine that cannot make
the root (no root rights, no network) runs tools/test.sh with
SHADING_LAB_REAL_BLENDER=0, which leaves this folder out and says so.
"""

import json
import os
import shutil
import subprocess
import tempfile

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REAL = os.path.join(ROOT, "blender_tests", "real_blender")
SCRIPTS = os.path.join(ROOT, "real_blender_tests", "scripts")
ROOTFS = os.environ.get("REAL_BLENDER_ROOT", os.path.join(ROOT, ".venv", "debian-sid"))
USER_DIR = tempfile.mkdtemp(prefix="shading_lab_real_user_")


def run_real(*args, timeout=600, env=None, check=False):
    """``blender_tests/real_blender ARGS`` with the test run's user folder."""
    full_env = dict(os.environ)
    full_env["BLENDER_USER_RESOURCES"] = USER_DIR
    full_env.pop("DISPLAY", None)
    full_env.update(env or {})
    proc = subprocess.run([REAL, *map(str, args)], capture_output=True, text=True, timeout=timeout,
                          env=full_env)
    if check:
        assert proc.returncode == 0, (args, proc.stdout[-3000:], proc.stderr[-3000:])
    return proc


def run_script(script, *args, blend=None, timeout=600, env=None):
    """A check script of scripts/ in the real program, in background mode;
    its exit status is 1 when a check failed (the reason on stdout/stderr)."""
    pre = [blend] if blend else []
    return run_real("-b", *pre, "--python-exit-code", "1", "--python", os.path.join(SCRIPTS, script),
                    "--", *args, timeout=timeout, env=env)


def script_json(proc):
    """The last line ``RESULT {json}`` a check script printed."""
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, (proc.stdout[-3000:], proc.stderr[-3000:])
    return json.loads(lines[-1][len("RESULT "):])


def error_lines(stderr: str):
    return [line for line in stderr.splitlines() if line.startswith("shading_lab: error:")]


@pytest.fixture(scope="session")
def real_blender():
    """The program's version line, once the extension is installed and enabled."""
    assert os.path.isfile(os.path.join(ROOTFS, ".shading-lab-root")), (
        f"no Debian root with Blender at {ROOTFS}: run tools/debian_root.sh (tools/test.sh does), "
        "or leave these tests out with SHADING_LAB_REAL_BLENDER=0")
    proc = run_real("--version", check=True)
    version = proc.stdout.splitlines()[0]
    assert version.startswith("Blender "), proc.stdout
    listed = run_real("--command", "extension", "list", check=True)
    assert "shading_lab" in listed.stdout, listed.stdout
    return version


@pytest.fixture(scope="session")
def sphere_blend(real_blender, tmp_path_factory):
    """A .blend made in the real program: a UV sphere (active), a point light,
    a sun and a camera (blender_tests/scenes.py's sphere_scene), 40x30 px."""
    path = tmp_path_factory.mktemp("scene") / "scene.blend"
    proc = run_script("make_scene.py", path, "40", "30")
    assert proc.returncode == 0 and path.is_file(), (proc.stdout[-2000:], proc.stderr[-2000:])
    return path


def pytest_sessionfinish(session, exitstatus):
    shutil.rmtree(USER_DIR, ignore_errors=True)
