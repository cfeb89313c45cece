"""Online estimators of the deformation Jacobian ``J`` (``p x n``, features per unit displacement).

Both learn from pairs ``(ds, dr)`` with ``ds = s_k - s_{k-1}`` the measured feature change and
``dr = u_{k-1} dt`` the commanded displacement, under the model ``ds = J dr + noise``.

* :class:`RLSEstimator` -- recursive least squares with exponential forgetting (Hosoda & Asada 1994).
* :class:`KalmanEstimator` -- linear Kalman filter on ``x = vec(J)`` (Qian & Su 2002).
* :func:`fit_jacobian_least_squares` -- the batch least-squares fit used for ``J(0)``.
"""

from __future__ import annotations

import numpy as np

from shapeservo_gym.validation import check_int, check_real, real_array

__all__ = ["KalmanEstimator", "RLSEstimator", "fit_jacobian_least_squares"]


def fit_jacobian_least_squares(dS: np.ndarray, dR: np.ndarray, *, ridge: float = 0.0) -> np.ndarray:
    """Batch least-squares Jacobian ``J = argmin sum_k ||dS_k - J dR_k||^2 + ridge ||J||_F^2``.

    Args:
        dS: Feature changes, a finite (m, p) array, one sample per row.
        dR: Displacements (SI), a finite (m, n) array, one sample per row.
        ridge: Tikhonov weight (>= 0); with 0 the minimum-norm solution (``lstsq``) is returned, so
            unexcited directions of ``dR`` give zero columns instead of an error.

    Returns:
        The (p, n) array ``J = dS^T dR (dR^T dR + ridge I)^{-1}`` (pseudo-inverse if ridge = 0).

    Raises:
        TypeError: if ``dS`` or ``dR`` is not real numbers, or ``ridge`` is not a real number.
        ValueError: if the shapes do not match, a value is not finite or ``ridge < 0``.

    """
    dS = real_array(dS, "dS")
    if dS.ndim != 2:
        raise ValueError(f"dS must be a 2-D (samples, features) array, got shape {dS.shape}")
    dR = real_array(dR, "dR")
    if dR.ndim != 2 or dR.shape[0] != dS.shape[0]:
        raise ValueError(f"dR must be a 2-D array with {dS.shape[0]} rows like dS, got shape {dR.shape}")
    ridge = check_real(ridge, "ridge", low=0.0)
    if ridge > 0:
        A = dR.T @ dR + ridge * np.eye(dR.shape[1])
        return np.linalg.solve(A, dR.T @ dS).T
    return np.linalg.lstsq(dR, dS, rcond=None)[0].T


