"""Episode metrics of the paper (Sect. VI-B, VI-C) and contour distance; pure NumPy.

Errors are sampled once per control step: ``errors[k] = ||e1_k|| = ||s_k - s_d||`` at time ``k dt``
(``k = 0`` is the reset observation). Functions accept either those norms (shape (T,)) or the error
vectors themselves (shape (T, p)), whose row norms are taken.

=================  ==============================================================================
``T_max``          steps until ``||e1|| <= tolerance`` (success), else the episode length
``t_d``            decay time: first ``k dt`` with ``||e1_k|| <= 0.1 ||e1_0||`` (None if never)
``t_s``            settling time: from ``t_d`` until ``||e1|| <= 0.01`` (None if never)
``IAE``            ``sum_k ||e1_k|| dt``, the rectangle rule for eq43
``T1``             ``||s_k - s_hat_k||`` with ``s_hat_{k+1} = s_hat_k + J_k u_k dt``, ``s_hat_0 = s_0``
``||e2||``         ``||(s_{k+1} - s_k)/dt - J_k u_k||``, one-step prediction error of ``J_k``
=================  ==============================================================================

Success words (SPEC section 7), one definition each, used by the env, the harness and the reports:

=====================  ==========================================================================
``within_tolerance``   the predicate ``||e1|| <= tolerance`` (the env's ``info["is_success"]``)
``reached``            inside the tolerance at some step (``k = 0`` included)
``held``               inside at the last step *and* on at least ``fraction`` (90%) of the steps of
                       the last ``window`` (2 s); the headline of every evaluation
``last_entry_time``    ``k dt`` of the last step at which the error enters the tolerance
``saturation_share``   share of the steps after the first reach with a velocity at its limit
``mirror_end``         the final contour is nearer the goal's mirror image than the goal itself
=====================  ==========================================================================
"""

from __future__ import annotations

from typing import Any

import numpy as np

from shapeservo_gym.validation import check_real, real_array

__all__ = [
    "HOLD_FRACTION",
    "HOLD_WINDOW_S",
    "MIRROR_MIN_PX",
    "MIRROR_RATIO",
    "SATURATION_LEVEL",
    "contour_distance",
    "convergence_steps",
    "decay_time",
    "e2_norm",
    "held",
    "iae",
    "last_entry_time",
    "mirror_distances",
    "mirror_end",
    "reached",
    "relative_jacobian_error",
    "saturation_share",
    "settling_time",
    "summarize_episode",
    "t1_curve",
    "within_tolerance",
]

#: ``held``: the trailing window (s) and the share of its steps that must be inside the tolerance.
HOLD_WINDOW_S = 2.0
HOLD_FRACTION = 0.9
#: ``saturation_share``: a velocity component counts as saturated at this share of its limit or more.
SATURATION_LEVEL = 0.999
#: ``mirror_end``: nearer the mirrored goal than ``MIRROR_RATIO`` times the goal, and at least
#: ``MIRROR_MIN_PX`` from the goal (closer than that the two are within the contour noise).
MIRROR_RATIO = 0.5
MIRROR_MIN_PX = 3.0


def _errors(errors: Any, name: str = "errors") -> np.ndarray:
    e = real_array(errors, name, finite=False)
    if e.ndim == 2:
        e = np.sqrt(np.einsum("ij,ij->i", e, e))
    if e.ndim != 1 or e.size == 0:
        raise ValueError(f"{name} must be a non-empty (T,) array of norms or (T, p) of vectors, got {e.shape}")
    if not np.isfinite(e).all() or (e < 0).any():
        raise ValueError(f"{name} must be finite and non-negative")
    return e


def _first(mask: np.ndarray, start: int = 0) -> int | None:
    idx = np.flatnonzero(mask[start:])
    return int(idx[0]) + start if idx.size else None


