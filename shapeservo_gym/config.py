"""Frozen configuration dataclasses for the scene, grippers and camera (SI units).

Every physical constant of the suite lives in a dataclass: this module holds the ones shared by all
objects; the six object presets live in :mod:`shapeservo_gym.presets`. The dataclasses are frozen,
reject unknown keys (a ``TypeError`` from the dataclass constructor) and validate their values in
``__post_init__`` with :mod:`shapeservo_gym.validation` (``TypeError`` for a wrong type, ``ValueError``
for a bad value, the message starting with ``Class.field``); a valid value is stored in its canonical
type (``float`` for a real field, ``int`` for an integer one). Derived quantities are ``@property``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from shapeservo_gym.validation import check_int, check_real


def check_fields(obj: Any, check: Callable[..., Any], *names: str, **bounds: Any) -> None:
    """Check the fields ``names`` of dataclass ``obj`` with ``check`` and store what it returns.

    ``check`` is one of :mod:`shapeservo_gym.validation`'s checkers, called as
    ``check(value, "Class.field", **bounds)``; the field is set with ``object.__setattr__``, so frozen
    dataclasses work (call it from ``__post_init__``).

    Raises:
        TypeError: a field has the wrong type.
        ValueError: a field has a bad value.
    """
    prefix = type(obj).__name__
    for name in names:
        object.__setattr__(obj, name, check(getattr(obj, name), f"{prefix}.{name}", **bounds))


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
        check_fields(self, check_int, "width_px", "height_px", low=1)
        check_fields(self, check_real, "width_m", "height_m", low=0.0, low_open=True)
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
        check_fields(self, check_real, "pixel_jitter", low=0.0)
        check_fields(self, check_real, "drop_probability", low=0.0, high=1.0, high_open=True)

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
        check_fields(self, check_real, "substep_dt", "max_speed", "max_angular_speed", low=0.0, low_open=True)
        check_fields(self, check_real, "velocity_retention", low=0.0, high=1.0, low_open=True)
        check_fields(self, check_real, "workspace_margin", low=0.0)
        check_fields(self, check_int, "substeps", "iterations", low=1)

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
        check_fields(self, check_real, "v_max", "w_max", "grasp_max_force", low=0.0, low_open=True)
        check_fields(self, check_real, "slip_distance", "marker_radius", low=0.0, low_open=True)
