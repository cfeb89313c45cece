"""Mask rendering and contours: pixel convention, ROI == full image, clipping, degenerate masks, accuracy.

Every test runs under ``np.errstate(all="raise")``.
"""

from __future__ import annotations

import math
import zlib

import numpy as np
import pytest

from shapeservo_gym.features import DegenerateContourError, contour_features, resample_contour
from shapeservo_gym.vision import extract_contour, geometric_contour, image_contour, render_mask
from shapeservo_gym.vision.mask import render_mask_roi

SIZE = (640, 480)
W, H = SIZE


@pytest.fixture(autouse=True)
def _raise_on_floating_point_errors():
    with np.errstate(all="raise"):
        yield


def transform(p: np.ndarray, centre, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return p @ np.array([[c, s], [-s, c]]) + np.asarray(centre, dtype=float)


def rect(a: float, b: float, centre=(320.0, 240.0), angle: float = 0.0) -> np.ndarray:
    return transform(np.array([[-a, -b], [a, -b], [a, b], [-a, b]]) / 2, centre, angle)


def l_shape(s: float, t: float, centre=(320.0, 240.0), angle: float = 0.0) -> np.ndarray:
    p = np.array([[0, 0], [s, 0], [s, t], [t, t], [t, 1.6 * s], [0, 1.6 * s]], dtype=float)
    return transform(p - p.mean(axis=0), centre, angle)


def bent_strip(length=400.0, width=16.0, amp=60.0, skew=25.0, centre=(320.0, 240.0), angle=0.0, m=80) -> np.ndarray:
    """Outline of a strip (a buckled cable) of the given length and width, bent by the first two buckling
    modes (``skew = 0``: a mirror-symmetric arch)."""
    t = np.linspace(0.0, 1.0, m)
    x, y = t * length, -amp * np.sin(np.pi * t) - skew * np.sin(2 * np.pi * t)
    scale = length / np.hypot(np.diff(x), np.diff(y)).sum()
    x, y = (x - x.mean()) * scale, (y - y.mean()) * scale
    dx, dy = np.gradient(x), np.gradient(y)
    nx, ny = -dy / np.hypot(dx, dy), dx / np.hypot(dx, dy)
    side_a = np.stack([x + nx * width / 2, y + ny * width / 2], axis=1)
    side_b = np.stack([x - nx * width / 2, y - ny * width / 2], axis=1)
    return transform(np.concatenate([side_a, side_b[::-1]]), centre, angle)


def signed_area(p: np.ndarray) -> float:
    u, v = p[:, 0], p[:, 1]
    return 0.5 * float(u @ np.roll(v, -1) - v @ np.roll(u, -1))


def centroid_of_outline(p: np.ndarray) -> np.ndarray:
    """Perimeter-weighted centroid of a closed polyline (exact, segment midpoints)."""
    q = np.roll(p, -1, axis=0)
    length = np.linalg.norm(q - p, axis=1)
    return ((p + q) / 2 * length[:, None]).sum(axis=0) / length.sum()


# ---------------------------------------------------------------------------------------------- masks


def test_render_mask_values_and_pixel_convention():
    # Pixel (i, j) covers [j, j+1) x [i, i+1); OpenCV fills every pixel the polygon's row span touches.
    m = render_mask(rect(10.0, 3.0, centre=(15.25, 6.75)), SIZE)  # u in [10.25, 20.25], v in [5.25, 8.25]
    assert m.shape == (H, W) and m.dtype == np.uint8
    assert set(np.unique(m)) == {0, 255}
    rows, cols = np.nonzero(m)
    assert (cols.min(), cols.max(), rows.min(), rows.max()) == (10, 20, 5, 8)
    assert np.count_nonzero(m) == 11 * 4


def test_contour_of_mask_has_no_half_pixel_bias():
    # Over sub-pixel shifts the boundary-pixel-centre contour matches the true outline on average: no
    # half-pixel shift of the centroid and no shrinking (mean enclosed area == polygon area).
    rng = np.random.default_rng(0)
    poly0 = rect(37.3, 21.7, centre=(0.0, 0.0), angle=0.4)
    d_centroid, d_area = [], []
    for _ in range(60):
        poly = poly0 + (200.0, 150.0) + rng.uniform(0.0, 1.0, 2)
        c = extract_contour(render_mask(poly, SIZE))
        d_centroid.append(centroid_of_outline(c) - poly.mean(axis=0))
        d_area.append(abs(signed_area(c)) - abs(signed_area(poly)))
    d_centroid = np.array(d_centroid)
    assert np.all(np.abs(d_centroid) < 0.5)
    assert np.all(np.abs(d_centroid.mean(axis=0)) < 0.05)  # a half-pixel convention slip would give 0.5
    assert abs(np.mean(d_area)) < 0.005 * abs(signed_area(poly0))


def test_several_polygons_are_filled_as_their_union():
    a, b = rect(40.0, 40.0, centre=(100.0, 100.0)), rect(40.0, 40.0, centre=(120.0, 110.0))
    both = render_mask([a, b], SIZE)
    np.testing.assert_array_equal(both, np.maximum(render_mask(a, SIZE), render_mask(b, SIZE)))
    assert both[105, 110] == 255  # inside the overlap: no even-odd hole
    np.testing.assert_array_equal(render_mask(np.stack([a, b]), SIZE), both)  # (M, N, 2) array
    assert not render_mask([], SIZE).any()


def test_partly_outside_is_clipped_like_the_visible_part():
    m = render_mask(rect(150.0, 100.0, centre=(25.0, 150.0)), SIZE)  # u in [-50, 100]
    np.testing.assert_array_equal(m, render_mask(rect(120.0, 100.0, centre=(40.1, 150.0)), SIZE))
    c = image_contour(rect(150.0, 100.0, centre=(25.0, 150.0)), SIZE)
    assert c is not None and c[:, 0].min() == pytest.approx(0.5)
    full = image_contour(rect(2000.0, 2000.0, centre=(320.0, 240.0)), SIZE)  # covers the whole image
    assert full.min(axis=0).tolist() == [0.5, 0.5] and full.max(axis=0).tolist() == [W - 0.5, H - 0.5]


def test_huge_coordinates_are_clipped_exactly():
    # Vertices far beyond int32 fixed point are clipped (Sutherland-Hodgman) before rasterising.
    far = np.array([[-1e7, 100.0], [100.25, 100.0], [100.25, 200.0], [-1e7, 200.0]])
    near = np.array([[-20.0, 100.0], [100.25, 100.0], [100.25, 200.0], [-20.0, 200.0]])
    np.testing.assert_array_equal(render_mask(far, SIZE), render_mask(near, SIZE))
    assert image_contour(far + (1e8, 0.0), SIZE) is None  # entirely outside
    tri = np.array([[100.0, 100.0], [300.0, 100.0], [5e7, 5e7]])  # edges cross the image, vertex far away
    assert render_mask(tri, SIZE)[101:, 101:].any() and not render_mask(tri, SIZE)[:99].any()


# ---------------------------------------------------------------------------------------------- ROI == full


def _random_scenes():
    rng = np.random.default_rng(1)
    for k in range(24):
        centre = rng.uniform([-60, -60], [W + 60, H + 60])  # some partly or fully outside the image
        angle = rng.uniform(-np.pi, np.pi)
        if k % 3 == 0:
            yield [bent_strip(centre=centre, angle=angle)]
        elif k % 3 == 1:
            yield [l_shape(rng.uniform(20, 200), rng.uniform(5, 40), centre=centre, angle=angle)]
        else:  # a chain of overlapping quads, like the segments of a cable
            step = 24.0 * np.array([math.cos(angle), math.sin(angle)])
            yield [rect(30.0, 8.0, centre=centre + j * step, angle=angle) for j in range(8)]


def test_roi_crop_equals_full_image_bit_for_bit():
    for polys in _random_scenes():
        full = render_mask(polys, SIZE)
        roi = render_mask_roi(polys, SIZE)
        if roi is None:
            assert not full.any()
            assert image_contour(polys, SIZE) is None
            continue
        crop, j0, i0 = roi
        window = full[i0 : i0 + crop.shape[0], j0 : j0 + crop.shape[1]]
        np.testing.assert_array_equal(crop, window)
        assert np.count_nonzero(full) == np.count_nonzero(window)  # nothing outside the window
        expected = extract_contour(full)
        got = image_contour(polys, SIZE)
        if expected.shape[0] < 2:
            assert got is None
        else:
            assert np.array_equal(got, resample_contour(expected, 300))


# ---------------------------------------------------------------------------------------------- contours


def test_extract_contour_format_and_direction():
    m = render_mask(l_shape(100.0, 30.0), SIZE)
    c = extract_contour(m)
    assert c.dtype == np.float64 and c.ndim == 2 and c.shape[1] == 2
    assert np.all(c % 1.0 == 0.5)  # pixel centres
    assert signed_area(c) < 0  # counter-clockwise on screen (and in the world)
    rows, cols = np.nonzero(m)
    top = (rows.min(), cols[rows == rows.min()].min())
    assert c[0].tolist() == [top[1] + 0.5, top[0] + 0.5]  # starts at the top-most, then left-most pixel
    np.testing.assert_array_equal(extract_contour(m > 0), c)  # boolean masks work too


def test_image_and_geometric_paths_share_direction():
    for poly in (l_shape(100.0, 30.0), bent_strip()):
        for p in (poly, poly[::-1]):
            assert signed_area(image_contour(p, SIZE)) < 0
            assert signed_area(geometric_contour(p)) < 0
    p = l_shape(100.0, 30.0)
    reversed_same_start = np.concatenate([p[:1], p[:0:-1]])
    np.testing.assert_allclose(geometric_contour(reversed_same_start), geometric_contour(p), atol=1e-9)
    assert np.array_equal(geometric_contour(p)[0], p[0])


def test_largest_blob_tie_break():
    m = np.zeros((60, 80), np.uint8)
    m[30:40, 50:60] = 255  # 10 x 10, lower
    m[10:20, 60:70] = 255  # 10 x 10, top-most: chosen among equal areas
    m[10:20, 5:15] = 255  # same area, same row, left-most: chosen
    m[50, 0:70] = 255  # a long line: most points, but zero area
    assert extract_contour(m)[0].tolist() == [5.5, 10.5]
    lines = np.zeros((60, 80), np.uint8)
    lines[5, 40:43] = 255
    lines[50, 2:30] = 255  # zero areas: more contour points wins
    assert extract_contour(lines)[:, 1].tolist() == [50.5] * 54


# ---------------------------------------------------------------------------------------------- degenerate


def test_empty_and_single_pixel_masks_give_no_contour():
    assert extract_contour(np.zeros((H, W), np.uint8)).shape == (0, 2)
    assert image_contour(rect(50.0, 50.0, centre=(-100.0, 240.0)), SIZE) is None  # out of view
    assert image_contour(rect(0.2, 0.2, centre=(100.5, 100.5)), SIZE) is None  # one pixel
    assert image_contour(np.full((4, 2), 100.5), SIZE) is None  # zero-area polygon: one pixel
    one = np.zeros((H, W), np.uint8)
    one[7, 9] = 255
    assert extract_contour(one).tolist() == [[9.5, 7.5]]


@pytest.mark.parametrize(
    "poly, s10",
    [
        (rect(1.0, 0.2, centre=(100.5, 100.5)), 0.0),  # two pixels
        (rect(50.0, 0.2, centre=(200.0, 100.5)), 0.0),  # one-pixel-wide horizontal line
        (rect(0.2, 50.0, centre=(200.5, 300.0)), 0.5),  # vertical line: s10 = +-0.5 (the wrap)
        (rect(60.0, 0.2, centre=(300.0, 300.0), angle=math.pi / 4), 0.25),  # diagonal line
    ],
    ids=["two-pixels", "horizontal", "vertical", "diagonal"],
)
def test_thin_objects_give_finite_features(poly, s10):
    c = image_contour(poly, SIZE)
    assert c is not None and c.shape == (300, 2)
    s = contour_features(c, SIZE)
    assert np.all(np.isfinite(s)) and np.all(np.abs(s[:9]) <= 1.0)
    assert abs(s[9]) == pytest.approx(s10, abs=1e-9)


def test_geometric_contour_of_coincident_points_raises():
    with pytest.raises(DegenerateContourError):
        geometric_contour(np.full((5, 2), 42.0))


# ---------------------------------------------------------------------------------------------- accuracy

# Max |s_image - s_exact| per component over random in-view poses at 640 x 480, measured (see the
# contour module docstring): asymmetric shapes of >= 100 px 0.0027, the 50 px L 0.0070, a mirror-symmetric
# arch 0.008 (s1..s6) / 0.048 (s7: phi_7 = 0 for mirror-symmetric shapes), rectangles s8, s9 0.002, s10
# 0.0094 (50 px). The tolerances below leave about a factor of two.
ACCURACY_CASES = {
    "bent-strip-400x16": (lambda c, a: bent_strip(centre=c, angle=a), [0.006] * 10),
    "L-120": (lambda c, a: l_shape(120.0, 40.0, centre=c, angle=a), [0.006] * 10),
    "L-250": (lambda c, a: l_shape(250.0, 60.0, centre=c, angle=a), [0.006] * 10),
    "L-50": (lambda c, a: l_shape(50.0, 15.0, centre=c, angle=a), [0.015] * 10),
    "arch-400x16": (lambda c, a: bent_strip(skew=0.0, centre=c, angle=a), [0.02] * 6 + [0.1] + [0.006] * 3),
    # Centrally symmetric: phi_3..phi_7 = 0, so s1..s7 are logs of pixel noise (ill-conditioned): not
    # compared; a square's principal axis is undefined (eta20 = eta02, eta11 = 0): s10 not compared either.
    "rect-300x80": (lambda c, a: rect(300.0, 80.0, centre=c, angle=a), [np.inf] * 7 + [0.006, 0.006, 0.02]),
    "rect-50x30": (lambda c, a: rect(50.0, 30.0, centre=c, angle=a), [np.inf] * 7 + [0.006, 0.006, 0.02]),
    "square-200": (lambda c, a: rect(200.0, 200.0, centre=c, angle=a), [np.inf] * 7 + [0.006, 0.006, np.inf]),
}


@pytest.mark.parametrize("name", list(ACCURACY_CASES))
def test_image_path_matches_exact_outline(name):
    make, tol = ACCURACY_CASES[name]
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    worst = np.zeros(10)
    poses = 0
    while poses < 12:
        poly = make(rng.uniform([260.0, 180.0], [380.0, 300.0]), rng.uniform(-np.pi, np.pi))
        if poly.min() < 4.0 or poly[:, 0].max() > W - 4.0 or poly[:, 1].max() > H - 4.0:
            continue  # keep the whole object in view: the exact outline ignores the image border
        poses += 1
        s_img = contour_features(image_contour(poly, SIZE), SIZE)
        s_geo = contour_features(geometric_contour(poly), SIZE)
        assert np.all(np.isfinite(s_img))
        d = np.abs(s_img - s_geo)
        d[9] = min(d[9], 1.0 - d[9])  # s10 wraps at +-0.5 (the principal axis has no direction)
        worst = np.maximum(worst, d)
    assert np.all(worst <= tol), f"{name}: worst |ds| = {np.array2string(worst, precision=4)}"


# ---------------------------------------------------------------------------------------------- bad arguments


@pytest.mark.parametrize(
    "polys",
    [
        np.zeros((5, 3)),
        np.zeros((2, 2)),
        [np.zeros((4, 2)), np.zeros(4)],
        np.array([[0, 0], [1, np.nan], [2, 0]]),
    ],
    ids=["3cols", "2points", "second-bad", "nan"],
)
def test_bad_polygons_raise(polys):
    for call in (render_mask, image_contour):
        with pytest.raises(ValueError, match="^polygons_px"):
            call(polys, SIZE)


@pytest.mark.parametrize(
    "polys",
    [
        3.0,
        None,
        "abc",
        np.zeros((4, 2), complex),
        np.zeros((4, 2), bool),
        np.zeros((2, 4, 2), complex),
        [[0, 0], [1, "1"], [2, 0]],
        [np.zeros((4, 2)), np.zeros((4, 2), complex)],
    ],
    ids=["scalar", "None", "str", "complex", "bool", "complex-3d", "str-point", "second-complex"],
)
def test_non_real_polygons_raise_type_error(polys):
    for call in (render_mask, image_contour):
        with pytest.raises(TypeError, match="^polygons_px"):
            call(polys, SIZE)


@pytest.mark.parametrize(
    ("size", "error"),
    [
        ((0, 480), ValueError),
        ((640,), ValueError),
        ((640, -2), ValueError),
        ((640, 480, 3), ValueError),
        ((640.5, 480), TypeError),
        ((640.0, 480), TypeError),
        ((True, 480), TypeError),
        ("ab", TypeError),
        (None, TypeError),
    ],
)
def test_bad_image_size_raises(size, error):
    for call in (render_mask, image_contour):
        with pytest.raises(error, match="^image_size"):
            call(rect(10.0, 10.0), size)
    assert render_mask(rect(10.0, 10.0), (np.int64(64), np.int32(48))).shape == (48, 64)


def test_other_bad_arguments_raise():
    with pytest.raises(ValueError, match="mask"):
        extract_contour(np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(ValueError, match="^n must"):
        image_contour(rect(10.0, 10.0), SIZE, n=2)
    for bad in (300.0, True, "300", None):
        with pytest.raises(TypeError, match="^n must be an int"):
            image_contour(rect(10.0, 10.0), SIZE, n=bad)
        with pytest.raises(TypeError, match="^n must be an int"):
            geometric_contour(rect(10.0, 10.0), n=bad)
    with pytest.raises(TypeError, match="^polygon_px must be real numbers"):
        geometric_contour(rect(10.0, 10.0).astype(complex))
    with pytest.raises(ValueError, match="polygon_px"):
        geometric_contour(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="n must"):
        geometric_contour(rect(10.0, 10.0), n=1)
