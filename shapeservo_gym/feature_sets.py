"""Feature sets: what the env observes of a contour (SPEC sections 5 and 6), behind one protocol and a registry.

A feature set (:class:`FeatureSet`) maps a closed (N, 2) pixel contour and the image size to a float64 vector of
fixed dimension ``dim``, with finite float32 bounds ``low`` / ``high`` (the env clips observations to them) and
the three task thresholds that only make sense in its own units: the success tolerance on ``||s - s_d||``, and
the goal sampler's ``max_noise_floor`` and ``min_feature_distance`` (:class:`~shapeservo_gym.tasks.GoalConfig`).
``ShapeServoEnv(features=name, feature_params={...})`` builds one through :func:`make_feature_set`; its
observation space, reward, default success tolerance and goal thresholds all follow it::

    >>> import gymnasium as gym
    >>> import shapeservo_gym
    >>> env = gym.make("ShapeServo/ElasticCable-v1", features="fourier", feature_params={"harmonics": 10})
    >>> env.observation_space["achieved_goal"].shape, env.unwrapped.success_tolerance
    ((41,), 0.015)
    >>> make_feature_set("points", {"n_points": 16}).dim
    32

Registered (:data:`FEATURE_SETS`):

==========================  =========  ==========================================================================
name                        dim        what
==========================  =========  ==========================================================================
``"moments"`` (default)     10         the paper's contour moments (Algorithm 1), :func:`~.features.contour_features`
``"moments_reflection"``    10         the same, s7 the signed, reflection-aware phi_7 feature
``"fourier"``               4 H + 1    normalised elliptic Fourier descriptors (H harmonics) + size + pose
``"points"``                2 n        the contour resampled to n points from a fixed start, in [-1, 1]
==========================  =========  ==========================================================================

Thresholds (measured by ``python scripts/calibrate_feature_sets.py``; its output, the command and the rule are
in ``docs/feature_sets.md``). The rule is the one behind the paper's set's values: ``success_tolerance`` is 4
times the largest per-object median noise floor at rest (image path, 32 sub-pixel shifts, the starts of seeds
0-9), rounded up to a multiple of 0.005; ``max_noise_floor = success_tolerance / 3`` and
``min_feature_distance = 8/3 success_tolerance`` (0.01 and 0.08 for 0.03). The paper's set measures 0.026 and
keeps 0.03; the reflection-aware variant measures 0.036 (its s7 is noisier near mirror symmetry) and keeps the
paper's values too, so that the two are compared on the same tasks at the same tolerance:

==========================  ===================  =================  ======================
name (default params)       success_tolerance    max_noise_floor    min_feature_distance
==========================  ===================  =================  ======================
``"moments"``               0.03                 0.01               0.08
``"moments_reflection"``    0.03                 0.01               0.08
``"fourier"`` (any H <= 32) 0.015                0.005              0.04
``"points"`` (n = 32)       0.05 sqrt(n / 32)    tolerance / 3      8/3 tolerance
==========================  ===================  =================  ======================

The points' floor is the norm over ``2 n`` components of a per-point jitter of about the same size, hence
``sqrt(n)`` (measured for n = 16, 32, 64). The goal distance rule keeps a start at least 8/3 tolerances from its
goal; the finer sets see the same goals as many more tolerances away (median start-to-goal distance over the
tolerance: moments 4, fourier 12, points 17), so their success is physically stricter.

Elliptic Fourier descriptors (``"fourier"``, Kuhl & Giardina 1982)
-------------------------------------------------------------------

The contour is read as the closed polyline ``p(t)``, ``t`` its arc length (``0 <= t < T``, ``T`` the perimeter),
and expanded as ``p(t) = (A0, C0) + sum_n [[a_n, b_n], [c_n, d_n]] (cos(2 pi n t / T), sin(2 pi n t / T))``;
for a polyline the coefficients are exact finite sums (:func:`elliptic_fourier_coefficients`, the same as
``pyefd.elliptic_fourier_descriptors(contour, order, normalize=False)``). Normalisation
(:func:`normalize_elliptic_fourier`):

* **direction**: the contour is first read in the canonical direction of :mod:`~shapeservo_gym.features`
  (signed area < 0 in (u, v), counter-clockwise on screen), so a reversed contour gives the same vector;
* **start point**: every harmonic is phase-shifted by ``n theta1``,
  ``theta1 = 0.5 atan2(2 (a1 b1 + c1 d1), a1^2 - b1^2 + c1^2 - d1^2)``, which moves the start to an end of the
  first-harmonic ellipse's major axis: independent of where the contour starts;
* **rotation**: rotated by ``-psi1``, ``psi1 = atan2(c1, a1)`` after the shift (the major axis' angle);
* **scale**: divided by ``E = sqrt(a1^2 + c1^2)``, the first ellipse's semi-major axis (px). Then ``a1 = 1``,
  ``b1 = c1 = 0`` and ``d1 = -(semi-minor / semi-major)`` for the canonical direction (``|d1| <= 1``);
* **the 180 degree ambiguity**: the other end of the major axis (``theta1 + pi``) is as valid and negates every
  even harmonic. The end is chosen so that ``c2 >= 0``: ``c2`` is the bend of an elongated object across its
  major axis (the C of a buckled cable), so the rule flips only where that bend changes side, where the even
  harmonics are small. Measured along pose-servo trajectories of the six objects (12 tuning tasks each, 2,600
  frames, 8 harmonics), ``c2 >= 0`` flipped 7 times by at most 0.08 in the features (``a2 >= 0``: 27 times,
  by up to 0.88).

The vector, ``4 H + 1`` components: ``d1``, then ``a_n, b_n, c_n, d_n`` for n = 2..H (all in [-1, 1] for any
contour whose first harmonic dominates; clipped to the bounds otherwise), then

* ``size = 2 E / W``: the normalisation removes scale, but a compressible object (the LinearSponge) changes
  size, and a task may ask for it; measured in the unit of the centroid (half image widths), so one pixel of
  growth weighs about as one pixel of translation. Bounds [0, 1] (an object up to the image width);
* ``u = (2 A0 - W) / W``, ``v = (2 C0 - H) / H``: the centroid of the curve (``(A0, C0)``, the mean of ``p(t)``
  over arc length), normalised like the paper's s8, s9;
* ``angle = psi1 / pi`` wrapped to [-0.5, 0.5): the first ellipse's major axis, an axis like the paper's s10
  (independent of the 180 degree choice; it wraps where the axis is vertical).

Invariances: the first ``4 H - 3`` components do not change under translation, rotation, scaling, start point
and direction (exactly, up to rounding, for a polyline whose vertices are moved rigidly or cyclically
renumbered); ``size`` scales with the contour, ``u``, ``v`` translate with it and ``angle`` turns with it.
Because ``t`` is the arc length, only a circle is a single harmonic: an ellipse traversed at constant speed
keeps its even harmonics exactly zero (central symmetry) but has odd ones (semi-axes 100 and 70 px: ``|a3| =
0.041``, first ellipse 95.5 x 72.9 px).

Contour points (``"points"``)
-----------------------------

The contour, read in the canonical direction, is resampled (:func:`~.features.resample_contour`) to ``n``
points at equal arc-length steps from a fixed start (:func:`contour_start_point`): the point of the contour at
the **phase of its first harmonic's major axis** (the start of the Fourier normalisation above), at the end of
that axis that points toward +u (image right; on a tie, up). The phase is an integral over the whole contour, so
the start does not depend on where the camera's contour starts and moves continuously as the object moves and
deforms (for the suite's elongated objects, lying roughly along u, it sits on the right end); it jumps only
when the major axis turns through vertical (the choice of end flips) or the first ellipse becomes a circle.
Measured along pose-servo paths of the six objects (12 tuning tasks each, 2,600 frames), it moved at most
3.3 px in a step, never more; "the rightmost crossing of the horizontal line through the centroid" jumped 9
times by up to 204 px (a buckled cable's arm leaving the line). Points are ``(2 u - W) / W``,
``(2 v - H) / H`` (like s8, s9), interleaved ``[u_0, v_0, u_1, v_1, ...]``, in [-1, 1] inside the image.
Translation moves every point by the same amount; nothing is rotation invariant (the points are the pose).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any, Protocol, runtime_checkable

import numpy as np

from shapeservo_gym.features import (
    MIN_PERIMETER,
    DegenerateContourError,
    _image_size,
    contour_features,
    resample_contour,
    validate_contour,
)
from shapeservo_gym.validation import check_choice, check_int, check_real

__all__ = [
    "DEFAULT_FEATURE_SET",
    "FEATURE_SETS",
    "ContourPointFeatures",
    "FeatureSet",
    "FourierFeatures",
    "MomentFeatures",
    "ReflectionMomentFeatures",
    "canonical_contour",
    "check_feature_set",
    "contour_start_point",
    "elliptic_fourier_coefficients",
    "make_feature_set",
    "normalize_elliptic_fourier",
    "register_feature_set",
]


@runtime_checkable
class FeatureSet(Protocol):
    """What the env needs of a feature set.

    Attributes:
        name: its registry name.
        params: its parameters (a dict, as given to :func:`make_feature_set`, defaults filled in).
        dim: the dimension of the feature vector, an int >= 1.
        low: (dim,) float32 lower bounds (finite; the env clips to them).
        high: (dim,) float32 upper bounds (finite, ``>= low``).
        labels: one short name per component.
        success_tolerance: default success tolerance on ``||s - s_d||`` (> 0).
        max_noise_floor: the goal sampler's bound on a goal's noise floor (> 0).
        min_feature_distance: the goal sampler's least start-to-goal distance (>= 0).
    """

    name: str
    params: dict[str, Any]
    dim: int
    low: np.ndarray
    high: np.ndarray
    labels: tuple[str, ...]
    success_tolerance: float
    max_noise_floor: float
    min_feature_distance: float

    def __call__(self, contour: np.ndarray, image_size: tuple[int, int]) -> np.ndarray:
        """The (dim,) float64 features of a closed (N, 2) pixel contour in an image of ``(W, H)`` px."""
        ...


class _Base:
    """Shared plumbing: parameters, bounds as read-only float32 arrays, equality by name and parameters."""

    name = ""

    def _finish(self, low: np.ndarray, high: np.ndarray, labels: tuple[str, ...]) -> None:
        self.low = np.asarray(low, dtype=np.float32)
        self.high = np.asarray(high, dtype=np.float32)
        self.low.flags.writeable = False
        self.high.flags.writeable = False
        self.dim = int(self.low.shape[0])
        self.labels = labels

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.params.items())
        return f"{type(self).__name__}({args})"

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and other.params == self.params  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash((type(self).__name__, tuple(sorted(self.params.items()))))


class MomentFeatures(_Base):
    """The paper's 10 contour-moment features (Algorithm 1): :func:`shapeservo_gym.features.contour_features`.

    Bounds: s1..s9 in [-1, 1], s10 in [-0.5, 0.5]. No parameters. Thresholds: success tolerance 0.03, goal
    noise floor 0.01, goal distance 0.08 (the values the env has always used; ``docs/feature_sets.md``).
    """

    name = "moments"
    _variant = "paper"
    success_tolerance = 0.03
    max_noise_floor = 0.01
    min_feature_distance = 0.08

    def __init__(self) -> None:
        self.params: dict[str, Any] = {}
        low = np.array([-1.0] * 9 + [-0.5])
        labels = tuple(f"s{i}" for i in range(1, 11))
        self._finish(low, -low, labels)

    def __call__(self, contour: np.ndarray, image_size: tuple[int, int] = (640, 480)) -> np.ndarray:
        """The (10,) features; raises like :func:`~shapeservo_gym.features.contour_features`."""
        return contour_features(contour, image_size=image_size, variant=self._variant)


class ReflectionMomentFeatures(MomentFeatures):
    """The paper's features with s7 the signed, reflection-aware phi_7 feature (``variant="reflection_aware"``).

    A shape and its mirror image about its principal axis differ (:func:`~shapeservo_gym.features.reflection_feature`).
    Same bounds and thresholds as ``"moments"`` (its measured noise floor is within them, ``docs/feature_sets.md``).
    """

    name = "moments_reflection"
    _variant = "reflection_aware"


def canonical_contour(contour: np.ndarray) -> np.ndarray:
    """``contour`` validated, as float64 (N, 2), read in the canonical direction (signed area < 0 in (u, v)).

    The direction rule of :mod:`shapeservo_gym.features`; a contour given the other way round is reversed
    (``c[::-1]``). Raises like :func:`~shapeservo_gym.features.validate_contour`.
    """
    c = validate_contour(contour)
    u, v = c[:, 0], c[:, 1]
    if float(u @ np.roll(v, -1) - np.roll(u, -1) @ v) > 0.0:
        return c[::-1].copy()
    return c


def _segments(c: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """Segments ``d_i = c_{i+1} - c_i`` of the closed polyline (zero-length ones dropped), their lengths, T."""
    d = np.roll(c, -1, axis=0) - c
    dt = np.hypot(d[:, 0], d[:, 1])
    total = float(dt.sum())
    if not total >= MIN_PERIMETER:
        raise DegenerateContourError(f"contour has perimeter {total:g} px < {MIN_PERIMETER:g} px: its points coincide")
    return d, dt, total


def curve_centroid(c: np.ndarray) -> np.ndarray:
    """The centroid of the closed polyline as a curve (uniform density along it), ``(A0, C0)`` px."""
    d, dt, total = _segments(c)
    mid = c + 0.5 * d
    return (dt @ mid) / total


def elliptic_fourier_coefficients(contour: np.ndarray, harmonics: int) -> np.ndarray:
    """Kuhl & Giardina's coefficients ``[a_n, b_n, c_n, d_n]``, n = 1..harmonics, of a closed contour, (H, 4) px.

    Exact for the polyline through the points (closed, the time ``t`` its arc length); the contour is taken as
    given (no change of direction), so this equals ``pyefd.elliptic_fourier_descriptors(contour, harmonics)``.

    Raises:
        TypeError: ``contour`` not real numbers, ``harmonics`` not an int.
        ValueError: a bad ``contour`` or ``harmonics < 1``; :class:`~shapeservo_gym.features.DegenerateContourError`
            for a zero perimeter.
    """
    harmonics = check_int(harmonics, "harmonics", low=1)
    c = validate_contour(contour)
    return _efd(c, harmonics)


def _efd(c: np.ndarray, harmonics: int) -> np.ndarray:
    d, dt, total = _segments(c)
    keep = dt > 0.0
    d, dt = d[keep], dt[keep]
    t = np.concatenate(([0.0], np.cumsum(dt)))
    n = np.arange(1, harmonics + 1, dtype=np.float64)
    phase = (2.0 * np.pi / total) * np.outer(n, t)  # (H, K + 1)
    dcos = np.diff(np.cos(phase), axis=1)
    dsin = np.diff(np.sin(phase), axis=1)
    rate = d / dt[:, None]  # (K, 2): dx/dt, dy/dt per segment
    k = (total / (2.0 * np.pi**2)) / (n * n)
    out = np.empty((harmonics, 4))
    out[:, 0] = k * (dcos @ rate[:, 0])
    out[:, 1] = k * (dsin @ rate[:, 0])
    out[:, 2] = k * (dcos @ rate[:, 1])
    out[:, 3] = k * (dsin @ rate[:, 1])
    return out


def normalize_elliptic_fourier(coeffs: np.ndarray) -> tuple[np.ndarray, float, float]:
    """Kuhl & Giardina's normalisation of (H, 4) coefficients: ``(normalised (H, 4), psi1 (rad), E (px))``.

    Start point (shift by ``n theta1``), rotation (by ``-psi1``), scale (``1 / E``) and the 180 degree choice
    ``c2 >= 0`` (module docstring). ``psi1`` is the angle of the first ellipse's major axis toward the chosen
    start, in (u, v) image coordinates; ``E`` its semi-major axis.

    Raises:
        DegenerateContourError: the first harmonic vanishes (``E <= 1e-9`` times the largest coefficient).
    """
    co = np.asarray(coeffs, dtype=np.float64)
    a1, b1, c1, d1 = co[0]
    theta = 0.5 * math.atan2(2.0 * (a1 * b1 + c1 * d1), a1 * a1 - b1 * b1 + c1 * c1 - d1 * d1)
    n = np.arange(1, co.shape[0] + 1)
    cs, sn = np.cos(n * theta), np.sin(n * theta)
    a, b, c, d = co.T
    a_s, b_s = a * cs + b * sn, b * cs - a * sn
    c_s, d_s = c * cs + d * sn, d * cs - c * sn
    psi = math.atan2(float(c_s[0]), float(a_s[0]))
    scale = math.hypot(float(a_s[0]), float(c_s[0]))
    if not scale > 1e-9 * float(np.abs(co).max()):  # a first harmonic of rounding noise (a circle traced twice)
        raise DegenerateContourError("contour has no first harmonic (E = 0): its Fourier descriptors are undefined")
    cp, sp = math.cos(psi) / scale, math.sin(psi) / scale
    out = np.empty_like(co)
    out[:, 0] = cp * a_s + sp * c_s
    out[:, 1] = cp * b_s + sp * d_s
    out[:, 2] = cp * c_s - sp * a_s
    out[:, 3] = cp * d_s - sp * b_s
    if out.shape[0] >= 2 and out[1, 2] < 0.0:  # the other end of the major axis: theta1 + pi, psi1 + pi
        out[1::2] = -out[1::2]
        psi = psi + math.pi if psi <= 0.0 else psi - math.pi
    return out, psi, scale


class FourierFeatures(_Base):
    """Normalised elliptic Fourier descriptors of the contour, plus its size and pose (module docstring).

    Components (``4 H + 1``): ``d1``, ``a_n, b_n, c_n, d_n`` (n = 2..H), ``size = 2 E / W``, centroid ``u``,
    ``v`` and ``angle`` (first-harmonic major axis / pi, in [-0.5, 0.5)).

    Args:
        harmonics: H, an int in [1, 64]; default 8 (33 components).
    """

    name = "fourier"
    _TOLERANCE = 0.015  #: measured for H = 4 to 32 (docs/feature_sets.md)

    def __init__(self, harmonics: int = 8) -> None:
        harmonics = check_int(harmonics, "harmonics", low=1, high=64)
        self.params = {"harmonics": harmonics}
        self.harmonics = harmonics
        self.success_tolerance = self._TOLERANCE
        self.max_noise_floor = self._TOLERANCE / 3.0
        self.min_feature_distance = self._TOLERANCE * 8.0 / 3.0
        shape = 4 * harmonics - 3
        low = np.concatenate((-np.ones(shape), [0.0, -1.0, -1.0, -0.5]))
        high = np.concatenate((np.ones(shape), [1.0, 1.0, 1.0, 0.5]))
        labels = ("d1", *(f"{x}{n}" for n in range(2, harmonics + 1) for x in "abcd"), "size", "u", "v", "angle")
        self._finish(low, high, labels)

    def __call__(self, contour: np.ndarray, image_size: tuple[int, int] = (640, 480)) -> np.ndarray:
        """The (4 H + 1,) features of a closed (N, 2) pixel contour.

        Raises:
            TypeError, ValueError: a bad ``contour`` or ``image_size``;
                :class:`~shapeservo_gym.features.DegenerateContourError` for a zero perimeter or first harmonic.
        """
        W, H = _image_size(image_size)
        c = canonical_contour(contour)
        norm, psi, scale = normalize_elliptic_fourier(_efd(c, self.harmonics))
        centre = curve_centroid(c)
        out = np.empty(self.dim)
        out[0] = norm[0, 3]
        out[1 : self.dim - 4] = norm[1:].ravel()
        out[-4] = 2.0 * scale / W
        out[-3] = (2.0 * centre[0] - W) / W
        out[-2] = (2.0 * centre[1] - H) / H
        out[-1] = (psi / math.pi + 0.5) % 1.0 - 0.5
        return out


def contour_start_point(contour: np.ndarray) -> tuple[int, np.ndarray]:
    """The fixed start of ``"points"``: ``(k, x)``, x (2,) px on the segment from ``contour[k]`` to ``contour[k+1]``.

    The point ``p(t*)`` of the closed polyline at the phase of its first harmonic's major axis (Kuhl &
    Giardina's start normalisation, module docstring): ``t* = T theta / (2 pi)`` with ``theta = theta1`` or
    ``theta1 + pi``, whichever puts the first ellipse's major-axis end toward +u (on a tie, toward -v). The
    contour is used as given (call :func:`canonical_contour` first for the canonical direction). Independent
    of the contour's start index; ill-defined only for a circular first ellipse (then ``theta1 = 0`` up to
    rounding noise).

    Raises:
        TypeError, ValueError: a bad ``contour``; :class:`~shapeservo_gym.features.DegenerateContourError`
            for a zero perimeter.
    """
    c = validate_contour(contour)
    d, dt, total = _segments(c)
    a1, b1, c1, d1 = _efd(c, 1)[0]
    theta = 0.5 * math.atan2(2.0 * (a1 * b1 + c1 * d1), a1 * a1 - b1 * b1 + c1 * c1 - d1 * d1)
    du = a1 * math.cos(theta) + b1 * math.sin(theta)
    dv = c1 * math.cos(theta) + d1 * math.sin(theta)
    if du < 0.0 or (du == 0.0 and dv > 0.0):
        theta += math.pi
    ts = ((theta / (2.0 * math.pi)) % 1.0) * total
    cum = np.cumsum(dt)  # cum[k]: arc length at the end of segment k
    k = min(int(np.searchsorted(cum, ts, side="right")), c.shape[0] - 1)
    before = float(cum[k] - dt[k])
    f = (ts - before) / dt[k] if dt[k] > 0.0 else 0.0
    return k, c[k] + min(max(f, 0.0), 1.0) * d[k]


class ContourPointFeatures(_Base):
    """The contour itself: ``n`` points at equal arc-length steps from a fixed start, normalised to [-1, 1].

    Components (``2 n``): ``u_0, v_0, u_1, v_1, ...`` with ``u = (2 u_px - W) / W``, ``v = (2 v_px - H) / H``;
    point 0 is :func:`contour_start_point` of the canonical-direction contour (module docstring).

    Args:
        n_points: n, an int in [3, 1024]; default 32 (64 components).
    """

    name = "points"
    _TOLERANCE_32 = 0.05  #: measured at n = 32; the floor of n points grows as sqrt(n) (docs/feature_sets.md)

    def __init__(self, n_points: int = 32) -> None:
        n_points = check_int(n_points, "n_points", low=3, high=1024)
        self.params = {"n_points": n_points}
        self.n_points = n_points
        self.success_tolerance = self._TOLERANCE_32 * math.sqrt(n_points / 32.0)
        self.max_noise_floor = self.success_tolerance / 3.0
        self.min_feature_distance = self.success_tolerance * 8.0 / 3.0
        labels = tuple(f"{x}{k}" for k in range(n_points) for x in "uv")
        self._finish(-np.ones(2 * n_points), np.ones(2 * n_points), labels)

    def __call__(self, contour: np.ndarray, image_size: tuple[int, int] = (640, 480)) -> np.ndarray:
        """The (2 n,) features of a closed (N, 2) pixel contour.

        Raises:
            TypeError, ValueError: a bad ``contour`` or ``image_size``;
                :class:`~shapeservo_gym.features.DegenerateContourError` for a zero perimeter.
        """
        W, H = _image_size(image_size)
        c = canonical_contour(contour)
        k, start = contour_start_point(c)
        path = np.concatenate((start[None, :], c[k + 1 :], c[: k + 1]))
        pts = resample_contour(path, self.n_points)
        out = np.empty((self.n_points, 2))
        out[:, 0] = (2.0 * pts[:, 0] - W) / W
        out[:, 1] = (2.0 * pts[:, 1] - H) / H
        return out.reshape(-1)


#: The default feature set's name (the paper's).
DEFAULT_FEATURE_SET = "moments"

#: Registry: name -> factory ``(**params) -> FeatureSet`` (a class, here), in registration order.
FEATURE_SETS: dict[str, Callable[..., FeatureSet]] = {
    "moments": MomentFeatures,
    "moments_reflection": ReflectionMomentFeatures,
    "fourier": FourierFeatures,
    "points": ContourPointFeatures,
}


def _param_names(factory: Callable[..., Any]) -> tuple[str, ...]:
    import inspect

    sig = inspect.signature(factory)
    return tuple(p.name for p in sig.parameters.values() if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD))


def check_feature_set(feature_set: Any, name: str = "feature set") -> Any:
    """Return ``feature_set`` if it has the :class:`FeatureSet` attributes with valid values.

    Raises:
        TypeError: an attribute is missing or of the wrong type.
        ValueError: bad bounds (shape, finiteness, order) or thresholds.
    """
    if not isinstance(feature_set, FeatureSet):
        raise TypeError(f"{name} must provide the FeatureSet protocol, got {type(feature_set).__name__}")
    dim = check_int(feature_set.dim, f"{name}.dim", low=1)
    for attr in ("low", "high"):
        arr = getattr(feature_set, attr)
        if not isinstance(arr, np.ndarray) or arr.dtype != np.float32:
            raise TypeError(f"{name}.{attr} must be a float32 array")
        if arr.shape != (dim,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}.{attr} must be finite with shape ({dim},), got shape {arr.shape}")
    if not np.all(feature_set.low <= feature_set.high):
        raise ValueError(f"{name}.low must be <= {name}.high")
    check_real(feature_set.success_tolerance, f"{name}.success_tolerance", low=0.0, low_open=True)
    check_real(feature_set.max_noise_floor, f"{name}.max_noise_floor", low=0.0, low_open=True)
    check_real(feature_set.min_feature_distance, f"{name}.min_feature_distance", low=0.0)
    return feature_set


def make_feature_set(features: str = DEFAULT_FEATURE_SET, params: Mapping[str, Any] | None = None) -> FeatureSet:
    """The feature set registered as ``features``, built with ``params`` (the env's ``feature_params``).

    Raises:
        TypeError: ``features`` not a str; ``params`` not a mapping or None; an unknown parameter (named, with
            the known ones) or a parameter of the wrong type.
        ValueError: ``features`` not registered (the message lists the known names and suggests the closest);
            a parameter with a bad value.
    """
    features = check_choice(features, "features", FEATURE_SETS)
    if params is None:
        params = {}
    if not isinstance(params, Mapping):
        raise TypeError(f"feature_params must be a dict or None, got {type(params).__name__} {params!r}")
    factory = FEATURE_SETS[features]
    known = _param_names(factory)
    unknown = sorted(str(k) for k in params if k not in known)
    if unknown:
        hint = f"known: {', '.join(known)}" if known else "it takes none"
        raise TypeError(f"feature_params: unknown parameter(s) {', '.join(unknown)} for features={features!r} ({hint})")
    return check_feature_set(factory(**params), f"features={features!r}")


def register_feature_set(name: str, factory: Callable[..., FeatureSet], *, overwrite: bool = False) -> None:
    """Register ``factory(**params) -> FeatureSet`` as ``name`` (``ShapeServoEnv(features=name)``).

    Raises:
        TypeError: ``name`` not a str, ``factory`` not callable.
        ValueError: ``name`` empty or already registered (unless ``overwrite``).
    """
    if not isinstance(name, str):
        raise TypeError(f"name must be a str, got {type(name).__name__} {name!r}")
    if not name:
        raise ValueError("name must not be empty")
    if not callable(factory):
        raise TypeError(f"factory must be callable, got {type(factory).__name__}")
    if name in FEATURE_SETS and not overwrite:
        raise ValueError(f"name {name!r} is already a registered feature set; pass overwrite=True to replace it")
    FEATURE_SETS[name] = factory