def convergence_steps(errors: Any, tolerance: float) -> int:
    """``T_max``: the first step ``k`` with ``||e1_k|| <= tolerance``, else ``len(errors)``."""
    e = _errors(errors)
    k = _first(e <= check_real(tolerance, "tolerance", low=0.0))
    return e.size if k is None else k


def _decay_index(e: np.ndarray) -> int | None:
    return _first(e <= 0.1 * e[0])


def decay_time(errors: Any, dt: float) -> float | None:
    """``t_d`` (s): first ``k dt`` with ``||e1_k|| <= 0.1 ||e1_0||``; None if never (0 if ``e1_0 = 0``)."""
    e = _errors(errors)
    dt = check_real(dt, "dt", low=0.0, low_open=True)
    k = _decay_index(e)
    return None if k is None else k * dt


def settling_time(errors: Any, dt: float, threshold: float = 0.01) -> float | None:
    """``t_s`` (s): time from ``t_d`` until ``||e1|| <= threshold``; None if either never happens."""
    e = _errors(errors)
    dt = check_real(dt, "dt", low=0.0, low_open=True)
    threshold = check_real(threshold, "threshold", low=0.0)
    kd = _decay_index(e)
    if kd is None:
        return None
    ks = _first(e <= threshold, kd)
    return None if ks is None else (ks - kd) * dt


def iae(errors: Any, dt: float) -> float:
    """Integrated absolute error ``IAE = sum_k ||e1_k|| dt`` (eq43, rectangle rule)."""
    return float(_errors(errors).sum() * check_real(dt, "dt", low=0.0, low_open=True))


# ---------------------------------------------------------------------- success words (SPEC section 7)
def within_tolerance(error: Any, tolerance: float) -> bool | np.ndarray:
    """The one success predicate: ``error <= tolerance``.

    ``error`` is ``||e1||`` (a float, or an array of them); returns a ``bool`` for a scalar and a bool
    array otherwise. The env's ``info["is_success"]`` and every metric below go through it.
    """
    if type(error) is float and type(tolerance) is float:  # the env's per-step call: no NumPy dispatch
        return error <= tolerance
    out = np.less_equal(error, tolerance)
    return bool(out) if out.ndim == 0 else out


def reached(errors: Any, tolerance: float) -> bool:
    """*reached*: ``||e1_k|| <= tolerance`` at some step ``k`` (the reset observation ``k = 0`` included)."""
    e = _errors(errors)
    return bool(within_tolerance(e, check_real(tolerance, "tolerance", low=0.0)).any())


def _window_steps(n: int, dt: float, window: float) -> int:
    """Number of trailing samples in ``window`` seconds: ``round(window / dt)``, at least 1, at most ``n``."""
    return min(n, max(1, int(round(window / dt))))


def held(
    errors: Any,
    tolerance: float,
    dt: float,
    window: float = HOLD_WINDOW_S,
    fraction: float = HOLD_FRACTION,
    *,
    failure: str | None = None,
) -> bool:
    """*held*: inside the tolerance at the last step **and** on at least ``fraction`` of the last ``window`` s.

    The window is the last ``m = round(window / dt)`` samples (60 at 30 Hz for 2 s: the samples at times
    ``t_K - window < t <= t_K``); an episode with fewer samples than that uses all its samples, the reset
    observation included. The condition is ``count(inside) >= fraction * m`` (54 of 60 by default; 53 is
    not enough). An episode that ended in a failure (``failure``, the env's ``info["failure"]``, not
    None or empty) is never held, whatever its errors: the last observation of a failed step is not a
    shape the policy holds.
    """
    if failure:
        _errors(errors)
        return False
    e = _errors(errors)
    tolerance = check_real(tolerance, "tolerance", low=0.0)
    dt = check_real(dt, "dt", low=0.0, low_open=True)
    window = check_real(window, "window", low=0.0, low_open=True)
    fraction = check_real(fraction, "fraction", low=0.0, high=1.0)
    m = _window_steps(e.size, dt, window)
    inside = within_tolerance(e[-m:], tolerance)
    return bool(inside[-1] and int(inside.sum()) >= fraction * m - 1e-9)


