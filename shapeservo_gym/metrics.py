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
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = [
    "contour_distance",
    "convergence_steps",
    "decay_time",
    "e2_norm",
    "iae",
    "relative_jacobian_error",
    "settling_time",
    "summarize_episode",
    "t1_curve",
]


def _errors(errors: Any, name: str = "errors") -> np.ndarray:
    e = np.asarray(errors, dtype=np.float64)
    if e.ndim == 2:
        e = np.sqrt(np.einsum("ij,ij->i", e, e))
    if e.ndim != 1 or e.size == 0:
        raise ValueError(
            f"{name} must be a non-empty (T,) array of norms or (T, p) of vectors, got {e.shape}"
        )
    if not np.isfinite(e).all() or (e < 0).any():
        raise ValueError(f"{name} must be finite and non-negative")
    return e


def _positive(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {value!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be positive and finite, got {value!r}")
    return v


def _non_negative(value: Any, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a non-negative number, got {value!r}") from None
    if not (np.isfinite(v) and v >= 0):
        raise ValueError(f"{name} must be non-negative and finite, got {value!r}")
    return v


def _first(mask: np.ndarray, start: int = 0) -> int | None:
    idx = np.flatnonzero(mask[start:])
    return int(idx[0]) + start if idx.size else None


def convergence_steps(errors: Any, tolerance: float) -> int:
    """``T_max``: the first step ``k`` with ``||e1_k|| <= tolerance``, else ``len(errors)``."""
    e = _errors(errors)
    k = _first(e <= _non_negative(tolerance, "tolerance"))
    return e.size if k is None else k


def _decay_index(e: np.ndarray) -> int | None:
    return _first(e <= 0.1 * e[0])


def decay_time(errors: Any, dt: float) -> float | None:
    """``t_d`` (s): first ``k dt`` with ``||e1_k|| <= 0.1 ||e1_0||``; None if never (0 if ``e1_0 = 0``)."""
    e = _errors(errors)
    dt = _positive(dt, "dt")
    k = _decay_index(e)
    return None if k is None else k * dt


def settling_time(errors: Any, dt: float, threshold: float = 0.01) -> float | None:
    """``t_s`` (s): time from ``t_d`` until ``||e1|| <= threshold``; None if either never happens."""
    e = _errors(errors)
    dt = _positive(dt, "dt")
    threshold = _non_negative(threshold, "threshold")
    kd = _decay_index(e)
    if kd is None:
        return None
    ks = _first(e <= threshold, kd)
    return None if ks is None else (ks - kd) * dt


def iae(errors: Any, dt: float) -> float:
    """Integrated absolute error ``IAE = sum_k ||e1_k|| dt`` (eq43, rectangle rule)."""
    return float(_errors(errors).sum() * _positive(dt, "dt"))


def _trajectory(features: Any, velocities: Any, jacobians: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    S = np.asarray(features, dtype=np.float64)
    if S.ndim != 2 or S.shape[0] < 1:
        raise ValueError(f"features must be a (T, p) array, got shape {S.shape}")
    T, p = S.shape
    U = np.asarray(velocities, dtype=np.float64)
    if U.ndim != 2 or U.shape[0] not in (T, T - 1):
        raise ValueError(f"velocities must be a (T, n) or (T - 1, n) array with T = {T}, got shape {U.shape}")
    U = U[: T - 1]
    n = U.shape[1]
    Js = np.asarray(jacobians, dtype=np.float64)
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

    Parameters
    ----------
    features : (T, p)
        Measured ``s_0 .. s_{T-1}``; ``s_hat_0 = s_0``.
    velocities : (T, n) or (T - 1, n)
        ``u_k``, applied between ``s_k`` and ``s_{k+1}`` (a last row is ignored).
    jacobians : (p, n) or (T, p, n)
        The estimate ``J_k`` used for step ``k`` (one matrix, or one per step).
    dt : float
        Control period (s).

    Returns
    -------
    (T,) array, ``T1_0 = 0``.

    """
    S, U, Js = _trajectory(features, velocities, jacobians)
    dt = _positive(dt, "dt")
    steps = np.einsum("kij,kj->ki", Js, U) * dt
    s_hat = S[0] + np.concatenate((np.zeros((1, S.shape[1])), np.cumsum(steps, axis=0)))
    d = S - s_hat
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def e2_norm(features: Any, velocities: Any, jacobians: Any, dt: float) -> np.ndarray:
    """``||e2_k|| = ||(s_{k+1} - s_k)/dt - J_k u_k||`` for ``k = 0 .. T-2`` (unfiltered differences).

    Arguments as for :func:`t1_curve`; returns a (T - 1,) array.
    """
    S, U, Js = _trajectory(features, velocities, jacobians)
    dt = _positive(dt, "dt")
    d = np.diff(S, axis=0) / dt - np.einsum("kij,kj->ki", Js, U)
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def relative_jacobian_error(J_hat: Any, J_true: Any) -> float | np.ndarray:
    """``||J_hat - J_true||_F / ||J_true||_F`` over the last two axes (a float, or an array for a batch).

    Where ``J_true = 0`` the ratio is undefined: it is 0 if ``J_hat = 0`` too, else ``inf``.
    """
    A = np.asarray(J_hat, dtype=np.float64)
    B = np.asarray(J_true, dtype=np.float64)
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
    c = np.asarray(x, dtype=np.float64)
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


def summarize_episode(
    errors: Any,
    dt: float,
    tolerance: float,
    *,
    threshold: float = 0.01,
    contour_distances: Any = None,
    features: Any = None,
    velocities: Any = None,
    jacobians: Any = None,
    true_jacobians: Any = None,
) -> dict[str, Any]:
    """All metrics of one episode in a dict.

    Always: ``T_max``, ``t_d``, ``t_s``, ``IAE``, ``initial_error``, ``final_error``, ``min_error``,
    ``success`` (``||e1|| <= tolerance`` was reached), ``steps``. With ``contour_distances`` (a
    float or per-step values): ``final_contour_distance``. With ``features``, ``velocities`` and
    ``jacobians`` (see :func:`t1_curve`): ``T1_final``, ``T1_mean``, ``e2_mean``. With
    ``true_jacobians`` too ((p, n) or (T, p, n)): ``jacobian_error_final``, ``jacobian_error_mean``.
    """
    e = _errors(errors)
    k = convergence_steps(e, tolerance)
    out: dict[str, Any] = {
        "T_max": k,
        "t_d": decay_time(e, dt),
        "t_s": settling_time(e, dt, threshold),
        "IAE": iae(e, dt),
        "initial_error": float(e[0]),
        "final_error": float(e[-1]),
        "min_error": float(e.min()),
        "success": bool(k < e.size),
        "steps": int(e.size),
    }
    if contour_distances is not None:
        cd = np.atleast_1d(np.asarray(contour_distances, dtype=np.float64))
        if cd.ndim != 1 or cd.size == 0 or not np.isfinite(cd).all():
            raise ValueError("contour_distances must be a finite float or a non-empty (T,) array")
        out["final_contour_distance"] = float(cd[-1])
    given = [x is not None for x in (features, velocities, jacobians)]
    if any(given) and not all(given):
        raise ValueError("features, velocities and jacobians must be given together")
    if all(given):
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
