"""The installed extension shades the active mesh into vertex colours.

Each result is compared with reference.py, an independent per-corner
evaluation of the spec's formulas written with mathutils.
"""

import math

import numpy as np
import pytest

import bpy
from conftest import EXTENSION_MODULE, read_attribute
import reference
import scenes

TOL = 1e-4


def expected(obj, scene, mode="GOURAUD"):
    return np.array([list(c) for c in reference.corner_reference(obj, scene, scene.shading_lab, mode)])


def test_extension_installed_as_a_user_does(extension):
    assert EXTENSION_MODULE in bpy.context.preferences.addons
    assert hasattr(bpy.types.Scene, "shading_lab")
    assert hasattr(bpy.types.Light, "shading_lab")
    assert "shading_lab.shade" in dir(bpy.ops.shading_lab) or hasattr(bpy.ops.shading_lab, "shade")
    assert extension.addon.cli._handle is not None  # register_cli_command returned a handle


def test_manifest_validates(built_zip):
    import subprocess
    import sys
    from conftest import blender_ext_script

    proc = subprocess.run([sys.executable, blender_ext_script(), "validate", built_zip],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    import zipfile

    names = zipfile.ZipFile(built_zip).namelist()
    assert "blender_manifest.toml" in names and "lib_shading/lighting.py" in names
    assert not [n for n in names if n.startswith(("blender_tests/", "lib_shading/tests/", ".ci/", "tools/"))]


@pytest.mark.parametrize("specular", ["PHONG", "BLINN"])
def test_gouraud_sphere_matches_independent_evaluation(empty_scene, specular):
    sphere = scenes.sphere_scene()
    s = empty_scene.shading_lab
    s.ka, s.kd, s.ks, s.shininess = 0.15, 0.6, 0.4, 20.0
    s.base_color = (0.9, 0.5, 0.3)
    s.specular_model = specular
    assert bpy.ops.shading_lab.shade(mode="GOURAUD") == {"FINISHED"}
    got = read_attribute(sphere.data)
    want = expected(sphere, empty_scene)
    assert np.all(got[:, 3] == 1.0)
    np.testing.assert_allclose(got[:, :3], want, atol=TOL)
    assert got[:, :3].max() > 0.5  # lit, with a highlight: not a trivial match


def test_with_subdivision_nonuniform_scale_and_rotation(empty_scene):
    sphere = scenes.sphere_scene(segments=16, rings=8)
    sphere.scale = (1.5, 0.7, 1.1)
    sphere.rotation_euler = (0.3, -0.5, 0.9)
    sphere.modifiers.new("Subdivision", "SUBSURF").levels = 1
    empty_scene.shading_lab.ks = 0.5
    n_user_corners = len(sphere.data.loops)
    assert bpy.ops.shading_lab.shade(mode="GOURAUD") == {"FINISHED"}
    # The user's mesh is untouched; the result is on the companion object.
    assert "ShadingLab" not in sphere.data.attributes
    assert len(sphere.data.loops) == n_user_corners
    companion = bpy.data.objects["ShadingLab Sphere"]
    got = read_attribute(companion.data)
    want = expected(sphere, empty_scene)
    assert len(got) == len(want) > n_user_corners
    np.testing.assert_allclose(got[:, :3], want, atol=TOL)


def test_deform_only_scale_and_rotation_writes_on_user_mesh(empty_scene):
    sphere = scenes.sphere_scene()
    sphere.scale = (2.0, 0.5, -1.0)  # non-uniform and negative
    sphere.rotation_euler = (1.0, 0.2, -0.4)
    assert bpy.ops.shading_lab.shade(mode="GOURAUD") == {"FINISHED"}
    np.testing.assert_allclose(read_attribute(sphere.data)[:, :3], expected(sphere, empty_scene), atol=TOL)


def test_flat_cube_one_colour_per_face(empty_scene):
    cube = scenes.add_cube()
    scenes.add_light("POINT", location=(3, -2, 4))
    scenes.add_camera()
    bpy.context.view_layer.objects.active = cube
    assert bpy.ops.shading_lab.shade(mode="FLAT") == {"FINISHED"}
    got = read_attribute(cube.data)[:, :3]
    want = expected(cube, empty_scene, "FLAT")
    np.testing.assert_allclose(got, want, atol=TOL)
    for poly in cube.data.polygons:
        face = got[list(poly.loop_indices)]
        assert np.ptp(face, axis=0).max() == 0.0
    assert len(np.unique(got.round(6), axis=0)) > 1


def test_gouraud_with_sharp_edges_equals_flat(empty_scene):
    """A cube's Blender normals are its face normals; under a sun and an
    orthographic camera the model does not depend on position, so Gouraud
    equals Flat."""
    cube = scenes.add_cube()
    scenes.add_light("SUN", rotation=(0.6, 0.3, 0.2))
    scenes.add_camera(location=(4, -5, 3), ortho=True)
    bpy.context.view_layer.objects.active = cube
    s = empty_scene.shading_lab
    s.normals = "BLENDER"
    bpy.ops.shading_lab.shade(mode="FLAT", attribute_name="Flat")
    bpy.ops.shading_lab.shade(mode="GOURAUD", attribute_name="Gouraud")
    flat = read_attribute(cube.data, "Flat")
    gouraud = read_attribute(cube.data, "Gouraud")
    np.testing.assert_allclose(gouraud, flat, atol=1e-6)
    # ...and with averaged (MEAN) normals it does not.
    bpy.ops.shading_lab.shade(mode="GOURAUD", attribute_name="Mean", normals="MEAN")
    assert np.abs(read_attribute(cube.data, "Mean") - flat).max() > 0.05


def test_operator_overrides_do_not_change_scene_settings(empty_scene):
    sphere = scenes.sphere_scene()
    bpy.ops.shading_lab.shade(mode="FLAT", kd=0.2)
    assert empty_scene.shading_lab.mode == "GOURAUD" and empty_scene.shading_lab.kd == pytest.approx(0.7)
    empty_scene.shading_lab.kd = 0.2
    empty_scene.shading_lab.mode = "FLAT"
    np.testing.assert_allclose(read_attribute(sphere.data)[:, :3], expected(sphere, empty_scene, "FLAT"),
                               atol=TOL)


def test_phong_to_vertex_colours_is_refused(empty_scene):
    sphere = scenes.sphere_scene()
    with pytest.raises(RuntimeError, match="Phong.*texture or render"):
        bpy.ops.shading_lab.shade(mode="PHONG", target="VERTEX_COLORS")
    assert "ShadingLab" not in sphere.data.attributes


def test_negative_coefficient_is_rejected_not_clamped(empty_scene):
    sphere = scenes.sphere_scene()
    empty_scene.shading_lab.kd = -0.5
    assert empty_scene.shading_lab.kd == -0.5  # soft limits: the value is kept...
    with pytest.raises(RuntimeError, match=r"Kd must lie in \[0, 1\]"):
        bpy.ops.shading_lab.shade()  # ...and rejected with a message
    assert "ShadingLab" not in sphere.data.attributes


def test_ks_without_camera_fails_clearly(empty_scene):
    sphere = scenes.add_uv_sphere()
    scenes.add_light("POINT", location=(2, 2, 2))
    with pytest.raises(RuntimeError, match="add a camera"):
        bpy.ops.shading_lab.shade(ks=0.5)
    assert bpy.ops.shading_lab.shade(ks=0.0) == {"FINISHED"}
    np.testing.assert_allclose(read_attribute(sphere.data)[:, :3],
                               np.array([list(c) for c in reference.corner_reference(
                                   sphere, empty_scene, _Coeffs(empty_scene.shading_lab, ks=0.0))]), atol=TOL)


class _Coeffs:
    """The scene settings with some values replaced (for the reference)."""

    def __init__(self, settings, **changes):
        self._s, self._c = settings, changes

    def __getattr__(self, name):
        return self._c[name] if name in self._c else getattr(self._s, name)


def test_foreign_attribute_is_left_untouched_unless_overwrite(empty_scene):
    sphere = scenes.sphere_scene()
    me = sphere.data
    attr = me.attributes.new("ShadingLab", "FLOAT_COLOR", "CORNER")
    user = np.random.default_rng(1).random(len(me.loops) * 4).astype(np.float32)
    attr.data.foreach_set("color", user)
    with pytest.raises(RuntimeError, match="did not create"):
        bpy.ops.shading_lab.shade()
    np.testing.assert_array_equal(read_attribute(me).ravel(), user)
    assert bpy.ops.shading_lab.shade(overwrite=True) == {"FINISHED"}
    np.testing.assert_allclose(read_attribute(me)[:, :3], expected(sphere, empty_scene), atol=TOL)
    # Now it is ours: a second shade needs no overwrite.
    assert bpy.ops.shading_lab.shade(mode="FLAT") == {"FINISHED"}


def test_lights_inverse_square_spot_and_picked(empty_scene):
    sphere = scenes.sphere_scene()
    spot = scenes.add_light("SPOT", location=(0, -3, 0), rotation=(math.radians(90), 0, 0), intensity=2.0)
    spot.data.spot_size = math.radians(30)
    spot.data.spot_blend = 0.3
    s = empty_scene.shading_lab
    s.attenuation = "INVERSE_SQUARE"
    assert bpy.ops.shading_lab.shade() == {"FINISHED"}
    np.testing.assert_allclose(read_attribute(sphere.data)[:, :3], expected(sphere, empty_scene), atol=TOL)
    # Picked lights: only the spot.
    s.lights = "PICKED"
    for light in bpy.data.lights:
        light.shading_lab.use = light.type == "SPOT"
    bpy.ops.shading_lab.shade()
    got = read_attribute(sphere.data)[:, :3]
    for obj in list(empty_scene.objects):
        if obj.type == "LIGHT" and obj.data.type != "SPOT":
            obj.hide_viewport = True
    np.testing.assert_allclose(got, expected(sphere, empty_scene), atol=TOL)


def test_physical_units_point_light_factor(empty_scene):
    """A 1000 W point light 2 m above a plane facing it gives
    Kd*1000/(4 pi^2 * 4) = 6.33257*Kd at the point under it (spec 2)."""
    bpy.ops.mesh.primitive_plane_add(size=0.01)
    plane = bpy.context.active_object
    scenes.add_light("POINT", location=(0, 0, 2), energy=1000.0)
    s = empty_scene.shading_lab
    s.units, s.ka, s.kd, s.ks = "PHYSICAL", 0.0, 1.0, 0.0
    assert bpy.ops.shading_lab.shade() == {"FINISHED"}
    got = read_attribute(plane.data)[:, :3]
    np.testing.assert_allclose(got, 6.33257, rtol=1e-4)