class RLSEstimator:
    """Recursive least squares with forgetting factor ``lambda`` (Hosoda & Asada 1994).

    Update for each pair, skipped when ``||dr|| < min_step``::

        g = P dr / (lambda + dr^T P dr)
        J <- J + (ds - J dr) g^T
        P <- (P - g dr^T P) / lambda,   then  P <- P * min(1, trace_max / trace(P))

    From ``J_0``, ``P_0 = p0 I`` and without the clamp, ``J_k`` minimises
    ``sum_i lambda^(k-i) ||ds_i - J dr_i||^2 + lambda^k / p0 ||J - J_0||_F^2`` and
    ``P_k^{-1} = lambda^k / p0 I + sum_i lambda^(k-i) dr_i dr_i^T``. The trace clamp bounds ``P``
    (no wind-up of ``1/lambda^k`` in unexcited directions); skipping tiny ``dr`` keeps noise on a
    motionless system from being fitted.

    Args:
        n_features: ``p``, an int >= 1 (10 for the benchmark).
        n_inputs: ``n``, an int >= 1 (6 for the benchmark).
        forgetting: ``lambda`` in (0, 1]; default 0.99 (memory of about 100 steps).
        p0: Initial covariance ``P_0 = p0 I`` (units 1/displacement^2), > 0; default 1e4.
        trace_max: Bound on ``trace(P)``, > 0; default ``n_inputs * 1e5``; ``inf`` disables the clamp.
        min_step: Updates with ``||dr|| < min_step`` (m, rad) are skipped, >= 0; default 1e-6.

    Raises:
        TypeError: if an argument is not a number (or not an int for ``n_features``, ``n_inputs``).
        ValueError: if it is out of range or not finite.

    """

    def __init__(
        self,
        n_features: int = 10,
        n_inputs: int = 6,
        *,
        forgetting: float = 0.99,
        p0: float = 1e4,
        trace_max: float | None = None,
        min_step: float = 1e-6,
    ) -> None:
        self.n_features = check_int(n_features, "n_features", low=1)
        self.n_inputs = check_int(n_inputs, "n_inputs", low=1)
        self.forgetting = check_real(forgetting, "forgetting", low=0.0, high=1.0, low_open=True)
        self.p0 = check_real(p0, "p0", low=0.0, low_open=True)
        self.trace_max = check_real(
            self.n_inputs * 1e5 if trace_max is None else trace_max, "trace_max", low=0.0, low_open=True, allow_inf=True
        )
        self.min_step = check_real(min_step, "min_step", low=0.0)
        self.reset()

    def reset(self, jacobian: np.ndarray | None = None, covariance: np.ndarray | None = None) -> None:
        """Restart from ``J_0`` (default zeros) and ``P_0`` (default ``p0 I``, a symmetric PD (n, n))."""
        n, p = self.n_inputs, self.n_features
        self.jacobian = (
            np.zeros((p, n)) if jacobian is None else real_array(jacobian, "jacobian", shape=(p, n)).copy(order="K")
        )
        if covariance is None:
            self.covariance = self.p0 * np.eye(n)
        else:
            P = real_array(covariance, "covariance", shape=(n, n))
            self.covariance = 0.5 * (P + P.T)
        self._clamp()
        self.n_updates = 0

    def _clamp(self) -> None:
        tr = float(np.trace(self.covariance))
        if tr > self.trace_max:
            self.covariance *= self.trace_max / tr

    def update(self, ds: np.ndarray, dr: np.ndarray) -> bool:
        """Process one pair; return False (and change nothing) when skipped or not finite."""
        ds = real_array(ds, "ds", shape=(self.n_features,), finite=False)
        dr = real_array(dr, "dr", shape=(self.n_inputs,), finite=False)
        if not (np.all(np.isfinite(ds)) and np.all(np.isfinite(dr))):
            return False
        if np.sqrt(dr @ dr) < self.min_step:
            return False
        P, J, lam = self.covariance, self.jacobian, self.forgetting
        Pdr = P @ dr
        g = Pdr / (lam + dr @ Pdr)
        J = J + np.outer(ds - J @ dr, g)
        P = (P - np.outer(g, Pdr)) / lam
        if not (np.isfinite(J).all() and np.isfinite(P).all()):
            return False
        self.jacobian = J
        self.covariance = 0.5 * (P + P.T)
        self._clamp()
        self.n_updates += 1
        return True


