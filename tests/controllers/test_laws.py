"""The four reference controllers on synthetic linear plants ``s_{k+1} = s_k + J u_k dt``."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

from baselines.controllers import (
    CONTROLLERS,
    FTSMC,
    LKF,
    LSMC,
    RLS,
    ShapeServoController,
    damped_pinv_solve,
    sig,
)

DT = 1 / 30
LIMITS = np.array([0.06, 0.06, 0.2, 0.06, 0.06, 0.2])
NAMES = list(CONTROLLERS)


def well_conditioned_jacobian(seed: int = 0) -> np.ndarray:
    """A rank-6 (10, 6) J; full action moves the features by 0.1 to 0.3 per second."""
    rng = np.random.default_rng(seed)
    U = np.linalg.qr(rng.normal(size=(10, 6)))[0]
    V = np.linalg.qr(rng.normal(size=(6, 6)))[0]
    Jn = U @ np.diag([0.3, 0.25, 0.2, 0.15, 0.12, 0.1]) @ V.T  # feature/s per unit action
    return Jn / LIMITS  # features per m (per rad for columns 2 and 5)


def rigid_box_jacobian() -> np.ndarray:
    """RigidBox-like: the shape rows s1..s7 do not depend on u; s8, s9, s10 do."""
    J = np.zeros((10, 6))
    J[7] = [1.25, 0, 0, 1.25, 0, 0]  # centroid x: 2 * 800 / 640 / 2 per gripper (per m)
    J[8] = [0, 1.67, 0, 0, 1.67, 0]  # centroid y
    J[9] = [0, -0.8, 0.05, 0, 0.8, 0.05]  # principal angle / pi
    return J


def obs(s: np.ndarray, s_d: np.ndarray) -> dict[str, np.ndarray]:
    return {
        "observation": np.concatenate((s, np.zeros(6))).astype(np.float32),
        "achieved_goal": s.astype(np.float32),
        "desired_goal": s_d.astype(np.float32),
    }


def rollout(policy, J, s0, s_d, steps, noise=0.0, seed=0):
    """Closed loop on the linear plant; returns true errors, actions and the policy's ||e2||."""
    rng = np.random.default_rng(seed)
    s = s0.copy()
    errors, actions, e2 = [], [], []
    for _ in range(steps):
        a, _ = policy.predict(obs(s + noise * rng.normal(size=10), s_d))
        actions.append(a)
        s = s + J @ (a.astype(np.float64) * LIMITS) * DT
        errors.append(np.linalg.norm(s - s_d))
        e2.append(np.linalg.norm(getattr(policy, "e2", np.zeros(1))))
    return np.array(errors), np.array(actions), np.array(e2)


@pytest.mark.parametrize("name", NAMES)
def test_reaches_goal_on_well_conditioned_plant(name):
    J = well_conditioned_jacobian(0)
    s0 = np.random.default_rng(1).uniform(-0.3, 0.3, 10)
    du = np.array([0.04, -0.03, 0.2, -0.02, 0.05, -0.15])  # reachable: s_d = s0 + J du
    s_d = s0 + J @ du
    policy = CONTROLLERS[name](hold_lead=0.0)  # the law's convergence (the lead stops it earlier, inside 0.027)
    errors, actions, _ = rollout(policy, J, s0, s_d, steps=300, noise=5e-4)
    assert errors[0] > 0.2
    reached = np.flatnonzero(errors < 0.02)
    assert reached.size and reached[0] < 250, f"{name}: min error {errors.min():.4f}"
    assert np.all(errors[-30:] < 0.02)
    assert np.all(np.abs(actions) <= 1.0) and actions.dtype == np.float32


@pytest.mark.parametrize("name", NAMES)
def test_reaches_goal_on_rank_deficient_rigid_box(name):
    J = rigid_box_jacobian()
    s0 = np.random.default_rng(2).uniform(-0.3, 0.3, 10)
    du = np.array([0.05, -0.04, 0.1, 0.05, -0.02, 0.1])
    s_d = s0 + J @ du  # goal differs only in s8, s9, s10
    assert np.allclose((s_d - s0)[:7], 0.0)
    policy = CONTROLLERS[name](hold_lead=0.0)
    errors, _, _ = rollout(policy, J, s0, s_d, steps=300, noise=5e-4, seed=3)
    reached = np.flatnonzero(errors < 0.02)
    assert reached.size and reached[0] < 250, f"{name}: min error {errors.min():.4f}"
    assert np.all(errors[-30:] < 0.02)


@pytest.mark.parametrize("cls", [LSMC, FTSMC])
def test_sliding_mode_estimate_reduces_e2(cls):
    """Open loop (paper Sect. VI-B): a smooth prescribed motion from a J(0) 30 % wrong."""
    rng = np.random.default_rng(4)
    J = well_conditioned_jacobian(4)
    policy = cls(initial_jacobian=J * (1 + 0.3 * rng.normal(size=J.shape)))
    w, phase = rng.uniform(0.5, 2.0, 6), rng.uniform(0, 2 * np.pi, 6)
    s, s_d = np.zeros(10), np.zeros(10)
    e2, rel = [], []
    for k in range(900):
        u = 0.6 * LIMITS * np.sin(w * k * DT + phase)
        a = policy.observe(obs(s + 2e-4 * rng.normal(size=10), s_d), u)
        s = s + J @ (a.astype(np.float64) * LIMITS) * DT
        e2.append(np.linalg.norm(policy.e2))
        rel.append(np.linalg.norm(policy.jacobian - J) / np.linalg.norm(J))
    e2 = np.array(e2)
    assert e2[-150:].mean() < 0.5 * e2[2:8].mean()
    assert rel[-1] < 0.75 * rel[0]


#: Exploration directions (rows, in action units) of the two bases, in the order they are executed.
EXPLORATION_DIRECTIONS = {
    "axes": np.eye(6),
    "dual": np.array(
        [
            [1, 0, 0, 1, 0, 0],  # common x
            [1, 0, 0, -1, 0, 0],  # differential x
            [0, 1, 0, 0, 1, 0],
            [0, 1, 0, 0, -1, 0],
            [0, 0, 1, 0, 0, 1],
            [0, 0, 1, 0, 0, -1],
        ],
        dtype=float,
    ),
}


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("basis", [None, "axes", "dual"])
def test_exploration_schedule_and_initial_fit(name, basis):
    J = well_conditioned_jacobian(5)
    policy = CONTROLLERS[name]() if basis is None else CONTROLLERS[name](exploration_basis=basis)
    if basis is None:
        assert policy.exploration_basis == "dual"  # the default
        assert (policy.exploration_amplitude, policy.exploration_steps) == (1.0, 3)
    n = policy.exploration_steps
    s, s_d = np.zeros(10), np.ones(10)
    actions = []
    for _ in range(24 * n):
        assert policy.is_exploring
        a, _ = policy.predict(obs(s, s_d))
        actions.append(a)
        s = s + J @ (a.astype(np.float64) * LIMITS) * DT
    actions = np.array(actions)
    amp = np.float32(policy.exploration_amplitude)
    stroke = np.concatenate((np.ones(n), -np.ones(2 * n), np.ones(n)))
    for j, d in enumerate(EXPLORATION_DIRECTIONS[policy.exploration_basis]):
        block = actions[4 * n * j : 4 * n * (j + 1)]
        np.testing.assert_array_equal(block, amp * np.outer(stroke, d).astype(np.float32))
    np.testing.assert_allclose(actions.sum(axis=0), 0.0)  # the grippers come back
    policy.predict(obs(s, s_d))
    assert not policy.is_exploring
    # noise-free linear plant: the least-squares J(0) is exact (float32 observations aside)
    assert np.linalg.norm(policy.jacobian - J) / np.linalg.norm(J) < 1e-3


