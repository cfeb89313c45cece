"""Rasterise polygons given in float pixel coordinates into a binary mask (the camera image of the object).

Pixel convention (the same as :mod:`shapeservo_gym.vision.camera` and :mod:`.contour`): pixel ``(row i,
column j)`` covers ``[j, j + 1) x [i, i + 1)`` in continuous (u, v) pixel coordinates; its centre is
``(j + 0.5, i + 0.5)``. Vertices are passed to ``cv2.fillPoly`` in fixed point with :data:`SHIFT` fractional
bits (1/256 px), shifted by -0.5 px into OpenCV's centre-at-integer frame. OpenCV fills, on every row, the
pixels whose centre lies within half a pixel of the polygon's span (every pixel the span touches; a span
ending exactly on a pixel boundary takes the next pixel too), so the contour through the centres of the
boundary pixels (:func:`.contour.extract_contour`) lies on the true outline on average: no half-pixel shift
and no shrinkage (the mean enclosed area over sub-pixel shifts equals the polygon's area, tested). Several
polygons are filled one by one, so the mask is their union (a single ``fillPoly`` call with several polygons
would use the even-odd rule and punch holes where they overlap).
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from shapeservo_gym.validation import check_int, real_array

__all__ = ["COORD_LIMIT", "SHIFT", "image_shape", "render_mask", "render_mask_roi"]

#: Fractional bits of the fixed-point vertices handed to ``cv2.fillPoly`` (1/256 px resolution).
SHIFT: int = 8
_ONE = 1 << SHIFT
#: Polygons with a vertex farther than this (px) from the origin are clipped (exactly, Sutherland-Hodgman)
#: to the image grown by :data:`_CLIP_MARGIN` before the fixed-point conversion, which must fit in int32.
COORD_LIMIT: float = float(1 << 20)
_CLIP_MARGIN = 8.0


def image_shape(image_size: object) -> tuple[int, int]:
    """Validate ``image_size = (W, H)`` (two ints > 0, px) and return it as Python ints.

    Raises:
        TypeError: ``image_size`` is not a pair, or not of ints (NumPy integers count; bools do not).
        ValueError: ``image_size`` has not two entries, or one is not > 0.
    """
    try:
        W, H = image_size  # type: ignore[misc]
    except TypeError:  # not iterable
        raise TypeError(
            f"image_size must be a pair (W, H) of ints > 0 (px), got {type(image_size).__name__} {image_size!r}"
        ) from None
    except ValueError:  # not two of them
        raise ValueError(f"image_size must be a pair (W, H) of ints > 0 (px), got {image_size!r}") from None
    return check_int(W, "image_size W", low=1), check_int(H, "image_size H", low=1)


def _polygon_arrays(polygons_px: object) -> list[np.ndarray]:
    """One (N, 2) array, an (M, N, 2) array or a sequence of (N_k, 2) arrays -> list of float64 arrays."""
    name = "polygons_px"
    if type(polygons_px) is np.ndarray and polygons_px.ndim == 2:  # the common case, without the ABC checks
        polys = [real_array(polygons_px, name, finite=False)]
    elif isinstance(polygons_px, np.ndarray) and polygons_px.ndim == 3:
        polys = list(real_array(polygons_px, name, finite=False))
    elif isinstance(polygons_px, np.ndarray) or (
        isinstance(polygons_px, Sequence) and len(polygons_px) > 0 and np.ndim(polygons_px[0]) == 1
    ):
        polys = [real_array(polygons_px, name, finite=False)]
    elif isinstance(polygons_px, Sequence) and not isinstance(polygons_px, str):
        polys = [real_array(p, f"{name}[{k}]", finite=False) for k, p in enumerate(polygons_px)]
    else:
        raise TypeError(
            f"polygons_px must be an (N, 2) array or a sequence of them, got {type(polygons_px).__name__} "
            f"{polygons_px!r}"
        )
    for k, p in enumerate(polys):
        if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 3:
            raise ValueError(f"polygons_px[{k}] must be an (N, 2) array with N >= 3, got shape {p.shape}")
    return polys


def _clip_half_plane(p: np.ndarray, axis: int, bound: float, upper: bool) -> np.ndarray:
    """Sutherland-Hodgman step: keep the part of closed polygon ``p`` with ``p[:, axis] <= bound`` (upper)."""
    a = p[:, axis]
    inside = a <= bound if upper else a >= bound
    nxt = np.roll(p, -1, axis=0)
    cross = inside != np.roll(inside, -1)
    out = np.empty((p.shape[0], 2, 2))
    out[:, 0] = p
    t = (bound - a[cross]) / (nxt[cross, axis] - a[cross])
    out[cross, 1] = p[cross] + t[:, None] * (nxt[cross] - p[cross])
    keep = np.stack((inside, cross), axis=1)
    return out[keep]


def _clip_to_box(p: np.ndarray, W: int, H: int) -> np.ndarray:
    m = _CLIP_MARGIN
    for axis, bound, upper in ((0, -m, False), (0, W + m, True), (1, -m, False), (1, H + m, True)):
        if p.shape[0] == 0:
            break
        p = _clip_half_plane(p, axis, bound, upper)
    return p


def _fixed_point(polygons_px: object, W: int, H: int) -> list[np.ndarray]:
    """Validated polygons as int32 (N_k, 2) arrays ``rint((uv - 0.5) * 2^SHIFT)`` (full-image frame).

    Polygons reaching beyond :data:`COORD_LIMIT` are first clipped to the slightly grown image, which leaves
    the mask unchanged and keeps the fixed-point values inside int32.
    """
    polys = _polygon_arrays(polygons_px)
    if not polys:
        return []
    allpts = polys[0] if len(polys) == 1 else np.concatenate(polys)
    big = np.abs(allpts).max()
    if not np.isfinite(big):
        raise ValueError("polygons_px must have finite coordinates")
    if big > COORD_LIMIT:
        polys = [q for q in (_clip_to_box(p, W, H) for p in polys) if q.shape[0] >= 3]
        if not polys:
            return []
        allpts = np.concatenate(polys)
    fixed = np.rint(allpts * _ONE - 0.5 * _ONE).astype(np.int32)
    if len(polys) == 1:
        return [fixed]
    ends = np.cumsum([p.shape[0] for p in polys])
    return [fixed[e - p.shape[0] : e] for p, e in zip(polys, ends.tolist(), strict=True)]


def _fill(mask: np.ndarray, fixed: list[np.ndarray], j0: int = 0, i0: int = 0) -> np.ndarray:
    """Fill the union of fixed-point polygons with 255 into ``mask``, whose pixel (0, 0) is image pixel
    (row i0, column j0). The shift is an exact integer, so a crop equals that window of the full image.
    """
    if j0 or i0:
        origin = np.array([j0 << SHIFT, i0 << SHIFT], dtype=np.int32)
        fixed = [p - origin for p in fixed]
    for p in fixed:
        cv2.fillPoly(mask, [p], 255, cv2.LINE_8, SHIFT)
    return mask


def render_mask(polygons_px: np.ndarray | Sequence[np.ndarray], image_size: tuple[int, int]) -> np.ndarray:
    """Rasterise the union of closed polygons (float px, (N, 2) each) into an (H, W) uint8 mask of 0 / 255.

    ``polygons_px`` is one (N, 2) array, an (M, N, 2) array or a sequence of (N_k, 2) arrays with N >= 3;
    ``image_size = (W, H)``. Parts outside the image are clipped away.

    Raises:
        TypeError: ``polygons_px`` is not an array or a sequence of them, or does not hold real numbers;
            ``image_size`` is not a pair of ints (see :func:`image_shape`).
        ValueError: a polygon is not (N, 2) with N >= 3 or not finite; ``image_size`` is not > 0.
    """
    W, H = image_shape(image_size)
    return _fill(np.zeros((H, W), dtype=np.uint8), _fixed_point(polygons_px, W, H))


def render_mask_roi(
    polygons_px: np.ndarray | Sequence[np.ndarray], image_size: tuple[int, int], pad: int = 2, align: int = 1
) -> tuple[np.ndarray, int, int] | None:
    """The window of :func:`render_mask` that holds the object, rasterised on its own (fast).

    The window is the pixel bounding box of every pixel the polygons can fill, grown by ``pad`` px and
    clipped to the image; with ``align > 1`` its edges are then moved outwards to multiples of ``align``
    (W and H must be multiples of it), so that it is a whole number of ``align x align`` blocks (the
    supersampled pixels of :mod:`.pixels`). Returns ``(crop, j0, i0)`` with
    ``crop == render_mask(...)[i0:i0 + h, j0:j0 + w]`` bit for bit, or ``None`` when the window is empty
    (everything lies outside the image).

    Raises:
        TypeError, ValueError: as :func:`render_mask`; ``align`` is not an int >= 1 or does not divide W and H.
    """
    W, H = image_shape(image_size)
    if type(align) is not int or align != 1:  # the contour path's default 1 skips the check
        align = check_int(align, "align", low=1)
        if W % align or H % align:
            raise ValueError(f"align must divide the image size, got align={align} for image_size {(W, H)}")
    fixed = _fixed_point(polygons_px, W, H)
    if not fixed:
        return None
    allpts = fixed[0] if len(fixed) == 1 else np.concatenate(fixed)
    # OpenCV fills pixel round(x / 2^SHIFT), which lies in [x >> SHIFT, (x >> SHIFT) + 1].
    lo = (allpts.min(axis=0) >> SHIFT).tolist()
    hi = (allpts.max(axis=0) >> SHIFT).tolist()
    j0 = max(0, lo[0] - pad)
    i0 = max(0, lo[1] - pad)
    j1 = min(W, hi[0] + 2 + pad)
    i1 = min(H, hi[1] + 2 + pad)
    if j0 >= j1 or i0 >= i1:
        return None
    if align != 1:  # outwards to whole blocks; W and H are multiples of align, so the image still holds it
        j0, i0 = j0 - j0 % align, i0 - i0 % align
        j1, i1 = j1 + (-j1) % align, i1 + (-i1) % align
    return _fill(np.zeros((i1 - i0, j1 - j0), dtype=np.uint8), fixed, j0, i0), j0, i0
