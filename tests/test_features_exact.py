"""Contour features on shapes whose moments are known in closed form, and the edges of each definition.

Written for the mutation run (docs/testing.md): each test pins a value of :func:`contour_features` (or of a
helper it documents) to a number derived by hand from the formulas in the docstring of
:mod:`shapeservo_gym.features`.
"""

import math

import numpy as np
import pytest

from shapeservo_gym import features as feat


def regular_polygon(n, r, centre=(320.0, 240.0), phase=0.0):
    t = phase - 2.0 * np.pi * np.arange(n) / n  # clockwise in (u, v): the canonical direction
    return np.column_stack((centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)))


@pytest.mark.parametrize("floor", [1e-6, 1e-3])
def test_custom_moment_floor_closed_form_on_a_symmetric_shape(floor):
    # a regular 64-gon: phi_2 .. phi_7 vanish by symmetry, so sbar_k = |q_k log(floor) + p_k log(h00)|, k >= 2
    c = regular_polygon(64, 50.0)
    m = feat.contour_moments(c)
    phi1 = m.eta20 + m.eta02
    sbar = [abs(math.log(phi1))] + [
        abs(q * math.log(floor) + p * math.log(m.h00))
        for q, p in zip(feat.PHI_FLOOR_ORDERS[1:], feat.PHI_SCALE_POWERS[1:], strict=True)
    ]
    mean, span = sum(sbar) / 7.0, max(sbar) - min(sbar)
    s = feat.contour_features(c, moment_floor=floor)
    np.testing.assert_allclose(s[:7], [(x - mean) / span for x in sbar], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(s[7:9], [0.0, 0.0], atol=1e-9)  # centred in the 640 x 480 image


@pytest.mark.parametrize("scale", [1.0, 0.04])  # twice the signed area 0.5 and 0.0008 px^2: any sign counts
def test_direction_is_canonical_for_a_tiny_shape(scale):
    # an asymmetric quadrilateral; eq2 attaches each point's arriving segment, so reading it the other way
    # round changes the features unless the contour is first put in the canonical direction
    c = scale * np.array([[0.0, 0.0], [1.0, 0.0], [0.25, 0.5], [0.0, 0.75]]) + 100.0
    np.testing.assert_allclose(feat.contour_features(c[::-1]), feat.contour_features(c), rtol=1e-9, atol=1e-12)


def test_normalisation_of_eq62_for_a_small_span(monkeypatch):
    # sbar_k = |log phi_k| (a perimeter of 1 px): values spanning 0.6 are normalised, not zeroed
    square = np.array([[0.0, 0.0], [0.25, 0.0], [0.25, 0.25], [0.0, 0.25]]) + 100.0
    phi = tuple(math.exp(-(3.0 + 0.1 * k)) for k in range(7))  # sbar = 3.0, 3.1, ..., 3.6
    monkeypatch.setattr(feat, "hu_invariants", lambda *eta: phi)
    s = feat.contour_features(square)
    sbar = np.array([3.0 + 0.1 * k for k in range(7)])
    np.testing.assert_allclose(s[:7], (sbar - sbar.mean()) / 0.6, rtol=1e-9)


def test_resample_default_is_300_points():
    assert feat.resample_contour(regular_polygon(7, 30.0)).shape == (300, 2)