@pytest.mark.parametrize("name", NAMES)
def test_rotation_weight_sets_the_metric_of_the_pseudo_inverse(name):
    rng = np.random.default_rng(3)
    J = rng.normal(size=(10, 6))
    b = J @ rng.normal(size=6) * 0.01
    rot = [2, 5]
    commands = {}
    for w in (1.0, 0.25):
        Lw = LIMITS * np.array([1.0, 1.0, w, 1.0, 1.0, w])
        # undamped, full column rank: the least-squares solution is unique, the metric changes nothing
        policy = CONTROLLERS[name](initial_jacobian=J, rotation_weight=w, damping=0.0)
        policy._J = J.copy()  # J(0) is loaded at the first control step; set it directly here
        np.testing.assert_allclose(policy._pinv(b), np.linalg.lstsq(J, b, rcond=None)[0], rtol=1e-6, atol=1e-12)
        # damped: L_w (A^T A + mu^2 I)^-1 A^T b with A = J L_w, mu^2 = d^2 tr(A^T A) / 6
        policy = CONTROLLERS[name](initial_jacobian=J, rotation_weight=w, damping=0.3)
        policy._J = J.copy()
        A = J * Lw
        mu2 = 0.3**2 * np.trace(A.T @ A) / 6 + 1e-12
        expected = Lw * np.linalg.solve(A.T @ A + mu2 * np.eye(6), A.T @ b)
        commands[w] = policy._pinv(b)
        np.testing.assert_allclose(commands[w], expected, rtol=1e-9, atol=1e-15)
    assert not np.allclose(commands[0.25], commands[1.0])
    # rank-deficient J (the two rotations act alike): a lower weight takes the free motion out of the rotations
    Jr = J.copy()
    Jr[:, 5] = Jr[:, 2]
    b = Jr @ np.array([0.0, 0.0, 0.2, 0.0, 0.0, 0.0])
    for w in (1.0, 0.25):
        policy = CONTROLLERS[name](initial_jacobian=Jr, rotation_weight=w, damping=1e-3)
        policy._J = Jr.copy()
        commands[w] = policy._pinv(b)
        np.testing.assert_allclose(Jr @ commands[w], b, rtol=1e-2, atol=1e-6)
    assert np.abs(commands[0.25][rot]).sum() <= np.abs(commands[1.0][rot]).sum() * 1.001


@pytest.mark.parametrize("name", NAMES)
def test_exploration_pause_rests_after_each_stroke_and_fits_the_same_jacobian(name):
    J = well_conditioned_jacobian(6)
    n, pause = 2, 3
    policy = CONTROLLERS[name](exploration_steps=n, exploration_pause=pause)
    s, s_d = np.zeros(10), np.ones(10)
    actions = []
    for _ in range(6 * (4 * n + 3 * pause)):
        assert policy.is_exploring
        a, _ = policy.predict(obs(s, s_d))
        actions.append(a)
        s = s + J @ (a.astype(np.float64) * LIMITS) * DT
    rest = np.zeros(pause)
    stroke = np.concatenate((np.ones(n), rest, -np.ones(2 * n), rest, np.ones(n), rest))
    expected = np.concatenate([np.outer(stroke, d) for d in EXPLORATION_DIRECTIONS["dual"]]).astype(np.float32)
    np.testing.assert_array_equal(np.array(actions), expected)
    policy.predict(obs(s, s_d))
    assert not policy.is_exploring
    assert np.linalg.norm(policy.jacobian - J) / np.linalg.norm(J) < 1e-3


def _explored_jacobian(policy, J, drift=None, jump_at=None, jump=None, noise=0.0, seed=0):
    """Run the exploration on ``s = J r (+ drift k) (+ a jump from step jump_at) (+ white noise)``; return J(0)."""
    rng = np.random.default_rng(seed)
    s_d, r = np.ones(10), np.zeros(6)
    for k in range(10**4):
        s = J @ r + rng.normal(0.0, noise, 10)
        if drift is not None:
            s = s + drift * k
        if jump_at is not None and k >= jump_at:
            s = s + jump
        a, _ = policy.predict(obs(s, s_d))
        if not policy.is_exploring:
            return policy.jacobian
        r = r + a.astype(np.float64) * LIMITS * DT
    raise AssertionError("the exploration did not end")


def test_trend_fit_reads_a_linear_drift_as_drift_and_a_jump_between_directions_as_a_level():
    J = well_conditioned_jacobian(6)
    drift = np.linspace(-1.0, 1.0, 10) * 2e-4  # per step: about the features' response to one stroke step
    biased = _explored_jacobian(RLS(), J, drift=drift)
    exact = _explored_jacobian(RLS(exploration_fit="trend"), J, drift=drift)
    assert np.linalg.norm(biased - J) / np.linalg.norm(J) > 0.01  # the global fit reads the drift as response
    np.testing.assert_allclose(exact, J, atol=1e-6)  # float32 actions
    # a jump between two directions (at the start of the third one, step 24) changes neither fit
    jump = np.linspace(1.0, 2.0, 10) * 0.01
    for fit in ("global", "trend"):
        np.testing.assert_allclose(_explored_jacobian(RLS(exploration_fit=fit), J, jump_at=24, jump=jump), J, atol=1e-6)


def test_jumps_fit_reads_a_snap_inside_a_direction_as_a_level_shift():
    # a snap within the differential x strokes (step 21 of 12-23, as on the cable) biases the global fit;
    # the jump-aware fit detects the step the linear response cannot explain and is exact again
    J = well_conditioned_jacobian(6)
    jump = np.linspace(1.0, 2.0, 10) * 0.01  # ||jump|| = 0.05, above JUMP_FLOOR
    biased = _explored_jacobian(RLS(), J, jump_at=21, jump=jump)
    assert np.linalg.norm(biased - J) / np.linalg.norm(J) > 0.01
    np.testing.assert_allclose(_explored_jacobian(RLS(exploration_fit="jumps"), J, jump_at=21, jump=jump), J, atol=1e-6)
    # without a jump it is the global fit
    np.testing.assert_allclose(
        _explored_jacobian(RLS(exploration_fit="jumps"), J), _explored_jacobian(RLS(), J), rtol=0, atol=0
    )


def test_jumps_fit_removes_a_single_frame_spike_and_keeps_the_global_fit_under_noise_alone():
    J = well_conditioned_jacobian(6)
    ctrl = RLS(exploration_fit="jumps")
    R = np.vstack((np.zeros(6), np.cumsum(ctrl._schedule * DT, axis=0)))
    S = R @ J.T
    spiked = S.copy()  # sample 27: the top of the third direction's first stroke (R[27] != mean R)
    spiked[27] += np.linspace(-1.0, 1.0, 10) * 0.05  # one frame off, the next back: two opposite jumps
    assert np.linalg.norm(RLS()._fit_exploration(spiked, R) - J) / np.linalg.norm(J) > 0.01
    np.testing.assert_allclose(ctrl._fit_exploration(spiked, R), J, atol=1e-9)
    # white noise far below the floor: no step is a jump, the fit is the global one bit for bit
    noisy = S + np.random.default_rng(4).normal(0.0, 2e-4, S.shape)
    np.testing.assert_array_equal(ctrl._fit_exploration(noisy, R), RLS()._fit_exploration(noisy, R))


