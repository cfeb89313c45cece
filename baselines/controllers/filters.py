"""Discrete derivative filters for noisy feature signals sampled every ``dt`` seconds.

The contour features jitter by about 0.004 (norm of the per-component std, i.e. about
``sigma = 0.0013`` per component) from frame to frame. A raw first difference at 30 Hz has a noise
std of ``sqrt(2) sigma / dt`` (about 0.055 /s per component, as large as the signal at full speed)
and a raw second difference ``sqrt(6) sigma / dt^2`` (about 2.9 /s^2): the controllers never use them
unfiltered.

:class:`LowPassDifferentiator` (the default everywhere) is a first-order low-pass of the finite
difference,

    d_k = (x_k - x_{k-1}) / dt,        y_k = y_{k-1} + alpha (d_k - y_{k-1}),
    alpha = dt / (tau + dt),

the backward-Euler discretisation of ``Y(s) = s / (tau s + 1) X(s)``. For white measurement noise of
std ``sigma`` its output std is ``sigma alpha / dt * sqrt(1 + alpha / (2 - alpha))``, i.e. about
``sigma / tau`` for ``tau >> dt``: with ``tau = 0.1`` s about 0.011 /s per component, a fifth of
the raw difference, at a lag of ``tau``. Cascading two of them gives the second derivative.
The filter is linear and time-invariant, so filtering the commanded velocity with the same
filter ("matched filtering" of the regressor) keeps ``sdot_f = J u_f`` exact on a linear plant.

:class:`LevantDifferentiator` is Levant's second-order robust exact differentiator (Levant 2003),
explicitly Euler-discretised; it is optional (nonlinear, so it cannot be matched on the regressor).
"""

from __future__ import annotations

import numpy as np

from shapeservo_gym.validation import check_real, real_array

#: Levant's recommended gains (lambda_0, lambda_1, lambda_2) for the second-order differentiator.
LEVANT_GAINS: tuple[float, float, float] = (1.1, 1.5, 2.0)


def lowpass_alpha(dt: float, tau: float) -> float:
    """Smoothing factor ``alpha = dt / (tau + dt)`` of a first-order low-pass (``tau = 0`` gives 1).

    Args:
        dt: Sample period (s), > 0.
        tau: Time constant (s), >= 0.

    Raises:
        TypeError: if ``dt`` or ``tau`` is not a real number.
        ValueError: if it is out of range or not finite.
    """
    check_real(dt, "dt", low=0.0, low_open=True)
    check_real(tau, "tau", low=0.0)
    return float(dt / (tau + dt))


class LowPass:
    """First-order low-pass ``y_k = y_{k-1} + alpha (x_k - y_{k-1})``, started at ``y_0 = x_0``.

    Args:
        dt: Sample period (s), > 0.
        tau: Time constant (s), >= 0; ``alpha = dt / (tau + dt)``; ``tau = 0`` passes the input through.

    Raises:
        TypeError: if ``dt`` or ``tau`` is not a real number.
        ValueError: if it is out of range or not finite.

    """

    def __init__(self, dt: float, tau: float) -> None:
        self.alpha = lowpass_alpha(dt, tau)
        self.dt = float(dt)
        self.tau = float(tau)
        self.value: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the state; the next input initialises the output."""
        self.value = None

    def update(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample and return the filtered value (a new array)."""
        x = real_array(x, "x", finite=False)
        if self.value is None:
            self.value = x.copy()
        else:
            self.value = self.value + self.alpha * (x - self.value)
        return self.value


class LowPassDifferentiator:
    """Low-pass filtered finite difference ``y_k = y_{k-1} + alpha ((x_k - x_{k-1})/dt - y_{k-1})``.

    The first sample gives ``y = 0`` (no difference yet); ``y`` starts from zero, which matches a
    signal that was at rest before the first sample.

    Args:
        dt: Sample period (s), > 0.
        tau: Time constant (s, >= 0) of the low-pass; ``tau = 0`` gives the raw backward difference.

    Raises:
        TypeError: if ``dt`` or ``tau`` is not a real number.
        ValueError: if it is out of range or not finite.

    """

    def __init__(self, dt: float, tau: float) -> None:
        self.alpha = lowpass_alpha(dt, tau)
        self.dt = float(dt)
        self.tau = float(tau)
        self._last: np.ndarray | None = None
        self.value: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the previous sample and the filtered derivative."""
        self._last = None
        self.value = None

    def update(self, x: np.ndarray) -> np.ndarray:
        """Take one sample ``x_k`` and return the filtered derivative ``y_k`` (a new array)."""
        x = real_array(x, "x", finite=False)
        if self._last is None:
            self._last = x.copy()
            self.value = np.zeros_like(x)
            return self.value
        raw = (x - self._last) / self.dt
        self._last = x.copy()
        self.value = self.value + self.alpha * (raw - self.value)
        return self.value


def _sig(x: np.ndarray, k: float) -> np.ndarray:
    return np.abs(x) ** k * np.sign(x)


class LevantDifferentiator:
    """Second-order robust exact differentiator (Levant 2003), Euler-discretised, elementwise.

    With ``f`` the input and ``L`` a bound on ``|f'''|``::

        v0 = -l2 L^(1/3) sig^(2/3)(z0 - f) + z1
        v1 = -l1 L^(1/2) sig^(1/2)(z1 - v0) + z2
        z0 += dt v0,  z1 += dt v1,  z2 += -dt l0 L sign(z2 - v1)

    so that ``z0 ~ f``, ``z1 ~ f'``, ``z2 ~ f''`` after a finite transient, with
    ``(l0, l1, l2) = (1.1, 1.5, 2.0)``. In noise of amplitude ``eps`` the errors scale like
    ``L^(1/3) eps^(2/3)`` and ``L^(2/3) eps^(1/3)`` for the first and second derivative.

    Args:
        dt: Sample period (s), > 0.
        lipschitz: ``L`` (> 0), bound on the third derivative of the input (units of the input per s^3).

    Raises:
        TypeError: if ``dt`` or ``lipschitz`` is not a real number.
        ValueError: if it is not positive or not finite.

    """

    def __init__(self, dt: float, lipschitz: float) -> None:
        self.dt = check_real(dt, "dt", low=0.0, low_open=True)
        self.lipschitz = check_real(lipschitz, "lipschitz", low=0.0, low_open=True)
        self.z: np.ndarray | None = None  # (3, n): value, first and second derivative

    def reset(self) -> None:
        """Forget the state; the next sample initialises ``z0 = f``, ``z1 = z2 = 0``."""
        self.z = None

    def update(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Take one sample and return ``(first derivative, second derivative)`` estimates."""
        x = real_array(x, "x", finite=False)
        if self.z is None:
            self.z = np.zeros((3,) + x.shape)
            self.z[0] = x
            return self.z[1].copy(), self.z[2].copy()
        l0, l1, l2 = LEVANT_GAINS
        L = self.lipschitz
        z0, z1, z2 = self.z
        v0 = -l2 * L ** (1.0 / 3.0) * _sig(z0 - x, 2.0 / 3.0) + z1
        v1 = -l1 * L**0.5 * _sig(z1 - v0, 0.5) + z2
        v2 = -l0 * L * np.sign(z2 - v1)
        self.z = np.stack((z0 + self.dt * v0, z1 + self.dt * v1, z2 + self.dt * v2))
        return self.z[1].copy(), self.z[2].copy()
