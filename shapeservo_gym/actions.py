"""Normalised actions <-> physical gripper velocities (SI).

An action is ``[vx1, vy1, w1, vx2, vy2, w2]`` in ``[-1, 1]^6``; the velocity is the action times the
limits ``[v_max, v_max, w_max, v_max, v_max, w_max]`` (m/s, m/s, rad/s). These functions are shared by
the environment and by the reference controllers, which live outside it.
"""

from __future__ import annotations

import numpy as np

from shapeservo_gym.config import GripperConfig
from shapeservo_gym.validation import real_array

ACTION_DIM = 6
_SHAPE = (ACTION_DIM,)


def velocity_limits(gripper: GripperConfig) -> np.ndarray:
    """The (6,) vector of per-axis velocity limits ``[v, v, w, v, v, w]`` (m/s, rad/s)."""
    v, w = gripper.v_max, gripper.w_max
    return np.array([v, v, w, v, v, w], dtype=np.float64)


def validate_action(action: object) -> np.ndarray:
    """Check an action and return it clipped to ``[-1, 1]`` (float64).

    Raises:
        TypeError: ``action`` does not hold real numbers (complex, bool, string, object).
        ValueError: ``action`` is not of shape (6,) or not finite.
    """
    arr = real_array(action, "action")
    if arr.shape != _SHAPE:  # the shape check apart: real_array(shape=...) costs 15% of this call
        real_array(arr, "action", shape=_SHAPE)  # raises
    return np.minimum(np.maximum(arr, -1.0), 1.0)  # np.clip, without its overhead


def action_to_velocity(action: object, limits: np.ndarray) -> np.ndarray:
    """Clip an action to ``[-1, 1]`` and scale it to a velocity (SI); raises like :func:`validate_action`."""
    return validate_action(action) * limits


def velocity_to_action(velocity: object, limits: np.ndarray) -> np.ndarray:
    """Scale a velocity (SI) to a float32 action, saturated to ``[-1, 1]``; raises like :func:`validate_action`."""
    vel = real_array(velocity, "velocity")
    if vel.shape != _SHAPE:
        real_array(vel, "velocity", shape=_SHAPE)  # raises
    return np.clip(vel / limits, -1.0, 1.0).astype(np.float32)