def test_jumps_fit_takes_at_most_a_share_of_the_steps_as_jumps_the_largest(monkeypatch):
    import baselines.controllers.base as base

    J = well_conditioned_jacobian(6)
    ctrl = RLS(exploration_fit="jumps")
    R = np.vstack((np.zeros(6), np.cumsum(ctrl._schedule * DT, axis=0)))
    m = len(R)
    S = R @ J.T
    # four jumps at the starts of directions (a level shift there does not bias the global fit, so all four are
    # detected against a zero median); the first and third are the largest
    for k, size in ((12, 0.15), (24, 0.05), (36, 0.2), (48, 0.1)):
        S[k:] += size
    seen, original = {}, np.linalg.lstsq

    def lstsq(A, B, rcond=None):
        seen["A"] = A  # the last call's design: the six displacement columns, the shifts, the intercept
        return original(A, B, rcond=rcond)

    monkeypatch.setattr(base.np.linalg, "lstsq", lstsq)
    k = np.arange(m)
    ctrl._fit_exploration(S, R)
    assert seen["A"].shape[1] == 6 + 4 + 1  # all four detected
    monkeypatch.setattr(base, "JUMP_SHARE", 2.5 / m)  # room for two
    got = ctrl._fit_exploration(S, R)
    expected = np.stack(((k >= 12), (k >= 36)), axis=1).astype(float)  # the two largest, in time order
    np.testing.assert_array_equal(seen["A"][:, 6:-1], expected)
    np.testing.assert_array_equal(seen["A"][:, -1], np.ones(m))
    np.testing.assert_allclose(got, J, atol=1e-9)  # the other two jumps bias nothing here


def test_exploration_shrink_zeroes_what_the_noise_cannot_resolve_and_keeps_what_it_can():
    J = well_conditioned_jacobian(6)
    J[:7] *= 1e-3  # shape rows far below the noise; centroid and angle rows far above it
    plain = _explored_jacobian(RLS(), J, noise=2e-4, seed=3)
    shrunk = _explored_jacobian(RLS(exploration_shrink=2.0), J, noise=2e-4, seed=3)
    assert np.count_nonzero(plain[:7]) == 42  # least squares fits noise into every shape entry
    assert np.count_nonzero(shrunk[:7]) < 10  # most are inside two standard errors: zero
    big = np.abs(J[7:]) > 0.1
    np.testing.assert_allclose(shrunk[7:][big], J[7:][big], rtol=0.1)  # the resolved entries are kept
    assert np.all(np.abs(shrunk) <= np.abs(plain) + 1e-15)  # a soft threshold only shrinks


def test_exploration_retry_repeats_after_a_snap_and_fits_on_the_second_pass_alone():
    J = well_conditioned_jacobian(6)
    jump = np.linspace(1.0, 2.0, 10) * 0.01  # ||jump|| = 0.05 > the 0.02 return tolerance
    policy = RLS(exploration_retries=1)
    s_d, r, steps = np.ones(10), np.zeros(6), 0
    while True:
        s = J @ r + (jump if steps >= 30 else 0.0)  # a snap in the middle of the third direction
        a, _ = policy.predict(obs(s, s_d))
        if not policy.is_exploring:
            break
        steps += 1
        r = r + a.astype(np.float64) * LIMITS * DT
    assert steps == 2 * 72  # explored twice
    np.testing.assert_allclose(policy.jacobian, J, atol=1e-6)  # the second pass saw no jump
    # without the retry the snap inside a direction biases J(0); with a plant that returns, no retry is made
    assert np.linalg.norm(_explored_jacobian(RLS(), J, jump_at=30, jump=jump) - J) > 1e-3
    policy = RLS(exploration_retries=1)
    np.testing.assert_allclose(_explored_jacobian(policy, J), J, atol=1e-6)
    assert policy.step_count == 73


def test_median_window_removes_single_frame_spikes_from_the_exploration_fit():
    J = well_conditioned_jacobian(6)
    spikes = np.zeros((73, 10))
    spikes[5::7, 6] = 0.08  # a log-Hu feature jumping for one frame, every 7th frame
    def explored(policy):
        s_d, r = np.ones(10), np.zeros(6)
        for k in range(10**4):
            a, _ = policy.predict(obs(J @ r + spikes[min(k, 72)], s_d))
            if not policy.is_exploring:
                return policy.jacobian
            r = r + a.astype(np.float64) * LIMITS * DT
    raw, median = explored(RLS()), explored(RLS(median_window=3))
    assert np.linalg.norm(raw[6] - J[6]) > 0.1  # the spikes leak into the fit of s7's row
    # isolated spikes vanish; the median delays s and r alike (exactly within a direction's strokes, nearly
    # where the window spans two directions)
    assert np.linalg.norm(median - J) / np.linalg.norm(J) < 0.03
    assert np.linalg.norm(median[6] - J[6]) < 0.1 * np.linalg.norm(raw[6] - J[6])


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("case", ["zero_plant", "at_goal", "huge", "random", "rank_deficient"])
def test_degenerate_inputs_give_bounded_finite_actions(name, case):
    rng = np.random.default_rng(8)
    policy = CONTROLLERS[name]()
    J = {"zero_plant": np.zeros((10, 6)), "rank_deficient": rigid_box_jacobian()}.get(case)
    s, s_d = rng.uniform(-1, 1, 10), rng.uniform(-1, 1, 10)
    for k in range(150):
        if case == "at_goal":
            o = obs(s_d, s_d)
        elif case == "huge":
            o = obs(rng.choice([-1e30, 1e30], 10) * (k % 3), -s_d * 1e20)
        elif case == "random":
            o = obs(rng.uniform(-1, 1, 10), s_d)
        else:
            o = obs(s, s_d)
        a, state = policy.predict(o)
        assert state is None
        assert a.shape == (6,) and a.dtype == np.float32
        assert np.isfinite(a).all() and np.all(np.abs(a) <= 1.0)
        assert np.isfinite(policy.jacobian).all()
        if J is not None:
            s = s + J @ (a.astype(np.float64) * LIMITS) * DT
    if case == "at_goal":  # the exploration transient has died out: the policy stands still
        assert np.abs(a).max() < 1e-3
        np.testing.assert_allclose(policy.last_velocity, a.astype(np.float64) * LIMITS)


def test_damped_pinv_solve_degenerate():
    np.testing.assert_array_equal(damped_pinv_solve(np.zeros((10, 6)), np.ones(10), 0.05), np.zeros(6))
    J = rigid_box_jacobian()
    x = damped_pinv_solve(J, np.ones(10), 0.05)
    assert np.isfinite(x).all()
    full = well_conditioned_jacobian(1)
    b = full @ np.arange(6.0)
    np.testing.assert_allclose(damped_pinv_solve(full, b, 0.0), np.arange(6.0), atol=1e-6)


def test_damped_pinv_solve_truncation():
    full = well_conditioned_jacobian(1) * LIMITS  # singular values 0.3 ... 0.1
    b = np.random.default_rng(3).normal(size=10)
    # a cutoff below the smallest singular value changes nothing
    np.testing.assert_allclose(damped_pinv_solve(full, b, 0.05, 0.2), damped_pinv_solve(full, b, 0.05), atol=1e-12)
    # a cutoff above it removes exactly the weak singular directions (0.12 and 0.1 < 0.45 * 0.3 < 0.15); not
    # 0.5, whose cutoff 0.15 equals the fourth singular value and falls on either side of it by the CPU's rounding
    U, sv, Vt = np.linalg.svd(full, full_matrices=False)
    x = damped_pinv_solve(full, b, 0.0, 0.45)
    np.testing.assert_allclose(x, Vt[:4].T @ ((U[:, :4].T @ b) / sv[:4]), atol=1e-10)
    assert np.all(damped_pinv_solve(np.zeros((10, 6)), b, 0.05, 0.1) == 0.0)
    # through a controller: the RigidBox-like J with a noisy shape row keeps the command bounded
    J = rigid_box_jacobian()
    J[0] = 1e-3  # a spurious, tiny gain
    u = RLS(initial_jacobian=J, pinv_rcond=0.05)._pinv(np.eye(10)[0])
    np.testing.assert_array_equal(u, np.zeros(6))