def last_entry_time(errors: Any, tolerance: float, dt: float) -> float | None:
    """Time ``k dt`` (s) of the last entry into the tolerance; None if never inside.

    An entry is a step with ``e_k <= tolerance`` and (``k == 0`` or ``e_{k-1} > tolerance``). It is the
    *last* such step, not the first: a policy that leaves and comes back is timed at its comeback. (An
    episode that ends outside still has the time of its last entry; :func:`held` says whether it stayed.)
    """
    e = _errors(errors)
    dt = check_real(dt, "dt", low=0.0, low_open=True)
    inside = within_tolerance(e, check_real(tolerance, "tolerance", low=0.0))
    entries = np.flatnonzero(inside & np.concatenate(([True], ~inside[:-1])))
    return None if entries.size == 0 else float(entries[-1] * dt)


def saturation_share(
    velocities: Any, limits: Any, errors: Any, tolerance: float, level: float = SATURATION_LEVEL
) -> float | None:
    """Share of the steps after the first reach whose applied velocity has a component at its limit.

    ``velocities[k]`` (SI, (T, n), or (T + 1, n) whose last row is ignored) is the velocity applied after
    the observation ``k`` of ``errors`` ((T + 1,)); with ``k_r`` the first step inside the tolerance
    (:func:`reached`), the steps counted are ``k_r .. T - 1``, and a step is saturated when
    ``|v_kj| >= level * limits_j`` for some component ``j`` (``level`` = 99.9%). None if the tolerance is
    never reached, or only at the last observation (no step after it).
    """
    e = _errors(errors)
    tolerance = check_real(tolerance, "tolerance", low=0.0)
    V = real_array(velocities, "velocities", finite=False)
    if V.ndim != 2 or V.shape[0] not in (e.size - 1, e.size):
        raise ValueError(
            f"velocities must be a (T, n) or (T + 1, n) array with T + 1 = {e.size} errors, got shape {V.shape}"
        )
    lim = real_array(limits, "limits", finite=False)
    if lim.shape != (V.shape[1],) or not (np.isfinite(lim).all() and (lim > 0).all()):
        raise ValueError(f"limits must be {V.shape[1]} positive finite numbers, got {limits!r}")
    if not np.isfinite(V).all():
        raise ValueError("velocities must be finite")
    level = check_real(level, "level", low=0.0, low_open=True)
    k = _first(within_tolerance(e, tolerance))
    after = V[: e.size - 1][k:] if k is not None else V[:0]
    if k is None or after.shape[0] == 0:
        return None
    saturated = (np.abs(after) >= level * lim).any(axis=1)
    return float(saturated.mean())


