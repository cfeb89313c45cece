"""The controllers and oracles with any feature set: the dimension comes from the env (an n x 6 Jacobian)."""

import gymnasium as gym
import numpy as np
import pytest

from baselines.controllers import CONTROLLERS, LSMC, N_FEATURES, env_feature_dim
from baselines.controllers.oracles import ORACLES

CABLE = "ShapeServo/ElasticCable-v1"


@pytest.mark.parametrize(
    ("features", "params", "dim"),
    [("moments", None, 10), ("fourier", None, 33), ("fourier", {"harmonics": 3}, 13), ("points", {"n_points": 20}, 40)],
)
def test_from_env_reads_the_feature_dimension(features, params, dim):
    env = gym.make(CABLE, features=features, feature_params=params)
    assert env_feature_dim(env) == env_feature_dim(env.unwrapped) == dim
    tol = env.unwrapped.success_tolerance
    for cls in CONTROLLERS.values():
        policy = cls.from_env(env)
        assert policy.n_features == dim and policy.jacobian.shape == (dim, 6)
        assert (policy.hold_band, policy.release_band) == (0.6 * tol, 0.9 * tol)  # the set's tolerance
        assert policy.return_band == 1.5 * tol
    for cls in ORACLES.values():
        assert cls.from_env(env).n_features == dim
    env.close()


def test_dimension_is_validated():
    policy = LSMC(n_features=33, k1=np.full(33, 5.0))
    assert policy.K1.shape == (33, 33)
    with pytest.raises(ValueError, match="k1"):
        LSMC(n_features=33, k1=np.ones(10))
    with pytest.raises(ValueError, match="initial_jacobian"):
        CONTROLLERS["RLS"](n_features=12, initial_jacobian=np.zeros((10, 6)))
    with pytest.raises(TypeError, match="^n_features"):
        CONTROLLERS["FTSMC"](n_features=3.0)
    with pytest.raises(ValueError, match="^n_features"):
        CONTROLLERS["LKF"](n_features=0)
    with pytest.raises(ValueError, match="must have 33 components"):
        CONTROLLERS["FTSMC"](n_features=33).predict({"achieved_goal": np.zeros(10), "desired_goal": np.zeros(10)})
    assert CONTROLLERS["RLS"]().n_features == N_FEATURES == 10


@pytest.mark.parametrize("features", ["fourier", "points"])
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_every_controller_runs_100_steps_on_the_cable(name, features):
    env = gym.make(CABLE, features=features)
    obs, _ = env.reset(seed=2000)
    policy = CONTROLLERS[name].from_env(env)
    for _ in range(100):  # 72 exploratory steps, then the law
        action, _ = policy.predict(obs)
        assert action.shape == (6,) and np.all(np.abs(action) <= 1.0)
        obs, _, terminated, truncated, info = env.step(action)
        assert info["failure"] is None and not (terminated or truncated)
    assert not policy.is_exploring
    J = policy.jacobian
    assert J.shape == (env.unwrapped.feature_set.dim, 6) and np.all(np.isfinite(J)) and np.any(J != 0.0)
    env.close()


@pytest.mark.parametrize(("features", "seed"), [("fourier", 2005), ("points", 2005)])
def test_ftsmc_reduces_the_error_on_an_easy_cable_task(features, seed):
    """A tuning task (seed 2005) on which FTSMC's defaults, tuned on the moments, also servo these sets."""
    env = gym.make(CABLE, features=features, terminate_on_success=False)
    obs, info = env.reset(seed=seed)
    start = info["shape_error"]
    policy = CONTROLLERS["FTSMC"].from_env(env)
    errors = []
    for _ in range(450):
        action, _ = policy.predict(obs)
        obs, _, _, truncated, info = env.step(action)
        errors.append(info["shape_error"])
        if truncated:
            break
    tol = env.unwrapped.success_tolerance
    assert errors[-1] < 0.1 * start and errors[-1] <= tol  # from 0.16 to 0.010 (fourier), 0.50 to 0.029 (points)
    assert np.mean(np.array(errors[-60:]) <= tol) >= 0.9  # and held over the last 2 s
    env.close()


def test_oracle_jacobian_servo_with_fourier():
    env = gym.make("ShapeServo/RigidBox-v1", features="fourier")
    obs, info = env.reset(seed=2001)
    oracle = ORACLES["Oracle-J"].from_env(env, refresh=30)
    for _ in range(30):
        action, _ = oracle.predict(obs)
        obs, *_, info = env.step(action)
    assert oracle._J.shape == (33, 6)
    assert info["shape_error"] < 0.2
    with pytest.raises(ValueError, match="33 components"):
        oracle.predict({"achieved_goal": np.zeros(10), "desired_goal": np.zeros(10)})
    env.close()
