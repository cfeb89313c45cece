"""The prior Jacobians J(0) (baselines.controllers.jacobian_priors) and ``from_env(env, jacobian_prior=True)``."""

import gymnasium as gym
import numpy as np
import pytest

import shapeservo_gym  # noqa: F401
from baselines.controllers import FTSMC, LKF, RLS
from baselines.controllers.jacobian_priors import (
    PRIOR_FEATURE_SETS,
    PRIOR_SEEDS,
    measure_prior,
    measure_prior_stats,
    prior_covariance,
    prior_jacobian,
    read_priors,
    write_priors,
)
from shapeservo_gym import OBJECT_NAMES, resolve_env_id
from shapeservo_gym.feature_sets import FEATURE_SETS

BOX = "ShapeServo/RigidBox-v1"


def test_a_prior_is_the_mean_of_the_quasi_static_jacobian_at_the_starts():
    env = gym.make(BOX)
    expected = []
    for seed in (2000, 2001):
        env.reset(seed=seed)
        expected.append(env.unwrapped.deformation_jacobian(method="quasi_static"))
    env.close()
    got = measure_prior(BOX, [2000, 2001])
    assert np.array_equal(got, (expected[0] + expected[1]) / 2)
    assert not np.array_equal(expected[0], expected[1])  # two tasks, two Jacobians: the mean is not one of them
    mean, block = measure_prior_stats(BOX, [2000, 2001])
    assert np.array_equal(mean, got)
    # two tasks: each deviates from the mean by +-d/2, d = J_1 - J_0, so cov_i(row f) = d_f d_f^T / 2 (1 / (N - 1));
    # the block is its mean over the n rows
    d = expected[1] - expected[0]
    expected_block = d.T @ d / (2 * d.shape[0])
    np.testing.assert_allclose(block, expected_block, rtol=1e-12, atol=1e-12 * np.abs(expected_block).max())
    assert np.array_equal(block, block.T) and np.linalg.eigvalsh(block).min() > -1e-15


def test_a_prior_is_measured_on_tuning_tasks_only():
    with pytest.raises(ValueError, match="tuning tasks only"):
        measure_prior(BOX, [1000])
    with pytest.raises(ValueError, match="at least one"):
        measure_prior(BOX, [])
    with pytest.raises(ValueError, match="at least two tuning tasks"):
        measure_prior_stats(BOX, [2000])  # one task has no spread


def test_the_table_round_trips_exactly_and_names_what_it_lacks(tmp_path):
    J = np.array([[0.1, -2.0 / 3.0, 1e-17, 0.0, 5.0, np.pi]] * 10)
    path = tmp_path / "priors.json"
    write_priors({"RigidBox": {"moments": J}}, range(2000, 2048), path)
    doc = read_priors(path)
    assert doc["seeds"] == list(range(2000, 2048))
    assert np.array_equal(prior_jacobian("RigidBox", "moments", path=path), J)  # bit for bit through JSON
    with pytest.raises(ValueError, match=r"'ElasticCable' with features 'moments'.*RigidBox/moments"):
        prior_jacobian("ElasticCable", "moments", path=path)
    with pytest.raises(ValueError, match="'fourier'"):
        prior_jacobian("RigidBox", "fourier", path=path)
    write_priors({"RigidBox": {"moments": J}}, [2000, 2005], path)
    assert read_priors(path)["seeds"] == [2000, 2005]  # the seeds themselves, whatever their spacing
    with pytest.raises(ValueError, match="no block covariance"):
        prior_covariance("RigidBox", "moments", path=path)  # an entry written as J alone
    C = np.diag([1.0 / 3.0, 2e-17, 0.0, 4.0, np.e, 1.0])
    write_priors({"RigidBox": {"moments": (J, C)}}, range(2000, 2048), path)
    assert np.array_equal(prior_jacobian("RigidBox", "moments", path=path), J)
    assert np.array_equal(prior_covariance("RigidBox", "moments", path=path), C)  # bit for bit too
    with pytest.raises(ValueError, match="'fourier'"):
        prior_covariance("RigidBox", "fourier", path=path)


def test_the_committed_table_covers_every_object_and_the_checked_feature_sets_from_the_prior_seeds():
    doc = read_priors()
    assert doc["seeds"] == list(PRIOR_SEEDS) and PRIOR_SEEDS.start >= 2000
    assert set(PRIOR_FEATURE_SETS) < set(FEATURE_SETS)
    for obj in OBJECT_NAMES:
        assert set(doc["priors"][obj]) == set(PRIOR_FEATURE_SETS)
        for features in PRIOR_FEATURE_SETS:
            env = gym.make(resolve_env_id(obj), features=features)
            n = env.observation_space["achieved_goal"].shape[0]
            env.close()
            J = prior_jacobian(obj, features)
            assert J.shape == (n, 6) and np.isfinite(J).all(), (obj, features)
            assert np.abs(J).max() > 0.0, (obj, features)
            C = prior_covariance(obj, features)
            assert C.shape == (6, 6) and np.array_equal(C, C.T) and np.trace(C) > 0.0, (obj, features)
            assert np.linalg.eigvalsh(C).min() >= -1e-12 * np.abs(C).max(), (obj, features)