@pytest.mark.parametrize("cls", list(CONTROLLERS.values()))
def test_unknown_keyword_raises_type_error(cls):
    with pytest.raises(TypeError):
        cls(gian=1.0)
    env = types.SimpleNamespace(unwrapped=types.SimpleNamespace(control_dt=0.05, velocity_limits=LIMITS * 2))
    with pytest.raises(TypeError):
        cls.from_env(env, bogus=1)
    with pytest.raises(TypeError):
        cls.from_env(env, control_dt=0.1)  # taken from the env, not twice


@pytest.mark.parametrize("cls", list(CONTROLLERS.values()))
def test_from_env_reads_dt_and_limits_only(cls):
    env = types.SimpleNamespace(unwrapped=types.SimpleNamespace(control_dt=0.05, velocity_limits=LIMITS * 2))
    policy = cls.from_env(env, exploration_steps=1)
    assert policy.control_dt == 0.05
    np.testing.assert_array_equal(policy.velocity_limits, LIMITS * 2)
    assert isinstance(policy, ShapeServoController)


@pytest.mark.parametrize("cls", list(CONTROLLERS.values()))
def test_dimension_errors_name_the_argument(cls):
    policy = cls()
    good = obs(np.zeros(10), np.ones(10))
    with pytest.raises(ValueError, match="achieved_goal"):
        policy.predict({**good, "achieved_goal": np.zeros(9, np.float32)})
    with pytest.raises(ValueError, match="desired_goal"):
        policy.predict({**good, "desired_goal": np.zeros((2, 10), np.float32)})
    with pytest.raises(ValueError, match="desired_goal"):
        policy.predict({"achieved_goal": good["achieved_goal"]})
    with pytest.raises(ValueError, match="achieved_goal"):
        policy.predict({**good, "achieved_goal": np.full(10, np.nan, np.float32)})
    with pytest.raises(TypeError, match="observation"):
        policy.predict(np.zeros(10))
    with pytest.raises(ValueError, match="initial_jacobian"):
        cls(initial_jacobian=np.zeros((6, 10)))
    with pytest.raises(ValueError, match="velocity_limits"):
        cls(velocity_limits=np.ones(5))
    with pytest.raises(ValueError, match="control_dt"):
        cls(control_dt=0.0)
    with pytest.raises(ValueError, match="exploration_steps"):
        cls(exploration_steps=0)
    with pytest.raises(ValueError, match="exploration_basis"):
        cls(exploration_basis="diagonal")
    with pytest.raises(ValueError, match="pinv_rcond"):
        cls(pinv_rcond=1.0)
    with pytest.raises(ValueError, match="velocity"):
        policy.observe(good, np.zeros(5))


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"p1": 1.0}, "p1"),
        ({"p1": 2.0}, "p1"),
        ({"p2": 0.5}, "p2"),
        ({"q1": 1.4}, "q1"),
        ({"p2": 1.8, "q2": 1.8}, "q2"),
        ({"a1": 0.0}, "a1"),
        ({"eps2": -1.0}, "eps2"),
        ({"phi1": -0.1}, "phi1"),
        ({"chi": 0.0}, "chi"),
    ],
)
def test_ftsmc_parameter_ranges(kwargs, name):
    with pytest.raises(ValueError, match=name):
        FTSMC(**kwargs)


@pytest.mark.parametrize("k", [2.0, 1.5, 1.0, 0.5, 1.3, 5.0 / 3.0])  # the fast paths and the general power
def test_sig_closed_form_and_odd(k):
    """``sig^k(x) = |x|^k sign(x)`` (Definition 1): odd, so the sliding surfaces keep the sign of the error."""
    x = np.array([-2.5, -1.0, -0.3, -1e-6, 0.0, 1e-6, 0.3, 1.0, 2.5])
    expected = np.array([math.copysign(abs(v) ** k, v) if v else 0.0 for v in x])
    np.testing.assert_allclose(sig(x, k), expected, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(sig(-x, k), -sig(x, k), rtol=1e-12, atol=0.0)
    assert np.all(np.sign(sig(x, k)) == np.sign(x))
    assert sig(np.array([-4.0]), k)[0] == pytest.approx(-(4.0**k))


def test_ftsmc_sliding_surface_keeps_the_sign_of_the_error():
    """eq23a, ``sigma1 = e1 + a1 sig^p1(e1dot) + b1 sig^q1(e1)``, with negative errors and rates."""
    policy = FTSMC()
    e1 = np.linspace(-0.5, 0.4, 10)
    sdot = np.linspace(0.3, -0.6, 10)
    policy.e1, policy.sdot = e1, sdot
    a1, p1, b1, q1 = policy.a1, policy.p1, policy.b1, policy.q1
    expected = e1 + a1 * np.abs(sdot) ** p1 * np.sign(sdot) + b1 * np.abs(e1) ** q1 * np.sign(e1)
    np.testing.assert_allclose(policy._sigma1(), expected, rtol=1e-12, atol=1e-15)


def test_lsmc_gain_shapes():
    LSMC(k1=np.full(10, 5.0), k2=3.0 * np.eye(10))
    with pytest.raises(ValueError, match="k1"):
        LSMC(k1=np.ones(6))
    with pytest.raises(ValueError, match="k2"):
        LSMC(k2=-np.eye(10))
    with pytest.raises(ValueError, match="gain"):
        RLS(gain=0.0)
    with pytest.raises(ValueError, match="process_noise"):
        LKF(process_noise=-1.0)


def test_episode_start_and_goal_change_reset():
    policy = FTSMC()
    s, g = np.zeros(10), np.ones(10)
    first = [policy.predict(obs(s, g))[0] for _ in range(5)]
    assert policy.step_count == 5
    a, _ = policy.predict(obs(s, g), episode_start=np.array([True]))
    assert policy.step_count == 1
    np.testing.assert_array_equal(a, first[0])  # exploration restarted
    policy.predict(obs(s, g))
    policy.predict(obs(s, -g))  # a new goal is a new episode
    assert policy.step_count == 1
    jumpy = RLS(jump_threshold=0.5)
    jumpy.predict(obs(s, g))
    jumpy.predict(obs(s + 1.0, g))
    assert jumpy.step_count == 1


def test_batch_of_one_and_last_velocity():
    policy = RLS()
    o = {k: v[None, :] for k, v in obs(np.zeros(10), np.ones(10)).items()}
    a, _ = policy.predict(o)
    assert a.shape == (1, 6)
    np.testing.assert_array_equal(policy.last_velocity, a[0].astype(np.float64) * LIMITS)


def test_saturation_keeps_direction():
    J = well_conditioned_jacobian(2)
    policy = RLS(initial_jacobian=J, gain=100.0)
    s_d = J @ np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])
    a, _ = policy.predict(obs(np.zeros(10), s_d))
    u_raw = 100.0 * np.linalg.lstsq(J * LIMITS, s_d, rcond=None)[0]  # unsaturated, in action units
    assert np.abs(a).max() == pytest.approx(1.0)
    np.testing.assert_allclose(a / np.linalg.norm(a), u_raw / np.linalg.norm(u_raw), atol=0.05)


