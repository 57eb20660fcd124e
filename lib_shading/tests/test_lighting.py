"""The lighting model (spec 1-3) against analytic values and an independent
per-point reference (reference_model.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from lib_shading import lighting
from lib_shading.lighting import (Light, Material, ShadeOptions, ShadingError, Viewer,
                                  physical_light_color, shade_points, spot_mask)
from lib_shading.tolerances import REORDERED_SUM_RTOL
from conftest import rotation
from reference_model import material_kwargs, reference_point

# Tolerances, named once.
TOL_F32 = 2e-6        # absolute, values of order 1 shaded in float32 (the default)
TOL_F64 = 1e-12       # absolute, the same shaded with ShadeOptions(dtype=float64)
TOL_F32_REL = 2e-5    # relative, random scenes in float32 against the float64 reference
TOL_SHINY_F32 = 2e-7  # per unit of shininess: float32 error of x^n grows like n * eps
TOL_SHINY_F64 = 1e-15  # the same in float64 (a few ulp of the cosine, times n)
TOL_PHYSICAL = 1e-5   # relative, the measured Cycles factors of spec 2 (6 digits given)

DTYPES = [(np.float32, TOL_F32), (np.float64, TOL_F64)]
UP = np.array([0.0, 0.0, 1.0])
ORIGIN = np.zeros(3)


def shade_one(point, normal, material, lights, viewer=None, dtype=np.float32, **options):
    """Shade a single point; ``(3,) float64``."""
    out = shade_points(np.array([point], dtype=np.float64), np.array([normal], dtype=np.float64), None,
                       material, lights, viewer, ShadeOptions(dtype=dtype, **options))
    assert out.shape == (1, 3) and out.dtype == dtype
    return out[0].astype(np.float64)


def direction(theta_deg, phi_deg=0.0):
    """Unit vector at polar angle ``theta`` from +Z, azimuth ``phi``."""
    t, p = math.radians(theta_deg), math.radians(phi_deg)
    return np.array([math.sin(t) * math.cos(p), math.sin(t) * math.sin(p), math.cos(t)])


def diffuse_only(kd=1.0, **kw):
    return Material(ka=0.0, kd=kd, ks=0.0, **kw)


def specular_only(ks=1.0, shininess=32.0, **kw):
    return Material(ka=0.0, kd=0.0, ks=ks, shininess=shininess, **kw)


# --- diffuse (Lambert) -------------------------------------------------------

@pytest.mark.parametrize("dtype,tol", DTYPES)
@pytest.mark.parametrize("kd", [1.0, 0.7, 0.25])
def test_light_at_45_degrees_gives_kd_cos45(dtype, tol, kd):
    m = diffuse_only(kd)
    for light in (Light("POINT", position=3.0 * direction(45, 30)),
                  Light("SUN", axis=-direction(45, 200))):
        got = shade_one(ORIGIN, UP, m, [light], dtype=dtype)
        np.testing.assert_allclose(got, kd * math.cos(math.radians(45)), atol=tol, rtol=0)
        np.testing.assert_allclose(got, kd * math.sqrt(0.5), atol=tol, rtol=0)


@pytest.mark.parametrize("dtype,tol", DTYPES)
@pytest.mark.parametrize("theta", [90.0, 120.0, 180.0])
def test_light_at_or_beyond_90_degrees_gives_zero(dtype, tol, theta):
    m = diffuse_only(0.9)
    for light in (Light("POINT", position=2.0 * direction(theta, 10)),
                  Light("SUN", axis=-direction(theta, 10))):
        got = shade_one(ORIGIN, UP, m, [light], dtype=dtype)
        np.testing.assert_allclose(got, 0.0, atol=tol, rtol=0)


def test_lambert_against_cosine_over_many_angles():
    m = diffuse_only(0.8)
    thetas = np.linspace(0, 180, 37)
    pts = np.zeros((len(thetas), 3))
    # The normal turns away from a fixed light overhead.
    light = Light("POINT", position=(0.0, 0.0, 5.0))
    normals = np.array([direction(t) for t in thetas])
    got = shade_points(pts, normals, None, m, [light], None, ShadeOptions(dtype=np.float64))
    expected = 0.8 * np.maximum(0.0, np.cos(np.radians(thetas)))
    np.testing.assert_allclose(got, np.repeat(expected[:, None], 3, axis=1), atol=TOL_F64, rtol=0)


# --- specular ------------------------------------------------------------------

@pytest.mark.parametrize("shininess", [0.0, 1.0, 7.5, 32.0, 1000.0, 10000.0])
@pytest.mark.parametrize("theta", [0.0, 30.0, 60.0, 85.0])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_perfectly_aligned_reflection_gives_ks(shininess, theta, dtype):
    m = specular_only(ks=0.6, shininess=shininess)
    L = direction(theta, 40)
    R = 2 * L.dot(UP) * UP - L  # the mirror direction
    light = Light("POINT", position=4.0 * L)
    tol = TOL_F64 + TOL_SHINY_F64 * shininess if dtype is np.float64 else TOL_F32 + TOL_SHINY_F32 * shininess
    for viewer in (Viewer("PERSPECTIVE", position=2.5 * R), Viewer("ORTHOGRAPHIC", direction=R)):
        got = shade_one(ORIGIN, UP, m, [light], viewer, dtype=dtype)
        np.testing.assert_allclose(got, 0.6, atol=tol, rtol=0)


@pytest.mark.parametrize("model", ["PHONG", "BLINN"])
@pytest.mark.parametrize("shininess", [0.0, 1.0, 32.0])
def test_viewer_behind_the_surface_gives_no_specular(model, shininess):
    m = specular_only(ks=1.0, shininess=shininess, specular_model=model)
    cases = []
    for theta_l in (0.0, 30.0, 60.0, 80.0, 89.0):
        L = direction(theta_l, 0)
        R = 2 * L.dot(UP) * UP - L
        below = R * np.array([1.0, 1.0, -1.0])  # the mirror direction, reflected under the plane
        cases += [(L, -UP), (L, -R), (L, below), (L, direction(95, 180)), (L, direction(91, 0))]
    for L, V in cases:
        V = V / np.linalg.norm(V)
        assert V.dot(UP) < 0
        light = Light("POINT", position=3.0 * L)
        for viewer in (Viewer("PERSPECTIVE", position=2.0 * V), Viewer("ORTHOGRAPHIC", direction=V)):
            got = shade_one(ORIGIN, UP, m, [light], viewer, dtype=np.float64)
            np.testing.assert_allclose(got, 0.0, atol=TOL_F64, rtol=0,
                                       err_msg=f"{model} L={L} V={V} n={shininess}")


@pytest.mark.parametrize("shininess", [0.0, 1.0, 64.0, 10000.0])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_blinn_aligned_half_vector_gives_ks(shininess, dtype):
    m = specular_only(ks=0.45, shininess=shininess, specular_model="BLINN")
    N = direction(20, 70)  # a tilted surface
    for angle in (10.0, 45.0, 80.0):
        # L and V symmetric about N: H = N exactly.
        t = np.cross(N, [1.0, 0.0, 0.0])
        t /= np.linalg.norm(t)
        a = math.radians(angle)
        L = math.cos(a) * N + math.sin(a) * t
        V = math.cos(a) * N - math.sin(a) * t
        light = Light("POINT", position=7.0 * L)
        tol = TOL_F64 + TOL_SHINY_F64 * shininess if dtype is np.float64 else TOL_F32 + TOL_SHINY_F32 * shininess
        for viewer in (Viewer("PERSPECTIVE", position=3.0 * V), Viewer("ORTHOGRAPHIC", direction=V)):
            got = shade_one(ORIGIN, N, m, [light], viewer, dtype=dtype)
            np.testing.assert_allclose(got, 0.45, atol=tol, rtol=0)


def test_blinn_off_axis_is_cos_power_of_half_angle():
    m = specular_only(ks=1.0, shininess=5.0, specular_model="BLINN")
    L, V = direction(40, 0), direction(10, 180)
    H = (L + V) / np.linalg.norm(L + V)
    got = shade_one(ORIGIN, UP, m, [Light("SUN", axis=-L)], Viewer("ORTHOGRAPHIC", direction=V),
                    dtype=np.float64)
    np.testing.assert_allclose(got, H[2] ** 5, atol=TOL_F64, rtol=0)


def test_phong_off_axis_is_cos_power_of_reflection_angle():
    m = specular_only(ks=1.0, shininess=3.0)
    L, V = direction(40, 0), direction(10, 180)  # R is at 40 deg, 180 az: 30 deg from V
    got = shade_one(ORIGIN, UP, m, [Light("SUN", axis=-L)], Viewer("ORTHOGRAPHIC", direction=V),
                    dtype=np.float64)
    np.testing.assert_allclose(got, math.cos(math.radians(30)) ** 3, atol=TOL_F64, rtol=0)


@pytest.mark.parametrize("model", ["PHONG", "BLINN"])
def test_shininess_zero_is_one_only_where_the_condition_holds(model):
    m = specular_only(ks=0.5, shininess=0.0, specular_model=model)
    L = direction(30, 0)
    light = Light("SUN", axis=-L)
    # R.V > 0 (and N.H > 0): spec = x^0 = 1.
    got = shade_one(ORIGIN, UP, m, [light], Viewer("ORTHOGRAPHIC", direction=direction(10, 180)),
                    dtype=np.float64)
    np.testing.assert_allclose(got, 0.5, atol=TOL_F64, rtol=0)
    if model == "PHONG":
        # R is at 30 deg, az 180; V at 70 deg, az 0: the angle between them is 100 deg, R.V < 0.
        got = shade_one(ORIGIN, UP, m, [light], Viewer("ORTHOGRAPHIC", direction=direction(70, 0)),
                        dtype=np.float64)
        np.testing.assert_allclose(got, 0.0, atol=TOL_F64, rtol=0)
    # Light behind the surface: N.L <= 0, no specular even for n = 0.
    got = shade_one(ORIGIN, UP, m, [Light("SUN", axis=-direction(120, 0))],
                    Viewer("ORTHOGRAPHIC", direction=UP), dtype=np.float64)
    np.testing.assert_allclose(got, 0.0, atol=TOL_F64, rtol=0)


def test_shininess_10000_is_a_pinpoint_highlight():
    m = specular_only(ks=1.0, shininess=10000.0)
    L = direction(30, 0)
    got = shade_one(ORIGIN, UP, m, [Light("SUN", axis=-L)], Viewer("ORTHOGRAPHIC", direction=direction(31, 180)),
                    dtype=np.float64)
    expected = math.cos(math.radians(1.0)) ** 10000  # 1 degree off the mirror direction
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=TOL_F64)
    assert np.all(np.isfinite(shade_one(ORIGIN, UP, m, [Light("SUN", axis=-L)],
                                        Viewer("ORTHOGRAPHIC", direction=direction(60, 180)))))


# --- colours and several lights ------------------------------------------------

@pytest.mark.parametrize("dtype,tol", DTYPES)
def test_rgb_colours_multiply_per_channel(dtype, tol):
    cd, cs, ia, il = (0.2, 0.5, 1.0), (1.0, 0.3, 0.6), (0.9, 0.4, 0.1), (1.5, 0.5, 0.25)
    ka, kd, ks = 0.3, 0.6, 0.4
    m = Material(ka=ka, kd=kd, ks=ks, shininess=8.0, base_color=cd, specular_color=cs, ambient_color=ia)
    L = direction(45, 0)
    R = 2 * L.dot(UP) * UP - L
    got = shade_one(ORIGIN, UP, m, [Light("POINT", position=2 * L, color=il)],
                    Viewer("ORTHOGRAPHIC", direction=R), dtype=dtype)
    c45 = math.sqrt(0.5)
    expected = [ia[i] * ka * cd[i] + il[i] * (kd * cd[i] * c45 + ks * cs[i] * 1.0) for i in range(3)]
    np.testing.assert_allclose(got, expected, atol=tol * 4, rtol=0)
    # Ambient only: Ia * Ka * Cd per channel.
    got = shade_one(ORIGIN, UP, m, [], Viewer("ORTHOGRAPHIC"), dtype=dtype)
    np.testing.assert_allclose(got, [ia[i] * ka * cd[i] for i in range(3)], atol=tol, rtol=0)


def test_several_lights_add():
    m = Material(ka=0.2, kd=0.7, ks=0.5, shininess=16.0, base_color=(0.8, 0.6, 0.4))
    lights = [Light("POINT", position=(1.0, 2.0, 3.0), color=(1.0, 0.9, 0.8)),
              Light("SUN", axis=-direction(60, 45), color=(0.3, 0.3, 0.6)),
              Light("SPOT", position=(0.0, 0.0, 4.0), axis=(0, 0, -1), spot_size=math.radians(50)),
              Light("AREA", position=(-2.0, 0.5, 1.0), color=(0.5, 1.0, 0.5))]
    viewer = Viewer("PERSPECTIVE", position=(0.5, -3.0, 2.0))
    P, N = np.array([0.1, -0.2, 0.0]), direction(10, 100)
    opts = dict(dtype=np.float64)
    total = shade_one(P, N, m, lights, viewer, **opts)
    ambient = shade_one(P, N, m, [], viewer, **opts)
    parts = [shade_one(P, N, m, [lt], viewer, **opts) - ambient for lt in lights]
    np.testing.assert_allclose(total, ambient + sum(parts), atol=TOL_F64, rtol=0)
    assert all(np.all(p > 0) for p in parts)  # every light reaches the point
    ref = reference_point(P, N, lights=lights, viewer=viewer, **material_kwargs(m))
    np.testing.assert_allclose(total, ref, atol=TOL_F64, rtol=0)
    # Two copies of one light give twice its contribution.
    twice = shade_one(P, N, m, [lights[0], lights[0]], viewer, **opts)
    np.testing.assert_allclose(twice - ambient, 2 * parts[0], atol=TOL_F64, rtol=0)


# --- light types ------------------------------------------------------------------

def test_sun_uses_the_light_plus_z_axis():
    m = diffuse_only(1.0)
    # An unrotated sun (axis = -Z, shining down) lights a floor fully and a ceiling not at all.
    sun = Light("SUN", position=(100.0, -50.0, -7.0), axis=(0.0, 0.0, -1.0))
    np.testing.assert_allclose(shade_one(ORIGIN, UP, m, [sun], dtype=np.float64), 1.0, atol=TOL_F64)
    np.testing.assert_allclose(shade_one(ORIGIN, -UP, m, [sun], dtype=np.float64), 0.0, atol=TOL_F64)
    # A rotated sun: world matrix R; its -Z column is the axis, its +Z column is L.
    for axis, angle in (((1, 0, 0), 0.7), ((0.3, -1.0, 0.2), 2.1), ((0, 1, 1), -1.2)):
        R = rotation(axis, angle)
        sun = Light("SUN", axis=-R[:, 2])
        for N in (R[:, 2], direction(30, 30), direction(100, 200)):
            expected = max(0.0, float(np.dot(N, R[:, 2])))
            got = shade_one((5.0, -3.0, 2.0), N, m, [sun], dtype=np.float64)
            np.testing.assert_allclose(got, expected, atol=TOL_F64)
        # The sun's position plays no part.
        far = Light("SUN", position=(1e5, 1e5, 1e5), axis=-R[:, 2])
        np.testing.assert_allclose(shade_one(ORIGIN, R[:, 2], m, [far], dtype=np.float64), 1.0, atol=TOL_F64)


@pytest.mark.parametrize("dtype,tol", DTYPES)
def test_spot_is_zero_outside_the_cone_and_full_inside(dtype, tol):
    m = diffuse_only(1.0)
    height = 5.0
    spot = Light("SPOT", position=(0.0, 0.0, height), axis=(0.0, 0.0, -1.0), spot_size=math.radians(60))
    point = Light("POINT", position=(0.0, 0.0, height))
    for off_axis in (0.0, 10.0, 29.0, 29.9, 30.1, 31.0, 45.0, 89.0):
        x = height * math.tan(math.radians(off_axis))
        P = (x, 0.0, 0.0)
        got = shade_one(P, UP, m, [spot], dtype=dtype)
        if off_axis < 30.0:
            # Full: exactly what a point light at the same place gives, Kd * cos.
            np.testing.assert_allclose(got, shade_one(P, UP, m, [point], dtype=dtype), atol=tol)
            np.testing.assert_allclose(got, math.cos(math.radians(off_axis)), atol=tol)
        else:
            np.testing.assert_allclose(got, 0.0, atol=tol)
    # A point behind the spot gets nothing, even with a huge cone.
    wide = Light("SPOT", position=(0.0, 0.0, 1.0), axis=(0.0, 0.0, -1.0), spot_size=math.radians(179))
    np.testing.assert_allclose(shade_one((0, 0, 2.0), -UP, m, [wide], dtype=dtype), 0.0, atol=tol)


def test_spot_blend_is_a_smooth_edge_inside_the_cone():
    half = math.radians(30)
    angles = np.radians(np.linspace(0, 40, 81))
    cos_a = np.cos(angles)
    mask = spot_mask(cos_a, 2 * half, 0.5, np.float64)
    assert np.all((mask >= 0) & (mask <= 1))
    assert np.all(np.diff(mask) <= 1e-12)  # non-increasing off the axis
    np.testing.assert_allclose(mask[angles > half], 0.0)
    # Inside the inner cone (outside the blend band), the mask is 1.
    spread = (1 - math.cos(half)) * 0.5
    inner = cos_a >= math.cos(half) + spread
    np.testing.assert_allclose(mask[inner], 1.0)
    assert inner.sum() > 5 and np.any((mask > 0) & (mask < 1))


def test_area_light_is_a_point_light_at_its_centre():
    m = Material(ka=0.0, kd=0.8, ks=0.3, shininess=10.0)
    viewer = Viewer("PERSPECTIVE", position=(0.0, -2.0, 3.0))
    P, N = (0.2, 0.1, 0.0), direction(15, 60)
    for att in ("NONE", "INVERSE_SQUARE"):
        area = shade_one(P, N, m, [Light("AREA", position=(1, 1, 2), axis=(0.3, 0.2, -1))], viewer,
                         dtype=np.float64, attenuation=att)
        point = shade_one(P, N, m, [Light("POINT", position=(1, 1, 2))], viewer,
                          dtype=np.float64, attenuation=att)
        np.testing.assert_allclose(area, point, atol=TOL_F64)


# --- attenuation and units -----------------------------------------------------------

@pytest.mark.parametrize("dtype,tol", DTYPES)
@pytest.mark.parametrize("d", [0.5, 1.0, 2.0, 10.0, 250.0])
def test_inverse_square_gives_one_over_d_squared(dtype, tol, d):
    m = diffuse_only(1.0)
    for kind in ("POINT", "SPOT", "AREA"):
        light = Light(kind, position=(0.0, 0.0, d), axis=(0.0, 0.0, -1.0), spot_size=math.radians(40))
        got = shade_one(ORIGIN, UP, m, [light], dtype=dtype, attenuation="INVERSE_SQUARE")
        np.testing.assert_allclose(got, 1.0 / d**2, atol=tol, rtol=tol)
        got = shade_one(ORIGIN, UP, m, [light], dtype=dtype, attenuation="NONE")
        np.testing.assert_allclose(got, 1.0, atol=tol)
    sun = Light("SUN", position=(0.0, 0.0, d))
    got = shade_one(ORIGIN, UP, m, [sun], dtype=dtype, attenuation="INVERSE_SQUARE")
    np.testing.assert_allclose(got, 1.0, atol=tol)


def test_inverse_square_applies_to_specular_too():
    m = specular_only(ks=1.0, shininess=4.0)
    got = shade_one(ORIGIN, UP, m, [Light("POINT", position=(0, 0, 3.0))], Viewer("ORTHOGRAPHIC"),
                    dtype=np.float64, attenuation="INVERSE_SQUARE")
    np.testing.assert_allclose(got, 1.0 / 9.0, atol=TOL_F64)


def test_physical_conversion_factors_of_spec_2():
    m = diffuse_only(1.0)
    # Point of P = 1000 W at d = 2, normal incidence: P / (4 pi^2 d^2) = 6.33257.
    il = physical_light_color("POINT", (1.0, 1.0, 1.0), 1000.0)
    for dtype in (np.float32, np.float64):
        got = shade_one(ORIGIN, UP, m, [Light("POINT", position=(0, 0, 2.0), color=il)],
                        dtype=dtype, units="PHYSICAL")
        np.testing.assert_allclose(got, 6.33257, rtol=TOL_PHYSICAL)
        np.testing.assert_allclose(got, 1000.0 / (4 * math.pi**2 * 4), rtol=TOL_PHYSICAL)
        # PHYSICAL is always inverse-square, whatever the attenuation setting says.
        got2 = shade_one(ORIGIN, UP, m, [Light("POINT", position=(0, 0, 2.0), color=il)],
                         dtype=dtype, units="PHYSICAL", attenuation="NONE")
        np.testing.assert_allclose(got2, got, rtol=TOL_PHYSICAL)
    # A spot of the same power, the point inside its cone: the same value.
    il = physical_light_color("SPOT", (1.0, 1.0, 1.0), 1000.0)
    got = shade_one(ORIGIN, UP, m, [Light("SPOT", position=(0, 0, 2.0), color=il, spot_size=1.0)],
                    units="PHYSICAL")
    np.testing.assert_allclose(got, 6.33257, rtol=TOL_PHYSICAL)
    # A sun of strength S: S / pi, no distance fall-off.
    for s in (1.0, 3.0):
        il = physical_light_color("SUN", (1.0, 1.0, 1.0), s)
        got = shade_one(ORIGIN, UP, m, [Light("SUN", position=(0, 0, 50.0), color=il)], units="PHYSICAL")
        np.testing.assert_allclose(got, s / math.pi, rtol=TOL_PHYSICAL)
    np.testing.assert_allclose(physical_light_color("SUN", (1, 1, 1), 1.0), 0.31831, rtol=TOL_PHYSICAL)
    # The light colour multiplies per channel.
    # The light colour multiplies per channel (Il alone is P / (4 pi^2); 1/d^2 is the attenuation).
    np.testing.assert_allclose(physical_light_color("POINT", (1.0, 0.5, 0.0), 1000.0),
                               np.array([1.0, 0.5, 0.0]) * 6.33257 * 2**2, rtol=TOL_PHYSICAL)


# --- against the independent reference on random scenes ---------------------------

@pytest.mark.parametrize("model", ["PHONG", "BLINN"])
@pytest.mark.parametrize("attenuation", ["NONE", "INVERSE_SQUARE"])
@pytest.mark.parametrize("viewer_kind", ["PERSPECTIVE", "ORTHOGRAPHIC"])
def test_random_scenes_match_the_reference(model, attenuation, viewer_kind):
    rng = np.random.default_rng(12345)
    n = 300
    points = rng.uniform(-2, 2, (n, 3))
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    m = Material(ka=0.15, kd=0.65, ks=0.45, shininess=float(rng.uniform(1, 64)), specular_model=model,
                 base_color=(0.9, 0.5, 0.2), specular_color=(0.7, 0.8, 1.0), ambient_color=(0.2, 0.3, 0.4))
    lights = [Light("POINT", position=rng.uniform(-4, 4, 3), color=(1.0, 0.8, 0.6)),
              Light("SUN", axis=rng.normal(size=3), color=(0.4, 0.5, 0.6)),
              Light("SPOT", position=(0, 0, 5.0), axis=(0.1, 0.0, -1.0), spot_size=math.radians(70)),
              Light("AREA", position=rng.uniform(-4, 4, 3), color=(0.3, 0.3, 0.3))]
    viewer = (Viewer("PERSPECTIVE", position=rng.uniform(-6, 6, 3)) if viewer_kind == "PERSPECTIVE"
              else Viewer("ORTHOGRAPHIC", direction=rng.normal(size=3)))
    kwargs = dict(lights=lights, viewer=viewer, attenuation=attenuation, **material_kwargs(m))
    expected = np.array([reference_point(p, nn, **kwargs) for p, nn in zip(points, normals)])
    for dtype, rtol, atol in ((np.float64, 1e-10, TOL_F64), (np.float32, TOL_F32_REL, TOL_F32_REL)):
        got = shade_points(points, normals, None, m, lights, viewer,
                           ShadeOptions(attenuation=attenuation, dtype=dtype, chunk=64))
        np.testing.assert_allclose(got, expected, rtol=rtol, atol=atol)
    assert np.ptp(expected) > 0.1  # the scene is not trivially constant


def test_chunking_does_not_change_the_result():
    rng = np.random.default_rng(7)
    points = rng.uniform(-1, 1, (1000, 3))
    normals = rng.normal(size=(1000, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    m = Material(ka=0.1, kd=0.7, ks=0.5, shininess=20.0)
    lights = [Light("POINT", position=(2, 2, 2))]
    viewer = Viewer("PERSPECTIVE", position=(0, -3, 1))
    a = shade_points(points, normals, None, m, lights, viewer, ShadeOptions(chunk=1000))
    b = shade_points(points, normals, None, m, lights, viewer, ShadeOptions(chunk=7))
    # Other chunks are other BLAS shapes: the same sums in another order.
    np.testing.assert_allclose(a, b, rtol=REORDERED_SUM_RTOL, atol=0)


# --- robustness: never NaN or Inf ----------------------------------------------------

FULL = dict(ka=0.1, kd=0.7, ks=0.5, shininess=32.0)


@pytest.mark.parametrize("model", ["PHONG", "BLINN"])
def test_light_exactly_on_the_point_contributes_nothing(model):
    m = Material(specular_model=model, **FULL)
    P = np.array([0.3, -0.2, 1.7])
    viewer = Viewer("PERSPECTIVE", position=(0, 0, 5))
    other = Light("POINT", position=(0, 0, 3))
    for att in ("NONE", "INVERSE_SQUARE"):
        for kind in ("POINT", "SPOT", "AREA"):
            on = Light(kind, position=P)
            got = shade_one(P, UP, m, [on, other], viewer, attenuation=att)
            alone = shade_one(P, UP, m, [other], viewer, attenuation=att)
            assert np.all(np.isfinite(got))
            np.testing.assert_allclose(got, alone, atol=TOL_F32)
        # Within MIN_DISTANCE (1e-9) counts as on the point.
        near = Light("POINT", position=P + 1e-11)
        got = shade_one(P, UP, m, [near], viewer, attenuation=att)
        np.testing.assert_allclose(got, 0.1, atol=TOL_F32)  # ambient only


@pytest.mark.parametrize("model", ["PHONG", "BLINN"])
def test_viewer_exactly_at_the_point_gives_no_specular(model):
    m = Material(specular_model=model, **FULL)
    P = np.array([1.0, 2.0, 3.0])
    light = Light("POINT", position=P + 2 * UP)
    got = shade_one(P, UP, m, [light], Viewer("PERSPECTIVE", position=P))
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got, 0.1 + 0.7, atol=TOL_F32)  # ambient + diffuse, no specular
    # Blinn's H = 0 (V = -L) does not divide by zero either.
    got = shade_one(ORIGIN, UP, m, [Light("SUN", axis=-UP)], Viewer("ORTHOGRAPHIC", direction=-UP))
    assert np.all(np.isfinite(got))


def test_lecture_divisions_by_zero_are_finite_everywhere():
    """Degenerate normals, light on the point, viewer on the point, every
    shininess extreme and NaN/Inf input: every output is finite."""
    pts = np.array([[0, 0, 0], [1, 1, 1], [np.nan, 0, 0], [np.inf, 0, 0], [0, -np.inf, 0],
                    [1e300, 1e300, 0], [0, 0, 2], [0, 0, 3]], dtype=np.float64)
    nrm = np.array([[0, 0, 0], [np.nan, np.nan, np.nan], [0, 0, 1], [0, 0, 1], [0, 0, 1],
                    [0, 0, 1], [np.inf, 0, 0], [0, 0, 1]], dtype=np.float64)
    lights = [Light("POINT", position=(0, 0, 2)), Light("SUN"), Light("SPOT", position=(0, 0, 3)),
              Light("AREA", position=(1, 1, 1)), Light("POINT", position=(np.nan, 0, 0)),
              Light("POINT", position=(1, 0, 0), color=(np.inf, 1, 1))]
    viewers = [Viewer("PERSPECTIVE", position=(0, 0, 3)), Viewer("PERSPECTIVE", position=(0, 0, 0)),
               Viewer("ORTHOGRAPHIC", direction=(0, 0, 0)), Viewer("PERSPECTIVE", position=(np.nan, 0, 0))]
    for n in (0.0, 1.0, 10000.0):
        for model in ("PHONG", "BLINN"):
            m = Material(ka=0.2, kd=1.0, ks=1.0, shininess=n, specular_model=model)
            for v in viewers:
                for att in ("NONE", "INVERSE_SQUARE"):
                    for dtype in (np.float32, np.float64):
                        out = shade_points(pts, nrm, None, m, lights, v, ShadeOptions(attenuation=att, dtype=dtype))
                        assert np.all(np.isfinite(out)), (n, model, v, att, dtype, out)
                        # Rows with no usable point or normal get the ambient term only.
                        np.testing.assert_allclose(out[[0, 1, 2, 3, 4, 6]], 0.2, atol=TOL_F32)


def test_invalid_mask_gives_ambient_only():
    m = Material(ka=0.25, kd=0.7, ks=0.5, base_color=(1.0, 0.5, 0.2))
    pts = np.zeros((3, 3))
    nrm = np.tile(UP, (3, 1))
    out = shade_points(pts, nrm, np.array([True, False, True]), m, [Light("POINT", position=(0, 0, 1))],
                       Viewer("PERSPECTIVE", position=(0, 0, 2)))
    np.testing.assert_allclose(out[1], [0.25, 0.125, 0.05], atol=TOL_F32)
    assert np.all(out[0] > out[1])


def test_empty_input():
    out = shade_points(np.zeros((0, 3)), np.zeros((0, 3)), None, Material(), [Light("SUN")], Viewer())
    assert out.shape == (0, 3)


# --- validation ---------------------------------------------------------------------

@pytest.mark.parametrize("field,value", [
    ("kd", -0.1), ("kd", 1.0001), ("ka", 1.5), ("ka", -1e-9), ("ks", 2.0), ("ks", float("nan")),
    ("kd", float("nan")), ("ka", float("inf")), ("shininess", 10001.0), ("shininess", -1.0),
    ("shininess", float("nan")), ("shininess", float("inf")),
    ("base_color", (1.0, float("nan"), 0.0)), ("base_color", (1.0, 0.5)), ("specular_color", (-1, 0, 0)),
    ("ambient_color", (0, 0, float("inf"))), ("specular_model", "COOK_TORRANCE"),
])
def test_out_of_range_coefficients_raise(field, value):
    kwargs = dict(ka=0.1, kd=0.5, ks=0.5, shininess=10.0)
    kwargs[field] = value
    m = Material(**kwargs)
    with pytest.raises(ShadingError):
        m.validate()
    with pytest.raises(ShadingError):
        shade_points(np.zeros((1, 3)), np.array([UP]), None, m, [Light("SUN")], Viewer())


@pytest.mark.parametrize("field,value", [("ka", 0.0), ("ka", 1.0), ("kd", 0.0), ("kd", 1.0),
                                         ("ks", 1.0), ("shininess", 0.0), ("shininess", 10000.0)])
def test_boundary_coefficients_are_accepted(field, value):
    kwargs = dict(ka=0.1, kd=0.5, ks=0.5, shininess=10.0)
    kwargs[field] = value
    out = shade_points(np.zeros((1, 3)), np.array([UP]), None, Material(**kwargs),
                       [Light("SUN")], Viewer("ORTHOGRAPHIC"))
    assert np.all(np.isfinite(out))


def test_specular_without_a_viewer_raises():
    with pytest.raises(ShadingError, match="viewer"):
        shade_points(np.zeros((1, 3)), np.array([UP]), None, Material(ks=0.1), [Light("SUN")], None)
    # Ks = 0 needs no viewer.
    out = shade_points(np.zeros((1, 3)), np.array([UP]), None, Material(ka=0.0, kd=0.5, ks=0.0),
                       [Light("SUN")], None)
    np.testing.assert_allclose(out, 0.5, atol=TOL_F32)


def test_bad_options_and_lights_raise():
    with pytest.raises(ShadingError):
        ShadeOptions(attenuation="LINEAR")
    with pytest.raises(ShadingError):
        ShadeOptions(units="CANDELA")
    with pytest.raises(ShadingError):
        Light("MESH")
    with pytest.raises(ShadingError):
        Viewer("FISHEYE")


@pytest.mark.parametrize("n_terms", [None, 3])
def test_shade_cosines_sums_the_lights_as_the_lecture_formula(n_terms):
    # The model from given cosines (three lights, so that the factor rows
    # grow when their number is not given), against the formula written out
    # in float64: I = Ia Ka Cd + sum_l att_l Il (Kd Cd max(0, N.L) + Ks Cs (R.V)^n),
    # the highlight only where N.L > 0, N.V > 0 and R.V = 2 (N.L)(N.V) - L.V > 0.
    rng = np.random.default_rng(7)
    n = 5000
    mat = Material(ka=0.2, kd=0.6, ks=0.4, shininess=7.0, base_color=(0.9, 0.5, 0.2),
                   specular_color=(0.3, 0.8, 1.0), ambient_color=(0.5, 0.6, 0.7)).validate()
    lights = [Light("POINT", color=c) for c in ((1.0, 0.9, 0.8), (0.2, 0.4, 0.6), (0.7, 0.0, 0.3))]
    ndv = rng.uniform(-1, 1, n)
    cos = [(rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(0.2, 2.0, n)) for _ in lights]
    expect = np.outer(np.multiply(mat.ambient_color, mat.base_color) * mat.ka, np.ones(n))
    for light, (ndl, ldv, att) in zip(lights, cos):
        rv = 2 * ndl * ndv - ldv
        spec = np.where((ndl > 0) & (ndv > 0) & (rv > 0), np.clip(rv, 0, 1), 0.0) ** mat.shininess
        expect += np.outer(light.color * mat.kd * np.asarray(mat.base_color), att * np.maximum(ndl, 0))
        expect += np.outer(light.color * mat.ks * np.asarray(mat.specular_color), att * spec)

    def terms():
        for light, (ndl, ldv, att) in zip(lights, cos):
            yield light, ndl.astype(np.float32), ldv.astype(np.float32), att.astype(np.float32)

    rows = lighting.shade_cosines(n, ndv.astype(np.float32), terms(), mat, n_terms=n_terms)
    assert rows.shape == (3, n) and rows.dtype == np.float32
    np.testing.assert_allclose(rows, expect, atol=TOL_F32_REL * 10, rtol=TOL_F32_REL)
    texels = np.full((n, 4), np.nan, dtype=np.float32)
    got = lighting.shade_cosines(n, ndv.astype(np.float32), terms(), mat, texels=texels, n_terms=n_terms)
    assert got is texels
    np.testing.assert_allclose(texels[:, :3], expect.T, atol=TOL_F32_REL * 10, rtol=TOL_F32_REL)
    assert np.all(texels[:, 3] == 1.0)
