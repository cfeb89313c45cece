"""Contour-moment features: closed forms, invariances, degenerate inputs, argument checks.

Every test runs under ``np.errstate(all="raise")``: no hidden overflow, division by zero or invalid value.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

import shapeservo_gym.features as features_module
from shapeservo_gym.features import (
    FEATURE_VARIANTS,
    MOMENT_FLOOR,
    PHI_FLOORS,
    PHI_SCALE_POWERS,
    REFLECTION_LOG_SPAN,
    REFLECTION_SCALE,
    DegenerateContourError,
    contour_features,
    contour_moments,
    hu_invariants,
    mirror_contour,
    reflection_feature,
    resample_contour,
)
from shapeservo_gym.vision import geometric_contour

W, H = 640, 480


@pytest.fixture(autouse=True)
def _raise_on_floating_point_errors():
    with np.errstate(all="raise"):
        yield


def rotate(p: np.ndarray, angle: float, about: np.ndarray | None = None) -> np.ndarray:
    """Rotate (u, v) points by ``angle`` (rad, from +u towards +v) about ``about`` (default: the origin)."""
    about = np.zeros(2) if about is None else about
    c, s = math.cos(angle), math.sin(angle)
    return (p - about) @ np.array([[c, s], [-s, c]]) + about


def circle(r: float, n: int, centre=(300.0, 200.0)) -> np.ndarray:
    t = np.arange(n) * (2 * np.pi / n)
    return np.stack([centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)], axis=1)


def rectangle_outline(a: float, b: float, step: float, centre=(320.0, 240.0)) -> np.ndarray:
    """Points every ``step`` px along the outline of an a (along u) x b rectangle, corners included."""
    na, nb = round(a / step), round(b / step)
    ta = np.arange(na) / na * a - a / 2
    tb = np.arange(nb) / nb * b - b / 2
    edges = [
        np.stack([ta, np.full(na, -b / 2)], 1),
        np.stack([np.full(nb, a / 2), tb], 1),
        np.stack([-ta, np.full(na, b / 2)], 1),
        np.stack([np.full(nb, -a / 2), -tb], 1),
    ]
    return np.concatenate(edges) + np.asarray(centre)


def polygon_area(p: np.ndarray) -> float:
    u, v = p[:, 0], p[:, 1]
    return 0.5 * float(u @ np.roll(v, -1) - v @ np.roll(u, -1))


# An asymmetric, non-convex polygon (px): no symmetry, so every phi_k is well away from zero.
ASYMMETRIC = np.array(
    [[250, 200], [390, 185], [420, 230], [360, 260], [330, 240], [300, 300], [260, 290], [275, 245]], float
)


def reference_features(c: np.ndarray, image_size=(W, H)) -> np.ndarray:
    """Algorithm 1 written out literally in raw pixel units (no rescaling), for the canonical direction."""
    if polygon_area(c) > 0:  # canonical direction: signed area < 0 in (u, v)
        c = np.concatenate([c[:1], c[:0:-1]])
    u, v = c[:, 0], c[:, 1]
    dm = np.linalg.norm(c - np.roll(c, 1, axis=0), axis=1)
    h00, h10, h01 = dm.sum(), (u * dm).sum(), (v * dm).sum()
    ub, vb = h10 / h00, h01 / h00

    def eta(i, j):
        return float(((u - ub) ** i * (v - vb) ** j * dm).sum())

    phi = hu_invariants(eta(2, 0), eta(1, 1), eta(0, 2), eta(3, 0), eta(2, 1), eta(1, 2), eta(0, 3))
    floors = [f0 * h00**p for f0, p in zip(PHI_FLOORS, PHI_SCALE_POWERS, strict=True)]
    sbar = np.array([abs(math.log(max(abs(f), floor))) for f, floor in zip(phi, floors, strict=True)])
    s = np.empty(10)
    s[:7] = (sbar - sbar.mean()) / (sbar.max() - sbar.min())
    s[7] = (2 * ub - image_size[0]) / image_size[0]
    s[8] = (2 * vb - image_size[1]) / image_size[1]
    s[9] = 0.5 * math.atan2(2 * eta(1, 1), eta(2, 0) - eta(0, 2)) / math.pi
    return s


# ---------------------------------------------------------------------------------------------- closed forms


def test_circle_moments_closed_form():
    # N = 4000 points on a circle: chords differ from arcs by a relative (pi/N)^2/6 = 1e-7.
    r = 50.0
    m = contour_moments(circle(r, 4000))
    assert m.h00 == pytest.approx(2 * np.pi * r, rel=1e-6)
    assert (m.ub, m.vb) == pytest.approx((300.0, 200.0), abs=1e-9)
    assert m.eta20 == pytest.approx(np.pi * r**3, rel=1e-6)
    assert m.eta02 == pytest.approx(np.pi * r**3, rel=1e-6)
    assert abs(m.eta11) < 1e-9 * r**3
    for e3 in (m.eta30, m.eta21, m.eta12, m.eta03):
        assert abs(e3) < 1e-9 * r**4


def test_rectangle_moments_closed_form():
    # Outline of an a x b rectangle. Horizontal edges: 2 * int x^2 dx = a^3/6; vertical edges: 2 b (a/2)^2.
    # Uniform samples every 0.05 px: the end corrections cancel around the closed loop, error O(step^2).
    a, b = 120.0, 40.0
    m = contour_moments(rectangle_outline(a, b, 0.05))
    assert m.h00 == pytest.approx(2 * (a + b), rel=1e-9)
    assert (m.ub, m.vb) == pytest.approx((320.0, 240.0), abs=1e-9)
    assert m.eta20 == pytest.approx(a**3 / 6 + a**2 * b / 2, rel=1e-6)
    assert m.eta02 == pytest.approx(b**3 / 6 + b**2 * a / 2, rel=1e-6)
    assert abs(m.eta11) < 1e-9 * a**3
    for e3 in (m.eta30, m.eta21, m.eta12, m.eta03):
        assert abs(e3) < 1e-9 * a**4


def test_features_match_literal_algorithm():
    # The implementation rescales moments by the perimeter; the literal raw-pixel formulas must agree.
    for c in (geometric_contour(ASYMMETRIC), ASYMMETRIC, geometric_contour(ASYMMETRIC)[::-1]):
        np.testing.assert_allclose(contour_features(c), reference_features(c), rtol=1e-9, atol=1e-12)


def test_floored_logs_of_a_thin_rectangle_take_the_absolute_value():
    # A 200 x 30 px rectangle (perimeter 460 px): phi_3..phi_7 vanish and hit the floors, whose logs in
    # pixel units are negative for phi_3, phi_4 (log(1e-24) + 8 log 460 = -6.2) and phi_5, phi_7
    # (log(1e-48) + 16 log 460 = -12.4), while phi_1, phi_2 and phi_6's floor (+12.2) give positive logs.
    # So sbar_k = |log max(|phi_k|, floor_k)| really needs the outer abs
    # (the asymmetric shapes above have only positive logs; dropping it moves s1..s7 here by 0.33).
    c = rectangle_outline(200.0, 30.0, 1.0)
    m = contour_moments(c)
    assert m.h00 == pytest.approx(460.0, rel=1e-12)
    phi = hu_invariants(*m[3:])
    logs = np.array(
        [math.log(max(abs(f), f0 * m.h00**p)) for f, f0, p in zip(phi, PHI_FLOORS, PHI_SCALE_POWERS, strict=True)]
    )
    assert np.all(logs[[2, 3, 4, 6]] < -6.0) and np.all(logs[[0, 1, 5]] > 12.0)  # the case the test is about
    sbar = np.abs(logs)
    expected = (sbar - sbar.mean()) / (sbar.max() - sbar.min())
    s = contour_features(c)
    np.testing.assert_allclose(s[:7], expected, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(s, reference_features(c), rtol=1e-9, atol=1e-12)
    signed = (logs - logs.mean()) / (logs.max() - logs.min())  # what the log without its abs would give
    assert np.abs(s[:7] - signed).max() > 0.3


def test_hu_invariants_match_opencv():
    # cv2.HuMoments applies Hu's standard formulas to the nu's it is given.
    names = ("nu20", "nu11", "nu02", "nu30", "nu21", "nu12", "nu03")
    eta = dict(zip(names, (3.0, -1.2, 2.1, 0.7, -0.3, 0.45, 1.1), strict=True))
    moments = {k: 0.0 for k in ("m00", "m10", "m01", "m20", "m11", "m02", "m30", "m21", "m12", "m03")}
    moments.update({k.replace("nu", "mu"): 0.0 for k in eta}, **eta)
    expected = cv2.HuMoments(moments).ravel()
    np.testing.assert_allclose(hu_invariants(*eta.values()), expected, rtol=1e-12)


def test_phi7_is_standard_and_rotation_invariant():
    # The paper's printed phi_7 (with (e12 - e30)^2) would change under this rotation; Hu's does not.
    c = geometric_contour(ASYMMETRIC)
    phi = np.array(hu_invariants(*contour_moments(c)[3:]))
    for angle in (0.3, 1.0, 2.5):
        rotated = rotate(c, angle, about=np.array([320.0, 240.0]))
        np.testing.assert_allclose(hu_invariants(*contour_moments(rotated)[3:]), phi, rtol=1e-9)
    e20, e11, e02, e30, e21, e12, e03 = contour_moments(c)[3:]
    a, b = e12 + e30, e21 + e03
    paper_phi7 = (3 * e21 - e03) * a * ((e12 - e30) ** 2 - 3 * b**2) - (e30 - 3 * e12) * b * (3 * a**2 - b**2)
    assert abs(paper_phi7 - phi[6]) > 1e-3 * abs(phi[6])


def test_normalisation_ranges():
    s = contour_features(geometric_contour(ASYMMETRIC))
    assert s.dtype == np.float64 and s.shape == (10,)
    assert abs(s[:7].mean()) < 1e-12
    assert s[:7].max() - s[:7].min() == pytest.approx(1.0, rel=1e-12)
    assert np.all(np.abs(s[:9]) <= 1.0) and abs(s[9]) <= 0.5


def test_equal_sbar_gives_zero_s1_to_s7(monkeypatch):
    # With a perimeter of exactly 1 px, sbar_k = |log|phi_k||; equal phi's make max == min: s1..s7 are 0.
    square = np.array([[0.0, 0.0], [0.25, 0.0], [0.25, 0.25], [0.0, 0.25]]) + 100.0
    monkeypatch.setattr(features_module, "hu_invariants", lambda *eta: (1e-3,) * 7)
    s = contour_features(square)
    assert np.array_equal(s[:7], np.zeros(7))
    assert np.all(np.isfinite(s))


# ---------------------------------------------------------------------------------------------- invariances


@pytest.fixture(scope="module")
def base_contour() -> np.ndarray:
    return geometric_contour(ASYMMETRIC)


def test_s1_to_s7_invariant_under_translation_and_rotation(base_contour):
    s = contour_features(base_contour)
    for shift in ((-120.0, 35.5), (7.25, -80.0)):
        np.testing.assert_allclose(contour_features(base_contour + shift)[:7], s[:7], rtol=1e-9, atol=1e-12)
    for angle in np.linspace(-np.pi, np.pi, 13):
        moved = geometric_contour(rotate(ASYMMETRIC, angle, about=np.array([330.0, 245.0])))
        np.testing.assert_allclose(contour_features(moved)[:7], s[:7], rtol=1e-9, atol=1e-12)


def test_invariant_under_start_index_and_direction(base_contour):
    s = contour_features(base_contour)
    variants = [np.roll(base_contour, k, axis=0) for k in (1, 17, 150, 299)]
    variants += [base_contour[::-1], np.roll(base_contour[::-1], 40, axis=0)]
    for c in variants:
        np.testing.assert_allclose(contour_features(c), s, rtol=1e-9, atol=1e-12)
    # Also on a coarse, unevenly spaced contour, where eq2's dm_k depends on the direction read.
    np.testing.assert_allclose(contour_features(ASYMMETRIC[::-1]), contour_features(ASYMMETRIC), rtol=1e-9)


def test_s8_s9_follow_the_centroid(base_contour):
    s = contour_features(base_contour)
    du, dv = 31.5, -12.25
    moved = contour_features(base_contour + (du, dv))
    assert moved[7] - s[7] == pytest.approx(2 * du / W, abs=1e-12)
    assert moved[8] - s[8] == pytest.approx(2 * dv / H, abs=1e-12)
    m = contour_moments(base_contour)
    assert s[7] == pytest.approx((2 * m.ub - W) / W) and s[8] == pytest.approx((2 * m.vb - H) / H)
    # image_size only rescales s8, s9.
    other = contour_features(base_contour, image_size=(1920, 1080))
    assert other[7] == pytest.approx((2 * m.ub - 1920) / 1920)
    assert other[8] == pytest.approx((2 * m.vb - 1080) / 1080)
    np.testing.assert_array_equal(other[[0, 1, 2, 3, 4, 5, 6, 9]], s[[0, 1, 2, 3, 4, 5, 6, 9]])


def test_s10_tracks_rotation_through_45_degrees():
    # A trapezoid elongated along u: principal angle alpha0 ~ 0 (not exactly: the resampled points are not
    # exactly mirror-symmetric). Rotating it by theta (from +u towards +v) gives s10 = (alpha0 + theta) / pi,
    # continuous through +-45 deg, where eta20 - eta02 changes sign (a plain arctan of the ratio jumps there).
    c0 = geometric_contour(np.array([[-100.0, -20.0], [100.0, -20.0], [60.0, 20.0], [-60.0, 20.0]]))
    centre = np.array([320.0, 240.0])
    alpha0 = contour_features(c0 + centre)[9] * np.pi
    assert abs(alpha0) < 0.01
    angles = np.deg2rad(np.arange(-88.0, 88.5, 1.0))
    s10 = np.array([contour_features(rotate(c0, a) + centre)[9] for a in angles])
    np.testing.assert_allclose(s10 * np.pi, alpha0 + angles, atol=1e-9)
    assert np.all(np.abs(np.diff(s10) - 1.0 / 180.0) < 1e-9)
    # The inherent wrap is at +-90 deg: the principal axis has no direction.
    wrapped = contour_features(rotate(c0, np.deg2rad(91.0)) + centre)[9]
    assert wrapped * np.pi == pytest.approx(alpha0 + np.deg2rad(91.0) - np.pi, abs=1e-9)


# ---------------------------------------------------------------------------------------------- degenerate


def test_coincident_points_raise_degenerate_error():
    same = np.full((10, 2), 123.4)
    for call in (contour_features, contour_moments, resample_contour):
        with pytest.raises(DegenerateContourError, match="perimeter"):
            call(same)
    assert issubclass(DegenerateContourError, ValueError)


@pytest.mark.parametrize(
    "contour",
    [
        circle(40.0, 300),
        rectangle_outline(80.0, 80.0, 1.0),  # square: phi_2 .. phi_7 = 0
        rectangle_outline(200.0, 30.0, 1.0),  # rectangle: phi_3 .. phi_7 = 0
        np.array([[100.0, 100.0], [200.0, 100.0], [150.0, 100.0]]),  # collinear (zero area)
        np.array([[100.0, 100.0], [100.0, 100.0], [100.5, 100.0]]),  # tiny, with a repeated point
    ],
    ids=["circle", "square", "rectangle", "collinear", "tiny"],
)
def test_symmetric_and_degenerate_shapes_give_finite_features(contour):
    s = contour_features(contour)
    assert np.all(np.isfinite(s))
    assert np.all(np.abs(s[:9]) <= 1.0)


def test_exactly_symmetric_shapes_hit_the_floor_deterministically():
    # phi_2..phi_7 of a rotated square are rounding noise; the floors swallow it, so s1..s7 do not depend on
    # the rotation (the log of rounding noise would jitter by tens). Small squares have the largest noise.
    for half in (2.0, 40.0):
        square = np.array([[-half, -half], [half, -half], [half, half], [-half, half]])
        ref = contour_features(geometric_contour(square + 300.0))[:7]
        for angle in np.linspace(0.1, 3.0, 7):
            c = geometric_contour(rotate(square, angle) + (600.3, 411.7))
            m = contour_moments(c)
            phi = hu_invariants(*m[3:])
            for f, f0, p in zip(phi[1:], PHI_FLOORS[1:], PHI_SCALE_POWERS[1:], strict=True):
                assert abs(f) < 1e-3 * f0 * m.h00**p
            np.testing.assert_allclose(contour_features(c)[:7], ref, rtol=1e-9)


def test_floors_and_moment_floor_argument():
    assert PHI_FLOORS == (MOMENT_FLOOR**2,) * 4 + (MOMENT_FLOOR**4, MOMENT_FLOOR**2, MOMENT_FLOOR**4)
    c = rectangle_outline(200.0, 30.0, 1.0)
    a = contour_features(c)
    b = contour_features(c, moment_floor=1e-6)
    assert np.all(np.isfinite(b)) and not np.allclose(a[:7], b[:7])
    np.testing.assert_array_equal(a[7:], b[7:])
    for bad in (0.0, -1.0, 1.0, 1e-100, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="^moment_floor"):
            contour_features(c, moment_floor=bad)
    for bad in ("small", True, None, 1e-6j):
        with pytest.raises(TypeError, match="^moment_floor"):
            contour_features(c, moment_floor=bad)
    np.testing.assert_array_equal(
        contour_features(c, moment_floor=np.float32(1e-6)), contour_features(c, moment_floor=float(np.float32(1e-6)))
    )


# ---------------------------------------------------------------------------------------------- resampling


def test_resample_fixed_step_and_start():
    square = np.array([[10.0, 10.0], [20.0, 10.0], [20.0, 20.0], [10.0, 20.0]])
    r = resample_contour(square, n=8)
    expected = [[10, 10], [15, 10], [20, 10], [20, 15], [20, 20], [15, 20], [10, 20], [10, 15]]
    np.testing.assert_allclose(r, expected, atol=1e-12)
    assert r.shape == (8, 2) and r.dtype == np.float64
    assert np.array_equal(resample_contour(ASYMMETRIC, 300)[0], ASYMMETRIC[0])
    # Equal steps along a polygon whose perimeter is a multiple of the step.
    steps = np.linalg.norm(np.diff(resample_contour(square, 40), axis=0), axis=1)
    np.testing.assert_allclose(steps, 1.0, atol=1e-12)


def test_resample_keeps_the_outline():
    # Every resampled point lies on the input polyline; repeated input points are harmless.
    c = np.repeat(ASYMMETRIC, 2, axis=0)
    r = resample_contour(c, 500)
    a, b = ASYMMETRIC, np.roll(ASYMMETRIC, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("pkd,kd->pk", r[:, None] - a, ab) / np.einsum("kd,kd->k", ab, ab), 0, 1)
    dist = np.linalg.norm(r[:, None] - (a + t[..., None] * ab), axis=2).min(axis=1)
    assert dist.max() < 1e-9
    assert polygon_area(r) == pytest.approx(polygon_area(ASYMMETRIC), rel=0.01)


# ---------------------------------------------------------------------------------------------- bad arguments

GOOD = geometric_contour(ASYMMETRIC)


@pytest.mark.parametrize(
    "contour",
    [
        np.zeros(10),
        np.zeros((10, 3)),
        np.zeros((2, 2)),
        np.zeros((0, 2)),
        np.array([[0.0, 0.0], [1.0, np.nan], [2.0, 0.0]]),
        np.array([[0.0, 0.0], [1.0, np.inf], [2.0, 0.0]]),
        np.array([[0.0, 0.0], [1e12, 0.0], [2.0, 0.0]]),
    ],
    ids=["1d", "3cols", "2points", "empty", "nan", "inf", "huge"],
)
def test_bad_contour_raises(contour):
    for call in (contour_features, resample_contour, contour_moments):
        with pytest.raises(ValueError, match="contour"):
            call(contour)


@pytest.mark.parametrize(
    ("size", "error"),
    [
        ((0, 480), ValueError),
        ((640, -1), ValueError),
        ((640,), ValueError),
        ((640, 480, 3), ValueError),
        ((np.nan, 480), ValueError),
        ((np.inf, 1), ValueError),
        ("ab", TypeError),
        (None, TypeError),
        ((True, 480), TypeError),
        ((640, "480"), TypeError),
        ((640, 480j), TypeError),
    ],
)
def test_bad_image_size_raises(size, error):
    with pytest.raises(error, match="^image_size"):
        contour_features(GOOD, image_size=size)


def test_image_size_accepts_numpy_numbers():
    ref = contour_features(GOOD)
    np.testing.assert_array_equal(contour_features(GOOD, image_size=np.array([640, 480])), ref)
    np.testing.assert_array_equal(contour_features(GOOD, image_size=(640.0, np.float32(480))), ref)


@pytest.mark.parametrize(
    ("n", "error"),
    [
        (2, ValueError),
        (0, ValueError),
        (-5, ValueError),
        (2.5, TypeError),
        (3.0, TypeError),
        (True, TypeError),
        ("300", TypeError),
        (None, TypeError),
    ],
)
def test_bad_n_raises(n, error):
    with pytest.raises(error, match="^n must"):
        resample_contour(GOOD, n=n)


def test_n_accepts_numpy_integers():
    np.testing.assert_array_equal(resample_contour(GOOD, n=np.int64(50)), resample_contour(GOOD, n=50))


@pytest.mark.parametrize(
    "contour",
    [np.zeros((5, 2), np.complex128), np.zeros((5, 2), bool), np.full((5, 2), "1"), [[0, 0], [1, 0], [1]], None],
    ids=["complex", "bool", "str", "ragged", "None"],
)
def test_non_real_contour_raises_type_error(contour):
    for call in (contour_features, resample_contour, contour_moments, mirror_contour):
        with pytest.raises(TypeError, match="^contour must be"):
            call(contour)


# ---------------------------------------------------------------------------------------------- reflection-aware


def equilateral_polygon(angles, edge: float, sub: int, start=(320.0, 240.0)) -> np.ndarray:
    """Convex polygon with unit edge directions ``angles`` (sorted), each edge split into ``sub`` equal chords."""
    a = np.sort(np.mod(np.asarray(angles, dtype=float), 2 * np.pi))
    steps = np.repeat(np.stack([np.cos(a), np.sin(a)], axis=1) * (edge / sub), sub, axis=0)
    return np.asarray(start) + np.concatenate([np.zeros((1, 2)), np.cumsum(steps, axis=0)[:-1]])


def closing_angles(angles: np.ndarray) -> np.ndarray:
    """``angles`` plus the two unit edges that close the polygon (the sum of all unit vectors is 0)."""
    s = np.array([np.cos(angles).sum(), np.sin(angles).sum()])
    r = float(np.linalg.norm(s))
    assert r <= 2.0
    base, half = math.atan2(-s[1], -s[0]), math.acos(r / 2.0)
    return np.concatenate([angles, [base + half, base - half]])


# All chords equal (72 x 5 px) and no symmetry: eq2 weighs a point and its mirror image alike, so the mirror is
# exact up to rounding (unequal chords make it exact to O(chord / perimeter) only, see mirror_contour).
EQUAL_CHORDS = equilateral_polygon(closing_angles(np.array([0.1, 0.9, 1.6, 2.9, 3.4, 4.4, 5.5])), 40.0, 8)
# Equal chords and mirror-symmetric about the vertical through its centroid: edge directions a and pi - a.
_A3 = -math.asin(math.sin(0.3) + math.sin(0.5))
SYMMETRIC = equilateral_polygon([0.3, 0.5, _A3, math.pi - 0.3, math.pi - 0.5, math.pi - _A3], 60.0, 10)


def s7_reflection(c: np.ndarray) -> float:
    return float(contour_features(c, variant="reflection_aware")[6])


def test_variants_registry_and_default_unchanged(base_contour):
    assert FEATURE_VARIANTS == ("paper", "reflection_aware")
    for c in (base_contour, ASYMMETRIC, circle(40.0, 300), rectangle_outline(200.0, 30.0, 1.0)):
        default = contour_features(c)
        np.testing.assert_array_equal(contour_features(c, variant="paper"), default)
        np.testing.assert_array_equal(contour_features(c, (640, 480), variant="paper"), default)
    for bad in ("Paper", "reflection", ""):
        with pytest.raises(ValueError, match="^variant.*paper.*reflection_aware"):
            contour_features(base_contour, variant=bad)
    for bad in (None, 1, True, ["paper"]):
        with pytest.raises(TypeError, match="^variant.*paper.*reflection_aware"):
            contour_features(base_contour, variant=bad)


@pytest.mark.parametrize(
    "contour",
    [geometric_contour(ASYMMETRIC), ASYMMETRIC, EQUAL_CHORDS, circle(40.0, 300), rectangle_outline(80.0, 20.0, 1.0)],
    ids=["asymmetric", "coarse", "equal-chords", "circle", "rectangle"],
)
def test_reflection_variant_equals_paper_except_s7(contour):
    paper = contour_features(contour)
    refl = contour_features(contour, variant="reflection_aware")
    others = [0, 1, 2, 3, 4, 5, 7, 8, 9]
    np.testing.assert_array_equal(refl[others], paper[others])  # bit for bit, normalisation of eq62 included
    assert np.all(np.isfinite(refl)) and abs(refl[6]) < 1.0


def test_reflection_s7_closed_form(base_contour):
    # s7 = tanh(asinh(x / c) / A), x = phi_7 / phi_1^(16/3), from the raw pixel moments (no rescaling).
    for c in (base_contour, ASYMMETRIC, EQUAL_CHORDS, base_contour * 3.0):
        m = contour_moments(c)
        phi = hu_invariants(*m[3:])
        x = phi[6] / phi[0] ** (16.0 / 3.0)
        expected = math.tanh(math.asinh(x / REFLECTION_SCALE) / REFLECTION_LOG_SPAN)
        assert s7_reflection(c) == pytest.approx(expected, rel=1e-9, abs=1e-15)
        assert reflection_feature(phi[0], phi[6]) == pytest.approx(expected, rel=1e-12, abs=1e-15)


def test_reflection_feature_function():
    assert reflection_feature(1.0, 0.0) == 0.0
    assert reflection_feature(0.0, 1.0) == 0.0 and reflection_feature(-1.0, 1.0) == 0.0
    for phi1, phi7 in ((0.02, 3e-15), (1.0, 1e-3), (5e4, 2e60)):
        v = reflection_feature(phi1, phi7)
        assert 0.0 < v < 1.0
        assert reflection_feature(phi1, -phi7) == -v  # odd
        # scale invariant: phi_1 ~ L^3, phi_7 ~ L^16 (raw arc-length-weighted moments)
        assert reflection_feature(phi1 * 7.0**3, phi7 * 7.0**16) == pytest.approx(v, rel=1e-12)
    # Linear through 0, slope 1 / (REFLECTION_SCALE * REFLECTION_LOG_SPAN); bounded, no overflow.
    tiny = 1e-3 * REFLECTION_SCALE
    assert reflection_feature(1.0, tiny) == pytest.approx(tiny / (REFLECTION_SCALE * REFLECTION_LOG_SPAN), rel=1e-6)
    assert 0.5 < reflection_feature(1e-300, 1e300) < 1.0
    # Monotone in phi_7.
    values = [reflection_feature(1.0, x) for x in np.geomspace(1e-16, 1.0, 50)]
    assert np.all(np.diff(values) > 0.0)


def test_mirror_flips_s7_and_keeps_the_paper_features():
    # Exact for equal chords.
    c = EQUAL_CHORDS
    m = mirror_contour(c)
    assert s7_reflection(c) == pytest.approx(-s7_reflection(m), rel=1e-9)
    assert abs(s7_reflection(c)) > 0.05  # the pair differs by more than the 0.03 success tolerance
    np.testing.assert_allclose(contour_features(m), contour_features(c), rtol=1e-9, atol=1e-12)
    phi, phi_m = hu_invariants(*contour_moments(c)[3:]), hu_invariants(*contour_moments(m)[3:])
    np.testing.assert_allclose(phi_m[:6], phi[:6], rtol=1e-9)
    assert phi_m[6] == pytest.approx(-phi[6], rel=1e-9)
    # Nearly, on a resampled contour (chords shorter across the corners).
    c = geometric_contour(ASYMMETRIC)
    s = contour_features(c, variant="reflection_aware")
    sm = contour_features(mirror_contour(c), variant="reflection_aware")
    assert np.sign(s[6]) == -np.sign(sm[6]) and abs(s[6] + sm[6]) < 1e-3 * abs(s[6])
    assert np.linalg.norm(contour_features(mirror_contour(c)) - contour_features(c)) < 1e-3  # the blind spot
    assert np.linalg.norm(sm - s) > 0.1


def test_mirror_contour_properties():
    for c, tol in ((EQUAL_CHORDS, 1e-9), (geometric_contour(ASYMMETRIC), 0.05)):
        m = mirror_contour(c)
        assert m.shape == c.shape and m.dtype == np.float64
        np.testing.assert_allclose(mirror_contour(m), c, atol=tol)  # an involution, point for point
        assert np.sign(polygon_area(m)) == np.sign(polygon_area(c))  # same rotational sense
        a, b = contour_moments(c), contour_moments(m)
        assert (b.ub, b.vb) == pytest.approx((a.ub, a.vb), abs=max(tol, 1e-9))
        assert b.h00 == pytest.approx(a.h00, rel=1e-12)
        assert contour_features(m)[9] == pytest.approx(contour_features(c)[9], abs=max(tol, 1e-9))
        # m[0] is the image of c[0]; m[k] that of c[-k]: mirrored distances to the centroid are kept.
        centre = np.array([a.ub, a.vb])
        np.testing.assert_allclose(
            np.linalg.norm(m - centre, axis=1),
            np.linalg.norm(np.roll(c[::-1], 1, axis=0) - centre, axis=1),
            atol=tol,
        )
    # Reflecting a shape that is mirror-symmetric about its principal axis gives the same point set.
    m = mirror_contour(SYMMETRIC)
    d = np.linalg.norm(m[:, None] - SYMMETRIC[None], axis=2).min(axis=1)
    assert d.max() < 1e-9
    with pytest.raises(ValueError, match="contour"):
        mirror_contour(np.zeros((2, 2)))
    with pytest.raises(DegenerateContourError):
        mirror_contour(np.full((5, 2), 3.0))


def test_reflection_s7_invariances():
    c = EQUAL_CHORDS
    s7 = s7_reflection(c)
    centre = np.array([320.0, 240.0])
    for k in (0.25, 3.7):  # scale about a point
        assert s7_reflection((c - centre) * k + centre) == pytest.approx(s7, rel=1e-9)
    for shift in ((-120.0, 35.5), (7.25, -80.0)):
        assert s7_reflection(c + shift) == pytest.approx(s7, rel=1e-9)
    for angle in np.linspace(-np.pi, np.pi, 9):
        assert s7_reflection(rotate(c, angle, about=centre)) == pytest.approx(s7, rel=1e-9)
    # Start index and traversal direction: phi_7's sign (and value) do not depend on them.
    phi7 = hu_invariants(*contour_moments(c)[3:])[6]
    for v in (np.roll(c, 5, axis=0), c[::-1], np.roll(c[::-1], 40, axis=0)):
        assert hu_invariants(*contour_moments(v)[3:])[6] == pytest.approx(phi7, rel=1e-9)
        assert s7_reflection(v) == pytest.approx(s7, rel=1e-9)
    # Also on a coarse, unevenly spaced contour (eq2's dm_k is read in the canonical direction).
    assert s7_reflection(ASYMMETRIC[::-1]) == pytest.approx(s7_reflection(ASYMMETRIC), rel=1e-9)
    assert s7_reflection(np.roll(ASYMMETRIC, 3, axis=0)) == pytest.approx(s7_reflection(ASYMMETRIC), rel=1e-9)


@pytest.mark.parametrize(
    "contour",
    [SYMMETRIC, circle(40.0, 300), rectangle_outline(200.0, 30.0, 1.0)],
    ids=["mirror-symmetric", "circle", "rectangle"],
)
def test_symmetric_shapes_give_zero_s7(contour):
    s = contour_features(contour, variant="reflection_aware")
    assert np.all(np.isfinite(s)) and abs(s[6]) < 1e-9  # rounding noise of phi_7, linear through 0
    # An out-and-back line on v = 0: phi_7 is exactly 0, and so is s7.
    line = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0], [10.0, 0.0]])
    assert contour_features(line, variant="reflection_aware")[6] == 0.0


def test_reflection_s7_is_continuous_through_zero():
    # Bend the mirror-symmetric polygon by eps (px at 100 px from its middle): phi_7 changes sign at eps = 0.
    vc = SYMMETRIC[:, 1].mean()
    bend = (SYMMETRIC[:, 1] - vc) ** 2 / 100.0
    eps = np.linspace(-2e-3, 2e-3, 201)
    bent = [SYMMETRIC + e * bend[:, None] * [1.0, 0.0] for e in eps]
    s7 = np.array([s7_reflection(c) for c in bent])
    assert np.sign(s7[0]) == -np.sign(s7[-1]) != 0.0
    assert np.max(np.abs(np.diff(s7))) < 5e-4  # no jump anywhere, 0 included
    assert np.max(np.abs(s7)) < 0.02
    # sign(phi_7) * |paper s7| would jump at eps = 0 by far more than the tolerance.
    near = (bent[99], bent[101])  # eps = -2e-5, +2e-5
    signs = [np.sign(hu_invariants(*contour_moments(c)[3:])[6]) for c in near]
    assert signs[0] == -signs[1]
    assert min(abs(contour_features(c)[6]) for c in near) > 0.05
    assert max(abs(s7_reflection(c)) for c in near) < 1e-3
