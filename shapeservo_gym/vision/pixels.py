"""Pixel observations: a small ``uint8`` camera image of the object alone (``obs_mode="pixels"``).

The image is rendered from the camera model of the contour pipeline (:mod:`.camera`, :mod:`.mask`), directly at
the requested size ``(W', H')``: the camera's world -> pixel map is scaled per axis, ``u' = u W'/W``,
``v' = v H'/H`` (``(W, H)`` the camera's 640 x 480), so the small image covers the same table area as the
camera (the whole field of view; pixels are not square unless ``W'/H' = W/H``: at 96 x 96 one is 8.3 mm wide and
6.25 mm tall). Nothing is rendered at 640 x 480 and resized.

* Rasterisation: the outline polygon is filled by :func:`.mask.render_mask_roi` (the contour pipeline's
  rasteriser) at :data:`SUPERSAMPLE` x the requested size, only in the window that holds the object, and each
  ``SUPERSAMPLE x SUPERSAMPLE`` block is averaged: the *coverage* of an output pixel, 0..255 in
  ``SUPERSAMPLE**2 + 1`` steps (anti-aliased, the default), or, with ``antialias=False``, the same coverage
  thresholded at one half (a binary mask of the pixels at least half covered). A direct binary fill at the
  small size would follow the mask's touch rule (a row's span fills every pixel it touches), which widens a 3 px
  wide cable by a whole pixel; on the supersampled grid the rule lengthens each span by one sample on average, so
  the coverage exceeds the true area by about ``1 / SUPERSAMPLE`` px^2 per image row and span (tested),
  and the image agrees with the 640 x 480 mask reduced by area averaging (IoU > 0.9 at 96 x 96 on every object,
  tested; 0.95-0.99 measured on the seed-0 starts).
* Colours: gray (``channels=1``) is the coverage itself, the object white (255) on a black table (0); RGB
  (``channels=3``) blends the table colour :data:`TABLE_RGB` into the object colour :data:`OBJECT_RGB` (those of
  the ``rgb_array`` frames) by the coverage. Nothing else is drawn: no contours, gripper markers or target.
"""

from __future__ import annotations

import cv2
import numpy as np

from shapeservo_gym.config import CameraConfig
from shapeservo_gym.validation import check_bool, check_int
from shapeservo_gym.vision.camera import Camera
from shapeservo_gym.vision.mask import render_mask_roi
from shapeservo_gym.vision.render import OBJECT_RGB, TABLE_RGB

__all__ = [
    "DEFAULT_PIXEL_SIZE",
    "MAX_PIXEL_SIZE",
    "OBJECT_RGB",
    "PIXEL_CHANNELS",
    "SUPERSAMPLE",
    "TABLE_RGB",
    "PixelRenderer",
    "pixel_size",
]

#: Default ``(W, H)`` of a pixel observation (px).
DEFAULT_PIXEL_SIZE: tuple[int, int] = (96, 96)
#: Largest width or height of a pixel observation (px).
MAX_PIXEL_SIZE: int = 2048
#: Channels a pixel observation may have: 1 (gray) or 3 (RGB).
PIXEL_CHANNELS: tuple[int, ...] = (1, 3)
#: Samples per output pixel along each axis (the coverage has ``SUPERSAMPLE**2 + 1`` levels).
SUPERSAMPLE: int = 4


def pixel_size(value: object, name: str = "pixel_size") -> tuple[int, int]:
    """``value`` as ``(W, H)``: an int ``n`` means ``(n, n)``; each in ``[1, MAX_PIXEL_SIZE]`` px.

    Raises:
        TypeError: ``value`` is neither an int nor a pair of ints (bools are not ints).
        ValueError: a pair of another length, or a size out of range.
    """
    if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
        n = check_int(value, name, low=1, high=MAX_PIXEL_SIZE)
        return n, n
    if not isinstance(value, (tuple, list)):
        raise TypeError(f"{name} must be an int or a pair (W, H) of ints, got {type(value).__name__} {value!r}")
    if len(value) != 2:
        raise ValueError(f"{name} must be an int or a pair (W, H) of ints, got {value!r}")
    return (
        check_int(value[0], f"{name} W", low=1, high=MAX_PIXEL_SIZE),
        check_int(value[1], f"{name} H", low=1, high=MAX_PIXEL_SIZE),
    )


