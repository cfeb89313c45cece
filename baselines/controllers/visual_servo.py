"""Classical visual servoing over an online Jacobian estimate (RLS or Kalman)."""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.controllers.base import N_FEATURES, N_INPUTS, ShapeServoController
from baselines.controllers.estimators import KalmanEstimator, RLSEstimator
from baselines.controllers.jacobian_priors import prior_covariance
from shapeservo_gym.validation import check_real, real_array

__all__ = ["LKF", "RLS"]

_INFO_FLOOR = 1e-12
#: The visual-servoing laws' default ``return_ratio`` (the base class's return rule, off there): measured on the
#: tuning seeds, ``docs/design_notes.md``, "A return home for the visual-servoing laws".
RETURN_RATIO = 2.0
#: The visual-servoing laws' default ``response_lag`` (s): the time constant of the object's first-order lag in the
#: estimator's model, measured on the tuning seeds, ``docs/design_notes.md``, "A lagged response in the estimators".
RESPONSE_LAG = 0.3


def _check_block_covariance(P: Any) -> np.ndarray | None:
    """``P`` as a finite, symmetric, positive semi-definite (6, 6) array, or None."""
    if P is None:
        return None
    P = real_array(P, "initial_covariance", shape=(N_INPUTS, N_INPUTS)).copy()
    scale = max(float(np.abs(P).max()), 1e-300)
    if float(np.abs(P - P.T).max()) > 1e-12 * scale:
        raise ValueError("initial_covariance must be symmetric")
    if float(np.linalg.eigvalsh(P).min()) < -1e-12 * scale:
        raise ValueError("initial_covariance must be positive semi-definite")
    return P


class _VisualServo(ShapeServoController):
    """``u_k = -k J_k^+ e1_k``, saturated; ``J_k`` from ``(ds, dq)`` every step.

    **A lagged response** (``response_lag = tau``, default 0.3 s, :data:`RESPONSE_LAG`). A deformable object does
    not follow a moving grasp at once: it lags behind it and creeps on after it stops. The estimator's measurement
    model is ``s_k = c + J q_k``, where ``q`` is the commanded displacement ``r`` passed through a first-order lag
    of time constant ``tau``::

        q_k = q_{k-1} + a (r_k - q_{k-1}),   a = dt / (tau + dt),   dq = q_k - q_{k-1}
        ds = s_k - s_{k-1} = J dq + noise

    So the estimator learns from ``(ds, dq)`` instead of ``(ds, dr)``, ``dr = u_{k-1} dt``. ``q`` starts at ``r``
    when the law starts, and the first pair is ``dq = 0`` (skipped). The pairs keep coming while the policy holds,
    because the object settles then and the model explains that motion; they stop by themselves once ``dq`` has
    decayed below ``min_step``. ``J`` keeps its meaning: ``dq`` adds up to the same displacement as ``dr``, so a
    settled object moves by ``J`` times the displacement. ``response_lag = 0`` is the plain model
    ``ds = J dr`` (Hosoda & Asada; Qian & Su), learning only while the law acts. On the tuning seeds the lag fixed
    201 tasks against 110 broken over RLS and LKF and the three conditions of the main job
    (``docs/design_notes.md``).

    The base class's return rule is on by default here (``return_ratio = 2``, :data:`RETURN_RATIO`): once the
    low-passed ``||e1||`` has doubled from its smallest value of the law and exceeds ``return_band`` (1.5 times
    the tolerance), the grippers go straight back to where it was smallest, at most twice an episode. A
    proportional law on a wrong estimate otherwise keeps driving the error up: on the tuning seeds the rule fixed
    87 tasks against 34 broken over RLS and LKF and the three conditions of the main job
    (``docs/design_notes.md``); ``return_ratio=0`` turns it off.
    """

    #: The estimator's ``P(0)`` when the law starts from ``initial_jacobian`` (None: the estimator's ``p0 I``).
    _initial_covariance: np.ndarray | None = None

    def __init__(self, *, gain: float = 2.0, response_lag: float = RESPONSE_LAG, **kwargs: Any) -> None:
        self.gain = check_real(gain, "gain", low=0.0, low_open=True)
        self.response_lag = check_real(response_lag, "response_lag", low=0.0)
        kwargs.setdefault("return_ratio", RETURN_RATIO)
        super().__init__(**kwargs)
        self._lag_alpha = self.control_dt / (self.response_lag + self.control_dt)
        # the lag model explains the object's settling while the policy holds: keep learning then
        self._adapt_while_holding = self.response_lag > 0.0

    def _make_estimator(self) -> RLSEstimator | KalmanEstimator:
        raise NotImplementedError

    def _reset_law(self) -> None:
        self.estimator = self._make_estimator()
        self._q: np.ndarray | None = None  # the lagged displacement q (response_lag > 0)

    def _initialise(self, J0: np.ndarray, dR: np.ndarray) -> None:
        # Continue as if the exploratory pairs had been processed: P0 = (sum dr dr^T)^{-1}, capped.
        est = self.estimator
        if dR.shape[0]:
            info = dR.T @ dR + _INFO_FLOOR * np.eye(N_INPUTS)
            P0 = self._covariance_scale() * np.linalg.inv(info)
            tr = float(np.trace(P0))
            cap = min(est.trace_max, N_INPUTS * est.p0)
            if tr > cap:
                P0 *= cap / tr
            est.reset(J0, P0)
        else:
            est.reset(J0, self._initial_covariance)

    def _covariance_scale(self) -> float:
        return 1.0

    def _update_estimate(self) -> None:
        self.e2 = self.sdot - self._J @ self.u_f  # prediction error of J_{k-1}, for monitoring only
        if self.response_lag > 0.0:
            if self._q is None:
                self._q = self._r.copy()
            q = self._q + self._lag_alpha * (self._r - self._q)
            dq = q - self._q
            self._q = q
        else:
            dq = self.dr
        if self.estimator.update(self.ds, dq):
            self._set_jacobian(self.estimator.jacobian)

    def _control(self) -> np.ndarray:
        return -self.gain * self._pinv(self.e1)


