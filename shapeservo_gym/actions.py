"""Normalised actions <-> physical gripper velocities (SI).

An action is ``[vx1, vy1, w1, vx2, vy2, w2]`` in ``[-1, 1]^6``; the velocity is the action times the
limits ``[v_max, v_max, w_max, v_max, v_max, w_max]`` (m/s, m/s, rad/s). These functions are shared by
the environment and by the reference controllers, which live outside it.
"""

from __future__ import annotations

import numpy as np

from shapeservo_gym.config import GripperConfig

ACTION_DIM = 6


def velocity_limits(gripper: GripperConfig) -> np.ndarray:
    """The (6,) vector of per-axis velocity limits ``[v, v, w, v, v, w]`` (m/s, rad/s)."""
    v, w = gripper.v_max, gripper.w_max
    return np.array([v, v, w, v, v, w], dtype=np.float64)


def as_real_array(x: object, name: str) -> np.ndarray:
    """``x`` as a float64 array; ``TypeError`` naming ``name`` unless its values are real numbers.

    Integers and floats are accepted; complex (whose imaginary part a cast would drop silently), bool,
    string and object values are rejected before anything uses them.
    """
    arr = np.asarray(x)
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be real numbers (int or float), got dtype {arr.dtype}")
    return arr.astype(np.float64, copy=False)


def _as_vector(x: object, name: str) -> np.ndarray:
    arr = as_real_array(x, name)
    if arr.shape != (ACTION_DIM,):
        raise ValueError(f"{name} must have shape ({ACTION_DIM},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def validate_action(action: object) -> np.ndarray:
    """Check shape and finiteness of an action and return it clipped to ``[-1, 1]`` (float64)."""
    return np.minimum(np.maximum(_as_vector(action, "action"), -1.0), 1.0)  # np.clip, without its overhead


def action_to_velocity(action: object, limits: np.ndarray) -> np.ndarray:
    """Clip an action to ``[-1, 1]`` and scale it to a velocity (SI)."""
    return validate_action(action) * limits


def velocity_to_action(velocity: object, limits: np.ndarray) -> np.ndarray:
    """Scale a velocity (SI) to a float32 action, saturated to ``[-1, 1]``."""
    vel = _as_vector(velocity, "velocity")
    return np.clip(vel / limits, -1.0, 1.0).astype(np.float32)
