"""The shape-servoing task: starts, goals, success, reward and termination (one object).

As panda-gym composes ``RobotTaskEnv`` from a robot and a ``Task``, :class:`~shapeservo_gym.envs.ShapeServoEnv`
composes a :class:`~shapeservo_gym.sim.Scene` (physics), a
:class:`~shapeservo_gym.envs.observation.ContourObserver` (camera -> contour -> features) and a
:class:`ShapeServoTask`, and takes its Gymnasium-Robotics ``GoalEnv`` methods (``compute_reward``,
``compute_terminated``, ``compute_truncated``) from the task. The task owns the goal configuration, the
success tolerance, the reward type, the termination rule and the current :class:`~shapeservo_gym.tasks.Goal`;
it samples starts and goals on the scene it is handed, through the observers it was built with.

Success has one definition, :func:`shapeservo_gym.metrics.within_tolerance` on ``||s - s_d||`` (float64 norm
of the float32 observation), and no failure; the metrics and the evaluation harness call the same function.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from shapeservo_gym.envs.observation import ContourObserver, feature_noise_floor, subpixel_grid
from shapeservo_gym.metrics import within_tolerance
from shapeservo_gym.sim import Scene
from shapeservo_gym.tasks import REWARD_TYPES, Goal, GoalConfig, drive_to, sample_goal, shape_error
from shapeservo_gym.validation import check_bool, check_choice, check_real

__all__ = ["ShapeServoTask"]

#: Sub-pixel shifts of the goal sampler's noise-floor test (3 x 3 grid).
_FLOOR_SHIFTS = subpixel_grid(3)


class ShapeServoTask:
    """Goals, success, reward and termination of shape servoing, vectorised as Gymnasium-Robotics expects.

    Args:
        config: how starts and goals are drawn (:class:`~shapeservo_gym.tasks.GoalConfig`); its feature-space
            thresholds left None are filled in from the observer's feature set (``task.config`` holds the result;
            the default set's for an observer without one).
        observer: the env's observer; starts and goals are observed through it without camera noise.
        floor_observer: an image-path observer for the noise-floor test of candidate goals.
        velocity_limits: the (6,) gripper velocity limits (SI) the goal drives respect.
        rigid: the object is one rigid body (goals are one SE(2) motion of it).
        tolerance: success tolerance on ``||s - s_d||`` (> 0).
        reward_type: ``"dense"`` (``-||s - s_d||``) or ``"sparse"`` (0 on success, else -1).
        terminate_on_success: whether success terminates an episode (a failure always does).

    """

    def __init__(
        self,
        config: GoalConfig,
        observer: ContourObserver,
        floor_observer: ContourObserver,
        velocity_limits: np.ndarray,
        rigid: bool,
        tolerance: float,
        reward_type: str,
        terminate_on_success: bool,
    ) -> None:
        if not isinstance(config, GoalConfig):
            raise TypeError(f"goal_config must be a GoalConfig, got {type(config).__name__}")
        self.reward_type = check_choice(reward_type, "reward_type", REWARD_TYPES)
        self.tolerance = tolerance
        self.terminate_on_success = terminate_on_success
        self.config = config.for_feature_set(getattr(observer, "feature_set", None))
        self.observer = observer
        self.floor_observer = floor_observer
        self.velocity_limits = np.asarray(velocity_limits, dtype=np.float64)
        self.rigid = check_bool(rigid, "rigid")
        self.goal: Goal | None = None

    @property
    def tolerance(self) -> float:
        """Success tolerance on ``||s - s_d||``, a finite float > 0 (settable)."""
        return self._tolerance

    @tolerance.setter
    def tolerance(self, value: float) -> None:
        self._tolerance = check_real(value, "success_tolerance", low=0.0, low_open=True)

    @property
    def terminate_on_success(self) -> bool:
        """Whether success terminates an episode (a bool, settable); a failure always does."""
        return self._terminate_on_success

    @terminate_on_success.setter
    def terminate_on_success(self, value: bool) -> None:
        self._terminate_on_success = check_bool(value, "terminate_on_success")

    # ------------------------------------------------------------------ starts and goals
    def observe(self, scene: Scene) -> tuple[np.ndarray, np.ndarray] | None:
        """Noise-free ``(contour, features)`` of ``scene`` through the env's contour source, or None."""
        return self.observer.observe(scene.outline())

    def noise_floor(self, scene: Scene) -> float:
        """Feature noise floor of a settled scene on the image path (3 x 3 sub-pixel shifts)."""
        return feature_noise_floor(self.floor_observer, scene.outline(), _FLOOR_SHIFTS)

    def deform_start(self, scene: Scene, rng: np.random.Generator, poses: np.ndarray | None = None) -> Scene:
        """The start: ``scene`` driven to ``poses`` (in place), else a random reachable deformation of it."""
        if poses is not None:
            if not drive_to(scene, poses, self.velocity_limits, self.config):
                raise ValueError("start_gripper_poses is not reachable (clamped, slipped or failed)")
            return scene
        _, start = sample_goal(
            scene, rng, self.config, self.velocity_limits, self.observe, self.rigid, noise_floor=self.noise_floor
        )
        return start

    def reset_goal(
        self, scene: Scene, rng: np.random.Generator, start_features: np.ndarray, poses: np.ndarray | None = None
    ) -> Goal:
        """Draw the episode's goal from ``scene`` (left untouched), or drive a copy to ``poses``; keep it."""
        if poses is None:
            self.goal, _ = sample_goal(
                scene,
                rng,
                self.config,
                self.velocity_limits,
                self.observe,
                self.rigid,
                start_features=start_features,
                noise_floor=self.noise_floor,
            )
            return self.goal
        candidate = scene.copy()
        observed = self.observe(candidate) if drive_to(candidate, poses, self.velocity_limits, self.config) else None
        if observed is None:
            raise ValueError("goal_gripper_poses is not reachable (clamped, slipped, failed or out of view)")
        self.goal = Goal(candidate.gripper_poses(), observed[0], observed[1], candidate.outline())
        return self.goal

    # ------------------------------------------------------------------ the GoalEnv contract
    def outcome(self, achieved_goal: Any, desired_goal: Any, failure: str | None) -> tuple[float, bool, float, bool]:
        """One transition, the norm computed once: ``(||s - s_d||, is_success, reward, terminated)``.

        What ``step()`` uses; the same helpers as the vectorised methods below, so the values are theirs.
        """
        error = shape_error(achieved_goal, desired_goal)
        failed = failure is not None
        success = self._success(error, failed)
        return float(error), bool(success), float(self._reward(error)), bool(self._terminated(success, failed))

    def is_success(self, achieved_goal: Any, desired_goal: Any, info: Any = None) -> bool | np.ndarray:
        """``||s - s_d|| <= tolerance`` and no failure in ``info``; a bool, or a bool array for a batch."""
        error = shape_error(achieved_goal, desired_goal)
        return _scalar_or_array(self._success(error, _failed(info, np.shape(error))))

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> np.ndarray | float:
        """Dense ``-||s - s_d||`` or sparse ``0 / -1`` (HER convention); float32 values, vectorised.

        A batch gives a float32 array, a single pair a Python float of the same float32 value. ``info`` is
        not used (a failure does not change the reward), as in Gymnasium-Robotics.
        """
        reward = self._reward(shape_error(achieved_goal, desired_goal))
        return reward if np.ndim(reward) else float(reward)

    def compute_terminated(self, achieved_goal: Any, desired_goal: Any, info: Any) -> bool | np.ndarray:
        """Success (when ``terminate_on_success``) or a failure (``info["failure"]`` not None); vectorised."""
        error = shape_error(achieved_goal, desired_goal)
        failed = _failed(info, np.shape(error))
        return _scalar_or_array(self._terminated(self._success(error, failed), failed))

    def compute_truncated(self, achieved_goal: Any, desired_goal: Any, info: Any) -> bool | np.ndarray:
        """Always False: the time limit is Gymnasium's ``TimeLimit`` wrapper (450 steps at registration)."""
        shape = np.shape(shape_error(achieved_goal, desired_goal))
        return False if not shape else np.zeros(shape, dtype=bool)

    def _success(self, error: Any, failed: Any) -> np.ndarray:
        return np.logical_and(within_tolerance(error, self.tolerance), np.logical_not(failed))

    def _reward(self, error: Any) -> np.ndarray:
        if self.reward_type == "sparse":
            return np.where(within_tolerance(error, self.tolerance), 0.0, -1.0).astype(np.float32)
        return np.negative(error).astype(np.float32)

    def _terminated(self, success: Any, failed: Any) -> np.ndarray:
        return np.logical_or(success, failed) if self.terminate_on_success else np.asarray(failed)


def _scalar_or_array(x: np.ndarray) -> bool | np.ndarray:
    return bool(x) if np.ndim(x) == 0 else x


def _failed(info: Any, shape: tuple[int, ...]) -> np.ndarray:
    """Where ``info`` reports a failure, broadcast to ``shape``.

    ``info`` is None, one info dict, a dict of per-env arrays (a vector env), or a sequence of info dicts
    (a batch of transitions, as HER relabels them).
    """
    if info is None:
        return np.zeros(shape, dtype=bool)
    if isinstance(info, Mapping):
        f = info.get("failure")
        failed = np.array([x is not None for x in f]) if isinstance(f, (list, tuple, np.ndarray)) else f is not None
    else:
        failed = np.array([i.get("failure") is not None for i in np.ravel(info)]).reshape(np.shape(info))
    return np.broadcast_to(failed, shape)
