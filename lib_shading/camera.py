"""Projection from a Blender camera's parameters (plain numbers, no bpy).

Follows Blender's ``BKE_camera_params_compute_viewplane`` (and Cycles'
camera), so that a pixel of ours looks where the same pixel of Eevee and
Cycles looks:

- camera space: the camera looks along its local -Z, +Y is up, +X right; the
  camera's world matrix is used without its scale (as Blender does);
- the *fitted* dimension (``viewfac``) is the image width for a horizontal
  fit and ``ycor * height`` for a vertical one (``ycor`` = pixel aspect
  y / x); ``AUTO`` fits the larger of the two and uses ``sensor_width``;
- perspective: a point at depth ``z = -Z`` lands at
  ``x_pix = X / z * lens * viewfac / sensor + W / 2 - shift_x * viewfac``;
- orthographic: ``x_pix = X * viewfac / ortho_scale + W / 2 - shift_x * viewfac``;
- y likewise, divided by ``ycor``; pixel (i, j) has its centre at
  (i + 0.5, j + 0.5) and row 0 is the bottom row;
- clipping is planar on the depth ``z``: ``clip_start <= z <= clip_end``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .lighting import ShadingError, Viewer

SENSOR_FITS = ("AUTO", "HORIZONTAL", "VERTICAL")
KINDS = ("PERSPECTIVE", "ORTHOGRAPHIC")


@dataclass
class Camera:
    """A camera, described by Blender's numbers.

    - ``matrix_world (4, 4)``: the camera object's world matrix.
    - ``kind``: ``PERSPECTIVE`` or ``ORTHOGRAPHIC`` (Blender ``PERSP`` / ``ORTHO``).
    - ``lens`` (mm), ``sensor_width``, ``sensor_height`` (mm), ``sensor_fit``.
    - ``ortho_scale``: the fitted dimension's size in scene units.
    - ``shift_x``, ``shift_y``: lens shift in units of the fitted dimension.
    - ``clip_start``, ``clip_end``: planar clipping depths.
    - ``width``, ``height``: the render size in pixels (resolution times
      percentage); ``pixel_aspect_x``, ``pixel_aspect_y``.
    """

    matrix_world: np.ndarray = field(default_factory=lambda: np.eye(4))
    kind: str = "PERSPECTIVE"
    lens: float = 50.0
    sensor_width: float = 36.0
    sensor_height: float = 24.0
    sensor_fit: str = "AUTO"
    ortho_scale: float = 6.0
    shift_x: float = 0.0
    shift_y: float = 0.0
    clip_start: float = 0.1
    clip_end: float = 1000.0
    width: int = 1920
    height: int = 1080
    pixel_aspect_x: float = 1.0
    pixel_aspect_y: float = 1.0

    def __post_init__(self):
        self.kind = {"PERSP": "PERSPECTIVE", "ORTHO": "ORTHOGRAPHIC"}.get(str(self.kind).upper(), str(self.kind).upper())
        if self.kind not in KINDS:
            raise ShadingError(f"camera type {self.kind!r} is not supported: use a perspective or orthographic camera")
        self.sensor_fit = str(self.sensor_fit).upper()
        if self.sensor_fit not in SENSOR_FITS:
            raise ShadingError(f"unknown sensor fit {self.sensor_fit!r}")
        self.matrix_world = np.asarray(self.matrix_world, dtype=np.float64).reshape(4, 4)
        if int(self.width) != self.width or int(self.height) != self.height or self.width < 1 or self.height < 1:
            raise ShadingError(f"the render size must be at least 1 x 1 pixels, got {self.width} x {self.height}")
        self.width, self.height = int(self.width), int(self.height)
        for name in ("lens", "sensor_width", "sensor_height", "ortho_scale", "pixel_aspect_x", "pixel_aspect_y"):
            value = float(getattr(self, name))
            if not (math.isfinite(value) and value > 0):
                raise ShadingError(f"camera {name.replace('_', ' ')} must be positive, got {value!r}")
        if not (math.isfinite(self.clip_start) and math.isfinite(self.clip_end) and self.clip_end > self.clip_start):
            raise ShadingError(f"camera clip end ({self.clip_end}) must be greater than clip start ({self.clip_start})")
        if self.kind == "PERSPECTIVE" and self.clip_start <= 0:
            raise ShadingError(f"a perspective camera needs clip start > 0, got {self.clip_start}")
        self._setup()

    # ------------------------------------------------------------------ set-up
    def _setup(self):
        m = self.matrix_world
        axes = m[:3, :3].copy()
        lengths = np.linalg.norm(axes, axis=0)
        if not np.all(np.isfinite(lengths)) or np.any(lengths <= 0):
            raise ShadingError("the camera's world matrix is singular (zero scale)")
        self.rotation = axes / lengths          # columns: camera X, Y, Z in world space
        self.location = m[:3, 3].copy()
        self.ycor = self.pixel_aspect_y / self.pixel_aspect_x
        w, h = self.width, self.height
        fit = self.sensor_fit
        if fit == "AUTO":
            fit = "HORIZONTAL" if self.pixel_aspect_x * w >= self.pixel_aspect_y * h else "VERTICAL"
        self.fit = fit
        sensor = self.sensor_height if self.sensor_fit == "VERTICAL" else self.sensor_width
        self.viewfac = float(w) if fit == "HORIZONTAL" else self.ycor * h
        if self.kind == "PERSPECTIVE":
            self.scale = self.lens * self.viewfac / sensor   # pixels per unit of X / z
        else:
            self.scale = self.viewfac / self.ortho_scale     # pixels per scene unit
        self.cx = 0.5 * w - self.shift_x * self.viewfac
        self.cy = 0.5 * h - self.shift_y * self.viewfac / self.ycor

    @property
    def orthographic(self) -> bool:
        return self.kind == "ORTHOGRAPHIC"

    def viewer(self) -> Viewer:
        """The viewer of spec 3 for this camera."""
        if self.orthographic:
            return Viewer("ORTHOGRAPHIC", direction=self.rotation[:, 2])
        return Viewer("PERSPECTIVE", position=self.location)

    # ------------------------------------------------------------------ transforms
    def to_camera(self, points: np.ndarray) -> np.ndarray:
        """World ``(n, 3)`` -> camera space ``(n, 3) float64`` (X right, Y up, looking along -Z)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self.location
        return p @ self.rotation

    def depth(self, cam_points: np.ndarray) -> np.ndarray:
        """Depth along the view axis, positive in front: ``z = -Z``."""
        return -np.asarray(cam_points)[..., 2]

    def project_camera(self, cam_points: np.ndarray) -> np.ndarray:
        """Camera-space ``(n, 3)`` with depth >= clip start -> ``(n, 3)``:
        pixel x, pixel y (row 0 at the bottom) and the depth z."""
        cam_points = np.asarray(cam_points, dtype=np.float64)
        return np.stack(self.project_columns(cam_points[:, 0], cam_points[:, 1], cam_points[:, 2]), axis=1)

    def project_columns(self, X, Y, Z):
        """:meth:`project_camera` of the camera-space columns ``X, Y, Z``
        (``(n,) float64`` each): ``(px, py, z)``, ``(n,) float64`` each."""
        z = -Z
        if self.orthographic:
            sx, sy = X, Y
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                safe = np.where(z > 0, z, np.nan)
                sx, sy = X / safe, Y / safe
        px = sx * self.scale + self.cx
        py = sy * self.scale / self.ycor + self.cy
        return px, py, z

    def project(self, points: np.ndarray) -> np.ndarray:
        """World ``(n, 3)`` -> ``(n, 3)`` pixel x, pixel y, depth (NaN x, y behind a perspective camera)."""
        return self.project_camera(self.to_camera(points))

    def pixel_ray(self, px, py):
        """The camera ray through pixel position (px, py): ``(origin (n, 3), direction (n, 3))`` in world
        space; the direction has unit depth (camera-space z component -1), so
        ``origin + t * direction`` is at depth ``t``."""
        px = np.atleast_1d(np.asarray(px, dtype=np.float64))
        py = np.atleast_1d(np.asarray(py, dtype=np.float64))
        x = (px - self.cx) / self.scale
        y = (py - self.cy) * self.ycor / self.scale
        n = len(px)
        if self.orthographic:
            o_cam = np.stack([x, y, np.zeros(n)], axis=1)
            d_cam = np.tile([0.0, 0.0, -1.0], (n, 1))
        else:
            o_cam = np.zeros((n, 3))
            d_cam = np.stack([x, y, -np.ones(n)], axis=1)
        return o_cam @ self.rotation.T + self.location, d_cam @ self.rotation.T


def render_size(resolution_x: int, resolution_y: int, percentage: int) -> tuple[int, int]:
    """Blender's render size: resolution times percentage (at least 1 pixel)."""
    return max(int(resolution_x * percentage / 100), 1), max(int(resolution_y * percentage / 100), 1)
