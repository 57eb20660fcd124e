"""Presets: every bundled preset applies through Blender's own
``script.execute_preset`` and sets what it names; a user preset round-trips
through ``AddPresetBase`` (add, apply, remove); bundled ones stay read-only;
``apply_preset_by_name`` (the CLI's ``--preset``)."""

import ast
import glob
import os

import bpy
import pytest

from conftest import ROOT, error_lines, run_blender

REPO_PRESETS = os.path.join(ROOT, "presets", "shading_lab")
MENU = "SHADINGLAB_MT_presets"
REQUIRED = {"Lecture Example", "Chalk", "Matte Plastic", "Glossy Plastic", "Polished Metal", "Rubber"}


def parse_preset(path):
    """``{prop: value}`` from a preset file, read with ``ast`` (not run):
    assignments to ``settings.<prop>`` (with ``settings =
    bpy.context.scene.shading_lab``) or to ``bpy.context.scene.shading_lab.<prop>``."""
    tree = ast.parse(open(path, encoding="utf-8").read())
    aliases = set()
    values = {}
    for node in tree.body:
        if not isinstance(node, ast.Assign) or len(node.targets) != 1:
            continue
        target = node.targets[0]
        if isinstance(target, ast.Name) and ast.unparse(node.value) == "bpy.context.scene.shading_lab":
            aliases.add(target.id)
        elif isinstance(target, ast.Attribute):
            owner = ast.unparse(target.value)
            if owner in aliases or owner == "bpy.context.scene.shading_lab":
                values[target.attr] = ast.literal_eval(node.value)
    return values


def current(settings, name):
    value = getattr(settings, name)
    return tuple(value) if hasattr(value, "__len__") and not isinstance(value, str) else value


def assert_applied(settings, expected):
    for name, value in expected.items():
        got = current(settings, name)
        if isinstance(value, (tuple, list)):
            assert got == pytest.approx(tuple(value), abs=1e-6), name
        elif isinstance(value, float):
            assert got == pytest.approx(value, abs=1e-6), name
        else:
            assert got == value, name


def installed_preset_dir(extension):
    return os.path.join(os.path.dirname(extension.__file__), "presets", "shading_lab")


def test_bundled_presets_are_in_the_repo_and_the_zip(extension):
    names = {bpy.path.display_name(os.path.basename(p), title_case=False)
             for p in glob.glob(os.path.join(REPO_PRESETS, "*.py"))}
    assert REQUIRED <= names
    installed = sorted(os.listdir(installed_preset_dir(extension)))
    assert installed == sorted(os.listdir(REPO_PRESETS))
    # Registered with Blender's preset search path: preset_paths / preset_find see them.
    paths = [os.path.normpath(p) for p in bpy.utils.preset_paths("shading_lab")]
    assert os.path.normpath(installed_preset_dir(extension)) in paths
    assert bpy.utils.preset_find("Glossy_Plastic", "shading_lab")


@pytest.mark.parametrize("filename", sorted(os.listdir(REPO_PRESETS)))
def test_bundled_preset_applies_through_execute_preset(empty_scene, extension, filename):
    path = os.path.join(installed_preset_dir(extension), filename)
    expected = parse_preset(os.path.join(REPO_PRESETS, filename))
    assert set(expected) >= {"ka", "kd", "ks", "shininess", "base_color"}, expected
    s = empty_scene.shading_lab
    # Start from values that no preset uses, so every assignment must land.
    s.ka, s.kd, s.ks, s.shininess = 0.987, 0.986, 0.985, 9999.0
    s.base_color = s.specular_color = s.ambient_color = (0.123, 0.456, 0.789)
    s.specular_model = "BLINN" if expected.get("specular_model") == "PHONG" else "PHONG"
    assert bpy.ops.script.execute_preset(filepath=path, menu_idname=MENU) == {"FINISHED"}
    assert_applied(s, expected)
    assert bpy.types.SHADINGLAB_MT_presets.bl_label == bpy.path.display_name(filename, title_case=False)
    s.base_color = (0.5, 0.5, 0.5)
    extension.addon.presets.apply_preset_by_name(empty_scene, bpy.path.display_name(filename))
    assert_applied(s, expected)