class RLS(_VisualServo):
    """Visual servoing with a recursive-least-squares Jacobian (Hosoda & Asada 1994).

    Law (every control step ``k``, after the exploration)::

        J_k = RLS(J_{k-1}; ds = s_k - s_{k-1}, dq = q_k - q_{k-1})   (q: r lagged by response_lag)
        u_k = sat(-k J_k^+ (s_k - s_d))

    ``J^+`` is the damped pseudo-inverse; the estimator starts from the exploration fit ``J(0)``
    with ``P0 = (sum dr dr^T)^{-1}`` over the exploratory steps (as if it had processed them),
    bounded by ``n p0``.

    Args:
        gain: ``k`` (1/s), > 0; default 2.
        response_lag: ``tau`` (s, >= 0) of the lagged-response model (:class:`_VisualServo`); default 0.3; 0 gives
            the plain ``ds = J dr``.
        forgetting: RLS ``lambda``, in (0, 1]; default 0.99.
        p0: RLS covariance scale (1/m^2), > 0; default 1e4; also the bound ``trace(P0) <= 6 p0``.
        trace_max: Bound on ``trace(P)`` (> 0) or None; default ``6e5``.
        min_step: Skip updates for ``||u_{k-1} dt|| <`` this (m, rad), >= 0; default 1e-6.
        **kwargs: Those of :class:`~baselines.controllers.base.ShapeServoController`.

    Raises:
        TypeError: if an argument has the wrong type (a bool or a string for a number).
        ValueError: if a value is out of its range or not finite.

    """

    def __init__(
        self,
        *,
        gain: float = 2.0,
        forgetting: float = 0.99,
        p0: float = 1e4,
        trace_max: float | None = None,
        min_step: float = 1e-6,
        **kwargs: Any,
    ) -> None:
        self._est_kwargs = {"forgetting": forgetting, "p0": p0, "trace_max": trace_max, "min_step": min_step}
        RLSEstimator(N_FEATURES, N_INPUTS, **self._est_kwargs)  # validate now
        super().__init__(gain=gain, **kwargs)

    def _make_estimator(self) -> RLSEstimator:
        return RLSEstimator(self.n_features, N_INPUTS, **self._est_kwargs)


