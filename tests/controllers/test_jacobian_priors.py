"""The prior Jacobians J(0) (baselines.controllers.jacobian_priors) and ``from_env(env, jacobian_prior=True)``."""

import gymnasium as gym
import numpy as np
import pytest

import shapeservo_gym  # noqa: F401
from baselines.controllers import FTSMC, RLS
from baselines.controllers.jacobian_priors import (
    PRIOR_FEATURE_SETS,
    PRIOR_SEEDS,
    measure_prior,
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


def test_a_prior_is_measured_on_tuning_tasks_only():
    with pytest.raises(ValueError, match="tuning tasks only"):
        measure_prior(BOX, [1000])
    with pytest.raises(ValueError, match="at least one"):
        measure_prior(BOX, [])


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
