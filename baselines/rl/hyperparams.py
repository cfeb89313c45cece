"""Hyperparameters of the RL baselines, per algorithm and per environment id (rl-baselines3-zoo style).

Each algorithm has one ``default`` block and one block per object that overrides it (key by key; a
``policy_kwargs`` or ``env_kwargs`` override replaces that whole dictionary). All object blocks are empty
today: nothing has been tuned per object yet, and a value belongs here only once a run has shown it helps.
:func:`get_hyperparams` merges the two and applies command-line overrides on top.

Besides the constructor arguments of the stable-baselines3 class, a block may hold these keys, which
:mod:`baselines.rl.training` consumes itself:

``n_envs``
    parallel training envs (:class:`~baselines.rl.vec_env.ShapeServoSB3VecEnv` when > 1, else ``DummyVecEnv``;
    ``vec_env`` of :func:`~baselines.rl.envs.make_vec_env` picks another).
``normalize``
    ``False``, ``True`` or a dict of :class:`~stable_baselines3.common.vec_env.VecNormalize` keyword
    arguments. ``True`` normalises all three observation keys with running statistics and leaves the
    reward alone (``norm_reward=False``: the dense reward ``-||s - s_d||`` is already of order one, and
    HER's relabelled rewards must stay on the scale of ``compute_reward``). HER is safe with normalised goal
    keys because SB3's off-policy algorithms store the *original* observations in the replay buffer and
    normalise only when sampling, after ``compute_reward`` has been evaluated on the raw relabelled goals.
``env_kwargs``
    keyword arguments for ``gym.make`` (e.g. ``{"reward_type": "sparse"}``). Evaluation always scores the
    policy on the default env, so these change what the agent is trained on, never how it is scored.
``noise_type``, ``noise_std``
    exploration noise of TD3: ``"normal"`` or ``"ornstein-uhlenbeck"`` with that standard deviation (in units
    of the normalised action, whose range is [-1, 1]).

The budgets are the project's: 200k environment steps per (algorithm, object, seed) run; 450-step episodes
(15 s at 30 Hz). Discount 0.98 gives an effective horizon of 50 steps, the order of one coarse motion.
"""

from __future__ import annotations

import copy
from typing import Any

from shapeservo_gym import OBJECT_NAMES
from shapeservo_gym.validation import check_choice

#: Keys of a block that are not constructor arguments of the SB3 class.
META_KEYS = ("n_envs", "normalize", "env_kwargs", "noise_type", "noise_std")

_OFF_POLICY_COMMON: dict[str, Any] = {
    "policy": "MultiInputPolicy",
    "n_envs": 1,
    "normalize": True,
    "buffer_size": 200_000,
    "batch_size": 256,
    "learning_starts": 2_000,
    "gamma": 0.98,
    "tau": 0.01,
    # Two gradient steps every 16 env steps (update-to-data ratio 1/8), not SAC's usual 1/1: on this
    # project's 2-core CPU, SAC at 1/1 with 256x256 networks trained at about 50 env steps/s
    # (scripts/train.py), i.e. about 70 minutes per 200k-step run; at 1/8 with 128x128 networks the runs of
    # docs/rl.md took about 10 minutes (their train.json). A choice of the benchmark, stated in docs/rl.md;
    # raise it with --set train_freq=1 gradient_steps=1.
    "train_freq": 16,
    "gradient_steps": 2,
}

HYPERPARAMS: dict[str, dict[str, dict[str, Any]]] = {
    "ppo": {
        "default": {
            "policy": "MultiInputPolicy",
            "n_envs": 4,
            "normalize": True,
            "n_steps": 512,  # per env: rollouts of 2048 transitions with 4 envs
            "batch_size": 128,
            "n_epochs": 10,
            "learning_rate": 3e-4,
            "gamma": 0.98,
            "gae_lambda": 0.95,
            "clip_range": 0.2,
            "ent_coef": 0.0,
            "policy_kwargs": {"net_arch": {"pi": [128, 128], "vf": [128, 128]}, "log_std_init": -0.5},
        },
    },
    "sac": {
        "default": {
            **_OFF_POLICY_COMMON,
            "learning_rate": 3e-4,
            "ent_coef": "auto",
            "policy_kwargs": {"net_arch": [128, 128]},
        },
    },
    "td3": {
        "default": {
            **_OFF_POLICY_COMMON,
            "learning_rate": 1e-3,
            "noise_type": "normal",
            "noise_std": 0.1,
            "policy_kwargs": {"net_arch": [128, 128]},
        },
    },
    "sac_her": {
        "default": {
            **_OFF_POLICY_COMMON,
            "learning_rate": 3e-4,
            "ent_coef": "auto",
            # The "future" strategy with 4 relabelled goals per real one (Andrychowicz et al. 2017).
            "replay_buffer_kwargs": {"n_sampled_goal": 4, "goal_selection_strategy": "future"},
            "policy_kwargs": {"net_arch": [128, 128]},
        },
    },
}

# One block per object and algorithm; empty until a run shows that an object needs something else.
for _algo in HYPERPARAMS:
    for _name in OBJECT_NAMES:
        HYPERPARAMS[_algo].setdefault(_name, {})

#: The algorithms ``scripts/train.py`` can train.
ALGO_NAMES: tuple[str, ...] = tuple(HYPERPARAMS)


def check_algo(algo: str) -> str:
    """Return ``algo`` if it is one of :data:`ALGO_NAMES`.

    Raises:
        TypeError: if ``algo`` is not a str.
        ValueError: if it is not one of :data:`ALGO_NAMES`.
    """
    return check_choice(algo, "algo", ALGO_NAMES)


def get_hyperparams(algo: str, env_id: str, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The merged block for ``algo`` on ``env_id`` (full id or object name), ``overrides`` applied last.

    Returns a fresh deep copy, so callers may change it freely.
    """
    from baselines.rl.envs import object_name

    blocks = HYPERPARAMS[check_algo(algo)]
    merged = copy.deepcopy(blocks["default"])
    merged.update(copy.deepcopy(blocks[object_name(env_id)]))
    merged.update(copy.deepcopy(overrides or {}))
    return merged