class KalmanEstimator:
    """Linear Kalman filter on ``x = vec(J)`` (Qian & Su 2002).

    ``x`` stacks the rows of ``J`` (row-major: ``x[i * n + j] = J[i, j]``), so the measurement
    ``ds = J dr + v`` reads ``ds = (I_p kron dr^T) x + v``. With the random walk
    ``x_{k+1} = x_k + w``, ``w ~ N(0, q I)``, ``v ~ N(0, r I)``, the standard filter is::

        P^- = P + Q,   S = H P^- H^T + R,   K = P^- H^T S^{-1},
        x <- x + K (ds - H x),   P <- (I - K H) P^-

    With isotropic ``Q = q I``, ``R = r I`` and ``P_0 = I_p kron P0`` the covariance keeps that
    Kronecker structure exactly, ``P = I_p kron Pb`` with one ``n x n`` block ``Pb``, and the filter
    reduces to (``S = dr^T Pb^- dr + r`` is a scalar)::

        Pb^- = Pb + q I,   k = Pb^- dr / S,   J <- J + (ds - J dr) k^T,   Pb <- Pb^- - k dr^T Pb^-

    which is what is computed (``covariance`` returns the full ``pn x pn`` matrix). Without excitation
    ``Pb`` grows by ``q`` per step; ``trace_max`` bounds ``trace(Pb)``. Updates with
    ``||dr|| < min_step`` only do the prediction.

    Args:
        n_features: ``p``, an int >= 1.
        n_inputs: ``n``, an int >= 1.
        process_noise: ``q`` (>= 0), variance per step of each Jacobian entry's random walk
            (feature^2 / displacement^2); default 1e-3.
        measurement_noise: ``r`` (> 0), variance of each component of ``ds`` (feature^2); default 4e-6 (two
            frames of 0.0013 std feature noise).
        p0: Initial block ``Pb = p0 I``, > 0; default 1e2.
        trace_max: Bound on ``trace(Pb)``, > 0; default ``n_inputs * 1e3``; ``inf`` disables it.
        min_step: Measurement updates with ``||dr|| < min_step`` are skipped, >= 0; default 1e-6.

    Raises:
        TypeError: if an argument is not a number (or not an int for ``n_features``, ``n_inputs``).
        ValueError: if it is out of range or not finite.

    """

    def __init__(
        self,
        n_features: int = 10,
        n_inputs: int = 6,
        *,
        process_noise: float = 1e-3,
        measurement_noise: float = 4e-6,
        p0: float = 1e2,
        trace_max: float | None = None,
        min_step: float = 1e-6,
    ) -> None:
        self.n_features = check_int(n_features, "n_features", low=1)
        self.n_inputs = check_int(n_inputs, "n_inputs", low=1)
        self.process_noise = check_real(process_noise, "process_noise", low=0.0)
        self.measurement_noise = check_real(measurement_noise, "measurement_noise", low=0.0, low_open=True)
        self.p0 = check_real(p0, "p0", low=0.0, low_open=True)
        self.trace_max = check_real(
            self.n_inputs * 1e3 if trace_max is None else trace_max, "trace_max", low=0.0, low_open=True, allow_inf=True
        )
        self.min_step = check_real(min_step, "min_step", low=0.0)
        self.reset()

    def reset(self, jacobian: np.ndarray | None = None, covariance: np.ndarray | None = None) -> None:
        """Restart from ``J_0`` (default zeros) and block ``Pb_0`` (default ``p0 I``, (n, n))."""
        n, p = self.n_inputs, self.n_features
        self.jacobian = (
            np.zeros((p, n)) if jacobian is None else real_array(jacobian, "jacobian", shape=(p, n)).copy(order="K")
        )
        if covariance is None:
            self.block_covariance = self.p0 * np.eye(n)
        else:
            P = real_array(covariance, "covariance", shape=(n, n))
            self.block_covariance = 0.5 * (P + P.T)
        self._clamp()
        self.n_updates = 0

    @property
    def state(self) -> np.ndarray:
        """``x = vec(J)``, row-major, shape (p n,)."""
        return self.jacobian.reshape(-1).copy()

    @property
    def covariance(self) -> np.ndarray:
        """The full state covariance ``I_p kron Pb``, shape (p n, p n)."""
        return np.kron(np.eye(self.n_features), self.block_covariance)

    def _clamp(self) -> None:
        tr = float(np.trace(self.block_covariance))
        if tr > self.trace_max:
            self.block_covariance *= self.trace_max / tr

    def update(self, ds: np.ndarray, dr: np.ndarray) -> bool:
        """Predict, then correct with one pair; return False when the correction was skipped."""
        ds = real_array(ds, "ds", shape=(self.n_features,), finite=False)
        dr = real_array(dr, "dr", shape=(self.n_inputs,), finite=False)
        P = self.block_covariance
        P = P + self.process_noise * np.eye(self.n_inputs)
        ok = bool(np.all(np.isfinite(ds)) and np.all(np.isfinite(dr))) and np.sqrt(dr @ dr) >= self.min_step
        if ok:
            Pdr = P @ dr
            k = Pdr / (dr @ Pdr + self.measurement_noise)
            J = self.jacobian + np.outer(ds - self.jacobian @ dr, k)
            P_post = P - np.outer(k, Pdr)
            ok = bool(np.isfinite(J).all() and np.isfinite(P_post).all())
            if ok:
                self.jacobian, P = J, P_post
                self.n_updates += 1
        self.block_covariance = 0.5 * (P + P.T)
        self._clamp()
        return ok
