"""The grasp-closure guard (:mod:`baselines.controllers.grasp_closure`): its projection in closed form, the
observed poses, the options of ``from_env``, and what it does on the real wallet (tuning seeds only)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import shapeservo_gym  # noqa: F401
from baselines.controllers import FTSMC, LKF, LSMC, RLS
from baselines.controllers.grasp_closure import allowed_basis, guard_closure, poses_from_observation
from shapeservo_gym.presets import make_preset
from shapeservo_gym.sim.objects import grasp_closure

METRIC = np.array([0.06, 0.06, 0.2, 0.06, 0.06, 0.2])


@pytest.mark.parametrize("name", ["RigidBox", "ArticulatedWallet"])
def test_the_guard_is_the_nearest_velocity_with_the_closure_rate_minus_k_c(name):
    closure = grasp_closure(make_preset(name))
    rng = np.random.default_rng(1)
    poses = np.array([[0.25, 0.3, 0.1], [0.54, 0.31, 0.05]])
    c, A = closure.residual(poses), closure.jacobian(poses)
    assert np.abs(c).max() > 1e-3  # off the closure: the correction term acts
    W = METRIC**2
    for gain in (0.0, 1.0, 3.0):
        u = rng.normal(0.0, 1.0, 6) * METRIC
        v = guard_closure(u, c, A, gain, METRIC)
        np.testing.assert_allclose(A @ v, -gain * c, atol=1e-12)
        # the change lies in the range of W A^T: the nearest such velocity in the metric W^-1
        lam = np.linalg.lstsq((W * A).T, u - v, rcond=None)[0]
        np.testing.assert_allclose((W * A).T @ lam, u - v, atol=1e-12)


def test_the_guard_leaves_an_allowed_motion_alone():
    closure = grasp_closure(make_preset("ArticulatedWallet"))
    poses = np.array([[0.25, 0.3, 0.1], [0.52, 0.31, 0.05]])
    A = closure.jacobian(poses)
    # a null-space motion of A, with no residual to remove (gain 0)
    null = np.linalg.svd(A)[2][-1]
    u = 0.05 * null
    np.testing.assert_allclose(guard_closure(u, closure.residual(poses), A, 0.0, METRIC), u, atol=1e-15)
    # the motion that only pulls the middle panel's ends apart is removed entirely
    pull = A[0] * METRIC**2
    np.testing.assert_allclose(guard_closure(pull, closure.residual(poses), A, 0.0, METRIC), 0.0, atol=1e-15)


def test_poses_from_observation_inverts_the_env_s_normalisation():
    env = gym.make("ShapeServo/ArticulatedWallet-v1")
    obs, info = env.reset(seed=2000)
    base = env.unwrapped
    size = (base.camera_config.width_m, base.camera_config.height_m)
    poses = poses_from_observation(obs["observation"][base.feature_set.dim :], size)
    np.testing.assert_allclose(poses, info["gripper_poses"], atol=1e-6)
    env.close()


@pytest.mark.parametrize("cls", [RLS, LKF, LSMC, FTSMC])
def test_from_env_sets_the_guard_where_the_object_imposes_a_closure(cls):
    wallet = gym.make("ShapeServo/ArticulatedWallet-v1")
    on = cls.from_env(wallet, closure_guard=True)
    assert on.grasp_closure == grasp_closure(wallet.unwrapped.preset)
    assert on.workspace == (0.8, 0.6)
    assert cls.from_env(wallet, closure_guard=False).grasp_closure is None
    cable = gym.make("ShapeServo/ElasticCable-v1")
    assert cls.from_env(cable, closure_guard=True).grasp_closure is None
    with pytest.raises(TypeError, match="closure_guard"):
        cls.from_env(wallet, closure_guard="yes")
    pixels = gym.make("ShapeServo/ArticulatedWallet-v1", obs_mode="pixels")
    with pytest.raises(ValueError, match="observation"):
        cls.from_env(pixels, closure_guard=True)


def test_the_guard_s_arguments_are_checked():
    closure = grasp_closure(make_preset("RigidBox"))
    with pytest.raises(ValueError, match="workspace"):
        FTSMC(grasp_closure=closure)
    with pytest.raises(TypeError, match="grasp_closure"):
        FTSMC(grasp_closure="box", workspace=(0.8, 0.6))
    with pytest.raises(ValueError, match="workspace"):
        FTSMC(grasp_closure=closure, workspace=(0.8, 0.0))
    with pytest.raises(ValueError, match="closure_gain"):
        FTSMC(grasp_closure=closure, workspace=(0.8, 0.6), closure_gain=-1.0)
    law = FTSMC(grasp_closure=closure, workspace=(0.8, 0.6))
    goals = {"achieved_goal": np.zeros(10), "desired_goal": np.zeros(10)}
    with pytest.raises(ValueError, match="observation"):
        law.predict(goals)
    with pytest.raises(ValueError, match="16 components"):
        law.predict({**goals, "observation": np.zeros(12)})


def _max_strain_of_the_law(env: gym.Env, policy, seed: int) -> float:
    """The largest grasp strain (m) after the exploration, over a full episode."""
    policy.reset()
    obs, _ = env.reset(seed=seed)
    worst, done = 0.0, False
    while not done:
        action, _ = policy.predict(obs, deterministic=True)
        exploring = policy.is_exploring
        obs, _, terminated, truncated, info = env.step(action)
        if not exploring:
            worst = max(worst, float(np.max(info["grasp_strain"])))
        done = terminated or truncated
    return worst


def test_on_the_wallet_the_guard_keeps_the_grasps_from_slipping():
    # tuning task 2005: every controller without the guard drives a grasp past the slip distance
    env = gym.make("ShapeServo/ArticulatedWallet-v1", terminate_on_success=False)
    slip = env.unwrapped.gripper_config.slip_distance
    unguarded = _max_strain_of_the_law(env, FTSMC.from_env(env, closure_guard=False), 2005)
    guarded = _max_strain_of_the_law(env, FTSMC.from_env(env, closure_guard=True), 2005)
    assert unguarded > 2 * slip
    assert guarded < 0.1 * slip
    env.close()


@pytest.mark.parametrize("name", ["RigidBox", "ArticulatedWallet"])
def test_allowed_basis_is_orthonormal_and_spans_the_motions_that_keep_the_closure(name):
    closure = grasp_closure(make_preset(name))
    poses = np.array([[0.25, 0.3, 0.1], [0.54, 0.31, 0.05]])
    A = closure.jacobian(poses)
    metric = np.array([0.06, 0.05, 0.2, 0.04, 0.06, 0.3])  # unequal scales: the metric's side matters
    N = allowed_basis(A, metric)
    assert N.shape == (6, 6 - closure.size)
    np.testing.assert_allclose(N.T @ N, np.eye(6 - closure.size), atol=1e-12)
    np.testing.assert_allclose(A @ (metric[:, None] * N), 0.0, atol=1e-12)


def test_the_observed_poses_are_float64_from_a_float32_observation():
    values = np.array([-0.3, 0.1, 0.25, 0.4, -0.2, -0.9], dtype=np.float32)
    poses = poses_from_observation(values, (0.8, 0.6))
    assert poses.dtype == np.float64
    expected = np.array([[0.7 * 0.4, 1.1 * 0.3, 0.25 * np.pi], [1.4 * 0.4, 0.8 * 0.3, -0.9 * np.pi]])
    np.testing.assert_allclose(poses, expected, rtol=1e-7)
    # float64 arithmetic on the float32 values, not float32 arithmetic
    assert poses[0, 0] == (float(values[0]) + 1.0) * 0.4


def test_the_guard_is_on_by_default_and_reads_a_batched_observation():
    env = gym.make("ShapeServo/ArticulatedWallet-v1")
    law = FTSMC.from_env(env)
    assert law.grasp_closure == grasp_closure(env.unwrapped.preset)
    obs, _ = env.reset(seed=2000)
    batched = {key: value[None, :] for key, value in obs.items()}
    action, _ = law.predict(batched, episode_start=np.array([True]))
    assert action.shape == (1, 6)
    env.close()


def test_from_env_leaves_the_guard_off_where_the_stand_in_env_cannot_give_it():
    import types

    from gymnasium import spaces

    limits = METRIC
    wallet = make_preset("ArticulatedWallet")
    base = types.SimpleNamespace(control_dt=1 / 30, velocity_limits=limits)
    assert FTSMC.from_env(types.SimpleNamespace(unwrapped=base)).grasp_closure is None  # no preset
    with_preset = types.SimpleNamespace(control_dt=1 / 30, velocity_limits=limits, preset=wallet)
    assert FTSMC.from_env(types.SimpleNamespace(unwrapped=with_preset)).grasp_closure is None  # no observation space
    flat = types.SimpleNamespace(unwrapped=with_preset, observation_space=spaces.Box(-1.0, 1.0, (16,)))
    assert FTSMC.from_env(flat).grasp_closure is None  # not a Dict observation
    with pytest.raises(ValueError, match="observation"):
        FTSMC.from_env(flat, closure_guard=True)


@pytest.mark.parametrize("rcond", [0.0, 0.3])
def test_the_guarded_pseudo_inverse_is_the_damped_least_squares_within_the_allowed_motions(rcond):
    """``J^+ b = L_w N (J L_w N)^+_damped b``: the law's damping and cutoff, in any basis N of the allowed motions."""
    env = gym.make("ShapeServo/ArticulatedWallet-v1")
    obs, _ = env.reset(seed=2000)
    law = FTSMC.from_env(env, damping=0.1, pinv_rcond=rcond)
    law.predict(obs, episode_start=np.array([True]))  # reads the gripper poses
    c, A = law._closure_at_poses()
    np.testing.assert_array_equal(c, law.grasp_closure.residual(law._poses))
    lim = law._pinv_scale
    # an independent basis of the allowed motions (x with A (lim x) = 0), rotated: the result must not depend on it
    rng = np.random.default_rng(0)
    null = np.linalg.svd(A * lim)[2][A.shape[0] :].T
    N = null @ np.linalg.qr(rng.normal(size=(null.shape[1], null.shape[1])))[0]
    # J chosen so that J L_w N has singular values from 1 down to 0.02: the cutoff 0.3 drops the small ones
    k = N.shape[1]
    U = np.linalg.qr(rng.normal(size=(10, k)))[0]
    V = np.linalg.qr(rng.normal(size=(k, k)))[0]
    sv = np.array([1.0, 0.6, 0.4, 0.1, 0.05, 0.02][:k])
    M = U @ np.diag(sv) @ V.T
    law._J = (M @ N.T) / lim
    law._closure = (c, A)
    b = rng.normal(size=10)
    mu2 = 0.1**2 * float(sv @ sv) / k + 1e-12
    f = sv / (sv * sv + mu2)
    f[sv < rcond * sv[0]] = 0.0
    expected = lim * (N @ (V @ (f * (U.T @ b))))
    got = law._pinv(b)
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(A @ got, 0.0, atol=1e-10)  # an allowed motion
    env.close()
