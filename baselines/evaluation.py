"""One harness that scores any ``predict()``-style policy on fixed task seeds (SPEC section 10).

A policy is anything with stable-baselines3's ``predict(observation, state=None, episode_start=None,
deterministic=True) -> (action, state)``: the reference controllers of :mod:`baselines.controllers`
and trained SB3 models alike. A policy that also has ``reset()`` is reset before each episode; one that
exposes ``jacobian`` (its current 10 x 6 estimate) has it recorded and, every ``oracle_every`` steps,
compared with the env's oracle :meth:`~shapeservo_gym.envs.ShapeServoEnv.deformation_jacobian`.
An episode counts as a success when ``||e1|| <= success_tolerance`` at some step without a failure; with
``terminate_on_success=False`` (the paper-style protocol of :mod:`baselines.suite`) the policy keeps
servoing to the end of the horizon, so the decay and settling times and the IAE are measured too.
The harness sees the env only through its public API; the policy sees only observations.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from shapeservo_gym import metrics

#: The documented evaluation task seeds: task i of every object is ``reset(seed=TASK_SEED_BASE + i)``.
TASK_SEED_BASE = 1000
DEFAULT_N_SEEDS = 10
#: The evaluation protocol's env options: the registered env (15 s horizon), servoing on after the first
#: success so that t_d, t_s and the IAE are measured over the whole horizon (paper Fig. 13/17).
EVAL_ENV_KWARGS: dict[str, Any] = {"terminate_on_success": False}


def task_seeds(n: int = DEFAULT_N_SEEDS) -> list[int]:
    """The first ``n`` fixed evaluation seeds: ``1000, 1001, ...``."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    return [TASK_SEED_BASE + i for i in range(n)]


class Policy(Protocol):
    """stable-baselines3's ``PolicyPredictor`` protocol."""

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Action for one observation."""
        ...


@dataclass
class EpisodeRecord:
    """Per-step record of one episode: index k = 0 is the reset observation."""

    env_id: str
    policy: str
    seed: int
    dt: float
    tolerance: float
    errors: np.ndarray  #: ||e1||, (T+1,)
    features: np.ndarray  #: s, (T+1, 10)
    goal_features: np.ndarray  #: s_d, (10,)
    velocities: np.ndarray  #: applied velocity (SI), (T, 6)
    contour_distance: np.ndarray  #: px, (T+1,)
    contours: list[np.ndarray]  #: every ``contour_every``-th contour (px), first and last always
    goal_contour: np.ndarray
    success: bool  #: ``||e1|| <= tolerance`` was reached at some step
    failure: str | None
    steps: int
    jacobians: np.ndarray | None = None  #: the policy's estimate after each step, (T, 10, 6)
    jacobian_error: dict[int, float] = field(default_factory=dict)  #: step -> relative error to the oracle

    def curves(self) -> dict[str, Any]:
        """The per-step signals the figures need (picklable, without the Jacobians)."""
        return {
            "errors": self.errors,
            "velocities": self.velocities,
            "contours": self.contours,
            "goal_contour": self.goal_contour,
            "dt": self.dt,
            "tolerance": self.tolerance,
            "seed": self.seed,
            "success": self.success,
            "failure": self.failure,
            "steps": self.steps,
        }

    def summary(self) -> dict[str, Any]:
        """The paper's indices for this episode (see :func:`shapeservo_gym.metrics.summarize_episode`)."""
        row = metrics.summarize_episode(self.errors, self.dt, self.tolerance)
        row.update(
            env_id=self.env_id,
            policy=self.policy,
            seed=self.seed,
            success=self.success,
            failure=self.failure or "",
            steps=self.steps,
            final_contour_distance=float(self.contour_distance[-1]),
            jacobian_error=(
                float(np.median(list(self.jacobian_error.values()))) if self.jacobian_error else float("nan")
            ),
        )
        return row


def run_episode(
    env: gym.Env,
    policy: Policy,
    seed: int,
    *,
    policy_name: str = "policy",
    contour_every: int = 5,
    oracle_every: int = 0,
    max_steps: int | None = None,
) -> EpisodeRecord:
    """Run one episode of ``policy`` on ``env`` from ``reset(seed=seed)`` and record it."""
    if contour_every < 1:
        raise ValueError(f"contour_every must be >= 1, got {contour_every}")
    if oracle_every < 0:
        raise ValueError(f"oracle_every must be >= 0, got {oracle_every}")
    unwrapped = env.unwrapped
    if hasattr(policy, "reset"):
        policy.reset()
    obs, info = env.reset(seed=seed)
    errors, feats, dists = [info["shape_error"]], [info["features"]], [info["contour_distance"]]
    contours, velocities, jacobians, jac_err = [info["contour"]], [], [], {}
    has_jacobian = hasattr(policy, "jacobian")
    state, episode_start = None, np.array([True])
    terminated = truncated = False
    k = 0
    while not (terminated or truncated):
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=True)
        episode_start = np.array([False])
        obs, _, terminated, truncated, info = env.step(np.asarray(action).reshape(-1))
        k += 1
        errors.append(info["shape_error"])
        feats.append(info["features"])
        dists.append(info["contour_distance"])
        velocities.append(info["velocity"])
        if k % contour_every == 0:
            contours.append(info["contour"])
        if has_jacobian:
            jacobians.append(np.array(policy.jacobian, dtype=np.float64))
            if oracle_every and k % oracle_every == 0 and info["failure"] is None:
                jac_err[k] = metrics.relative_jacobian_error(jacobians[-1], unwrapped.deformation_jacobian())
        if max_steps is not None and k >= max_steps:
            break
    if k % contour_every:
        contours.append(info["contour"])
    return EpisodeRecord(
        env_id=env.spec.id if env.spec else type(unwrapped).__name__,
        policy=policy_name,
        seed=seed,
        dt=unwrapped.control_dt,
        tolerance=unwrapped.success_tolerance,
        errors=np.array(errors),
        features=np.array(feats),
        goal_features=np.array(info["goal_features"]),
        velocities=np.array(velocities).reshape(-1, 6),
        contour_distance=np.array(dists),
        contours=contours,
        goal_contour=info["goal_contour"],
        success=bool(np.any(np.array(errors) <= unwrapped.success_tolerance)) and info["failure"] is None,
        failure=info["failure"],
        steps=k,
        jacobians=np.array(jacobians) if jacobians else None,
        jacobian_error=jac_err,
    )


def evaluate(
    env_id: str,
    policy: Policy,
    seeds: list[int] | None = None,
    *,
    policy_name: str = "policy",
    env_kwargs: dict[str, Any] | None = None,
    **episode_kwargs: Any,
) -> list[EpisodeRecord]:
    """Score ``policy`` on ``env_id`` over ``seeds`` (default :func:`task_seeds`)."""
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        return [
            run_episode(env, policy, seed, policy_name=policy_name, **episode_kwargs)
            for seed in (seeds if seeds is not None else task_seeds())
        ]
    finally:
        env.close()
