"""Sliding-mode shape controllers with adaptive Jacobian (paper Sect. IV): LSMC and FTSMC.

Discrete-time reading of the paper's laws at period ``dt`` (see SPEC section 8 and
:mod:`baselines.controllers.base` for the signals). At control step ``k``:

1. ``e2 = sdot - J u_f`` with ``J = J_{k-1}`` and ``u_f`` the velocity ``u_{k-1}`` passed through the
   same low-pass as ``sdot``; ``e2dot``, ``e2ddot`` are filtered differences of ``e2``.
2. ``beta_hat += dt (tanh(||u||^2/chi) ||u||^2 - gamma beta_hat)`` (eq49), ``u = u_f``.
3. ``J += dt (...) u^+`` (eq15 / eq31), skipped if ``||u|| < u_min`` or ``||sigma2|| < sigma2_min``.
4. ``u_k`` from the law (eq10 / eq25) with the updated ``J``, then saturated by the base class.

Discrete-time safeguards (all documented parameters): ``u^+ = u^T / max(||u||^2, u_reg^2)`` (the
paper's ``u^T/||u||^2`` whenever ``||u|| >= u_reg``; smaller motions, dominated by feature noise,
adapt proportionally less); ``sigma2^{T+} c = sigma2 c / max(||sigma2||^2, sigma2_damping^2, dt c)``
for the scalar ``c`` it multiplies (bounded as ``sigma2 -> 0``, and one step never overshoots
``sigma2 = 0``: without the ``dt c`` floor the discrete gain ``dt c / ||sigma2||^2`` explodes); a
single update is clamped to ``||dJ||_F <= max_jacobian_step * max(||J||_F, ||J(0)||_F)``; a
non-finite ``J`` is rejected. Opt-in (``udot_gate > 0``, off by default): the update is also skipped while the
filtered input rate is above ``udot_gate`` limits per second on some axis, ``max_j |udot_j| / limit_j > udot_gate``.
A deformable object's response lags a grasp velocity that changes fast, and there the instantaneous model
``sdot = J u`` behind ``e2`` is poorest (``docs/design_notes.md``, "An adaptation gate on the input's rate").
The goal is constant within an episode, so ``sd_dot = 0``, ``e1dot = sdot``, ``e1ddot = sddot``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.controllers.base import N_FEATURES, ShapeServoController, as_gain_matrix
from shapeservo_gym.validation import check_int, check_real

__all__ = ["FTSMC", "LSMC"]


def _abs_pow(x: np.ndarray, k: float) -> np.ndarray:
    """``|x|^k`` elementwise, with fast paths for the common powers."""
    a = np.abs(x)
    if k == 2.0:
        return a * a
    if k == 1.5:
        return a * np.sqrt(a)
    if k == 1.0:
        return a
    if k == 0.5:
        return np.sqrt(a)
    return a**k


def sig(x: np.ndarray, k: float) -> np.ndarray:
    """``sig^k(x) = |x|^k sign(x)`` elementwise (Definition 1)."""
    return np.copysign(_abs_pow(x, k), x)


def _switch(x: np.ndarray, phi: float) -> np.ndarray:
    """``sgn(x)``, or its smooth replacement ``tanh(x / phi)`` when ``phi > 0`` (the paper's Remark)."""
    return np.tanh(x / phi) if phi > 0 else np.sign(x)


class _AdaptiveSlidingMode(ShapeServoController):
    """Shared state of LSMC/FTSMC: ``e2`` filters, ``beta_hat`` and the guarded ``J`` update."""

    def __init__(
        self,
        *,
        chi: float,
        gamma: float,
        beta0: float,
        u_min: float,
        u_reg: float,
        sigma2_min: float,
        sigma2_damping: float,
        max_jacobian_step: float,
        udot_gate: float = 0.0,
        **kwargs: Any,
    ) -> None:
        self.chi = check_real(chi, "chi", low=0.0, low_open=True)
        self.gamma = check_real(gamma, "gamma", low=0.0, low_open=True)
        self.beta0 = check_real(beta0, "beta0", low=0.0)
        self.u_min = check_real(u_min, "u_min", low=0.0)
        self.u_reg = check_real(u_reg, "u_reg", low=0.0)
        self.sigma2_min = check_real(sigma2_min, "sigma2_min", low=0.0)
        self.sigma2_damping = check_real(sigma2_damping, "sigma2_damping", low=0.0)
        self.max_jacobian_step = check_real(max_jacobian_step, "max_jacobian_step", low=0.0, low_open=True)
        self.udot_gate = check_real(udot_gate, "udot_gate", low=0.0)
        super().__init__(**kwargs)

    def _reset_law(self) -> None:
        self.beta_hat = self.beta0
        p = self.n_features
        self.e2 = np.zeros(p)
        self.e2dot = np.zeros(p)
        self.e2ddot = np.zeros(p)
        self.sigma1 = np.zeros(p)
        self.sigma2 = np.zeros(p)
        self._e2_last: np.ndarray | None = None
        self._J_scale = 0.0

    def _initialise(self, J0: np.ndarray, dR: np.ndarray) -> None:
        self._J_scale = float(np.linalg.norm(J0))
        self._update_e2()

    def _update_e2(self) -> None:
        """``e2 = sdot - J u_f`` and its low-pass filtered first and second differences."""
        e2 = self.sdot - self._J @ self.u_f
        if self._e2_last is not None:
            a, dt = self._alpha, self.control_dt
            e2dot = self.e2dot + a * ((e2 - self._e2_last) / dt - self.e2dot)
            self.e2ddot = self.e2ddot + a * ((e2dot - self.e2dot) / dt - self.e2ddot)
            self.e2dot = e2dot
        self._e2_last = e2
        self.e2 = e2

    def _adapt(self, direction_fn: Any) -> None:
        """Steps 1-3: ``e2``, ``beta_hat`` and ``J += dt * v u^+`` with ``v = direction_fn(tnu)``."""
        self._update_e2()
        u = self.u_f
        nu2 = float(u @ u)
        tnu = np.tanh(nu2 / self.chi) * nu2  # tanh(||u||^2/chi) ||u||^2
        self.beta_hat += self.control_dt * (tnu - self.gamma * self.beta_hat)
        self.sigma2 = self._sigma2()
        n2 = float(self.sigma2 @ self.sigma2)
        if nu2 < self.u_min**2 or n2 < self.sigma2_min**2:
            return
        if self.udot_gate > 0.0 and float(np.max(np.abs(self.udot) / self.velocity_limits)) > self.udot_gate:
            return  # the input changes fast: the object's response lags it (module docstring)
        v = direction_fn(tnu, n2)
        dJ = np.outer(v * self.control_dt, u / max(nu2, self.u_reg**2))
        size = float(np.linalg.norm(dJ))
        limit = self.max_jacobian_step * max(float(np.linalg.norm(self._J)), self._J_scale)
        if size > limit:
            dJ *= limit / size
        self._set_jacobian(self._J + dJ)

    def _sigma2(self) -> np.ndarray:
        raise NotImplementedError

    def _sigma2_pinv_times(self, c: float, n2: float) -> np.ndarray:
        """``sigma2^{T+} c`` for a scalar ``c >= 0``, as ``sigma2 c / max(||sigma2||^2, d^2, dt c)``.

        ``d = sigma2_damping`` bounds it as ``sigma2 -> 0``; the ``dt c`` floor keeps one step of
        ``dt * sigma2^{T+} c`` no longer than ``||sigma2||`` (no overshoot of ``sigma2 = 0``).
        """
        return self.sigma2 * (c / max(n2, self.sigma2_damping**2, self.control_dt * c, 1e-300))


class LSMC(_AdaptiveSlidingMode):
    """Linear sliding-mode control with adaptive Jacobian (paper eq8, eq10, eq15, eq49).

    Law, with ``e1 = s - s_d``, ``e1dot = sdot``, ``e1ddot = sddot``, ``e2 = sdot - J u``::

        sigma1 = K1 e1 + e1dot                                               (eq8)
        u      = J^+ K1^{-1} (-sigma1 + K1 sd_dot - e1ddot)                    (eq10)
        sigma2 = K2 e2 + e2dot                                               (eq8)
        varpi  = -sigma2 - e2ddot - sigma2^{T+} tanh(||u||^2/chi) beta_hat ||u||^2
        J     += dt (sddot - J udot - K2^{-1} varpi) u^+                      (eq15)
        beta_hat += dt (tanh(||u||^2/chi) ||u||^2 - gamma beta_hat)           (eq49)

    On the surface ``sigma1 = 0`` the error decays as ``exp(-K1 t)``; ``sigma1`` itself decays at
    1/s. The ``e1ddot`` term feeds back ``udot / K1`` through one sample of delay, which the
    discrete loop tolerates only for ``K1`` large enough (with raw differences, ``K1 > 61`` /s at
    30 Hz); with the 0.2 s derivative filter the default 10 /s is stable. On a linear plant the
    ``J`` law corrects ``e2`` at 1/s (``-K2^{-1} varpi = e2 + K2^{-1}(e2dot + e2ddot)``).

    Args:
        k1: ``K1`` (1/s): a scalar, an (n,) diagonal or an (n, n) SPD matrix; default 10.
        k2: ``K2`` (1/s), like ``k1``; default 10.
        chi: ``chi`` (m^2/s^2), > 0; default 1e-3.
        gamma: ``gamma`` (1/s), > 0; default 1.
        beta0: ``beta_hat(0)``, >= 0; default 0.001 (Algorithm 1).
        u_min: Skip the ``J`` update below ``||u|| = u_min`` (SI, mixed m/s and rad/s), >= 0; default 1e-3.
        u_reg: Regularise ``u^+`` below ``||u|| = u_reg`` (SI), >= 0; default 0.06 (the linear speed limit).
        sigma2_min: Skip the ``J`` update below ``||sigma2|| = sigma2_min``, >= 0; default 1e-6.
        sigma2_damping: Damping of ``sigma2^{T+}`` (feature/s), >= 0; default 0.2.
        max_jacobian_step: Largest single update relative to ``||J||_F``, > 0; default 0.05.
        udot_gate: Skip the ``J`` update while ``max_j |udot_j| / limit_j > udot_gate`` (1/s: limits per second of
            the filtered input rate), >= 0; default 0 (off; see the module docstring).
        **kwargs: Those of :class:`~baselines.controllers.base.ShapeServoController`.

    Raises:
        TypeError: if an argument has the wrong type (a bool or a string for a number, a non-real gain).
        ValueError: if a value is out of its range or not finite, or a gain not positive (definite).

    """

    def __init__(
        self,
        *,
        k1: float | np.ndarray = 10.0,
        k2: float | np.ndarray = 10.0,
        chi: float = 1e-3,
        gamma: float = 1.0,
        beta0: float = 1e-3,
        u_min: float = 1e-3,
        u_reg: float = 0.06,
        sigma2_min: float = 1e-6,
        sigma2_damping: float = 0.2,
        max_jacobian_step: float = 0.05,
        udot_gate: float = 0.0,
        **kwargs: Any,
    ) -> None:
        n = check_int(kwargs.get("n_features", N_FEATURES), "n_features", low=1)
        self.K1 = as_gain_matrix(k1, n, "k1")
        self.K2 = as_gain_matrix(k2, n, "k2")
        self._K1_inv = np.linalg.inv(self.K1)
        self._K2_inv = np.linalg.inv(self.K2)
        super().__init__(
            chi=chi,
            gamma=gamma,
            beta0=beta0,
            u_min=u_min,
            u_reg=u_reg,
            sigma2_min=sigma2_min,
            sigma2_damping=sigma2_damping,
            max_jacobian_step=max_jacobian_step,
            udot_gate=udot_gate,
            **kwargs,
        )

    def _sigma2(self) -> np.ndarray:
        return self.K2 @ self.e2 + self.e2dot

    def _update_estimate(self) -> None:
        def direction(tnu: float, n2: float) -> np.ndarray:
            varpi = -self.sigma2 - self.e2ddot - self._sigma2_pinv_times(tnu * self.beta_hat, n2)
            return self.sddot - self._J @ self.udot - self._K2_inv @ varpi

        self._adapt(direction)

    def _control(self) -> np.ndarray:
        self.sigma1 = self.K1 @ self.e1 + self.sdot
        return self._pinv(self._K1_inv @ (-self.sigma1 - self.sddot))


class FTSMC(_AdaptiveSlidingMode):
    """Finite-time (non-singular terminal) sliding-mode control with adaptive Jacobian.

    Paper eq23a, eq25, eq31, eq49, with ``sig^k(x) = |x|^k sign(x)``, ``|x|^k`` elementwise and
    ``sgn(x)`` replaced by ``tanh(x / phi)`` when ``phi > 0`` (the default)::

        sigma1 = e1 + a1 sig^p1(e1dot) + b1 sig^q1(e1)                               (eq23a)
        u      = J^+ (-a1 p1 |e1dot|^(p1-1) e1ddot - eps1 sgn(sigma1)
                      - b1 q1 |e1|^(q1-1) e1dot + sd_dot)                              (eq25)
        sigma2 = e2 + a2 sig^p2(e2dot) + b2 sig^q2(e2)                               (eq23a)
        varpi  = sigma2^{T+} (tanh(||u||^2/chi) beta_hat ||u||^2 + ||sigma1||^2 / 4)
        J     += dt (sddot - J udot + eps2 sgn(sigma2) + varpi
                     + a2 p2 |e2dot|^(p2-1) e2ddot + b2 q2 |e2|^(q2-1) e2dot) u^+     (eq31)
        beta_hat += dt (tanh(||u||^2/chi) ||u||^2 - gamma beta_hat)                   (eq49)

    The reaching law makes ``J u ~ -eps1 tanh(sigma1/phi1)``: ``eps1`` is the feature speed far
    from the goal and ``eps1 / phi1`` the rate close to it (2 /s by default). The boundary layer
    ``phi1 = 0.2`` is wider than the feature errors of most components, so the ten components are
    weighed by their size rather than by their sign alone (with ``phi1 = 0.03`` the reaching law
    pushed a 0.04 error of a shape feature as hard as a 0.18 centroid error); ``phi1 = 0.1`` chattered
    (``docs/design_notes.md``).

    Args:
        a1: ``alpha_1`` (> 0); default 0.02.
        b1: ``beta_1`` (> 0); default 0.5.
        p1: Power in (1, 2); default 1.5.
        q1: Power ``> p1``; default 2.0.
        eps1: Reaching speed of ``sigma1`` (feature/s), > 0; default 0.4.
        phi1: Boundary layer (>= 0) of the ``tanh`` switch of ``sigma1``; ``0`` gives ``sign``; default 0.2.
        a2: ``alpha_2`` (> 0); default 0.02.
        b2: ``beta_2`` (> 0); default 0.5.
        p2: Power in (1, 2); default 1.5.
        q2: Power ``> p2``; default 2.0.
        eps2: Reaching speed of ``sigma2`` (feature/s^2), > 0; default 0.05.
        phi2: Boundary layer (>= 0) of the ``tanh`` switch of ``sigma2``; ``0`` gives ``sign``; default 0.02.
        chi: As for :class:`LSMC`; default 1e-3.
        gamma: As for :class:`LSMC`; default 1.
        beta0: As for :class:`LSMC`; default 1e-3.
        u_min: As for :class:`LSMC`; default 1e-3.
        u_reg: As for :class:`LSMC`; default 0.06.
        sigma2_min: As for :class:`LSMC`; default 1e-6.
        sigma2_damping: As for :class:`LSMC`; default 0.2.
        max_jacobian_step: As for :class:`LSMC`; default 0.05.
        udot_gate: As for :class:`LSMC`; default 0 (off).
        **kwargs: Those of :class:`~baselines.controllers.base.ShapeServoController`.

    Raises:
        TypeError: if an argument has the wrong type (a bool or a string for a number).
        ValueError: if a value is out of its range or not finite.

    """

    def __init__(
        self,
        *,
        a1: float = 0.02,
        b1: float = 0.5,
        p1: float = 1.5,
        q1: float = 2.0,
        eps1: float = 0.4,
        phi1: float = 0.2,
        a2: float = 0.02,
        b2: float = 0.5,
        p2: float = 1.5,
        q2: float = 2.0,
        eps2: float = 0.05,
        phi2: float = 0.02,
        chi: float = 1e-3,
        gamma: float = 1.0,
        beta0: float = 1e-3,
        u_min: float = 1e-3,
        u_reg: float = 0.06,
        sigma2_min: float = 1e-6,
        sigma2_damping: float = 0.2,
        max_jacobian_step: float = 0.05,
        udot_gate: float = 0.0,
        **kwargs: Any,
    ) -> None:
        for name, value in (("a1", a1), ("b1", b1), ("a2", a2), ("b2", b2), ("eps1", eps1), ("eps2", eps2)):
            setattr(self, name, check_real(value, name, low=0.0, low_open=True))
        for pname, p, qname, q in (("p1", p1, "q1", q1), ("p2", p2, "q2", q2)):
            p = check_real(p, pname, low=1.0, high=2.0, low_open=True, high_open=True)
            q = check_real(q, qname)
            if not q > p:
                raise ValueError(f"{qname} must be greater than {pname} = {p!r}, got {q!r}")
            setattr(self, pname, p)
            setattr(self, qname, q)
        self.phi1 = check_real(phi1, "phi1", low=0.0)
        self.phi2 = check_real(phi2, "phi2", low=0.0)
        super().__init__(
            chi=chi,
            gamma=gamma,
            beta0=beta0,
            u_min=u_min,
            u_reg=u_reg,
            sigma2_min=sigma2_min,
            sigma2_damping=sigma2_damping,
            max_jacobian_step=max_jacobian_step,
            udot_gate=udot_gate,
            **kwargs,
        )

    def _reset_law(self) -> None:
        super()._reset_law()
        self._sigma1_step = -1

    def _sigma1(self) -> np.ndarray:
        return self.e1 + self.a1 * sig(self.sdot, self.p1) + self.b1 * sig(self.e1, self.q1)

    def _sigma2(self) -> np.ndarray:
        return self.e2 + self.a2 * sig(self.e2dot, self.p2) + self.b2 * sig(self.e2, self.q2)

    def _update_estimate(self) -> None:
        self.sigma1 = self._sigma1()
        self._sigma1_step = self.step_count
        s1sq = float(self.sigma1 @ self.sigma1)

        def direction(tnu: float, n2: float) -> np.ndarray:
            varpi = self._sigma2_pinv_times(tnu * self.beta_hat + 0.25 * s1sq, n2)
            return (
                self.sddot
                - self._J @ self.udot
                + self.eps2 * _switch(self.sigma2, self.phi2)
                + varpi
                + self.a2 * self.p2 * _abs_pow(self.e2dot, self.p2 - 1.0) * self.e2ddot
                + self.b2 * self.q2 * _abs_pow(self.e2, self.q2 - 1.0) * self.e2dot
            )

        self._adapt(direction)

    def _control(self) -> np.ndarray:
        if self._sigma1_step != self.step_count:  # not yet computed by _update_estimate
            self.sigma1 = self._sigma1()
        sdot, e1 = self.sdot, self.e1
        b = (
            -self.a1 * self.p1 * _abs_pow(sdot, self.p1 - 1.0) * self.sddot
            - self.eps1 * _switch(self.sigma1, self.phi1)
            - self.b1 * self.q1 * _abs_pow(e1, self.q1 - 1.0) * sdot
        )
        return self._pinv(b)