def test_controllers_registry():
    assert list(CONTROLLERS) == ["RLS", "LKF", "LSMC", "FTSMC"]
    assert all(issubclass(c, ShapeServoController) for c in CONTROLLERS.values())


# ---------------------------------------------------------------- the hold band (issue 11)
#: The largest feature noise floor measured at rest on the image path (norm of the per-component std).
NOISE_FLOOR = 0.008
TOL = 0.03


def _converge_then_hold(name, noise_norm, steps=600, **kwargs):
    J = well_conditioned_jacobian(0)
    s0 = np.random.default_rng(1).uniform(-0.3, 0.3, 10)
    s_d = s0 + J @ np.array([0.04, -0.03, 0.2, -0.02, 0.05, -0.15])
    policy = CONTROLLERS[name](**kwargs)
    errors, actions, _ = rollout(policy, J, s0, s_d, steps=steps, noise=noise_norm / np.sqrt(10), seed=4)
    return errors, actions


@pytest.mark.parametrize("lead", [0.0, 0.3])
@pytest.mark.parametrize("name", NAMES)
def test_hold_band_holds_under_noise_floor(name, lead):
    """With frame noise at the measured floor, each law ends inside the tolerance and stays there, still
    (with and without the hold's lead, which reads the noisy filtered rate ``sdot``)."""
    from shapeservo_gym.metrics import held

    errors, actions = _converge_then_hold(name, NOISE_FLOOR, hold_lead=lead)
    assert held(np.concatenate(([1.0], errors)), TOL, DT), f"{name}: last errors {errors[-60:].max():.4f}"
    assert np.all(errors[-200:] <= TOL), f"{name}: max error over the last 200 steps {errors[-200:].max():.4f}"
    # holding means not moving: over the last 200 steps most actions are exactly zero
    still = np.mean(np.all(actions[-200:] == 0.0, axis=1))
    assert still >= 0.9, f"{name}: only {still:.0%} of the last 200 actions are zero"


@pytest.mark.parametrize("name", NAMES)
def test_goal_ramp_follows_the_reference_then_holds_under_noise_floor(name):
    """With ``goal_ramp`` (2 s, 60 steps) each law stays near the moving reference, so the true error falls
    along the ramp instead of at once, then ends inside the tolerance and holds, at the measured noise floor."""
    from shapeservo_gym.metrics import held

    errors, actions = _converge_then_hold(name, NOISE_FLOOR, goal_ramp=2.0)
    plain, _ = _converge_then_hold(name, NOISE_FLOOR)
    k0 = CONTROLLERS[name]().exploration_length  # the law's first step: the ramp starts there
    np.testing.assert_array_equal(errors[:k0], plain[:k0])  # the exploration is the same
    # halfway along the ramp the reference has covered half the error (the law lags it by some 15 steps), while
    # the law on the whole error has gone much further
    k = k0 + 30
    assert 0.6 * errors[k0] < errors[k] < 0.9 * errors[k0], f"{name}: {errors[k]:.3f} of {errors[k0]:.3f}"
    assert errors[k] > 1.5 * plain[k], f"{name}: {errors[k]:.3f} against {plain[k]:.3f} without the ramp"
    assert held(np.concatenate(([1.0], errors)), TOL, DT), f"{name}: last errors {errors[-60:].max():.4f}"
    assert np.mean(np.all(actions[-200:] == 0.0, axis=1)) >= 0.9


@pytest.mark.parametrize("name", NAMES)
def test_without_hold_band_the_law_keeps_moving_on_noise(name):
    """The safeguard is what stills the loop: with ``hold_band=0`` the law chases the noise."""
    _, actions = _converge_then_hold(name, NOISE_FLOOR, hold_band=0.0, release_band=0.0)
    still = np.mean(np.all(actions[-200:] == 0.0, axis=1))
    assert still < 0.1
    assert np.mean(np.abs(actions[-200:])) > 1e-3


def test_hold_band_releases_on_disturbance():
    """Hysteresis: a disturbance that takes ``||e1||`` past ``release_band`` resumes the law, which returns."""
    J = well_conditioned_jacobian(0)
    s_d = np.zeros(10)
    policy = FTSMC(hold_band=0.012, release_band=0.024)
    s = s_d + J @ np.array([0.04, -0.03, 0.2, -0.02, 0.05, -0.15])
    rng = np.random.default_rng(5)
    for _ in range(400):
        a, _ = policy.predict(obs(s + 1e-3 * rng.normal(size=10), s_d))
        s = s + J @ (a.astype(np.float64) * LIMITS) * DT
    assert policy.holding and np.linalg.norm(s - s_d) <= 0.012 + 0.005
    kick = J @ np.array([0.01, 0.01, -0.03, 0.01, -0.01, 0.03])  # a reachable disturbance
    s = s + 0.04 * kick / np.linalg.norm(kick)  # ||e1|| ~ 0.04, past the release band
    moved, errors = [], []
    for _ in range(300):
        a, _ = policy.predict(obs(s + 1e-3 * rng.normal(size=10), s_d))
        moved.append(np.any(a != 0.0))
        s = s + J @ (a.astype(np.float64) * LIMITS) * DT
        errors.append(np.linalg.norm(s - s_d))
    assert any(moved[:30]), "the law did not resume after the disturbance"
    assert errors[-1] <= 0.015 and policy.holding


def _stalled_rollout(name, **kwargs):
    """A plant whose feature 0 no motion moves, 0.02 off its goal: the error stalls inside the tolerance."""
    J = well_conditioned_jacobian(0)
    J[0] = 0.0
    s0 = np.random.default_rng(1).uniform(-0.3, 0.3, 10)
    s_d = s0 + J @ np.array([0.04, -0.03, 0.2, -0.02, 0.05, -0.15])
    s_d[0] = s0[0] + 0.02
    policy = CONTROLLERS[name](**{"hold_lead": 0.0, **kwargs})  # the stall rule alone
    errors, actions, _ = rollout(policy, J, s0, s_d, steps=600, noise=NOISE_FLOOR / np.sqrt(10), seed=4)
    return policy, errors, actions


@pytest.mark.parametrize("name", NAMES)
def test_stall_rule_holds_an_error_that_stopped_falling_inside_the_tolerance(name):
    """``||e1||`` stuck at 0.02 (above the 0.018 band): without the rule the law acts on; with it (default) it stops."""
    _, errors, actions = _stalled_rollout(name, stall_hold=0.0)
    assert np.all(errors[-200:] > 0.018) and np.all(errors[-200:] < TOL)
    assert np.mean(np.all(actions[-200:] == 0.0, axis=1)) < 0.1  # never holds: the band is not reached
    policy, errors, actions = _stalled_rollout(name)
    assert policy.stall_hold == 1.0 and policy.holding and policy.stall_band == pytest.approx(0.0225)
    assert np.all(actions[-200:] == 0.0), f"{name}: still moving after the stall"
    assert np.all(errors[-200:] < TOL)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"stall_hold": -1.0}, "stall_hold"),
        ({"stall_band": 0.03}, "stall_band"),
        ({"hold_band": -0.1}, "hold_band"),
        ({"hold_band": 0.02, "release_band": 0.01}, "release_band"),
        ({"slew_rate": -1.0}, "slew_rate"),
        ({"hold_lead": -0.1}, "hold_lead"),
        ({"hold_lead": float("inf")}, "hold_lead"),
        ({"hold_band": float("nan")}, "hold_band"),
        ({"goal_ramp": -1.0}, "goal_ramp"),
        ({"goal_ramp": float("nan")}, "goal_ramp"),
    ],
)
def test_hold_band_parameters_validated(kwargs, match):
    with pytest.raises(ValueError, match=match):
        FTSMC(**kwargs)


