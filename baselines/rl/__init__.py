"""stable-baselines3 baselines: PPO, SAC, TD3, SAC+HER and TQC+HER, scored like the reference controllers.

- :mod:`baselines.rl.hyperparams`: hyperparameters per algorithm and env id.
- :mod:`baselines.rl.envs`: env ids, Monitor / vectorised / ``VecNormalize`` factories, training seeds.
- :mod:`baselines.rl.vec_env`: :class:`ShapeServoSB3VecEnv`, the fast vector env behind SB3's ``VecEnv`` API
  (``n_envs > 1``), and :func:`~baselines.rl.vec_env.ppo_rollout_rate`, its benchmark.
- :mod:`baselines.rl.training`: :func:`train` with evaluation on the task seeds, checkpoints and resume.
- :mod:`baselines.rl.agent`: :func:`load_agent` -> a ``predict()`` policy for :mod:`baselines.evaluation`.
- :mod:`baselines.rl.report`: agents beside the controllers, learning curves, ``docs/rl.md``.
- :mod:`baselines.rl.layout`: the files of a run folder.
- :mod:`baselines.rl.zoo`: the same hyperparameters as rl-baselines3-zoo files (``baselines/rl/zoo/*.yml``).
"""

from baselines.rl.agent import ALGOS, DISPLAY_NAMES, AgentPolicy, load_agent
from baselines.rl.envs import make_env, make_vec_env, resolve_env_id
from baselines.rl.hyperparams import ALGO_NAMES, HYPERPARAMS, get_hyperparams
from baselines.rl.layout import RunLayout, find_runs
from baselines.rl.training import TrainConfig, TrainResult, train
from baselines.rl.vec_env import ShapeServoSB3VecEnv

__all__ = [
    "ALGOS",
    "ALGO_NAMES",
    "DISPLAY_NAMES",
    "HYPERPARAMS",
    "AgentPolicy",
    "RunLayout",
    "ShapeServoSB3VecEnv",
    "TrainConfig",
    "TrainResult",
    "find_runs",
    "get_hyperparams",
    "load_agent",
    "make_env",
    "make_vec_env",
    "resolve_env_id",
    "train",
]
