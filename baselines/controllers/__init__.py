"""Model-based shape-servoing policies (paper Sect. IV and VI) and their Jacobian estimators.

Every policy has SB3's ``predict(observation, state, episode_start, deterministic)`` and is built
from the env's feature dimension, control period and velocity limits only (any feature set: the
Jacobian is n x 6)::

    policy = CONTROLLERS["FTSMC"].from_env(env)
    action, _ = policy.predict(observation)
"""

from __future__ import annotations

from baselines.controllers.base import (
    DEFAULT_CONTROL_DT,
    DEFAULT_VELOCITY_LIMITS,
    N_FEATURES,
    N_INPUTS,
    ShapeServoController,
    damped_pinv_solve,
    env_feature_dim,
)
from baselines.controllers.estimators import KalmanEstimator, RLSEstimator, fit_jacobian_least_squares
from baselines.controllers.filters import LevantDifferentiator, LowPass, LowPassDifferentiator, lowpass_alpha
from baselines.controllers.sliding_mode import FTSMC, LSMC, sig
from baselines.controllers.visual_servo import LKF, RLS

#: Controller name -> class, in the paper's order.
CONTROLLERS: dict[str, type[ShapeServoController]] = {"RLS": RLS, "LKF": LKF, "LSMC": LSMC, "FTSMC": FTSMC}

__all__ = [
    "CONTROLLERS",
    "DEFAULT_CONTROL_DT",
    "DEFAULT_VELOCITY_LIMITS",
    "FTSMC",
    "LKF",
    "LSMC",
    "N_FEATURES",
    "N_INPUTS",
    "RLS",
    "KalmanEstimator",
    "LevantDifferentiator",
    "LowPass",
    "LowPassDifferentiator",
    "RLSEstimator",
    "ShapeServoController",
    "damped_pinv_solve",
    "env_feature_dim",
    "fit_jacobian_least_squares",
    "lowpass_alpha",
    "sig",
]
