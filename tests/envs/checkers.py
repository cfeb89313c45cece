"""Gymnasium's and SB3's env checkers with warnings as errors, for the tests of every option."""

from __future__ import annotations

import warnings

import gymnasium as gym
from gymnasium.utils.env_checker import check_env


def assert_env_checkers_pass(env: gym.Env) -> None:
    """Run Gymnasium's ``check_env`` (render check skipped) and SB3's on ``env.unwrapped``; any warning fails."""
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)
