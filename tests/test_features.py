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
    MOMENT_FLOOR,
    PHI_FLOORS,
    PHI_SCALE_POWERS,
    DegenerateContourError,
    contour_features,
    contour_moments,
    hu_invariants,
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
    for bad in (0.0, -1.0, 1.0, 1e-100, float("nan"), "small"):
        with pytest.raises(ValueError, match="moment_floor"):
            contour_features(c, moment_floor=bad)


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
    "size", [(0, 480), (640, -1), (640,), (640, 480, 3), "ab", None, (np.nan, 480), (np.inf, 1)]
)
def test_bad_image_size_raises(size):
    with pytest.raises(ValueError, match="image_size"):
        contour_features(GOOD, image_size=size)


@pytest.mark.parametrize("n", [2, 0, -5, 2.5, True, "300"])
def test_bad_n_raises(n):
    with pytest.raises(ValueError, match="n must"):
        resample_contour(GOOD, n=n)