class PixelRenderer:
    """Renders an object outline (world, m) into an ``(H, W, channels)`` ``uint8`` image (module docstring).

    Args:
        camera_config: the camera whose view the image covers (:class:`~shapeservo_gym.config.CameraConfig`;
            None: the default 640 x 480 over 0.8 m x 0.6 m).
        size: ``(W, H)`` of the image in pixels, or an int for a square one (:func:`pixel_size`).
        channels: 1 (gray: object 255 on 0) or 3 (RGB: :data:`OBJECT_RGB` on :data:`TABLE_RGB`).
        antialias: the coverage of each pixel (True, default) or a binary image of the pixels at least half
            covered (False).

    Raises:
        TypeError: an argument of the wrong type.
        ValueError: an argument with a bad value.

    Example:
        >>> import numpy as np
        >>> renderer = PixelRenderer(size=(8, 6), channels=1)
        >>> square = np.array([[0.31, 0.21], [0.49, 0.21], [0.49, 0.39], [0.31, 0.39]])  # world m; 0.1 m / px
        >>> image = renderer.render(square)
        >>> image.shape, image.dtype.name
        ((6, 8, 1), 'uint8')
        >>> image[..., 0]
        array([[  0,   0,   0,   0,   0,   0,   0,   0],
               [  0,   0,   0,   0,   0,   0,   0,   0],
               [  0,   0,   0, 255, 255,   0,   0,   0],
               [  0,   0,   0, 255, 255,   0,   0,   0],
               [  0,   0,   0,   0,   0,   0,   0,   0],
               [  0,   0,   0,   0,   0,   0,   0,   0]], dtype=uint8)

    """

    def __init__(
        self,
        camera_config: CameraConfig | None = None,
        size: int | tuple[int, int] = DEFAULT_PIXEL_SIZE,
        channels: int = 3,
        antialias: bool = True,
    ) -> None:
        self.camera = Camera(camera_config)
        #: ``(W, H)`` of the image (px)
        self.size: tuple[int, int] = pixel_size(size)
        self.channels: int = check_int(channels, "pixel_channels")
        if self.channels not in PIXEL_CHANNELS:
            raise ValueError(f"pixel_channels must be 1 (gray) or 3 (RGB), got {self.channels}")
        self.antialias: bool = check_bool(antialias, "pixel_antialias")
        W, H = self.size
        cam_w, cam_h = self.camera.image_size
        s = SUPERSAMPLE
        self._fine_size = (W * s, H * s)
        self._scale = np.array([W * s / cam_w, H * s / cam_h])
        # coverage (0..255) -> pixel value(s)
        if self.channels == 1:
            palette = np.arange(256, dtype=np.float64)[:, None]
        else:
            table, obj = np.array(TABLE_RGB, dtype=np.float64), np.array(OBJECT_RGB, dtype=np.float64)
            palette = table + np.arange(256)[:, None] / 255.0 * (obj - table)
        if not self.antialias:
            palette = np.where(np.arange(256)[:, None] >= 128, palette[255], palette[0])
        #: ``(256, channels)`` uint8: the pixel value of each coverage 0..255
        self.palette: np.ndarray = np.rint(palette).astype(np.uint8)
        self._lut = np.ascontiguousarray(self.palette.reshape(1, 256, self.channels))  # cv2.LUT's, per channel

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(H, W, channels)``, the shape of an image (channel-last, as stable-baselines3 wants it)."""
        return (self.size[1], self.size[0], self.channels)

    def coverage(self, outline_world: np.ndarray, shift_px: np.ndarray | None = None) -> np.ndarray:
        """The ``(H, W)`` uint8 coverage of each pixel by the polygon, 0 (empty) .. 255 (covered).

        ``outline_world`` is one closed polygon (M, 2) in world metres, or an (K, M, 2) array / sequence of
        them (their union); ``shift_px`` an optional image-plane offset in *camera* pixels (the camera noise's
        jitter, :class:`~shapeservo_gym.config.CameraNoiseConfig`). Parts outside the view are clipped away.

        Raises:
            TypeError, ValueError: the polygons are not real, finite (M, 2) arrays with M >= 3.
        """
        if isinstance(outline_world, np.ndarray):
            polys = self._fine(outline_world, shift_px)
        else:
            polys = [self._fine(np.asarray(p), shift_px) for p in outline_world]
        W, H = self.size
        out = np.zeros((H, W), dtype=np.uint8)
        roi = render_mask_roi(polys, self._fine_size, pad=0, align=SUPERSAMPLE)
        if roi is not None:
            crop, j0, i0 = roi
            s = SUPERSAMPLE
            h, w = crop.shape[0] // s, crop.shape[1] // s
            # the mean of each s x s block of 0 / 255 samples, rounded half up: (sum + s*s/2) // (s*s), which
            # is what INTER_AREA computes for an integer factor (tested), six times faster than NumPy's sum
            out[i0 // s : i0 // s + h, j0 // s : j0 // s + w] = cv2.resize(crop, (w, h), interpolation=cv2.INTER_AREA)
        return out

    def render(self, outline_world: np.ndarray, shift_px: np.ndarray | None = None) -> np.ndarray:
        """The ``(H, W, channels)`` uint8 image of the object alone (arguments: :meth:`coverage`)."""
        cover = self.coverage(outline_world, shift_px)
        if self.channels == 1:
            image = cover if self.antialias else cv2.LUT(cover, self._lut)
            return image.reshape(self.shape)
        return cv2.LUT(cv2.cvtColor(cover, cv2.COLOR_GRAY2RGB), self._lut)

    def _fine(self, outline_world: np.ndarray, shift_px: np.ndarray | None) -> np.ndarray:
        """World polygon -> supersampled image coordinates (the camera map, shifted, scaled per axis)."""
        p = self.camera.world_to_pixel(outline_world)
        if shift_px is not None:
            p += shift_px
        p *= self._scale
        return p