def test_the_rigid_box_prior_has_no_shape_response():
    """Physics: a rigidly held box does not deform, so its mean shape rows s1..s7 vanish next to the pose rows."""
    J = prior_jacobian("RigidBox", "moments")
    assert np.abs(J[:7]).max() < 0.05 * np.abs(J[7:]).max()


@pytest.mark.parametrize("cls", [RLS, FTSMC])
def test_from_env_starts_from_the_prior_without_exploring(cls):
    env = gym.make(BOX)
    policy = cls.from_env(env, jacobian_prior=True)
    assert policy.exploration_length == 0
    assert np.array_equal(policy.initial_jacobian, prior_jacobian("RigidBox", "moments"))
    obs, _ = env.reset(seed=2100)
    policy.predict(obs)
    assert not policy.is_exploring and np.array_equal(policy.jacobian, prior_jacobian("RigidBox", "moments"))
    assert cls.from_env(env).exploration_length > 0  # off by default: the paper's exploration
    env.close()
    refl = gym.make(BOX, features="moments_reflection")
    assert np.array_equal(cls.from_env(refl, jacobian_prior=True).initial_jacobian,
                          prior_jacobian("RigidBox", "moments_reflection"))  # fmt: skip
    refl.close()


def test_from_env_checks_the_prior_option():
    env = gym.make(BOX)
    with pytest.raises(TypeError, match="jacobian_prior must be a bool"):
        RLS.from_env(env, jacobian_prior=1)
    with pytest.raises(TypeError, match="initial_jacobian.*jacobian_prior"):
        RLS.from_env(env, jacobian_prior=True, initial_jacobian=np.zeros((10, 6)))
    with pytest.raises(TypeError, match="jacobian_priors"):
        RLS.from_env(env, jacobian_priors=True)  # misspelled: unknown keyword arguments still raise
    env.close()


def test_lkf_from_the_prior_starts_from_the_prior_covariance_and_the_others_do_not_take_it():
    env = gym.make("ShapeServo/ElasticCable-v1")
    policy = LKF.from_env(env)  # the cable's entry: the prior, and for LKF its block covariance
    C = prior_covariance("ElasticCable", "moments")
    assert policy.exploration_length == 0 and np.array_equal(policy._initial_covariance, C)
    obs, _ = env.reset(seed=2100)
    policy.predict(obs)
    assert np.array_equal(policy.estimator.block_covariance, C)  # P(0) of the filter, before any correction
    assert np.array_equal(policy.estimator.jacobian, prior_jacobian("ElasticCable", "moments"))
    explored = LKF.from_env(env, jacobian_prior=False)
    assert explored.exploration_length > 0 and explored._initial_covariance is None
    own = np.eye(6)
    assert np.array_equal(LKF.from_env(env, initial_covariance=own)._initial_covariance, own)  # the caller's wins
    rls = RLS.from_env(env)
    rls.predict(obs)
    assert np.array_equal(rls.estimator.covariance, rls.estimator.p0 * np.eye(6))  # RLS keeps p0 I
    env.close()


class _BareEnv:
    """A stand-in env without an observation space: only what ``from_env`` reads."""

    def __init__(self, **attrs):
        self.object_name = "ElasticCable"
        self.control_dt = 1.0 / 30.0
        self.velocity_limits = np.array([0.06, 0.06, 0.2, 0.06, 0.06, 0.2])
        self.__dict__.update(attrs)

    @property
    def unwrapped(self):
        return self


def test_from_env_finds_the_prior_by_the_env_feature_set_then_its_features_name_then_the_paper_set():
    from types import SimpleNamespace

    from shapeservo_gym.feature_sets import make_feature_set

    refl, moments = (prior_jacobian("ElasticCable", f) for f in ("moments_reflection", "moments"))
    fs = SimpleNamespace(name="moments_reflection", params=make_feature_set("moments_reflection").params)
    # the feature set object names the set, even where ``features`` says another (a set assigned afterwards)
    assert np.array_equal(LKF.from_env(_BareEnv(feature_set=fs, features="moments")).initial_jacobian, refl)
    # without a feature set object, the ``features`` name; without either, the paper's moments
    assert np.array_equal(LKF.from_env(_BareEnv(features="moments_reflection")).initial_jacobian, refl)
    assert np.array_equal(LKF.from_env(_BareEnv()).initial_jacobian, moments)
    assert np.array_equal(LKF.from_env(_BareEnv())._initial_covariance, prior_covariance("ElasticCable", "moments"))