def test_slew_rate_limits_the_change_of_velocity():
    J = well_conditioned_jacobian(0)
    s0 = np.random.default_rng(1).uniform(-0.3, 0.3, 10)
    s_d = s0 + J @ np.array([0.04, -0.03, 0.2, -0.02, 0.05, -0.15])
    policy = FTSMC(slew_rate=2.0)
    _, actions, _ = rollout(policy, J, s0, s_d, steps=300, noise=5e-4)
    control = actions[len(policy._schedule) + 1 :].astype(np.float64)
    assert np.max(np.abs(np.diff(control, axis=0))) <= 2.0 * DT + 1e-6


# ---------------------------------------------------------------- arguments (shapeservo_gym.validation's rule)
NAN, INF = float("nan"), float("inf")
BASE_ARGUMENTS = [
    ({"control_dt": True}, TypeError, "control_dt"),
    ({"control_dt": "0.03"}, TypeError, "control_dt"),
    ({"control_dt": NAN}, ValueError, "control_dt"),
    ({"control_dt": -0.1}, ValueError, "control_dt"),
    ({"velocity_limits": np.ones(6, complex)}, TypeError, "velocity_limits"),
    ({"velocity_limits": [True] * 6}, TypeError, "velocity_limits"),
    ({"velocity_limits": np.full(6, NAN)}, ValueError, "velocity_limits"),
    ({"velocity_limits": -np.ones(6)}, ValueError, "velocity_limits"),
    ({"exploration_amplitude": True}, TypeError, "exploration_amplitude"),
    ({"exploration_amplitude": 0.0}, ValueError, "exploration_amplitude"),
    ({"exploration_amplitude": 1.5}, ValueError, "exploration_amplitude"),
    ({"exploration_steps": True}, TypeError, "exploration_steps"),
    ({"exploration_steps": 3.0}, TypeError, "exploration_steps"),
    ({"exploration_steps": -1}, ValueError, "exploration_steps"),
    ({"exploration_pause": 1.0}, TypeError, "exploration_pause"),
    ({"exploration_pause": -1}, ValueError, "exploration_pause"),
    ({"rotation_weight": 0.0}, ValueError, "rotation_weight"),
    ({"exploration_fit": "trnd"}, ValueError, "exploration_fit"),
    ({"exploration_fit": 1}, TypeError, "exploration_fit"),
    ({"exploration_shrink": -1.0}, ValueError, "exploration_shrink"),
    ({"exploration_shrink": "2"}, TypeError, "exploration_shrink"),
    ({"exploration_retries": -1}, ValueError, "exploration_retries"),
    ({"exploration_retries": 1.0}, TypeError, "exploration_retries"),
    ({"exploration_return_tol": 0.0}, ValueError, "exploration_return_tol"),
    ({"median_window": 2}, ValueError, "median_window"),
    ({"median_window": 0}, ValueError, "median_window"),
    ({"median_window": 3.0}, TypeError, "median_window"),
    ({"rotation_weight": NAN}, ValueError, "rotation_weight"),
    ({"rotation_weight": "1"}, TypeError, "rotation_weight"),
    ({"initial_jacobian": np.zeros((10, 6), complex)}, TypeError, "initial_jacobian"),
    ({"initial_jacobian": np.full((10, 6), NAN)}, ValueError, "initial_jacobian"),
    ({"damping": True}, TypeError, "damping"),
    ({"damping": -0.1}, ValueError, "damping"),
    ({"pinv_rcond": "0"}, TypeError, "pinv_rcond"),
    ({"pinv_rcond": NAN}, ValueError, "pinv_rcond"),
    ({"exploration_basis": None}, TypeError, "exploration_basis"),
    ({"exploration_basis": "dul"}, ValueError, "exploration_basis"),
    ({"derivative_tau": True}, TypeError, "derivative_tau"),
    ({"derivative_tau": INF}, ValueError, "derivative_tau"),
    ({"jump_threshold": True}, TypeError, "jump_threshold"),
    ({"jump_threshold": 0.0}, ValueError, "jump_threshold"),
    ({"hold_band": True}, TypeError, "hold_band"),
    ({"release_band": NAN}, ValueError, "release_band"),
    ({"slew_rate": "1"}, TypeError, "slew_rate"),
]


@pytest.mark.parametrize("cls", list(CONTROLLERS.values()))
@pytest.mark.parametrize(("kwargs", "error", "name"), BASE_ARGUMENTS)
def test_base_arguments_follow_the_rule(cls, kwargs, error, name):
    """A wrong type raises TypeError, a bad value ValueError; the message starts with the name."""
    with pytest.raises(error, match=f"^{name} "):
        cls(**kwargs)


@pytest.mark.parametrize(
    ("cls", "kwargs", "error", "name"),
    [
        (LSMC, {"k1": True}, TypeError, "k1"),
        (LSMC, {"k1": np.full(10, NAN)}, ValueError, "k1"),
        (LSMC, {"k2": 1j}, TypeError, "k2"),
        (LSMC, {"chi": True}, TypeError, "chi"),
        (LSMC, {"gamma": "1"}, TypeError, "gamma"),
        (LSMC, {"beta0": -1.0}, ValueError, "beta0"),
        (LSMC, {"u_min": NAN}, ValueError, "u_min"),
        (LSMC, {"u_reg": True}, TypeError, "u_reg"),
        (LSMC, {"sigma2_min": -1}, ValueError, "sigma2_min"),
        (LSMC, {"sigma2_damping": "0.2"}, TypeError, "sigma2_damping"),
        (LSMC, {"max_jacobian_step": 0.0}, ValueError, "max_jacobian_step"),
        (LSMC, {"udot_gate": -1.0}, ValueError, "udot_gate"),
        (FTSMC, {"udot_gate": True}, TypeError, "udot_gate"),
        (FTSMC, {"udot_gate": NAN}, ValueError, "udot_gate"),
        (FTSMC, {"a1": True}, TypeError, "a1"),
        (FTSMC, {"b2": NAN}, ValueError, "b2"),
        (FTSMC, {"p1": "1.5"}, TypeError, "p1"),
        (FTSMC, {"q2": NAN}, ValueError, "q2"),
        (FTSMC, {"eps1": INF}, ValueError, "eps1"),
        (FTSMC, {"phi2": True}, TypeError, "phi2"),
        (RLS, {"gain": True}, TypeError, "gain"),
        (RLS, {"gain": NAN}, ValueError, "gain"),
        (RLS, {"forgetting": True}, TypeError, "forgetting"),
        (RLS, {"trace_max": -1.0}, ValueError, "trace_max"),
        (LKF, {"measurement_noise": "4e-6"}, TypeError, "measurement_noise"),
        (LKF, {"process_noise": NAN}, ValueError, "process_noise"),
        (LKF, {"min_step": True}, TypeError, "min_step"),
        (RLS, {"response_lag": -0.1}, ValueError, "response_lag"),
        (LKF, {"response_lag": "0.3"}, TypeError, "response_lag"),
        (LKF, {"response_lag": NAN}, ValueError, "response_lag"),
        (LKF, {"initial_covariance": np.eye(5)}, ValueError, "initial_covariance"),
        (LKF, {"initial_covariance": np.full((6, 6), NAN)}, ValueError, "initial_covariance"),
        (LKF, {"initial_covariance": "eye"}, TypeError, "initial_covariance"),
        (LKF, {"initial_covariance": np.triu(np.ones((6, 6)))}, ValueError, "initial_covariance"),
        (LKF, {"initial_covariance": -np.eye(6)}, ValueError, "initial_covariance"),
        (LKF, {"initial_covariance": np.eye(6)}, ValueError, "initial_covariance"),  # without an initial_jacobian
    ],
)
def test_law_arguments_follow_the_rule(cls, kwargs, error, name):
    with pytest.raises(error, match=f"^{name} "):
        cls(**kwargs)


