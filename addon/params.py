"""Shade parameters: one record for the scene settings, operator overrides and
the command line. bpy-free, so it is tested without Blender.

Names follow the scene property group (``scene.shading_lab``); enum values
are Blender-style upper case identifiers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace

from ..lib_shading.auto import DEFAULT_TOLERANCE
from ..lib_shading.jobs import Job
from ..lib_shading.lighting import Material, ShadeOptions, ShadingError
from ..lib_shading.reflect import DEFAULT_DEPTH, check_depth

#: AUTO: per face the cheapest of FLAT, GOURAUD, PHONG within ``tolerance``.
MODES = ("FLAT", "GOURAUD", "PHONG", "AUTO")
TARGETS = ("VERTEX_COLORS", "TEXTURE", "RENDER")
NORMALS = ("BLENDER", "MEAN", "AREA", "ANGLE")
SPECULAR = ("PHONG", "BLINN")
ATTENUATION = ("NONE", "INVERSE_SQUARE")
UNITS = ("LECTURE", "PHYSICAL")
INTERPOLATION = ("PERSPECTIVE", "AFFINE")
#: The render: rasterized (the default) or ray cast from the eye (lib_shading.eye_rays).
VISIBILITY = ("RASTER", "RAYS")
LIGHT_SETS = ("VISIBLE", "PICKED")
SHADOWS = ("OFF", "RAY_TRACED")
MAX_AREA_SAMPLES = 1024

MAX_RESOLUTION = 16384
_MATERIAL = Material()
MAX_SUPERSAMPLE = 16


@dataclass
class ShadeParams:
    """Everything one shade needs besides the scene itself."""

    mode: str = "GOURAUD"
    target: str = "VERTEX_COLORS"
    # The coefficients default to the lighting model's own (lib_shading.Material).
    ka: float = _MATERIAL.ka
    kd: float = _MATERIAL.kd
    ks: float = _MATERIAL.ks
    shininess: float = _MATERIAL.shininess
    base_color: tuple = _MATERIAL.base_color
    specular_color: tuple = _MATERIAL.specular_color
    ambient_color: tuple = _MATERIAL.ambient_color
    specular_model: str = _MATERIAL.specular_model
    #: The scene default mirror reflectance (materials with their own settings have their own).
    kr: float = _MATERIAL.kr
    #: Mirror bounces traced where Kr > 0 (0 .. 8; 0: no reflections).
    reflection_depth: int = DEFAULT_DEPTH
    normals: str = "BLENDER"
    attenuation: str = "NONE"
    units: str = "LECTURE"
    interpolation: str = "PERSPECTIVE"
    visibility: str = "RASTER"
    lights: str = "VISIBLE"
    resolution: int = 1024
    supersample: int = 1
    margin: int = 16
    attribute_name: str = "ShadingLab"
    image_name: str = ""
    overwrite: bool = False
    tolerance: float = DEFAULT_TOLERANCE
    #: OFF (the lecture's model) or RAY_TRACED (vis_l by a ray per point and light).
    shadows: str = "OFF"
    #: Rays per point to an area light (stratified over its shape).
    area_samples: int = 16
    #: Shade even where the estimated memory exceeds what is available (lib_shading.memory).
    ignore_memory_limit: bool = False
    extra: dict = field(default_factory=dict)

    def validate(self) -> "ShadeParams":
        """Raise :class:`ShadingError` with a user-facing message for any bad
        value; values are never clamped (spec 1)."""
        for name, allowed in (
            ("mode", MODES), ("target", TARGETS), ("normals", NORMALS),
            ("specular_model", SPECULAR), ("attenuation", ATTENUATION), ("units", UNITS),
            ("interpolation", INTERPOLATION), ("visibility", VISIBILITY), ("lights", LIGHT_SETS),
            ("shadows", SHADOWS),
        ):
            value = str(getattr(self, name)).upper().replace("-", "_")
            if value not in allowed:
                raise ShadingError(f"{name.replace('_', ' ')} must be one of {', '.join(allowed)}, got {getattr(self, name)!r}")
            setattr(self, name, value)
        self.material().validate()
        check_depth(self.reflection_depth)
        _int_in("resolution", self.resolution, 1, MAX_RESOLUTION)
        _int_in("supersample", self.supersample, 1, MAX_SUPERSAMPLE)
        _int_in("margin", self.margin, 0, 4096)
        _int_in("area shadow samples", self.area_samples, 1, MAX_AREA_SAMPLES)
        tol = self.tolerance
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not math.isfinite(tol) or tol <= 0:
            raise ShadingError(f"the Auto tolerance must be a number greater than 0, got {tol!r}")
        if not self.attribute_name.strip():
            raise ShadingError("the attribute name must not be empty")
        if self.mode == "PHONG" and self.target == "VERTEX_COLORS":
            raise ShadingError(
                "Phong shading is per pixel and cannot be stored in vertex colours: "
                "use the texture or render target, or choose Flat or Gouraud"
            )
        return self

    def material(self) -> Material:
        return Material(
            ka=self.ka, kd=self.kd, ks=self.ks, shininess=self.shininess,
            base_color=tuple(self.base_color), specular_color=tuple(self.specular_color),
            ambient_color=tuple(self.ambient_color), specular_model=self.specular_model, kr=self.kr,
        )

    def options(self) -> ShadeOptions:
        return ShadeOptions(attenuation=self.attenuation, units=self.units)

    def job(self, shadows=None) -> Job:
        """The settings that go down into ``lib_shading.jobs`` (one shade);
        ``shadows``: the occluders (``lib_shading.shadows.Shadows``) when
        shadows are ray traced, else None."""
        options = self.options()
        options.shadows = shadows if self.shadows == "RAY_TRACED" else None
        return Job(self.mode, self.material(), options, self.normals, self.tolerance, self.resolution,
                   self.margin, self.interpolation, self.supersample, visibility=self.visibility,
                   reflection_depth=int(self.reflection_depth))

    def with_overrides(self, **overrides) -> "ShadeParams":
        known = {f.name for f in fields(self)}
        unknown = set(overrides) - known
        if unknown:
            raise ShadingError(f"unknown setting(s): {', '.join(sorted(unknown))}")
        return replace(self, **overrides)


def _int_in(name, value, lo, hi):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or int(value) != value or not lo <= value <= hi:
        raise ShadingError(f"{name} must be a whole number from {lo} to {hi}, got {value!r}")


def param_names() -> list[str]:
    """The settings that the scene property group mirrors."""
    return [f.name for f in fields(ShadeParams) if f.name != "extra"]
