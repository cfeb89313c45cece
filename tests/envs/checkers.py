"""Gymnasium's and SB3's env checkers with warnings as errors, for the tests of every option; bitwise equality of
episode records."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env


def assert_env_checkers_pass(env: gym.Env) -> None:
    """Run Gymnasium's ``check_env`` (render check skipped) and SB3's on ``env.unwrapped``; any warning fails."""
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)


def assert_same(a: Any, b: Any) -> None:
    """``a`` and ``b`` (nested dicts, lists and tuples of arrays and scalars) are equal bit for bit.

    Arrays must have the same dtype and values; a NaN scalar equals a NaN scalar.
    """
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            assert_same(a[key], b[key])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            assert_same(x, y)
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
    else:
        assert a == b or (a != a and b != b)  # NaN == NaN here