@pytest.mark.parametrize(
    ("oracle", "kwargs", "error", "name"),
    [
        ("Oracle-J", {"gain": True}, TypeError, "gain"),
        ("Oracle-J", {"gain": 0.0}, ValueError, "gain"),
        ("Oracle-J", {"damping": NAN}, ValueError, "damping"),
        ("Oracle-J", {"refresh": 10.0}, TypeError, "refresh"),
        ("Oracle-J", {"refresh": True}, TypeError, "refresh"),
        ("Oracle-J", {"refresh": 0}, ValueError, "refresh"),
        ("Oracle-J", {"hold_band": "0"}, TypeError, "hold_band"),
        ("Oracle-pose", {"gain": "3"}, TypeError, "gain"),
        ("Oracle-pose", {"gain": -1.0}, ValueError, "gain"),
        ("Oracle-FTSMC", {"refresh": 10.0}, TypeError, "refresh"),
        ("Oracle-FTSMC", {"refresh": 0}, ValueError, "refresh"),
        ("Oracle-FTSMC", {"phi1": -1.0}, ValueError, "phi1"),
        ("Oracle-FTSMC", {"initial_jacobian": np.zeros((10, 6))}, TypeError, "initial_jacobian"),
    ],
)
def test_oracle_arguments_follow_the_rule(oracle, kwargs, error, name):
    from baselines.controllers.oracles import ORACLES

    with pytest.raises(error, match=f"^{name} "):
        ORACLES[oracle](None, **kwargs)  # checked before the env is read


@pytest.mark.parametrize("cls", list(CONTROLLERS.values()))
def test_observations_and_velocities_must_be_real(cls):
    policy = cls()
    good = obs(np.zeros(10), np.ones(10))
    with pytest.raises(TypeError, match=r"^observation\['achieved_goal'\] must be real"):
        policy.predict({**good, "achieved_goal": np.zeros(10, complex)})
    with pytest.raises(TypeError, match=r"^observation\['desired_goal'\] must be real"):
        policy.predict({**good, "desired_goal": ["0"] * 10})
    with pytest.raises(TypeError, match="^velocity must be real"):
        policy.observe(good, np.zeros(6, complex))
    with pytest.raises(ValueError, match="^velocity must be finite"):
        policy.observe(good, np.full(6, np.nan))


def test_numpy_scalars_are_accepted_as_their_python_kind():
    policy = FTSMC(exploration_steps=np.int64(2), control_dt=np.float32(0.05), p1=np.float64(1.4))
    assert type(policy.exploration_steps) is int and type(policy.control_dt) is float
    assert policy.exploration_steps == 2 and policy.p1 == 1.4


# ---------------------------------------------------------------- the return rule (issue 11)
def _diverging_rollout(**kwargs):
    """An estimate of the wrong sign that barely learns (tiny p0): RLS's law drives the error up."""
    J = well_conditioned_jacobian(0)
    s0 = np.random.default_rng(1).uniform(-0.3, 0.3, 10)
    s_d = s0 + J @ np.array([0.01, -0.01, 0.03, -0.01, 0.01, -0.03])
    policy = RLS(initial_jacobian=-J, p0=1e-8, **kwargs)
    errors, actions, _ = rollout(policy, J, s0, s_d, steps=120, noise=1e-4, seed=2)
    return policy, errors, actions


def test_without_the_return_rule_a_wrong_estimate_drives_the_error_up():
    policy, errors, _ = _diverging_rollout(return_ratio=0.0)
    assert np.all(np.diff(errors[5:]) > 0) and errors[-1] > 5 * errors[0]
    assert policy.returns_left == 2 and not policy.returning


def test_return_rule_drives_back_home_at_most_return_limit_times():
    """On by default in RLS: past 2x its smallest low-passed error (and 0.045) it goes straight back, twice."""
    policy, errors, actions = _diverging_rollout()
    assert policy.return_ratio == 2.0 and policy.return_band == pytest.approx(0.045) and policy.returns_left == 0
    # home is the start (the error only grew): twice the true error comes back to it after passing twice it
    home = errors[0]
    back = [k for k in range(1, len(errors)) if errors[k] <= 1.02 * home < errors[k - 1]]
    assert len(back) == 2, f"returns at steps {back}"
    assert errors[: back[0]].max() > 2 * home  # it left first, past the ratio
    # a return is a straight line at the limit speed: the same saturated action, step after step
    k = back[0]
    run = actions[k - 3 : k]
    assert np.abs(run).max() == pytest.approx(1.0)
    np.testing.assert_allclose(run, np.broadcast_to(run[0], run.shape), atol=1e-6)
    # then, the limit used, the law on the wrong estimate goes on driving the error up
    assert errors[-1] > 5 * home


def test_return_rule_limit_and_off_switch():
    policy, errors, _ = _diverging_rollout(return_limit=1)
    home = errors[0]
    assert policy.returns_left == 0
    assert len([k for k in range(1, len(errors)) if errors[k] <= 1.02 * home < errors[k - 1]]) == 1
    assert FTSMC().return_ratio == LSMC().return_ratio == 0.0  # off by default in the sliding-mode laws
    assert LKF().return_ratio == 2.0


@pytest.mark.parametrize(
    "kwargs, error, name",
    [
        ({"return_ratio": 0.5}, ValueError, "return_ratio"),
        ({"return_ratio": -1.0}, ValueError, "return_ratio"),
        ({"return_ratio": "2"}, TypeError, "return_ratio"),
        ({"return_band": -0.1}, ValueError, "return_band"),
        ({"return_limit": 1.5}, TypeError, "return_limit"),
        ({"return_limit": -1}, ValueError, "return_limit"),
    ],
)
def test_return_rule_parameters_validated(kwargs, error, name):
    for cls in (RLS, FTSMC):
        with pytest.raises(error, match=name):
            cls(**kwargs)


def _lagged_plant_run(policy, J, tau, steps=900, noise=0.0, seed=0, trace=None):
    """Impose piecewise-constant random velocities on the plant ``s = s0 + J q``, ``q`` the first-order lag of ``r``.

    The policy only observes (``observe``); returns the true J's relative error of the final estimate. ``trace``, a
    list, also gets ``(J_hat, max_j |udot_j| / limit_j)`` after every step.
    """
    rng = np.random.default_rng(seed)
    s0, s_d = rng.normal(size=10) * 0.1, np.zeros(10)
    r, q = np.zeros(6), np.zeros(6)
    a = DT / (tau + DT)
    u = np.zeros(6)
    for k in range(steps):
        s = s0 + J @ q
        if k % 6 == 0:
            u = rng.uniform(-1.0, 1.0, size=6) * LIMITS
        policy.observe(obs(s + noise * rng.normal(size=10), s_d), u)
        if trace is not None:
            trace.append((policy.jacobian, float(np.max(np.abs(policy.udot) / LIMITS))))
        r = r + u * DT
        q = q + a * (r - q)
    return np.linalg.norm(policy.jacobian - J) / np.linalg.norm(J)


