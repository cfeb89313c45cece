"""Frozen configuration dataclasses for the scene, grippers and camera (SI units).

Every physical constant of the suite lives in a dataclass: this module holds the ones shared by all
objects; the six object presets live in :mod:`shapeservo_gym.presets`. The dataclasses are frozen,
reject unknown keys (a ``TypeError`` from the dataclass constructor) and validate their values in
``__post_init__`` (a ``ValueError`` naming the field). Derived quantities are ``@property``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


def check_positive(obj: Any, *names: str) -> None:
    """Raise ``ValueError`` naming the first attribute of ``obj`` in ``names`` that is not finite and > 0."""
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{type(obj).__name__}.{name} must be a finite number > 0, got {value!r}")


def check_nonnegative(obj: Any, *names: str) -> None:
    """Raise ``ValueError`` naming the first attribute of ``obj`` in ``names`` that is not finite and >= 0."""
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
            raise ValueError(f"{type(obj).__name__}.{name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class CameraConfig:
    """A fixed camera looking straight down at the table.

    The image (u right, v down, pixels) covers the table rectangle ``[0, width_m] x [0, height_m]``
    (x right, y up, metres) exactly: ``u = x * px_per_m``, ``v = height_px - y * px_per_m``.
    """

    width_px: int = 640  #: image width W (px)
    height_px: int = 480  #: image height H (px)
    width_m: float = 0.8  #: table width seen by the camera (m)
    height_m: float = 0.6  #: table height seen by the camera (m)

    def __post_init__(self) -> None:
        for name in ("width_px", "height_px"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
                raise ValueError(f"CameraConfig.{name} must be a positive int, got {value!r}")
        check_positive(self, "width_m", "height_m")
        if not math.isclose(self.width_px / self.width_m, self.height_px / self.height_m, rel_tol=1e-9):
            raise ValueError(
                "CameraConfig must have square pixels: width_px/width_m "
                f"({self.width_px / self.width_m}) != height_px/height_m ({self.height_px / self.height_m})"
            )

    @property
    def px_per_m(self) -> float:
        """Scale of the image (px/m)."""
        return self.width_px / self.width_m

    @property
    def image_size(self) -> tuple[int, int]:
        """``(W, H)`` in pixels."""
        return (self.width_px, self.height_px)


@dataclass(frozen=True)
class CameraNoiseConfig:
    """Optional camera imperfections, off by default.

    ``pixel_jitter`` is the standard deviation (px) of a random sub-pixel shift of the whole object
    image each frame plus independent Gaussian noise of the same size on each contour point;
    ``drop_probability`` is the chance that a frame is dropped (the previous contour is returned).
    """

    pixel_jitter: float = 0.0  #: std of image-plane jitter (px)
    drop_probability: float = 0.0  #: probability of a dropped frame, in [0, 1)

    def __post_init__(self) -> None:
        check_nonnegative(self, "pixel_jitter", "drop_probability")
        if self.drop_probability >= 1.0:
            raise ValueError(f"CameraNoiseConfig.drop_probability must be < 1, got {self.drop_probability}")

    @property
    def enabled(self) -> bool:
        """True when any noise is switched on."""
        return self.pixel_jitter > 0.0 or self.drop_probability > 0.0


@dataclass(frozen=True)
class SceneConfig:
    """Time stepping and table of the physics scene.

    The control period is ``substep_dt * substeps`` (default 1/300 s x 10 = 1/30 s, the paper's
    30 FPS camera). Table friction is modelled as viscous damping: Pymunk's ``space.damping`` is the
    fraction of velocity a body keeps after one second (``velocity_retention``).
    """

    substep_dt: float = 1.0 / 300.0  #: physics step (s)
    substeps: int = 10  #: physics steps per control period
    velocity_retention: float = 0.02  #: fraction of velocity kept per second (table friction, 1/s)
    iterations: int = 10  #: Pymunk solver iterations per substep
    workspace_margin: float = 0.03  #: grippers are clamped this far inside the camera view (m)
    max_speed: float = 5.0  #: any body faster than this (m/s) is a physics failure
    max_angular_speed: float = 100.0  #: any body spinning faster (rad/s) is a physics failure

    def __post_init__(self) -> None:
        check_positive(self, "substep_dt", "velocity_retention", "max_speed", "max_angular_speed")
        check_nonnegative(self, "workspace_margin")
        for name in ("substeps", "iterations"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"SceneConfig.{name} must be an int >= 1, got {value!r}")
        if self.velocity_retention > 1.0:
            raise ValueError(f"SceneConfig.velocity_retention must be <= 1, got {self.velocity_retention}")

    @property
    def control_dt(self) -> float:
        """Control period (s)."""
        return self.substep_dt * self.substeps


@dataclass(frozen=True)
class GripperConfig:
    """The two kinematic grippers and their grasps.

    Velocity limits are the paper's (Sect. VI): ``|v| <= 0.06`` m/s per axis, ``|w| <= 0.2`` rad/s.
    A grasp holds the object through constraints whose force is capped at ``grasp_max_force`` (N);
    a grasp whose anchor error exceeds ``slip_distance`` (m) is reported as slipping.
    """

    v_max: float = 0.06  #: linear speed limit per axis (m/s)
    w_max: float = 0.2  #: angular speed limit (rad/s)
    grasp_max_force: float = 20.0  #: force cap of each grasp constraint (N)
    slip_distance: float = 0.01  #: anchor error beyond which a grasp counts as slipping (m)
    marker_radius: float = 0.012  #: drawn radius of a gripper marker (m); rendering only

    def __post_init__(self) -> None:
        check_positive(self, "v_max", "w_max", "grasp_max_force", "slip_distance", "marker_radius")