def _trajectory(features: Any, velocities: Any, jacobians: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    S = real_array(features, "features", finite=False)
    if S.ndim != 2 or S.shape[0] < 1:
        raise ValueError(f"features must be a (T, p) array, got shape {S.shape}")
    T, p = S.shape
    U = real_array(velocities, "velocities", finite=False)
    if U.ndim != 2 or U.shape[0] not in (T, T - 1):
        raise ValueError(f"velocities must be a (T, n) or (T - 1, n) array with T = {T}, got shape {U.shape}")
    U = U[: T - 1]
    n = U.shape[1]
    Js = real_array(jacobians, "jacobians", finite=False)
    if Js.shape == (p, n):
        Js = np.broadcast_to(Js, (T - 1, p, n))
    elif Js.ndim == 3 and Js.shape[0] in (T, T - 1) and Js.shape[1:] == (p, n):
        Js = Js[: T - 1]
    else:
        raise ValueError(f"jacobians must be ({p}, {n}) or (T, {p}, {n}) with T = {T}, got shape {Js.shape}")
    for name, arr in (("features", S), ("velocities", U), ("jacobians", Js)):
        if not np.isfinite(arr).all():
            raise ValueError(f"{name} must be finite")
    return S, U, Js


def t1_curve(features: Any, velocities: Any, jacobians: Any, dt: float) -> np.ndarray:
    """``T1_k = ||s_k - s_hat_k||`` (eq40, eq41), explicit Euler: ``s_hat_{k+1} = s_hat_k + J_k u_k dt``.

    Args:
        features: (T, p), the measured ``s_0 .. s_{T-1}``; ``s_hat_0 = s_0``.
        velocities: (T, n) or (T - 1, n), ``u_k``, applied between ``s_k`` and ``s_{k+1}`` (a last row is
            ignored).
        jacobians: (p, n) or (T, p, n), the estimate ``J_k`` used for step ``k`` (one matrix, or one per step).
        dt: control period (s).

    Returns:
        (T,) array, ``T1_0 = 0``.

    Raises:
        TypeError: an array does not hold real numbers, or ``dt`` is not a real number.
        ValueError: an array has the wrong shape or is not finite, or ``dt`` is not finite and > 0.
    """
    S, U, Js = _trajectory(features, velocities, jacobians)
    dt = check_real(dt, "dt", low=0.0, low_open=True)
    steps = np.einsum("kij,kj->ki", Js, U) * dt
    s_hat = S[0] + np.concatenate((np.zeros((1, S.shape[1])), np.cumsum(steps, axis=0)))
    d = S - s_hat
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def e2_norm(features: Any, velocities: Any, jacobians: Any, dt: float) -> np.ndarray:
    """``||e2_k|| = ||(s_{k+1} - s_k)/dt - J_k u_k||`` for ``k = 0 .. T-2`` (unfiltered differences).

    Arguments as for :func:`t1_curve`; returns a (T - 1,) array.
    """
    S, U, Js = _trajectory(features, velocities, jacobians)
    dt = check_real(dt, "dt", low=0.0, low_open=True)
    d = np.diff(S, axis=0) / dt - np.einsum("kij,kj->ki", Js, U)
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def relative_jacobian_error(J_hat: Any, J_true: Any) -> float | np.ndarray:
    """``||J_hat - J_true||_F / ||J_true||_F`` over the last two axes (a float, or an array for a batch).

    Where ``J_true = 0`` the ratio is undefined: it is 0 if ``J_hat = 0`` too, else ``inf``.
    """
    A = real_array(J_hat, "J_hat", finite=False)
    B = real_array(J_true, "J_true", finite=False)
    if B.ndim < 2:
        raise ValueError(f"J_true must be at least 2-D, got shape {B.shape}")
    if A.shape[-2:] != B.shape[-2:]:
        raise ValueError(f"J_hat must have the matrix shape {B.shape[-2:]} of J_true, got {A.shape}")
    try:
        np.broadcast_shapes(A.shape, B.shape)
    except ValueError:
        raise ValueError(f"J_hat {A.shape} and J_true {B.shape} do not broadcast") from None
    if not (np.isfinite(A).all() and np.isfinite(B).all()):
        raise ValueError("J_hat and J_true must be finite")
    num = np.sqrt(((A - B) ** 2).sum(axis=(-2, -1)))
    den = np.sqrt((B**2).sum(axis=(-2, -1)))
    den = np.broadcast_to(den, num.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.where(num > 0, np.inf, 0.0))
    return float(out) if out.ndim == 0 else out


def _contour(x: Any, name: str) -> np.ndarray:
    c = real_array(x, name, finite=False)
    if c.ndim != 2 or c.shape[1] != 2 or c.shape[0] < 1:
        raise ValueError(f"{name} must be an (N, 2) array of points, got shape {c.shape}")
    if not np.isfinite(c).all():
        raise ValueError(f"{name} must be finite")
    return c


def contour_distance(a: Any, b: Any) -> float:
    """Mean symmetric nearest-point distance (px) between two point sets (N, 2) and (M, 2).

    ``0.5 * (mean_i min_j ||a_i - b_j|| + mean_j min_i ||a_i - b_j||)``. The nearest neighbours are
    searched on float32 squared distances ``|a|^2 + |b|^2 - 2 a.b`` (two small matrix products), and
    the distances to the chosen neighbours are then recomputed exactly in float64, so identical
    contours give exactly 0. About 0.1 ms for N = M = 300.
    """
    a = _contour(a, "a")
    b = _contour(b, "b")
    n = a.shape[0]
    p = np.concatenate((a, b))
    p -= a[0]  # smaller magnitudes: less cancellation in float32
    pp = np.einsum("ij,ij->i", p, p)
    rows = np.empty((p.shape[0], 4), np.float32)  # rows [x, y, |p|^2, 1]: a's then b's
    rows[:, :2] = p
    rows[:, 2] = pp
    rows[:, 3] = 1.0
    cols = np.empty((4, p.shape[0]), np.float32)  # columns [-2x, -2y, 1, |p|^2]
    cols[:2] = p.T
    cols[:2] *= -2.0
    cols[2] = 1.0
    cols[3] = pp
    nearest = np.empty(p.shape[0], np.intp)  # for each a the nearest b, then for each b the nearest a
    np.dot(rows[:n], np.ascontiguousarray(cols[:, n:])).argmin(axis=1, out=nearest[:n])
    np.dot(rows[n:], np.ascontiguousarray(cols[:, :n])).argmin(axis=1, out=nearest[n:])
    nearest[:n] += n
    d = p - p.take(nearest, axis=0)
    dist = np.sqrt(np.einsum("ij,ij->i", d, d))
    return 0.5 * float(dist[:n].sum() / n + dist[n:].sum() / (p.shape[0] - n))


def mirror_distances(contour: Any, goal_contour: Any) -> tuple[float, float]:
    """``(d_goal, d_mirror)`` (px): :func:`contour_distance` of ``contour`` to the goal and to its mirror.

    The mirrored goal is :func:`shapeservo_gym.features.mirror_contour` of ``goal_contour`` (its
    reflection about its principal axis through the centroid): the shape the paper's 10 features cannot
    tell from the goal (SPEC section 5).
    """
    from shapeservo_gym.features import mirror_contour  # lazy: features does not depend on metrics

    contour = _contour(contour, "contour")
    goal = _contour(goal_contour, "goal_contour")
    return contour_distance(contour, goal), contour_distance(contour, mirror_contour(goal))


def mirror_end(contour: Any, goal_contour: Any, ratio: float = MIRROR_RATIO, min_px: float = MIRROR_MIN_PX) -> bool:
    """True when ``contour`` ended at the goal's mirror twin rather than at the goal.

    With ``(d_goal, d_mirror) =`` :func:`mirror_distances`: ``d_mirror < ratio * d_goal`` and
    ``d_goal >= min_px`` (default: less than half the distance to the goal, and at least 3 px from the
    goal, so that a contour at the goal, whose mirror is close too for a nearly symmetric goal, never counts).
    """
    ratio = check_real(ratio, "ratio", low=0.0, low_open=True)
    min_px = check_real(min_px, "min_px", low=0.0)
    d_goal, d_mirror = mirror_distances(contour, goal_contour)
    return bool(d_goal >= min_px and d_mirror < ratio * d_goal)


def summarize_episode(
    errors: Any,
    dt: float,
    tolerance: float,
    *,
    threshold: float = 0.01,
    failure: str | None = None,
    window: float = HOLD_WINDOW_S,
    fraction: float = HOLD_FRACTION,
    contour_distances: Any = None,
    final_contour: Any = None,
    goal_contour: Any = None,
    features: Any = None,
    velocities: Any = None,
    jacobians: Any = None,
    true_jacobians: Any = None,
    velocity_limits: Any = None,
) -> dict[str, Any]:
    """All metrics of one episode in a dict; ``errors`` has ``T + 1`` samples for ``T`` control steps.

    Always: ``held`` (:func:`held`, never after a ``failure``), ``reached``
    (:func:`reached`), ``last_entry_time`` (:func:`last_entry_time`), the paper's ``T_max``, ``t_d``,
    ``t_s``, ``IAE``, then ``initial_error``, ``final_error``, ``min_error``, ``steps`` (``T``, the
    control steps: ``len(errors) - 1``) and ``success``, an alias of ``reached`` kept for the callers
    written before *reached* and *held* (:mod:`baselines.rl`); reports lead with ``held``.
    With ``contour_distances`` (a float or per-step values): ``final_contour_distance``. With
    ``final_contour`` and ``goal_contour`` ((N, 2) px): ``final_contour_distance``, ``mirror_distance``
    (to the mirrored goal, :func:`mirror_distances`) and ``mirror_end`` (:func:`mirror_end`). With
    ``velocities`` and ``velocity_limits``: ``saturation_share`` (:func:`saturation_share`). With
    ``features``, ``velocities`` and ``jacobians`` (see :func:`t1_curve`): ``T1_final``, ``T1_mean``,
    ``e2_mean``; with ``true_jacobians`` too ((p, n) or (T, p, n)): ``jacobian_error_final``,
    ``jacobian_error_mean``.
    """
    e = _errors(errors)
    k = convergence_steps(e, tolerance)
    was_reached = reached(e, tolerance)
    out: dict[str, Any] = {
        "held": held(e, tolerance, dt, window, fraction, failure=failure),
        "reached": was_reached,
        "last_entry_time": last_entry_time(e, tolerance, dt),
        "T_max": k,
        "t_d": decay_time(e, dt),
        "t_s": settling_time(e, dt, threshold),
        "IAE": iae(e, dt),
        "initial_error": float(e[0]),
        "final_error": float(e[-1]),
        "min_error": float(e.min()),
        "steps": int(e.size - 1),
        "success": was_reached,
    }
    if contour_distances is not None:
        cd = np.atleast_1d(real_array(contour_distances, "contour_distances", finite=False))
        if cd.ndim != 1 or cd.size == 0 or not np.isfinite(cd).all():
            raise ValueError("contour_distances must be a finite float or a non-empty (T,) array")
        out["final_contour_distance"] = float(cd[-1])
    if (final_contour is None) != (goal_contour is None):
        raise ValueError("final_contour and goal_contour must be given together")
    if final_contour is not None:
        d_goal, d_mirror = mirror_distances(final_contour, goal_contour)
        out["final_contour_distance"] = d_goal
        out["mirror_distance"] = d_mirror
        out["mirror_end"] = mirror_end(final_contour, goal_contour)
    trio = [x is not None for x in (features, velocities, jacobians)]
    if (features is not None or jacobians is not None) and not all(trio):
        raise ValueError("features, velocities and jacobians must be given together")
    if velocity_limits is not None and velocities is None:
        raise ValueError("velocity_limits needs velocities")
    if velocities is not None and velocity_limits is None and not all(trio):
        raise ValueError(
            "velocities must be given together with velocity_limits (saturation share) or with features and "
            "jacobians (T1, e2)"
        )
    if velocity_limits is not None:
        out["saturation_share"] = saturation_share(velocities, velocity_limits, e, tolerance)
    if all(trio):
        t1 = t1_curve(features, velocities, jacobians, dt)
        out["T1_final"] = float(t1[-1])
        out["T1_mean"] = float(t1.mean())
        e2 = e2_norm(features, velocities, jacobians, dt)
        out["e2_mean"] = float(e2.mean()) if e2.size else 0.0
        if true_jacobians is not None:
            rel = np.atleast_1d(relative_jacobian_error(jacobians, true_jacobians))
            out["jacobian_error_final"] = float(rel[-1])
            out["jacobian_error_mean"] = float(rel.mean())
    elif true_jacobians is not None:
        raise ValueError("true_jacobians needs features, velocities and jacobians")
    return out