def test_user_preset_round_trip(empty_scene, extension):
    s = empty_scene.shading_lab
    s.ka, s.kd, s.ks, s.shininess = 0.11, 0.22, 0.33, 44.0
    s.base_color, s.specular_color, s.ambient_color = (0.1, 0.2, 0.3), (0.4, 0.5, 0.6), (0.7, 0.8, 0.9)
    s.specular_model = "BLINN"
    wanted = {n: current(s, n) for n in extension.addon.presets.PRESET_PROPS}

    assert bpy.ops.shading_lab.preset_add(name="My Test Look") == {"FINISHED"}
    user_dir = bpy.utils.user_resource("SCRIPTS", path="presets/shading_lab")
    path = os.path.join(user_dir, "My_Test_Look.py")
    assert os.path.isfile(path)
    assert user_dir.startswith(os.environ["BLENDER_USER_RESOURCES"])
    assert parse_preset(path).keys() == wanted.keys()

    # The menu lists it, with a remove button; bundled presets have none.
    from layout_recorder import draw

    menu = draw(bpy.types.SHADINGLAB_MT_presets)
    files = [i.props.filepath for i in menu.find("operator", "script.execute_preset")]
    assert path in files and len(files) == len(os.listdir(REPO_PRESETS)) + 1
    removes = [i.props.name for i in menu.find("operator", "shading_lab.preset_add") if i.kwargs.get("icon") == "REMOVE"]
    assert removes == ["My Test Look"]

    s.ka, s.kd, s.ks, s.shininess, s.specular_model = 0.9, 0.9, 0.9, 1.0, "PHONG"
    assert bpy.ops.script.execute_preset(filepath=path, menu_idname=MENU) == {"FINISHED"}
    assert_applied(s, wanted)
    assert extension.addon.presets.find_preset("my-test-look") == path

    # The last applied preset is the menu's active one: remove it.
    assert bpy.ops.shading_lab.preset_add(remove_active=True) == {"FINISHED"}
    assert not os.path.exists(path)
    assert all(not f.endswith("My_Test_Look.py") for f in
               (i.props.filepath for i in draw(bpy.types.SHADINGLAB_MT_presets).find("operator", "script.execute_preset")))


def test_bundled_presets_are_read_only(empty_scene, extension):
    bundled = os.path.join(installed_preset_dir(extension), "Chalk.py")
    before = open(bundled, encoding="utf-8").read()
    # A user preset of a bundled name is refused, and a bundled one cannot be removed.
    assert bpy.ops.shading_lab.preset_add(name="Chalk") == {"CANCELLED"}
    assert bpy.ops.shading_lab.preset_add(name="Chalk", remove_name=True) == {"CANCELLED"}
    assert os.path.isfile(bundled) and open(bundled, encoding="utf-8").read() == before


def test_unknown_preset_lists_the_names(empty_scene, extension):
    ShadingError = extension.lib_shading.lighting.ShadingError
    with pytest.raises(ShadingError) as err:
        extension.addon.presets.apply_preset_by_name(empty_scene, "Velvet")
    message = str(err.value)
    assert "Velvet" in message and all(name in message for name in REQUIRED)


def test_cli_preset(empty_scene, extension, tmp_path):
    bpy.ops.mesh.primitive_ico_sphere_add()
    bpy.ops.object.light_add(type="SUN")
    bpy.ops.object.camera_add(location=(0, -5, 0), rotation=(1.5708, 0, 0))
    empty_scene.camera = bpy.context.active_object
    bpy.context.view_layer.objects.active = bpy.data.objects["Icosphere"]
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    out = tmp_path / "out.blend"
    proc = run_blender("--command", "shading_lab", "shade", blend, "--preset", "glossy plastic", "--save", out)
    assert proc.returncode == 0, proc.stderr
    proc = run_blender("--command", "shading_lab", "shade", blend, "--preset", "Velvet")
    assert proc.returncode == 1
    lines = error_lines(proc.stderr)
    assert len(lines) == 1 and "Velvet" in lines[0] and "Glossy Plastic" in lines[0]
    bpy.ops.wm.open_mainfile(filepath=str(out))
    assert bpy.context.scene.shading_lab.shininess == pytest.approx(
        parse_preset(os.path.join(REPO_PRESETS, "Glossy_Plastic.py"))["shininess"])