class LKF(_VisualServo):
    """Visual servoing with a linear-Kalman-filter Jacobian (Qian & Su 2002).

    Law (every control step ``k``, after the exploration)::

        J_k = KF(J_{k-1}; ds = (I kron dq^T) vec(J) + v, dq = q_k - q_{k-1}; Q = q I, R = r I)
        u_k = sat(-k J_k^+ (s_k - s_d))

    The filter starts from the exploration fit ``J(0)`` with block covariance
    ``Pb0 = r (sum dr dr^T)^{-1}`` over the exploratory steps, bounded by ``n p0``. Without an exploration (an
    ``initial_jacobian``) it starts from ``Pb0 = initial_covariance``, or ``p0 I`` if that is None. ``from_env``
    with an object's prior ``J(0)`` (:mod:`baselines.controllers.jacobian_priors`) passes the prior's own block
    covariance: how far a task's quasi-static Jacobian lies from the prior, measured on the same tuning tasks, so
    the filter weighs the prior against the first measurements as a Kalman filter should. With ``p0 I`` it
    discarded the prior within a step (``p0 dq^T dq`` is about 25 ``r`` for a 1 mm step); on the tuning tasks the
    prior's covariance fixed 99 LKF tasks against 32 broken on the cable and the beam (``docs/design_notes.md``,
    "The prior's covariance for the Kalman filter").

    Args:
        gain: ``k`` (1/s), > 0; default 2.
        response_lag: As for :class:`RLS`; default 0.3.
        process_noise: ``q`` per step (feature^2/m^2), >= 0; default 1e-3.
        measurement_noise: ``r`` (feature^2), > 0; default 4e-6.
        p0: Default block covariance scale, > 0; default 1e2.
        trace_max: Bound on the block trace (> 0) or None; default ``6e3``.
        min_step: Skip corrections for ``||u_{k-1} dt|| <`` this, >= 0; default 1e-6.
        initial_covariance: ``Pb0`` (6, 6) when the law starts from ``initial_jacobian``: finite, symmetric and
            positive semi-definite (feature^2 per SI unit^2, as ``J^2``), or None (default: ``p0 I``); needs an
            ``initial_jacobian`` (an exploration sets ``Pb0`` itself).
        **kwargs: Those of :class:`~baselines.controllers.base.ShapeServoController`.

    Raises:
        TypeError: if an argument has the wrong type (a bool or a string for a number).
        ValueError: if a value is out of its range or not finite, or ``initial_covariance`` is not symmetric
            positive semi-definite or comes without an ``initial_jacobian``.

    """

    def __init__(
        self,
        *,
        gain: float = 2.0,
        process_noise: float = 1e-3,
        measurement_noise: float = 4e-6,
        p0: float = 1e2,
        trace_max: float | None = None,
        min_step: float = 1e-6,
        initial_covariance: Any = None,
        **kwargs: Any,
    ) -> None:
        self._initial_covariance = _check_block_covariance(initial_covariance)
        if self._initial_covariance is not None and kwargs.get("initial_jacobian") is None:
            raise ValueError("initial_covariance needs an initial_jacobian (an exploration sets P(0) itself)")
        self._est_kwargs = {
            "process_noise": process_noise,
            "measurement_noise": measurement_noise,
            "p0": p0,
            "trace_max": trace_max,
            "min_step": min_step,
        }
        KalmanEstimator(N_FEATURES, N_INPUTS, **self._est_kwargs)  # validate now
        super().__init__(gain=gain, **kwargs)

    def _make_estimator(self) -> KalmanEstimator:
        return KalmanEstimator(self.n_features, N_INPUTS, **self._est_kwargs)

    @classmethod
    def _prior_options(cls, object_name: str | None, features: str, params: Any) -> dict[str, Any]:
        return {"initial_covariance": prior_covariance(object_name, features, params)}

    def _covariance_scale(self) -> float:
        return self.estimator.measurement_noise
