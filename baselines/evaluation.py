"""One harness that scores any ``predict()``-style policy on fixed task seeds (SPEC section 10).

A policy is anything with stable-baselines3's ``predict(observation, state=None, episode_start=None,
deterministic=True) -> (action, state)``: the reference controllers of :mod:`baselines.controllers`,
the privileged oracles of :mod:`baselines.controllers.oracles` and trained SB3 models alike. A policy
that also has ``reset()`` is reset before each episode; one that exposes ``jacobian`` (its current
10 x 6 estimate) has it recorded and, every ``oracle_every`` steps, compared with the env's quasi-static
oracle :meth:`~shapeservo_gym.envs.ShapeServoEnv.deformation_jacobian` (``method="quasi_static"``).

Success words are those of :mod:`shapeservo_gym.metrics` and nothing else (one definition each):
*held* (inside the tolerance at the last step and on 90% of the last 2 s, no failure), the headline;
*reached* (inside at some step); the last entry time; the saturation share after the first reach; the
final contour distance to the goal and to its mirror image, and *mirror end*. With
``terminate_on_success=False`` (the protocol of :mod:`baselines.suite`) the policy keeps servoing to the
end of the horizon, so holding, the decay and settling times and the IAE are measured over it.

Seeds: task ``i`` of an object is ``reset(seed=base + i)``. Reports use the **reporting seeds**
(:func:`task_seeds`, 1000 and up); every default of a controller or of the protocol is chosen on the
**tuning seeds** (:func:`tuning_seeds`, 2000 and up) only, never by looking at a reporting task.
Policies named in :data:`baselines.controllers.oracles.ORACLES` (or with ``oracle = True``) read the
simulator: they are marked ``oracle`` in every record and row and excluded from rankings.
The harness sees the env only through its public API.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from shapeservo_gym import metrics
from shapeservo_gym.validation import check_int

#: Reporting seeds: task i of every object in a report is ``reset(seed=REPORTING_SEED_BASE + i)``.
REPORTING_SEED_BASE = 1000
#: Tuning seeds: defaults (gains, filters, protocol options) are chosen on ``TUNING_SEED_BASE + i`` only.
TUNING_SEED_BASE = 2000
#: The name of :data:`REPORTING_SEED_BASE` before tuning seeds were kept apart.
TASK_SEED_BASE = REPORTING_SEED_BASE
DEFAULT_N_SEEDS = 10
_MAX_SEEDS = TUNING_SEED_BASE - REPORTING_SEED_BASE  # the two ranges never overlap
#: The evaluation protocol's env options: the registered env (15 s horizon), servoing on after the first
#: success so that holding, t_d, t_s and the IAE are measured over the whole horizon (paper Fig. 13/17).
EVAL_ENV_KWARGS: dict[str, Any] = {"terminate_on_success": False}


def _seeds(base: int, n: int, high: int = _MAX_SEEDS) -> list[int]:
    return [base + i for i in range(check_int(n, "n", low=1, high=high))]


def task_seeds(n: int = DEFAULT_N_SEEDS, first: int = 0) -> list[int]:
    """``n`` reporting seeds from ``1000 + first``: ``1000, 1001, ...`` (the tasks every report is computed on).

    ``first > 0`` skips the first ``first`` reporting seeds: a replication of a report on reporting tasks it has
    not used (``first=30`` after the main job's 30 seeds per object), never on tuning seeds.

    Raises:
        TypeError: if ``n`` or ``first`` is not an int (a bool or a float included).
        ValueError: unless ``1 <= n`` and ``0 <= first`` with ``first + n <= 1000`` (beyond, the seeds would run
            into the tuning seeds).
    """
    first = check_int(first, "first", low=0, high=_MAX_SEEDS - 1)
    return _seeds(REPORTING_SEED_BASE + first, n, _MAX_SEEDS - first)


#: The reporting seeds under the name that says what they are for.
reporting_seeds = task_seeds


def tuning_seeds(n: int = DEFAULT_N_SEEDS, first: int = 0) -> list[int]:
    """``n`` tuning seeds from ``2000 + first``: ``2000, 2001, ...``, the only tasks defaults may be chosen on.

    Disjoint from :func:`task_seeds` for any ``n`` (both are capped at 1000 seeds). Tune a controller or
    a protocol option on these, then report on :func:`task_seeds`. ``first > 0`` skips the first ``first``
    tuning seeds: a check of a choice made on the first ``first`` on tuning tasks it was not chosen on.

    Raises:
        TypeError: if ``n`` or ``first`` is not an int (a bool or a float included).
        ValueError: unless ``1 <= n`` and ``0 <= first`` with ``first + n <= 1000``.
    """
    first = check_int(first, "first", low=0, high=_MAX_SEEDS - 1)
    return _seeds(TUNING_SEED_BASE + first, n, _MAX_SEEDS - first)


def oracle_names() -> tuple[str, ...]:
    """Names of the privileged policies (:data:`baselines.controllers.oracles.ORACLES`)."""
    from baselines.controllers.oracles import ORACLES

    return tuple(ORACLES)


def is_oracle(policy: Any = None, name: str | None = None) -> bool:
    """True for a privileged policy: its ``name`` is in ``ORACLES``, or the object has ``oracle = True``."""
    return bool((name is not None and name in oracle_names()) or getattr(policy, "oracle", False))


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
    """Per-step record of one episode: index k = 0 is the reset observation, ``steps`` control steps follow.

    The success words and every other metric are computed from these arrays by
    :func:`shapeservo_gym.metrics.summarize_episode` (:meth:`summary`), nowhere else.
    """

    env_id: str
    policy: str
    seed: int
    dt: float
    tolerance: float
    errors: np.ndarray  #: ||e1||, (T+1,)
    features: np.ndarray  #: s, (T+1, 10)
    goal_features: np.ndarray  #: s_d, (10,)
    velocities: np.ndarray  #: applied velocity (SI), (T, 6)
    contours: list[np.ndarray]  #: every ``contour_every``-th contour (px), first and last always
    goal_contour: np.ndarray
    failure: str | None
    steps: int  #: T, the control steps (``len(errors) - 1``)
    velocity_limits: np.ndarray | None = None  #: the env's limits (SI, (6,)), for the saturation share
    oracle: bool = False  #: a privileged policy (reads the simulator): never ranked
    jacobians: np.ndarray | None = None  #: the policy's estimate after each step, (T, 10, 6)
    jacobian_error: dict[int, float] = field(default_factory=dict)  #: step -> relative error to the oracle

    @property
    def reached(self) -> bool:
        """:func:`shapeservo_gym.metrics.reached`: ``||e1|| <= tolerance`` at some step."""
        return metrics.reached(self.errors, self.tolerance)

    @property
    def held(self) -> bool:
        """:func:`shapeservo_gym.metrics.held`: inside at the end and on 90% of the last 2 s, no failure."""
        return metrics.held(self.errors, self.tolerance, self.dt, failure=self.failure)

    @property
    def final_contour_distance(self) -> float:
        """:func:`shapeservo_gym.metrics.contour_distance` of the last contour to the goal contour (px)."""
        return metrics.contour_distance(self.contours[-1], self.goal_contour)

    @property
    def success(self) -> bool:
        """Alias of :attr:`reached`, kept for the callers written before *reached* and *held* existed."""
        return self.reached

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
            "held": self.held,
            "reached": self.reached,
            "success": self.success,
            "oracle": self.oracle,
            "failure": self.failure,
            "steps": self.steps,
            "final_contour_distance": self.final_contour_distance,
        }

    def summary(self) -> dict[str, Any]:
        """One row: :func:`shapeservo_gym.metrics.summarize_episode` plus the episode's identity.

        Keys: ``held``, ``reached``, ``last_entry_time``, ``saturation_share`` (with the velocity limits),
        ``final_contour_distance``, ``mirror_distance``, ``mirror_end``, the paper's ``T_max``, ``t_d``,
        ``t_s``, ``IAE``, ``initial_error``, ``final_error``, ``min_error``, ``steps`` (control steps),
        ``success`` (= ``reached``), then ``env_id``, ``policy``, ``seed``, ``oracle``, ``tolerance``,
        ``failure`` ("" if none) and ``jacobian_error`` (median over the episode of the relative error to
        the quasi-static oracle Jacobian; NaN when not measured).
        """
        row = metrics.summarize_episode(
            self.errors,
            self.dt,
            self.tolerance,
            failure=self.failure,
            final_contour=self.contours[-1],
            goal_contour=self.goal_contour,
            velocities=self.velocities if self.velocity_limits is not None else None,
            velocity_limits=self.velocity_limits,
        )
        row.update(
            env_id=self.env_id,
            policy=self.policy,
            seed=self.seed,
            oracle=self.oracle,
            tolerance=self.tolerance,
            failure=self.failure or "",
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
    """Run one episode of ``policy`` on ``env`` from ``reset(seed=seed)`` and record it.

    ``oracle_every`` > 0: every that many steps, a policy with a ``jacobian`` estimate is compared with
    ``env.unwrapped.deformation_jacobian(method="quasi_static")`` (12 settled probe copies of the scene,
    about 35 ms, so keep it sparse). The record is marked ``oracle`` when :func:`is_oracle` says so.

    Args:
        env: The env (its ``unwrapped`` gives ``control_dt``, ``success_tolerance`` and the oracle).
        policy: Anything with SB3's ``predict``.
        seed: The task seed of ``env.reset(seed=seed)``.
        policy_name: The policy's name in the record.
        contour_every: Keep every that many contours (an int >= 1; the first and the last always).
        oracle_every: Compare the Jacobian estimate with the oracle every that many steps (an int >= 0;
            0: never).
        max_steps: Cut the episode after that many control steps (an int >= 1), or None: the env's horizon.

    Returns:
        The :class:`EpisodeRecord` of the episode.

    Raises:
        TypeError: if ``contour_every``, ``oracle_every`` or ``max_steps`` is not an int.
        ValueError: if it is out of range.
    """
    contour_every = check_int(contour_every, "contour_every", low=1)
    oracle_every = check_int(oracle_every, "oracle_every", low=0)
    if max_steps is not None:
        max_steps = check_int(max_steps, "max_steps", low=1)
    unwrapped = env.unwrapped
    if hasattr(policy, "reset"):
        policy.reset()
    obs, info = env.reset(seed=seed)
    errors, feats = [info["shape_error"]], [info["features"]]
    goal_features, goal_contour = np.array(info["goal_features"]), np.array(info["goal_contour"])  # once per episode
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
        velocities.append(info["velocity"])
        if k % contour_every == 0:
            contours.append(info["contour"])
        if has_jacobian:
            jacobians.append(np.array(policy.jacobian, dtype=np.float64))
            if oracle_every and k % oracle_every == 0 and info["failure"] is None:
                try:
                    true_j = unwrapped.deformation_jacobian(method="quasi_static")
                except RuntimeError:  # a probe left the view: no oracle at this step
                    true_j = None
                if true_j is not None:
                    jac_err[k] = metrics.relative_jacobian_error(jacobians[-1], true_j)
        if max_steps is not None and k >= max_steps:
            break
    if k % contour_every:
        contours.append(info["contour"])
    limits = getattr(unwrapped, "velocity_limits", None)
    return EpisodeRecord(
        env_id=env.spec.id if env.spec else type(unwrapped).__name__,
        policy=policy_name,
        seed=seed,
        dt=unwrapped.control_dt,
        tolerance=unwrapped.success_tolerance,
        errors=np.array(errors),
        features=np.array(feats),
        goal_features=goal_features,
        velocities=np.array(velocities).reshape(-1, 6),
        contours=contours,
        goal_contour=goal_contour,
        failure=info["failure"],
        steps=k,
        velocity_limits=None if limits is None else np.asarray(limits, dtype=np.float64),
        oracle=is_oracle(policy, policy_name),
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
    """Score ``policy`` on ``env_id`` over ``seeds`` (default :func:`task_seeds`, the reporting seeds)."""
    env = gym.make(env_id, **(env_kwargs or {}))
    try:
        return [
            run_episode(env, policy, seed, policy_name=policy_name, **episode_kwargs)
            for seed in (seeds if seeds is not None else task_seeds())
        ]
    finally:
        env.close()
