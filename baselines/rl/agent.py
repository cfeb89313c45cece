"""Trained agents as harness policies: the algorithm classes, a ``predict`` wrapper and :func:`load_agent`.

:class:`AgentPolicy` turns an SB3 model (and the ``VecNormalize`` statistics it was trained with) into a
policy for :func:`baselines.evaluation.run_episode`: it takes the *raw* observation dict of one
un-vectorised env, normalises it as the training envs did, and returns one action, like the reference
controllers.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from sb3_contrib import TQC
from stable_baselines3 import PPO, SAC, TD3
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from baselines.rl.envs import resolve_env_id
from baselines.rl.hyperparams import check_algo
from baselines.rl.layout import RunLayout, vecnormalize_path

#: Algorithm name -> stable-baselines3 (or sb3-contrib) class. ``sac_her`` is SAC and ``tqc_her`` TQC, each
#: with a ``HerReplayBuffer`` (:data:`~baselines.rl.hyperparams.HER_ALGOS`).
ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC, "td3": TD3, "sac_her": SAC, "tqc_her": TQC}
#: Names shown in tables and figures.
DISPLAY_NAMES = {"ppo": "PPO", "sac": "SAC", "td3": "TD3", "sac_her": "SAC+HER", "tqc_her": "TQC+HER"}


def is_off_policy(algo: str) -> bool:
    """Whether ``algo`` learns from a replay buffer (saved with its checkpoints)."""
    return issubclass(ALGOS[check_algo(algo)], OffPolicyAlgorithm)


class AgentPolicy:
    """SB3's ``predict`` protocol on raw single-env observations, with the training normalisation.

    Args:
        model: a trained SB3 model.
        normalizer: the ``VecNormalize`` whose statistics the model was trained with, or None. Only its
            side-effect-free ``normalize_obs`` is used, so passing the live training wrapper is safe.
        name: the policy's name in tables.

    """

    def __init__(self, model: BaseAlgorithm, normalizer: VecNormalize | None = None, name: str = "agent") -> None:
        self.model = model
        self.normalizer = normalizer
        self.name = name

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Action for one raw observation dict (or a batch of them), as ``model.predict``."""
        if self.normalizer is not None:
            observation = self.normalizer.normalize_obs(observation)
        return self.model.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)


def _run_config(model_path: Path) -> dict[str, Any] | None:
    """``config.json`` of the run a model file belongs to (final model or checkpoint), if any."""
    for folder in (model_path.parent, model_path.parent.parent):
        cfg = RunLayout(folder).config
        if cfg.exists():
            return json.loads(cfg.read_text())
    return None


def load_normalizer(path: Path, env_id: str) -> VecNormalize:
    """Frozen ``VecNormalize`` statistics from ``path`` (``training=False``, no reward scaling)."""
    venv = DummyVecEnv([lambda: gym.make(env_id)])
    normalizer = VecNormalize.load(str(path), venv)
    normalizer.training = False
    normalizer.norm_reward = False
    venv.close()
    return normalizer


def load_agent(
    path: str | Path,
    env_id: str | None = None,
    *,
    algo: str | None = None,
    device: str = "cpu",
) -> AgentPolicy:
    """Load a trained agent as a harness policy, restoring its ``VecNormalize`` statistics if it had any.

    Args:
        path: a run folder (its ``final_model.zip`` is loaded) or a model ``.zip`` (final or checkpoint).
        env_id: the env the agent acts in (object name or id). Defaults to the run's; a mismatch raises.
        algo: the algorithm; read from the run's ``config.json`` when None.
        device: torch device.

    Returns:
        An :class:`AgentPolicy` whose ``predict(obs_dict)`` works on one un-vectorised env.

    """
    path = Path(path)
    model_path = RunLayout(path).final_model if path.is_dir() else path
    if not model_path.exists():
        raise FileNotFoundError(f"no model at {model_path}")
    config = _run_config(model_path) or {}
    algo = algo or config.get("algo")
    if algo is None:
        raise ValueError(f"{model_path} has no config.json beside it: pass algo= ({', '.join(ALGOS)})")
    check_algo(algo)
    if config.get("algo", algo) != algo:
        raise ValueError(f"{model_path} was trained with {config['algo']!r}, not {algo!r}")
    if env_id is None:
        if "env_id" not in config:
            raise ValueError(f"{model_path} has no config.json beside it: pass env_id=")
        env_id = config["env_id"]
    env_id = resolve_env_id(env_id)
    if config.get("env_id", env_id) != env_id:
        raise ValueError(f"{model_path} was trained on {config['env_id']}, not {env_id}")
    # Prediction needs no replay buffer: load an off-policy model with a one-transition plain buffer, so
    # neither the 200k-transition allocation nor HER's env (it must compute rewards) is needed.
    no_buffer = {"replay_buffer_class": None, "replay_buffer_kwargs": {}, "buffer_size": 1}
    model = ALGOS[algo].load(str(model_path), device=device, custom_objects=no_buffer if is_off_policy(algo) else None)
    norm_path = vecnormalize_path(model_path)
    normalizer = load_normalizer(norm_path, env_id) if norm_path.exists() else None
    if normalizer is None and config.get("normalized"):
        raise FileNotFoundError(f"{model_path} was trained with VecNormalize but {norm_path} is missing")
    return AgentPolicy(model, normalizer, name=DISPLAY_NAMES[algo])
