"""Privileged upper bounds for the reference controllers (SPEC section 8): *oracles*, not controllers.

Both read the simulator through the unwrapped env, which no real robot can; they are marked as oracles
in every table and excluded from rankings. They tell a controller's gap from the task's limit:

- :class:`OracleJacobianServo` (``"Oracle-J"``): the visual-servoing law ``u = -k J^+ e1`` of
  :class:`~baselines.controllers.RLS` on the env's *true* Jacobian
  (:meth:`~shapeservo_gym.envs.ShapeServoEnv.deformation_jacobian`, quasi-static), refreshed every
  ``refresh`` steps. No exploration. The best a Jacobian-based law can do with these features: a gap
  between a controller and Oracle-J comes from its estimator or its law.
- :class:`OracleFTSMC` (``"Oracle-FTSMC"``): FTSMC's own law, hold band and output stage on that true
  Jacobian (:func:`law_on_oracle_jacobian`): ``J(0)`` from the oracle when the law starts (no exploration),
  then set to it again every ``refresh`` steps of the law; no estimator. What FTSMC would do with a perfect
  estimate: where it misses FTSMC's target, no estimator can meet it with FTSMC's law and these features.
- :class:`PoseServo` (``"Oracle-pose"``): drives the grippers along a straight line in pose space to the
  goal's gripper poses (``env.unwrapped.goal.gripper_poses``), the path the goal sampler itself took
  (projected onto the loop-closure constraint of the box and the wallet, as there), then stops. What
  the task itself allows: a gap between Oracle-J and Oracle-pose is the features' limit (shapes they
  cannot tell apart, local minima of ``||e1||``).

Both share the controllers' output stage (uniform saturation into the limits, ``velocity_to_action``)
and the hold band of :class:`~baselines.controllers.base.ShapeServoController` where it applies.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.controllers.base import N_INPUTS, ShapeServoController, damped_pinv_solve, env_feature_dim
from baselines.controllers.sliding_mode import FTSMC
from shapeservo_gym.actions import velocity_to_action
from shapeservo_gym.tasks import project_to_closure
from shapeservo_gym.validation import check_int, check_real

__all__ = ["ORACLES", "OracleFTSMC", "OracleJacobianServo", "PoseServo", "law_on_oracle_jacobian"]


def _saturate(u: np.ndarray, limits: np.ndarray) -> np.ndarray:
    ratio = float(np.max(np.abs(u) / limits))
    return u / ratio if ratio > 1.0 else u


class _Oracle:
    """SB3-style ``predict`` over a privileged reference to the env (``oracle = True``)."""

    oracle = True

    def __init__(self, env: Any) -> None:
        self.env = env
        base = env.unwrapped
        self.n_features = env_feature_dim(env)  #: the env's feature dimension n (the Jacobian is n x 6)
        self.control_dt = float(base.control_dt)
        self.velocity_limits = np.asarray(base.velocity_limits, dtype=np.float64)
        self.reset()

    @classmethod
    def from_env(cls, env: Any, **kwargs: Any) -> _Oracle:
        """Build on ``env`` (kept: the oracle reads its simulator every step)."""
        return cls(env, **kwargs)

    def reset(self) -> None:
        """Forget the episode."""
        self.step_count = 0

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]:
        """``(action, state)`` for the env's current state (``observation`` gives ``e1`` only)."""
        if episode_start is not None and bool(np.any(episode_start)):
            self.reset()
        s = np.asarray(observation["achieved_goal"], dtype=np.float64).reshape(-1)
        s_d = np.asarray(observation["desired_goal"], dtype=np.float64).reshape(-1)
        if s.shape != (self.n_features,) or s_d.shape != (self.n_features,):
            raise ValueError(
                f"observation goals must have {self.n_features} components (the env's), got {s.shape} and {s_d.shape}"
            )
        u = _saturate(self._velocity(s - s_d), self.velocity_limits)
        self.step_count += 1
        action = velocity_to_action(u, self.velocity_limits)
        batched = np.ndim(observation["achieved_goal"]) == 2
        return (action[None, :] if batched else action), state

    def _velocity(self, e1: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class OracleJacobianServo(_Oracle):
    """``u = -k L (J L)^+_damped e1`` on the env's true, quasi-static Jacobian (privileged).

    Args:
        env: The env being servoed, a ``gymnasium.Env`` (its unwrapped ``deformation_jacobian`` is called).
        gain: ``k`` (1/s), > 0; default 2 (as :class:`~baselines.controllers.RLS`).
        damping: Relative damping of the pseudo-inverse, as the controllers', >= 0; default 0.05.
        refresh: Steps between two oracle calls, an int >= 1; default 10. Each call settles 12 probe copies of
            the scene for 90 steps (about 125 ms on the cable), so the main job uses ``refresh=30``
            (:data:`baselines.suite.ORACLE_KWARGS`).
        hold_band: Below this ``||e1||`` (>= 0) the servo stops; default 0 (off: the oracle servos on to the
            noise floor).

    Raises:
        TypeError: if an argument has the wrong type (a bool or a string for a number, a float for
            ``refresh``).
        ValueError: if a value is out of its range or not finite.

    """

    def __init__(
        self, env: Any, *, gain: float = 2.0, damping: float = 0.05, refresh: int = 10, hold_band: float = 0.0
    ) -> None:
        self.gain = check_real(gain, "gain", low=0.0, low_open=True)
        self.damping = check_real(damping, "damping", low=0.0)
        self.refresh = check_int(refresh, "refresh", low=1)
        self.hold_band = check_real(hold_band, "hold_band", low=0.0)
        super().__init__(env)

    def reset(self) -> None:
        """Forget the episode (the Jacobian is fetched again at the next step)."""
        super().reset()
        self._J: np.ndarray | None = None

    def _velocity(self, e1: np.ndarray) -> np.ndarray:
        if self.hold_band and float(np.linalg.norm(e1)) <= self.hold_band:
            return np.zeros_like(self.velocity_limits)
        if self._J is None or self.step_count % self.refresh == 0:
            try:
                self._J = self.env.unwrapped.deformation_jacobian(method="quasi_static")
            except RuntimeError:  # a probe left the view: keep the last Jacobian
                if self._J is None:
                    return np.zeros_like(self.velocity_limits)
        lim = self.velocity_limits
        return -self.gain * lim * damped_pinv_solve(self._J * lim, e1, self.damping)


class PoseServo(_Oracle):
    """Straight-line pose servo to the goal's gripper poses (privileged).

    ``u = (p(t + dt) - p(t)) / dt`` toward the waypoint ``p + min(1, k dt) (p_goal - p)`` projected onto
    the object's loop-closure constraint (box, wallet), then saturated uniformly: a first-order approach
    at rate ``k`` (1/s, default 3) that becomes a constant-speed straight line whenever it saturates.
    Angles are wrapped to the shortest turn.

    Args:
        env: The env being servoed (its unwrapped ``scene`` and ``goal`` are read).
        gain: ``k`` (1/s), > 0; default 3.

    Raises:
        TypeError: if ``gain`` is not a real number.
        ValueError: if it is not positive or not finite.
    """

    def __init__(self, env: Any, *, gain: float = 3.0) -> None:
        self.gain = check_real(gain, "gain", low=0.0, low_open=True)
        super().__init__(env)

    def _velocity(self, e1: np.ndarray) -> np.ndarray:
        base = self.env.unwrapped
        poses = base.scene.gripper_poses()
        delta = base.goal.gripper_poses - poses
        delta[:, 2] = (delta[:, 2] + np.pi) % (2.0 * np.pi) - np.pi
        step = delta * min(1.0, self.gain * self.control_dt)
        # the largest step the limits allow along this direction, then onto the closure constraint
        ratio = float(np.max(np.abs(step.reshape(6)) / (self.velocity_limits * self.control_dt)))
        if ratio > 1.0:
            step /= ratio
        waypoint = project_to_closure(base.scene, poses + step)
        return (waypoint - poses).reshape(6) / self.control_dt


def law_on_oracle_jacobian(controller: type[ShapeServoController]) -> type[ShapeServoController]:
    """A privileged subclass of ``controller``: its law on the env's quasi-static Jacobian, no estimator.

    The subclass is built with ``from_env(env, refresh=30, **controller_kwargs)`` (``refresh``: an int >= 1).
    When its law starts (at the first step: there is no exploration) ``J(0)`` is
    ``env.unwrapped.deformation_jacobian(method="quasi_static")``; then, at every step of the law that is not
    held whose count is a multiple of ``refresh``, ``J`` is set to it again instead of the controller's
    estimator update. The law, its hold band, stall rule and output stage are the controller's. A probe that
    leaves the view keeps the last ``J``. The diagnosis ``shapeservo tune --oracle-refresh N`` runs the same
    class for every controller; the main job runs :class:`OracleFTSMC`.
    """

    class LawOnOracleJacobian(controller):  # type: ignore[misc, valid-type]
        oracle = True

        def __init__(self, oracle_env: Any, *, refresh: int = 30, **kwargs: Any) -> None:
            self.env = oracle_env
            self.refresh = check_int(refresh, "refresh", low=1)
            if "initial_jacobian" in kwargs:
                raise TypeError("initial_jacobian is not an option here: J(0) comes from the oracle")
            n = kwargs.get("n_features", env_feature_dim(oracle_env))
            super().__init__(initial_jacobian=np.zeros((n, N_INPUTS)), **kwargs)

        @classmethod
        def from_env(cls, env: Any, **kwargs: Any) -> Any:
            """Build on ``env`` (kept: the oracle reads its simulator), as the controller's ``from_env``."""
            return super().from_env(env, oracle_env=env, jacobian_prior=False, **kwargs)

        def _oracle_jacobian(self) -> np.ndarray | None:
            try:
                return self.env.unwrapped.deformation_jacobian(method="quasi_static")
            except RuntimeError:  # a probe left the view
                return None

        def _start_control(self, s: np.ndarray, r: np.ndarray) -> None:
            J0 = self._oracle_jacobian()
            if J0 is not None:
                self.initial_jacobian = J0
            super()._start_control(s, r)

        def _update_estimate(self) -> None:
            if self.step_count % self.refresh == 0:
                J = self._oracle_jacobian()
                if J is not None:
                    self._set_jacobian(J)

    LawOnOracleJacobian.__name__ = LawOnOracleJacobian.__qualname__ = f"Oracle{controller.__name__}"
    LawOnOracleJacobian.__doc__ = (
        f"{controller.__name__}'s law on the env's true quasi-static Jacobian (privileged): see "
        ":func:`law_on_oracle_jacobian`."
    )
    return LawOnOracleJacobian


#: FTSMC's law on the true Jacobian (``"Oracle-FTSMC"``): the upper bound of FTSMC's targets.
OracleFTSMC = law_on_oracle_jacobian(FTSMC)

#: Oracle name -> class (privileged; marked as oracles wherever they appear).
ORACLES: dict[str, type] = {"Oracle-J": OracleJacobianServo, "Oracle-pose": PoseServo, "Oracle-FTSMC": OracleFTSMC}