@pytest.mark.parametrize("cls", [RLS, LKF])
def test_response_lag_learns_the_jacobian_of_a_lagging_object(cls):
    """An object that follows the grasp through a 0.3 s lag: the lagged-response model recovers J, the plain one not."""
    J = well_conditioned_jacobian(4)
    lagged = _lagged_plant_run(cls(response_lag=0.3), J, tau=0.3, noise=1e-4)
    plain = _lagged_plant_run(cls(response_lag=0.0), J, tau=0.3, noise=1e-4)
    assert lagged < 0.02 and plain > 0.5, (lagged, plain)  # measured: 0.003-0.005 against 0.71
    # an object without lag is the plain model's: there it is the lagged one that is off
    assert _lagged_plant_run(cls(response_lag=0.0), J, tau=1e-9) < 0.02


@pytest.mark.parametrize("cls", [RLS, LKF])
def test_response_lag_feeds_the_estimator_the_lagged_displacement_and_learns_while_holding(cls):
    J = well_conditioned_jacobian(5)
    for lag in (0.0, 0.3):
        policy = cls(response_lag=lag, initial_jacobian=J)
        assert policy.response_lag == lag and policy._adapt_while_holding == (lag > 0)
        pairs = []
        update = policy.estimator.update

        def record(ds, dq, update=update, pairs=pairs, policy=policy):
            pairs.append((policy.step_count, policy.holding, np.array(dq)))
            return update(ds, dq)

        s, s_d = np.full(10, 0.01), np.zeros(10)
        r, rs = np.zeros(6), []
        for k in range(150):
            if k == 1:  # the estimator exists from the first step on (reset at the first predict)
                policy.estimator.update = record
            action, _ = policy.predict(obs(s, s_d))
            rs.append(r.copy())
            u = np.asarray(action, dtype=np.float64) * LIMITS
            r = r + u * DT
            s = s + J @ (u * DT)
        dqs = np.array([dq for _, _, dq in pairs])
        if lag == 0.0:
            # the plain model: the commanded displacement of the last step, never while holding
            assert not any(h for _, h, _ in pairs) and len(pairs) > 10
            expected = [rs[k] - rs[k - 1] for k, _, _ in pairs]
            np.testing.assert_allclose(dqs, np.array(expected), rtol=1e-12, atol=1e-15)
        else:
            a = DT / (0.3 + DT)
            # q starts at r at the first update (step 1 here: no exploration), whose pair is dq = 0
            q, expected = rs[1].copy(), [np.zeros(6)]
            for rk in rs[2:]:
                new = q + a * (rk - q)
                expected.append(new - q)
                q = new
            np.testing.assert_allclose(dqs, np.array(expected), rtol=1e-12, atol=1e-15)
            assert [k for k, _, _ in pairs] == list(range(1, 150))  # every step, holding or not
            assert any(h for _, h, _ in pairs)  # the object settles while the policy holds: still learning
    assert LSMC()._adapt_while_holding is False and FTSMC()._adapt_while_holding is False
    assert RLS().response_lag == LKF().response_lag == 0.3


def test_lkf_weighs_a_prior_by_its_covariance():
    """A right prior with a small covariance survives noisy first measurements; with ``p0 I`` the filter drops it.

    One correction is the Kalman formula with ``Pb^- = Pb0 + q I`` (estimators), and over a noisy run the filter
    that knows the prior is good stays near it while the one with the default ``p0 I`` follows the noise.
    """
    J = well_conditioned_jacobian(6)
    rng = np.random.default_rng(0)
    J0 = J + 0.02 * np.abs(J).mean() * rng.normal(size=J.shape)  # a good prior
    C = (0.02 * np.abs(J).mean()) ** 2 * np.eye(6)  # its own spread
    policy = LKF(initial_jacobian=J0, initial_covariance=C, response_lag=0.0)
    s, s_d = np.full(10, 0.05), np.zeros(10)
    policy.predict(obs(s, s_d))
    np.testing.assert_array_equal(policy.estimator.block_covariance, C)
    est = policy.estimator
    dr, ds = np.full(6, 1e-3), J @ np.full(6, 1e-3) + 0.01
    P = C + est.process_noise * np.eye(6)
    k = P @ dr / (dr @ P @ dr + est.measurement_noise)
    est.update(ds, dr)
    np.testing.assert_allclose(est.jacobian, J0 + np.outer(ds - J0 @ dr, k), rtol=1e-12, atol=1e-12)
    errors = {}
    for name, cov in (("prior", C), ("p0", None)):
        errors[name] = _lagged_plant_run(
            LKF(initial_jacobian=J0, initial_covariance=cov, response_lag=0.0, process_noise=0.0),
            J, tau=1e-9, steps=60, noise=2e-3,
        )
    prior_error = np.linalg.norm(J0 - J) / np.linalg.norm(J)
    assert errors["prior"] < 1.5 * prior_error < errors["p0"], (errors, prior_error)


# ---------------------------------------------------------------- the adaptation gate on the input's rate (udot_gate)
def _gated_run(policy, J, tau):
    """``_lagged_plant_run`` for 600 steps (noise 1e-4): ``J_hat`` and the filtered input rate at every step."""
    trace = []
    _lagged_plant_run(policy, J, tau, steps=600, noise=1e-4, trace=trace)
    jacobians, rates = zip(*trace)
    return np.array(jacobians), np.array(rates)


@pytest.mark.parametrize("cls", [LSMC, FTSMC])
def test_udot_gate_freezes_the_adaptation_while_the_input_changes_fast(cls):
    J = well_conditioned_jacobian(4)
    start = J * 1.3
    off, _ = _gated_run(cls(initial_jacobian=start), J, tau=0.3)
    never, _ = _gated_run(cls(initial_jacobian=start, udot_gate=1e9), J, tau=0.3)
    np.testing.assert_array_equal(off, never)  # 0 is off: a gate that never closes changes nothing
    jacobians, rates = _gated_run(cls(initial_jacobian=start, udot_gate=1.5), J, tau=0.3)
    moved = np.any(np.diff(jacobians, axis=0) != 0.0, axis=(1, 2))
    fast = rates[1:] > 1.5
    assert fast.sum() > 50 and (~fast).sum() > 50  # the velocity jumps every 6 steps: both kinds of step occur
    assert not moved[fast].any()  # no update while the input changes faster than the gate
    assert moved[~fast].mean() > 0.9  # and the update runs otherwise


@pytest.mark.parametrize("cls", [LSMC, FTSMC])
def test_udot_gate_on_a_lagging_object(cls):
    """An object that follows the grasp through a 0.3 s lag: the update learns a worse ``J`` from the steps where the
    input changes fast (measured final relative error 0.45-0.53 without the gate, 0.34-0.41 with it). Without a lag
    the gate only slows the learning down (0.003-0.004 -> 0.02-0.06 after 900 steps)."""
    J = well_conditioned_jacobian(4)
    start = J * 1.3
    gated = _lagged_plant_run(cls(initial_jacobian=start, udot_gate=1.5), J, tau=0.3, noise=1e-4)
    plain = _lagged_plant_run(cls(initial_jacobian=start), J, tau=0.3, noise=1e-4)
    assert gated < 0.85 * plain, (gated, plain)
    assert _lagged_plant_run(cls(initial_jacobian=start, udot_gate=1.5), J, tau=1e-9, noise=1e-4) < 0.1


@pytest.mark.parametrize("name", ["LSMC", "FTSMC"])
def test_udot_gate_holds_under_noise_floor(name):
    from shapeservo_gym.metrics import held

    errors, actions = _converge_then_hold(name, NOISE_FLOOR, udot_gate=1.5)
    assert held(np.concatenate(([1.0], errors)), TOL, DT), f"{name}: last errors {errors[-60:].max():.4f}"
    assert np.mean(np.all(actions[-200:] == 0.0, axis=1)) >= 0.9
