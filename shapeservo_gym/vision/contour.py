"""Object contours: the image path (polygons -> mask -> ``cv2.findContours``) and the exact outline path.

Both return closed contours in continuous pixel coordinates (u right, v down, px; pixel ``(i, j)`` covers
``[j, j + 1) x [i, i + 1)``, see :mod:`.mask`), traversed counter-clockwise on screen and in the world
(signed area ``0.5 sum (u_k v_{k+1} - u_{k+1} v_k) < 0`` in (u, v)) and resampled by
:func:`shapeservo_gym.features.resample_contour` to ``n`` points at a fixed arc-length step.

* :func:`extract_contour` returns the centres ``(j + 0.5, i + 0.5)`` of the outer boundary pixels of the
  largest blob (8-connected, ``RETR_EXTERNAL``, ``CHAIN_APPROX_NONE``).
* :func:`image_contour` rasterises only a crop around the polygons (their pixel bounding box clipped to the
  image, grown by 2 px) and gives exactly the contour of the full-image mask (tested bit for bit). It returns
  ``None`` -- "no contour", the object is out of view -- when nothing is visible or the visible blob is a
  single pixel.
* :func:`geometric_contour` resamples the exact outline polygon (no rasterisation): the noise-free reference.

The features of the two paths agree to a few thousandths for asymmetric shapes; features of Hu invariants
that vanish by symmetry are ill-conditioned (:mod:`shapeservo_gym.features`, ``docs/design_notes.md``).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from shapeservo_gym.features import resample_contour, validate_contour
from shapeservo_gym.validation import check_int
from shapeservo_gym.vision.mask import render_mask_roi

__all__ = ["extract_contour", "geometric_contour", "image_contour"]

_EMPTY = np.empty((0, 2), dtype=np.float64)


def _largest(contours: Sequence[np.ndarray]) -> tuple[np.ndarray, float]:
    """Largest contour by enclosed area; ties: more points, then smallest (v, u) of the first point.

    Returns the (K, 2) int32 points and the signed area (OpenCV's sign convention: < 0 counter-clockwise).
    """
    if len(contours) == 1:
        c = contours[0].reshape(-1, 2)
        return c, cv2.contourArea(c, oriented=True)
    best_key = None
    best = contours[0]
    best_area = 0.0
    for c in contours:
        c = c.reshape(-1, 2)
        a = cv2.contourArea(c, oriented=True)
        key = (-abs(a), -c.shape[0], int(c[0, 1]), int(c[0, 0]))
        if best_key is None or key < best_key:
            best_key, best, best_area = key, c, a
    return best, best_area


def _outer_contour(mask: np.ndarray) -> np.ndarray | None:
    """Largest outer contour of ``mask``: int32 (K, 2) pixel indices (j, i), counter-clockwise, or None."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return None
    c, area = _largest(contours)
    if area > 0.0:  # keep the first point, reverse the rest (OpenCV's outer contours are already CCW)
        c = np.concatenate((c[:1], c[:0:-1]))
    return c


def extract_contour(mask: np.ndarray) -> np.ndarray:
    """Outer contour of the largest blob of a binary (H, W) mask (nonzero = object), float (K, 2) px.

    Points are boundary-pixel centres ``(u, v) = (j + 0.5, i + 0.5)``, counter-clockwise on screen, starting
    at the blob's top-most (then left-most) pixel. The largest blob is the one of largest enclosed area, then
    most contour points, then smallest (v, u) of its first point. An empty mask gives an empty (0, 2) array.
    """
    m = np.asarray(mask)
    if m.ndim != 2:
        raise ValueError(f"mask must be a 2-D (H, W) array, got shape {m.shape}")
    if m.dtype != np.uint8:
        m = (m != 0).astype(np.uint8)
    c = _outer_contour(m)
    if c is None:
        return _EMPTY.copy()
    return c + 0.5


def image_contour(
    polygons_px: np.ndarray | Sequence[np.ndarray],
    image_size: tuple[int, int] = (640, 480),
    n: int = 300,
    occlude: tuple[int, int, int, int] | None = None,
) -> np.ndarray | None:
    """The camera's contour of the union of polygons (float px): mask -> largest outer contour -> n points.

    Equivalent to ``resample_contour(extract_contour(render_mask(polygons_px, image_size)), n)`` but
    rasterises only a crop around the polygons. A polygon partly outside the image gives the contour of its
    visible part. Returns ``None`` (no contour: out of view) when the mask is empty or its largest blob is a
    single pixel. A blob of two pixels (contour out and back) is read as the closed polyline through its two
    centres. ``occlude = (j0, i0, j1, i1)`` (pixel columns ``j0 <= j < j1``, rows ``i0 <= i < i1``) clears that
    rectangle of the mask before the contour is extracted (an occluding patch; the camera perturbation).

    Raises:
        TypeError: ``polygons_px`` does not hold real numbers, ``image_size`` not ints, ``n`` not an int.
        ValueError: bad ``polygons_px`` or ``image_size`` (see :func:`~shapeservo_gym.vision.render_mask`)
            or ``n < 3``.
    """
    n = check_int(n, "n", low=3)
    roi = render_mask_roi(polygons_px, image_size)
    if roi is None:
        return None
    crop, j0, i0 = roi
    if occlude is not None:
        oj0, oi0, oj1, oi1 = occlude
        crop[max(oi0 - i0, 0) : max(oi1 - i0, 0), max(oj0 - j0, 0) : max(oj1 - j0, 0)] = 0
    c = _outer_contour(crop)
    if c is None or c.shape[0] < 2:
        return None
    c = c + np.array([j0 + 0.5, i0 + 0.5])
    if c.shape[0] == 2:
        c = np.array([c[0], 0.5 * (c[0] + c[1]), c[1]])
    return resample_contour(c, n)


def geometric_contour(polygon_px: np.ndarray, n: int = 300) -> np.ndarray:
    """The exact outline (one closed (N, 2) polygon, float px) resampled to ``n`` points, counter-clockwise.

    Starts at ``polygon_px[0]``; a clockwise polygon is traversed backwards from that vertex.

    Raises:
        TypeError: ``polygon_px`` does not hold real numbers, or ``n`` is not an int.
        ValueError: bad arguments (see :func:`shapeservo_gym.features.resample_contour`);
            :class:`shapeservo_gym.features.DegenerateContourError` for a polygon of zero perimeter.
    """
    p = validate_contour(polygon_px, "polygon_px")
    q = p - p[0]
    u = q[:, 0]
    v = q[:, 1]
    # Twice the signed area (shoelace); q[0] = 0, so the closing term vanishes.
    if float(u[:-1] @ v[1:] - v[:-1] @ u[1:]) > 0.0:
        p = np.concatenate((p[:1], p[:0:-1]))
    return resample_contour(p, n)
