"""Contour -> 10-D contour-moment feature vector (paper Sect. III, Algorithm 1, eq2-eq65); pure NumPy.

All lengths are pixels (u right, v down). The input is a closed contour ``c_k = (u_k, v_k)``, k = 1..N, with
``c_0 = c_N`` (the first point's predecessor is the last point):

* ``dm_k = ||c_k - c_{k-1}||`` (px); ``h_ij = sum_k u_k^i v_k^j dm_k`` (eq2, px^(i+j+1));
  centroid ``ub = h10 / h00``, ``vb = h01 / h00`` (px); ``h00`` is the perimeter.
* ``eta_ij = sum_k (u_k - ub)^i (v_k - vb)^j dm_k`` (eq3, px^(i+j+1)), raw (not scale-normalised).
* ``phi_1..phi_7`` (eq6): Hu's invariants of the eta's, with Hu's *standard* ``phi_7`` (the paper prints
  ``(e12 - e30)^2`` in its first bracket, which breaks rotation invariance)::

      phi1 = e20 + e02                                   phi2 = (e20 - e02)^2 + 4 e11^2
      phi3 = (e30 - 3 e12)^2 + (3 e21 - e03)^2           phi4 = (e30 + e12)^2 + (e21 + e03)^2
      phi5 = (e30 - 3 e12)(e30 + e12)[(e30 + e12)^2 - 3 (e21 + e03)^2]
           + (3 e21 - e03)(e21 + e03)[3 (e30 + e12)^2 - (e21 + e03)^2]
      phi6 = (e20 - e02)[(e30 + e12)^2 - (e21 + e03)^2] + 4 e11 (e30 + e12)(e21 + e03)
      phi7 = (3 e21 - e03)(e30 + e12)[(e30 + e12)^2 - 3 (e21 + e03)^2]
           - (e30 - 3 e12)(e21 + e03)[3 (e30 + e12)^2 - (e21 + e03)^2]

  ``phi_k`` scales as ``length^p_k`` with ``p = (3, 6, 8, 8, 16, 11, 16)`` (:data:`PHI_SCALE_POWERS`).
* ``sbar_k = |log max(|phi_k|, PHI_FLOORS[k] * h00^p_k)|``, k = 1..7 (eq44 with a floor, see below);
  ``sbar_8 = ub``, ``sbar_9 = vb`` (eq63, px); ``sbar_10 = 0.5 atan2(2 eta11, eta20 - eta02)`` (eq61, rad).
* ``s_i = (sbar_i - mean(sbar_1..7)) / (max(sbar_1..7) - min(sbar_1..7))``, i = 1..7 (eq62; all zeros when the
  seven are equal); ``s_8 = (2 ub - W) / W``, ``s_9 = (2 vb - H) / H`` (eq66); ``s_10 = sbar_10 / pi`` (eq65).
  So ``s1..s9`` lie in [-1, 1] (s8, s9 for a centroid inside the image) and ``s10`` in [-0.5, 0.5].

Decisions (SPEC section 5 leaves them open):

* **Floor.** Moments are computed in dimensionless form (coordinates centred and divided by the perimeter
  ``h00``), so ``phi_k = phi'_k * h00^p_k`` and ``log|phi_k| = log|phi'_k| + p_k log h00`` never overflows.
  A symmetric shape makes some invariants vanish (circle, square: phi_2..phi_7; rectangle: phi_3..phi_7;
  mirror symmetry: phi_7) through factors such as ``e30 - 3 e12`` or ``e20 - e02``; phi_k is a product of
  ``q_k = (2, 2, 2, 2, 4, 2, 4)`` such factors (:data:`PHI_FLOOR_ORDERS`). The floor on ``|phi'_k|`` is
  ``PHI_FLOORS[k] = MOMENT_FLOOR^q_k`` with :data:`MOMENT_FLOOR` = 1e-12, i.e. a dimensionless factor below
  1e-12 counts as zero. Measured, an exactly symmetric outline of 3 px or more anywhere in a 640 x 480 image
  leaves rounding noise of at most 2e-15 in those factors (``|phi'_3| < 3e-30``, ``|phi'_5| < 7e-60``),
  while moving one corner of a 1000 px outline by 0.01 px already gives 2e-8 (a buckled cable: 1e-3). So
  exactly symmetric shapes give deterministic, finite features (not the log of rounding noise, or
  ``-inf``), and no asymmetry that a camera could resolve is floored.
* **Direction.** eq2 attaches to ``c_k`` the segment arriving at it, which depends on the traversal
  direction. The contour is read in the canonical direction, counter-clockwise on screen and in the world
  (signed area ``0.5 sum (u_k v_{k+1} - u_{k+1} v_k) < 0`` in (u, v)); a contour given the other way round is
  read backwards. eq2 stays literal and ``s`` is independent of start index and traversal direction.
* **Degenerate contours.** A contour whose perimeter is below :data:`MIN_PERIMETER` (all points coincide)
  raises :class:`DegenerateContourError` (a ``ValueError``); nothing ever returns NaN or inf.
  Collinear contours (a one-pixel-wide line, traversed out and back) have a positive perimeter and finite
  features.
* **Accuracy of the image path.** Features built on Hu invariants that vanish by symmetry are
  ill-conditioned, because the image path takes the log of pixel noise where the exact path hits the
  floor; asymmetric shapes agree with the exact outline to a few thousandths (``docs/design_notes.md``).

Reflection-aware variant (``contour_features(..., variant="reflection_aware")``, SPEC section 5, issue 11)
------------------------------------------------------------------------------------------------------------

The paper's ``s`` cannot tell a shape from its mirror image about its principal axis through the centroid
(:func:`mirror_contour`): phi_1..phi_6 are even under a reflection, phi_7 is odd (it is
``Im(c30 conj(c21)^3)`` with ``c30 = (e30 - 3 e12) + i (3 e21 - e03)``, ``c21 = (e30 + e12) + i (e21 + e03)``,
and a reflection conjugates both), ``|log|phi_7||`` drops its sign, and the centroid and the principal angle
are those of the mirror too. The variant keeps the paper's ``s1..s6`` and ``s8..s10`` **bit for bit** (the
mean, max and min of eq62 still run over all seven ``sbar_k``, ``sbar_7`` included: they are the paper's
numbers, computed unchanged) and replaces only ``s7`` by a signed, scale-invariant, smooth function of
phi_7::

    x  = phi_7 / phi_1^(16/3)                                 (scale invariant: phi_7 ~ L^16, phi_1 ~ L^3)
    s7 = tanh( asinh(x / REFLECTION_SCALE) / REFLECTION_LOG_SPAN )      REFLECTION_SCALE = 1e-10,
                                                                         REFLECTION_LOG_SPAN = 40

* **Scale.** ``eta_pq = sum (u - ub)^p (v - vb)^q dm`` scales as ``L^(p+q+1)`` (the arc-length weight
  ``dm`` is a length), so phi_1 ~ L^3 and phi_7 (quartic in the third-order eta's) ~ L^16:
  ``phi_7 / phi_1^(16/3)`` is dimensionless. It is bounded: ``|phi_7| <= |c30| |c21|^3 <= (r phi_1)^4``
  with ``r`` the largest distance of a point from the centroid, and a closed curve has ``r^3 <~ 4 phi_1``,
  so ``|x| <~ 6`` (random polygons: ``|x| < 0.02``; this suite's goals: ``5e-10 < |x| < 6e-4``).
* **Continuity and sign.** ``s7`` is an odd, analytic function of ``x``: it passes through 0 smoothly when
  phi_7 changes sign (``s7 ~ x / (REFLECTION_SCALE * REFLECTION_LOG_SPAN)`` for ``|x| << 1e-10``), where
  ``sign(phi_7) |log|phi_7||`` would jump. A shape and its mirror give ``s7`` of opposite sign and equal
  magnitude; a mirror-symmetric shape (phi_7 = 0) gives 0. ``|s7| < 1`` for any input (the tanh).
* **The constants.** ``x`` is quartic in the third-order moments, so over this suite's goals it spans six
  decades and its noise under sub-pixel shifts of the image is *relative* (``std(log|x|)`` 0.03-0.5).
  ``asinh`` is logarithmic above ``REFLECTION_SCALE`` (``s7 ~ sign(x) log(2|x| / 1e-10) / 40``), which
  makes that noise uniform: ``std(s7) ~ std(log|x|) / 40``, within 1.5 x the paper's own sensitivity
  ``std(log|phi_7|) / span`` (span = max - min of ``sbar_1..7``, 48-62 on this suite's goals). A smaller
  ``REFLECTION_LOG_SPAN`` widens the gap to the mirror (``~ 2 asinh(|x| / 1e-10) / 40``) and the noise
  alike; 40 keeps every measured goal's mirror beyond 0.1 and the noise floor below a third of 0.03.
  ``REFLECTION_SCALE = 1e-10`` is the image-path noise of ``x`` for an exactly mirror-symmetric object at
  rest (std 1e-10 for the straight cable): below it, ``x`` is noise and ``s7`` is linear. Near a
  mirror-symmetric configuration ``x`` is quartic in the asymmetry ``eps`` (``s7 ~ 4 log eps / 40``), so
  ``s7`` is continuous there but steep (a large, finite gain for a Jacobian-based law). How far a goal
  and its mirror end up apart, and the variant's noise floor, are measured in ``docs/design_notes.md``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from shapeservo_gym.validation import check_choice, check_int, check_real, real_array

__all__ = [
    "FEATURE_VARIANTS",
    "MIN_PERIMETER",
    "MOMENT_FLOOR",
    "PHI_FLOORS",
    "PHI_FLOOR_ORDERS",
    "PHI_SCALE_POWERS",
    "REFLECTION_LOG_SPAN",
    "REFLECTION_SCALE",
    "ContourMoments",
    "DegenerateContourError",
    "contour_features",
    "contour_moments",
    "hu_invariants",
    "mirror_contour",
    "reflection_feature",
    "resample_contour",
    "validate_contour",
]

#: A dimensionless symmetry-breaking moment factor below this counts as zero (see module docstring).
MOMENT_FLOOR: float = 1e-12
#: Number of factors that vanish by symmetry in phi_1..phi_7.
PHI_FLOOR_ORDERS: tuple[int, ...] = (2, 2, 2, 2, 4, 2, 4)
#: Floors on the dimensionless ``|phi'_k| = |phi_k| / h00^p_k`` before the log: ``MOMENT_FLOOR^q_k``.
PHI_FLOORS: tuple[float, ...] = tuple(MOMENT_FLOOR**q for q in PHI_FLOOR_ORDERS)
#: ``phi_k`` scales as ``length^p_k``: eta_ij ~ length^(i+j+1), so phi1 ~ L^3, phi2 ~ L^6, phi3,4 ~ L^8, ...
PHI_SCALE_POWERS: tuple[int, ...] = (3, 6, 8, 8, 16, 11, 16)
#: Contours with a perimeter below this (px) are degenerate (all points coincide).
MIN_PERIMETER: float = 1e-6
#: Largest accepted |coordinate| (px); keeps raw moments far from overflow.
MAX_COORDINATE: float = 1e9

#: Feature variants of :func:`contour_features`: the paper's 10 features, or with s7 the signed phi_7 feature.
FEATURE_VARIANTS: tuple[str, ...] = ("paper", "reflection_aware")
#: ``x = phi_7 / phi_1^(16/3)`` below this is treated linearly by the reflection-aware s7 (module docstring).
REFLECTION_SCALE: float = 1e-10
#: Units of ``asinh(x / REFLECTION_SCALE)`` (natural log) per unit of the reflection-aware s7 (module docstring).
REFLECTION_LOG_SPAN: float = 40.0

_LOG_FLOORS = tuple(math.log(f) for f in PHI_FLOORS)
_LOG_REFLECTION_SCALE = math.log(REFLECTION_SCALE)


class DegenerateContourError(ValueError):
    """A contour with (numerically) zero perimeter: its points all coincide, so it has no shape."""


class ContourMoments(NamedTuple):
    """Raw contour moments in pixel units (eq2, eq3); direction-canonical (see module docstring)."""

    h00: float  #: perimeter (px)
    ub: float  #: centroid u = h10 / h00 (px)
    vb: float  #: centroid v = h01 / h00 (px)
    eta20: float  #: px^3
    eta11: float  #: px^3
    eta02: float  #: px^3
    eta30: float  #: px^4
    eta21: float  #: px^4
    eta12: float  #: px^4
    eta03: float  #: px^4


def validate_contour(contour: object, name: str = "contour") -> np.ndarray:
    """Return ``contour`` as an (N, 2) float64 array of pixel points.

    Raises:
        TypeError: (naming ``name``) ``contour`` does not hold real numbers.
        ValueError: (naming ``name``) unless N >= 3 and every coordinate is finite with
            ``|value| <= MAX_COORDINATE``.
    """
    c = real_array(contour, name, finite=False)  # one reduction below checks finiteness and the bound
    if c.ndim != 2 or c.shape[1] != 2:
        raise ValueError(f"{name} must be an (N, 2) array of (u, v) points, got shape {c.shape}")
    if c.shape[0] < 3:
        raise ValueError(f"{name} must have at least 3 points, got {c.shape[0]}")
    # One reduction checks both: NaN compares False, inf exceeds the bound.
    if not np.abs(c).max() <= MAX_COORDINATE:
        raise ValueError(f"{name} must have finite coordinates with |value| <= {MAX_COORDINATE:g} px")
    return c


def _scaled_moments(c: np.ndarray) -> tuple[float, float, float, list[float]]:
    """Return ``(h00, ub, vb, eta')``, ``eta'_ij = eta_ij / h00^(i+j+1)`` in the order of ContourMoments."""
    u = c[:, 0]
    v = c[:, 1]
    d = np.empty_like(c)
    np.subtract(c[1:], c[:-1], out=d[1:])
    np.subtract(c[0], c[-1], out=d[0])
    du = d[:, 0]
    dv = d[:, 1]
    dm = np.hypot(du, dv)
    h00 = float(dm.sum())
    if not h00 >= MIN_PERIMETER:
        raise DegenerateContourError(f"contour has perimeter {h00:g} px < {MIN_PERIMETER:g} px: its points coincide")
    # Twice the signed area, 2A = sum (u_k dv_k - v_k du_k) (shoelace with d_k = c_k - c_{k-1}).
    # Canonical direction has A < 0; otherwise read backwards: c_k's arriving segment is then c_{k+1} - c_k.
    if float(u @ dv - v @ du) > 0.0:
        dm = np.concatenate((dm[1:], dm[:1]))
    w = dm / h00
    ub = float(u @ w)
    vb = float(v @ w)
    x = (u - ub) / h00
    y = (v - vb) / h00
    m = np.empty((7, c.shape[0]))
    np.multiply(x, x, out=m[0])
    np.multiply(x, y, out=m[1])
    np.multiply(y, y, out=m[2])
    np.multiply(m[0], x, out=m[3])
    np.multiply(m[0], y, out=m[4])
    np.multiply(m[2], x, out=m[5])
    np.multiply(m[2], y, out=m[6])
    return h00, ub, vb, (m @ w).tolist()


def contour_moments(contour: np.ndarray) -> ContourMoments:
    """Raw perimeter, centroid and central moments (eq2, eq3) of a closed contour, in pixel units.

    Raises:
        TypeError: ``contour`` does not hold real numbers.
        ValueError: a bad ``contour`` (see :func:`validate_contour`); :class:`DegenerateContourError` for a
            zero perimeter.
    """
    c = validate_contour(contour)
    h00, ub, vb, eta = _scaled_moments(c)
    e2 = h00**3
    e3 = h00**4
    return ContourMoments(
        h00, ub, vb, eta[0] * e2, eta[1] * e2, eta[2] * e2, eta[3] * e3, eta[4] * e3, eta[5] * e3, eta[6] * e3
    )


def hu_invariants(
    eta20: float, eta11: float, eta02: float, eta30: float, eta21: float, eta12: float, eta03: float
) -> tuple[float, float, float, float, float, float, float]:
    """Hu's seven invariants ``phi_1..phi_7`` (eq6, standard ``phi_7``) of the given central moments."""
    a = eta30 + eta12
    b = eta21 + eta03
    p = eta30 - 3.0 * eta12
    q = 3.0 * eta21 - eta03
    a2 = a * a
    b2 = b * b
    dd = eta20 - eta02
    return (
        eta20 + eta02,
        dd * dd + 4.0 * eta11 * eta11,
        p * p + q * q,
        a2 + b2,
        p * a * (a2 - 3.0 * b2) + q * b * (3.0 * a2 - b2),
        dd * (a2 - b2) + 4.0 * eta11 * a * b,
        q * a * (a2 - 3.0 * b2) - p * b * (3.0 * a2 - b2),
    )


def _image_size(image_size: object) -> tuple[float, float]:
    try:
        W, H = image_size  # type: ignore[misc]
    except TypeError:  # not iterable
        raise TypeError(
            f"image_size must be a pair (W, H) of numbers > 0 (px), got {type(image_size).__name__} {image_size!r}"
        ) from None
    except ValueError:  # not two of them
        raise ValueError(f"image_size must be a pair (W, H) of numbers > 0 (px), got {image_size!r}") from None
    return (
        check_real(W, "image_size W", low=0.0, low_open=True),
        check_real(H, "image_size H", low=0.0, low_open=True),
    )


def reflection_feature(phi1: float, phi7: float) -> float:
    """Reflection-aware ``s7 = tanh(asinh(x / REFLECTION_SCALE) / REFLECTION_LOG_SPAN)``, ``x = phi7 / phi1^(16/3)``.

    ``phi1``, ``phi7``: Hu's phi_1 and phi_7 (eq6) of one contour, in any one length unit (``x`` is scale
    invariant). Odd and smooth in ``phi7``, in (-1, 1); 0 for ``phi7 == 0`` and, deterministically, for a
    non-positive ``phi1`` (no contour has one). Computed through logs, so it never overflows. See the module
    docstring for the formula, the constants and why.
    """
    if phi7 == 0.0 or not phi1 > 0.0:
        return 0.0
    # log(|x| / REFLECTION_SCALE); capped far above any contour's (|x| < 10) so that exp cannot overflow.
    log_ratio = math.log(abs(phi7)) - (16.0 / 3.0) * math.log(phi1) - _LOG_REFLECTION_SCALE
    magnitude = math.tanh(math.asinh(math.exp(min(log_ratio, 700.0))) / REFLECTION_LOG_SPAN)
    return math.copysign(magnitude, phi7)


def contour_features(
    contour: np.ndarray,
    image_size: tuple[int, int] = (640, 480),
    *,
    moment_floor: float = MOMENT_FLOOR,
    variant: str = "paper",
) -> np.ndarray:
    """The paper's 10-D shape feature vector ``s`` (Algorithm 1) of a closed (N, 2) pixel contour.

    ``image_size = (W, H)`` (px) normalises the centroid (eq66); ``moment_floor`` sets the floors
    ``moment_floor^q_k`` on the dimensionless ``|phi_k| / h00^p_k`` (default :data:`MOMENT_FLOOR`). Returns
    a float64 array of shape (10,), see the module docstring for the formulas. Independent of the contour's
    start index and direction. ``variant`` (one of :data:`FEATURE_VARIANTS`): ``"paper"`` (default) the
    paper's features; ``"reflection_aware"`` the same vector with ``s7`` replaced by
    :func:`reflection_feature` of its phi_1 and phi_7 (signed, so a shape and its mirror image differ;
    ``s1..s6`` and ``s8..s10`` stay bit-identical to ``"paper"``, see the module docstring).

    Raises:
        TypeError: (naming it) an argument of the wrong type: ``contour`` not real numbers, ``image_size``
            not a pair of real numbers, ``moment_floor`` not a real number, ``variant`` not a str.
        ValueError: (naming it) an argument with a bad value; :class:`DegenerateContourError` (a
            ``ValueError``) for a zero perimeter.
    """
    variant = check_choice(variant, "variant", FEATURE_VARIANTS)
    W, H = _image_size(image_size)
    if moment_floor is not MOMENT_FLOOR:  # the default skips the check
        moment_floor = check_real(moment_floor, "moment_floor", low=1e-70, high=1.0, high_open=True)
    if moment_floor == MOMENT_FLOOR:
        floors, log_floors = PHI_FLOORS, _LOG_FLOORS
    else:
        floors = tuple(moment_floor**q for q in PHI_FLOOR_ORDERS)
        log_floors = tuple(math.log(f) for f in floors)
    c = validate_contour(contour)
    h00, ub, vb, eta = _scaled_moments(c)
    phi = hu_invariants(*eta)
    log_h00 = math.log(h00)
    sbar = [
        abs((math.log(abs(f)) if abs(f) > floor else log_floor) + p * log_h00)
        for f, floor, log_floor, p in zip(phi, floors, log_floors, PHI_SCALE_POWERS, strict=True)
    ]
    lo = min(sbar)
    span = max(sbar) - lo
    out = np.empty(10)
    if span > 0.0:
        mean = math.fsum(sbar) / 7.0
        out[:7] = [(s - mean) / span for s in sbar]
    else:
        out[:7] = 0.0
    out[7] = (2.0 * ub - W) / W
    out[8] = (2.0 * vb - H) / H
    # eta' = eta / h00^3 for second order: same angle as the raw moments.
    out[9] = 0.5 * math.atan2(2.0 * eta[1], eta[0] - eta[2]) / math.pi
    if variant == "reflection_aware":
        # phi' = phi / h00^p (dimensionless moments): x = phi_7' / phi_1'^(16/3) = phi_7 / phi_1^(16/3).
        out[6] = reflection_feature(phi[0], phi[6])
    return out


def mirror_contour(contour: np.ndarray) -> np.ndarray:
    """Reflect a closed (N, 2) pixel contour about its principal axis through its centroid.

    The centroid ``(ub, vb)`` and the principal angle ``theta = 0.5 atan2(2 eta11, eta20 - eta02)`` are
    those of :func:`contour_features` (eq2, eq3, eq61: arc-length weighted, canonical direction); each point
    ``p`` goes to ``c + M (p - c)`` with ``M = [[cos 2theta, sin 2theta], [sin 2theta, -cos 2theta]]``, the
    reflection across the line through ``c`` at angle ``theta``. The result starts at the image of
    ``contour[0]`` and runs through the others in reverse index order (``m[k]`` is the image of
    ``contour[-k]``), so it keeps the input's rotational sense (sign of the signed area).

    A reflection flips the sign of phi_7 and keeps phi_1..phi_6, the centroid and the principal axis, so the
    paper's 10 features of the mirror equal those of ``contour`` and ``mirror_contour(mirror_contour(c))``
    is ``c`` point for point: exactly (up to rounding) when all chords ``||c_k - c_{k-1}||`` are equal.
    Otherwise only nearly: eq2 weighs each point by the chord arriving at it (canonical direction), and in
    the mirror that is the image of the chord departing from it. On the env's goal contours (300 points at
    equal arc-length steps, the longest chord 1.6-2.2 x the shortest) the paper's
    features of the mirror differ by at most 2e-3 per component and the double mirror moves points by at
    most 0.1 px. When the principal axis is undefined (``eta11 = 0`` and
    ``eta20 = eta02``, e.g. a circle) ``theta = 0``: the reflection across the horizontal line through the
    centroid. Raises like :func:`contour_moments`.
    """
    c = validate_contour(contour)
    _, ub, vb, eta = _scaled_moments(c)
    theta2 = math.atan2(2.0 * eta[1], eta[0] - eta[2])
    cos2, sin2 = math.cos(theta2), math.sin(theta2)
    centre = np.array([ub, vb])
    reflected = (c - centre) @ np.array([[cos2, sin2], [sin2, -cos2]]) + centre
    return np.concatenate((reflected[:1], reflected[:0:-1]))


def resample_contour(contour: np.ndarray, n: int = 300) -> np.ndarray:
    """Resample a closed contour to ``n`` points at a fixed arc-length step ``perimeter / n`` (px).

    Point k lies at arc length ``k * perimeter / n`` from the input's first point along the closed polyline
    ``c_0 .. c_{N-1} c_0`` (linear interpolation), so the output starts at ``contour[0]`` and keeps its
    direction. Repeated points (zero-length segments) are allowed.

    Raises:
        TypeError: ``contour`` does not hold real numbers, or ``n`` is not an int.
        ValueError: a bad ``contour`` (see :func:`validate_contour`) or ``n < 3``;
            :class:`DegenerateContourError` for a zero perimeter.
    """
    n = check_int(n, "n", low=3)
    c = validate_contour(contour)
    closed = np.concatenate((c, c[:1]))
    d = closed[1:] - closed[:-1]
    cum = np.empty(closed.shape[0])
    cum[0] = 0.0
    np.cumsum(np.hypot(d[:, 0], d[:, 1]), out=cum[1:])
    total = float(cum[-1])
    if not total >= MIN_PERIMETER:
        raise DegenerateContourError(f"contour has perimeter {total:g} px < {MIN_PERIMETER:g} px: its points coincide")
    s = np.arange(n) * (total / n)
    out = np.empty((n, 2))
    # A zero-length segment (cum[i] == cum[i + 1]) joins two equal points, so either side is right.
    out[:, 0] = np.interp(s, cum, closed[:, 0])
    out[:, 1] = np.interp(s, cum, closed[:, 1])
    return out
