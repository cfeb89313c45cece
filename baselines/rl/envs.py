"""Environment factories for training: ids, Monitor, vectorised envs, observation normalisation, seeds.

Training envs are seeded away from the evaluation tasks: the evaluation harness resets task ``i`` with seed
``1000 + i`` (:func:`baselines.evaluation.task_seeds`), while training env ``rank`` of a run with seed
``seed`` starting at timestep ``t`` is reset first with :func:`train_env_seed` ``(seed, t) + rank``, a
32-bit number drawn by NumPy's ``SeedSequence`` (later resets continue each env's own generator).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

from baselines.rl.vec_env import ShapeServoSB3VecEnv
from shapeservo_gym import object_name, resolve_env_id  # noqa: F401  (re-exported for the RL tools)
from shapeservo_gym.validation import check_choice, check_int

#: ``vec_env`` choices of :func:`make_vec_env`; ``"shapeservo"`` is :class:`~baselines.rl.vec_env.ShapeServoSB3VecEnv`.
VEC_ENV_KINDS = ("auto", "dummy", "subproc", "shapeservo")
#: Observation keys normalised by ``normalize=True`` (all of them; see :mod:`baselines.rl.hyperparams`).
NORM_OBS_KEYS = ("observation", "achieved_goal", "desired_goal")


def train_env_seed(seed: int, start_timestep: int = 0) -> int:
    """Reset seed of training env 0 for a run ``seed`` (re)started at ``start_timestep``; rank r adds r.

    Raises:
        TypeError: if ``seed`` or ``start_timestep`` is not an int.
        ValueError: if either is negative.
    """
    seed = check_int(seed, "seed", low=0)
    start_timestep = check_int(start_timestep, "start_timestep", low=0)
    return int(np.random.SeedSequence([seed, start_timestep]).generate_state(1)[0] >> 1)


def _build_monitored_env(
    env_id: str, rank: int, env_kwargs: dict[str, Any], monitor_dir: Path | None, append_monitor: bool
) -> gym.Env:
    env = gym.make(env_id, **env_kwargs)
    filename = None if monitor_dir is None else str(Path(monitor_dir) / str(rank))
    return Monitor(env, filename=filename, info_keywords=("is_success",), override_existing=not append_monitor)


def make_env(
    env_id: str,
    rank: int = 0,
    *,
    env_kwargs: dict[str, Any] | None = None,
    monitor_dir: Path | None = None,
    append_monitor: bool = False,
) -> Callable[[], gym.Env]:
    """A picklable thunk building ``gym.make(env_id, **env_kwargs)`` wrapped in SB3's ``Monitor``.

    The Monitor records ``is_success`` at episode end; with ``monitor_dir`` it writes
    ``monitor_dir/<rank>.monitor.csv`` (appending to it when ``append_monitor``, for resumed runs). The thunk
    is a ``functools.partial`` of a function of this module, so a ``SubprocVecEnv`` worker that unpickles it
    imports this module and with it ``shapeservo_gym``, which registers the ids.

    Raises:
        TypeError: if ``rank`` is not an int.
        ValueError: if ``rank < 0`` or ``env_id`` is unknown.
    """
    return functools.partial(
        _build_monitored_env,
        resolve_env_id(env_id),
        check_int(rank, "rank", low=0),
        dict(env_kwargs or {}),
        monitor_dir,
        append_monitor,
    )


def make_vec_env(
    env_id: str,
    n_envs: int = 1,
    *,
    env_kwargs: dict[str, Any] | None = None,
    monitor_dir: Path | None = None,
    append_monitor: bool = False,
    vec_env: str = "auto",
    normalize: bool | dict[str, Any] = False,
    gamma: float = 0.99,
) -> VecEnv:
    """``n_envs`` Monitor-wrapped envs in a vectorised env, optionally normalised.

    ``vec_env`` picks the vectorised env: ``"shapeservo"`` is :class:`~baselines.rl.vec_env.ShapeServoSB3VecEnv`
    (the ids' shared-memory vector env behind SB3's API, env 0 in this process; the same transitions as
    ``"dummy"``, faster), ``"dummy"`` SB3's ``DummyVecEnv``, ``"subproc"`` its ``SubprocVecEnv``; ``"auto"``
    (the default) is ``"shapeservo"`` when ``n_envs > 1``, else ``"dummy"``. ``normalize=True`` means
    ``VecNormalize(norm_obs=True, norm_reward=False, norm_obs_keys=NORM_OBS_KEYS, gamma=gamma)``; a dict
    overrides those keyword arguments. The envs are not seeded here: call ``venv.seed(...)`` before reset.

    Raises:
        TypeError: if ``n_envs`` is not an int or ``vec_env`` not a str.
        ValueError: if ``n_envs < 1`` or ``vec_env`` is not one of :data:`VEC_ENV_KINDS`.
    """
    n_envs = check_int(n_envs, "n_envs", low=1)
    vec_env = check_choice(vec_env, "vec_env", VEC_ENV_KINDS)
    if vec_env == "auto":
        vec_env = "shapeservo" if n_envs > 1 else "dummy"
    if monitor_dir is not None:
        Path(monitor_dir).mkdir(parents=True, exist_ok=True)
    venv: VecEnv
    if vec_env == "shapeservo":
        venv = ShapeServoSB3VecEnv(
            env_id, n_envs, env_kwargs=env_kwargs, monitor_dir=monitor_dir, append_monitor=append_monitor
        )
    else:
        thunks = [
            make_env(env_id, rank, env_kwargs=env_kwargs, monitor_dir=monitor_dir, append_monitor=append_monitor)
            for rank in range(n_envs)
        ]
        venv = SubprocVecEnv(thunks) if vec_env == "subproc" else DummyVecEnv(thunks)
    return normalize_vec_env(venv, normalize, gamma) if normalize else venv


def normalize_vec_env(venv: VecEnv, normalize: bool | dict[str, Any] = True, gamma: float = 0.99) -> VecNormalize:
    """``VecNormalize(norm_obs=True, norm_reward=False, norm_obs_keys=NORM_OBS_KEYS, gamma=gamma)`` around
    ``venv``; a dict ``normalize`` overrides those keyword arguments.
    """
    kwargs: dict[str, Any] = {
        "norm_obs": True,
        "norm_reward": False,
        "norm_obs_keys": list(NORM_OBS_KEYS),
        "gamma": gamma,
    }
    if isinstance(normalize, dict):
        kwargs.update(normalize)
    return VecNormalize(venv, **kwargs)
