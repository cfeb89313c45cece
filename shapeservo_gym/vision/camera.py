"""The one world <-> pixel map of the suite (SPEC section 1).

World: the table plane, x right, y up (m). Image: u right, v down (px), continuous coordinates in which pixel
``(row i, column j)`` covers ``[j, j + 1) x [i, i + 1)`` (its centre is ``(j + 0.5, i + 0.5)``), so the image
``[0, W] x [0, H]`` covers the table ``[0, width_m] x [0, height_m]`` exactly::

    u = x * px_per_m,        v = H - y * px_per_m
    x = u / px_per_m,        y = (H - v) / px_per_m
"""

from __future__ import annotations

import numpy as np

from shapeservo_gym.config import CameraConfig
from shapeservo_gym.validation import real_array

__all__ = ["Camera"]


def _points(a: object, name: str) -> np.ndarray:
    p = real_array(a, name, finite=False)
    if p.ndim < 1 or p.shape[-1] != 2:
        raise ValueError(f"{name} must be an array of shape (..., 2), got shape {p.shape}")
    return p


class Camera:
    """A fixed camera looking straight down at the table, described by a :class:`CameraConfig`.

    Both maps are vectorised over arrays of shape ``(..., 2)`` and return float64 arrays of the same shape.

    >>> cam = Camera()
    >>> cam.world_to_pixel([0.4, 0.3]).tolist()
    [320.0, 240.0]

    Raises:
        TypeError: ``config`` is neither a :class:`CameraConfig` nor None; a map is given points that are
            not real numbers.
        ValueError: a map is given an array whose last axis is not of length 2.
    """

    def __init__(self, config: CameraConfig | None = None) -> None:
        self._config = CameraConfig() if config is None else config
        if not isinstance(self._config, CameraConfig):
            raise TypeError(f"config must be a CameraConfig or None, got {type(config).__name__}")
        self._scale = float(self._config.px_per_m)
        self._height = float(self._config.height_px)

    @property
    def config(self) -> CameraConfig:
        """The camera's configuration."""
        return self._config

    @property
    def image_size(self) -> tuple[int, int]:
        """``(W, H)`` in pixels."""
        return self._config.image_size

    @property
    def px_per_m(self) -> float:
        """Image scale (px/m)."""
        return self._scale

    def world_to_pixel(self, xy: np.ndarray) -> np.ndarray:
        """World points ``(x, y)`` (m) -> pixel points ``(u, v) = (x s, H - y s)`` (px), ``s = px_per_m``."""
        p = _points(xy, "xy")
        out = p * self._scale
        out[..., 1] = self._height - out[..., 1]
        return out

    def pixel_to_world(self, uv: np.ndarray) -> np.ndarray:
        """Pixel points ``(u, v)`` (px) -> world points ``(x, y) = (u / s, (H - v) / s)`` (m)."""
        p = _points(uv, "uv")
        out = p / self._scale
        out[..., 1] = (self._height - p[..., 1]) / self._scale
        return out
