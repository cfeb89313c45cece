"""Metrics against closed-form answers."""

from __future__ import annotations

import timeit

import numpy as np
import pytest

from shapeservo_gym.metrics import (
    contour_distance,
    convergence_steps,
    decay_time,
    e2_norm,
    held,
    iae,
    last_entry_time,
    mirror_distances,
    mirror_end,
    reached,
    relative_jacobian_error,
    saturation_share,
    settling_time,
    summarize_episode,
    t1_curve,
    within_tolerance,
)

DT = 1 / 30


def exponential(e0=0.5, tau=0.7, steps=600):
    t = np.arange(steps) * DT
    return e0 * np.exp(-t / tau), t


def test_exponential_decay_closed_forms():
    e0, tau = 0.5, 0.7
    e, _ = exponential(e0, tau)
    assert decay_time(e, DT) == pytest.approx(tau * np.log(10), abs=DT)
    # from 0.1 e0 down to 0.01: tau ln(0.1 e0 / 0.01)
    assert settling_time(e, DT, 0.01) == pytest.approx(tau * np.log(0.1 * e0 / 0.01), abs=DT)
    assert iae(e, DT) == pytest.approx(e0 * tau, abs=e0 * DT)
    # the rectangle sum exactly: e0 dt / (1 - exp(-dt / tau)) (minus the tail)
    exact = e0 * DT * (1 - np.exp(-600 * DT / tau)) / (1 - np.exp(-DT / tau))
    assert iae(e, DT) == pytest.approx(exact, rel=1e-12)
    assert convergence_steps(e, 0.02) == int(np.ceil(tau * np.log(e0 / 0.02) / DT))


def test_never_reached():
    e = np.full(50, 0.3)
    assert convergence_steps(e, 0.02) == 50
    assert decay_time(e, DT) is None
    assert settling_time(e, DT) is None
    e_slow = np.linspace(1.0, 0.05, 50)  # decays below 10 % but never to 0.01
    assert decay_time(e_slow, DT) is not None
    assert settling_time(e_slow, DT) is None


def test_vectors_and_norms_agree():
    rng = np.random.default_rng(0)
    E = rng.normal(size=(40, 10)) * np.exp(-np.arange(40) / 5)[:, None]
    n = np.linalg.norm(E, axis=1)
    assert iae(E, DT) == pytest.approx(iae(n, DT))
    assert convergence_steps(E, 0.5) == convergence_steps(n, 0.5)


def test_zero_initial_error():
    assert decay_time(np.zeros(5), DT) == 0.0
    assert settling_time(np.zeros(5), DT) == 0.0
    assert convergence_steps(np.zeros(5), 0.0) == 0


def linear_trajectory(seed=1, T=60):
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(10, 6))
    U = rng.normal(0, 0.05, size=(T, 6))
    S = np.zeros((T, 10))
    S[0] = rng.normal(size=10)
    for k in range(T - 1):
        S[k + 1] = S[k] + J @ U[k] * DT
    return S, U, J


def test_t1_and_e2_vanish_for_the_true_jacobian():
    S, U, J = linear_trajectory()
    np.testing.assert_allclose(t1_curve(S, U, J, DT), 0.0, atol=1e-12)
    np.testing.assert_allclose(t1_curve(S, U[:-1], np.broadcast_to(J, (60, 10, 6)), DT), 0.0, atol=1e-12)
    np.testing.assert_allclose(e2_norm(S, U, J, DT), 0.0, atol=1e-10)
    assert t1_curve(S, U, J, DT).shape == (60,)
    assert e2_norm(S, U, J, DT).shape == (59,)


def test_t1_integrates_a_constant_jacobian_error():
    S, U, J = linear_trajectory()
    D = np.zeros_like(J)
    D[0, 0] = 0.5
    t1 = t1_curve(S, U, J + D, DT)
    expected = np.abs(np.concatenate(([0.0], np.cumsum(0.5 * U[:-1, 0] * DT))))
    np.testing.assert_allclose(t1, expected, atol=1e-12)
    np.testing.assert_allclose(e2_norm(S, U, J + D, DT), np.abs(0.5 * U[:-1, 0]), atol=1e-10)


def test_relative_jacobian_error():
    J = np.arange(60.0).reshape(10, 6)
    assert relative_jacobian_error(J, J) == 0.0
    assert relative_jacobian_error(2 * J, J) == pytest.approx(1.0)
    assert relative_jacobian_error(np.zeros((10, 6)), np.zeros((10, 6))) == 0.0
    assert relative_jacobian_error(J, np.zeros((10, 6))) == np.inf
    batch = relative_jacobian_error(np.stack([J, 2 * J, 3 * J]), J)
    np.testing.assert_allclose(batch, [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="J_hat"):
        relative_jacobian_error(np.ones((6, 10)), J)


def circle(radius, n=300, center=(320.0, 240.0)):
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.column_stack((center[0] + radius * np.cos(t), center[1] + radius * np.sin(t)))


def test_contour_distance_closed_forms():
    a = circle(100.0)
    assert contour_distance(a, a) == 0.0
    assert contour_distance(a, a[::-1]) == 0.0  # order does not matter
    # concentric circles sampled at the same angles: every nearest point is radial
    assert contour_distance(a, circle(103.0)) == pytest.approx(3.0, abs=1e-9)
    # a shift smaller than half the sample spacing (2.1 px) pairs each point with its copy
    assert contour_distance(a, a + [0.6, -0.8]) == pytest.approx(1.0, abs=1e-9)


def test_contour_distance_symmetric_and_matches_brute_force():
    rng = np.random.default_rng(3)
    a = rng.uniform(0, 640, size=(300, 2))
    b = rng.uniform(0, 640, size=(250, 2))
    d = np.linalg.norm(a[:, None] - b[None], axis=2)
    brute = 0.5 * (d.min(axis=1).mean() + d.min(axis=0).mean())
    assert contour_distance(a, b) == pytest.approx(brute, rel=1e-6)
    assert contour_distance(a, b) == pytest.approx(contour_distance(b, a), rel=1e-12)


def test_contour_distance_is_fast_enough_to_run_every_step():
    a, b = circle(100.0), circle(90.0, center=(300.0, 250.0))
    best = min(timeit.repeat(lambda: contour_distance(a, b), number=20, repeat=5)) / 20
    assert best < 2e-3  # generous bound for a shared machine; the design target is ~0.1 ms


def test_summarize_episode():
    e, _ = exponential()
    S, U, J = linear_trajectory(T=len(e))
    out = summarize_episode(
        e,
        DT,
        0.02,
        contour_distances=np.linspace(9, 1, len(e)),
        features=S,
        velocities=U,
        jacobians=J,
        true_jacobians=J,
    )
    assert out["T_max"] == convergence_steps(e, 0.02)
    assert out["success"] is True
    assert out["t_d"] == decay_time(e, DT)
    assert out["t_s"] == settling_time(e, DT)
    assert out["IAE"] == iae(e, DT)
    assert out["final_contour_distance"] == 1.0
    assert out["T1_final"] == pytest.approx(0.0, abs=1e-10)
    assert out["jacobian_error_final"] == 0.0
    short = summarize_episode(np.full(10, 0.5), DT, 0.02)
    assert short["success"] is False and short["T_max"] == 10 and "T1_mean" not in short
    assert short["steps"] == 9  # control steps: the 10 samples include the reset observation


def test_validation_names_the_argument():
    with pytest.raises(ValueError, match="errors"):
        iae([], DT)
    with pytest.raises(ValueError, match="errors"):
        iae([0.1, np.nan], DT)
    with pytest.raises(ValueError, match="dt"):
        decay_time([1.0, 0.1], 0.0)
    with pytest.raises(ValueError, match="tolerance"):
        convergence_steps([1.0], -1.0)
    with pytest.raises(ValueError, match="threshold"):
        settling_time([1.0], DT, threshold=np.inf)
    with pytest.raises(ValueError, match="velocities"):
        t1_curve(np.zeros((5, 10)), np.zeros((3, 6)), np.zeros((10, 6)), DT)
    with pytest.raises(ValueError, match="jacobians"):
        t1_curve(np.zeros((5, 10)), np.zeros((5, 6)), np.zeros((6, 10)), DT)
    with pytest.raises(ValueError, match="features"):
        e2_norm(np.zeros(5), np.zeros((5, 6)), np.zeros((10, 6)), DT)
    with pytest.raises(ValueError, match="a must"):
        contour_distance(np.zeros((5, 3)), np.zeros((5, 2)))
    with pytest.raises(ValueError, match="b must"):
        contour_distance(np.zeros((5, 2)), np.full((5, 2), np.inf))
    with pytest.raises(ValueError, match="together"):
        summarize_episode([1.0, 0.5], DT, 0.1, features=np.zeros((2, 10)))


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda v: decay_time([1.0, 0.1], v), "dt"),
        (lambda v: iae([1.0, 0.1], v), "dt"),
        (lambda v: t1_curve(np.zeros((3, 2)), np.zeros((3, 1)), np.zeros((2, 1)), v), "dt"),
        (lambda v: convergence_steps([1.0], v), "tolerance"),
        (lambda v: reached([1.0], v), "tolerance"),
        (lambda v: settling_time([1.0], DT, threshold=v), "threshold"),
        (lambda v: held([0.01], 0.03, DT, window=v), "window"),
        (lambda v: held([0.01], 0.03, DT, fraction=v), "fraction"),
        (lambda v: saturation_share(np.zeros((1, 1)), [1.0], [1.0, 1.0], 0.03, level=v), "level"),
        (lambda v: mirror_end(circle(10.0), circle(20.0), ratio=v), "ratio"),
        (lambda v: mirror_end(circle(10.0), circle(20.0), min_px=v), "min_px"),
    ],
    ids=lambda x: x if isinstance(x, str) else "",
)
@pytest.mark.parametrize(
    ("bad", "error"),
    [
        (True, TypeError),
        ("0.1", TypeError),
        (None, TypeError),
        (0.1j, TypeError),
        (np.array([0.1]), TypeError),
        (np.nan, ValueError),
        (np.inf, ValueError),
        (-1.0, ValueError),
    ],
    ids=["bool", "str", "None", "complex", "array", "nan", "inf", "negative"],
)
def test_scalar_arguments_follow_the_validation_rule(call, name, bad, error):
    with pytest.raises(error, match=f"^{name} must"):
        call(bad)


def test_scalar_arguments_bounds():
    assert decay_time([1.0, 0.1], np.float32(0.5)) == 0.5  # NumPy reals count as reals
    assert convergence_steps([0.0], 0) == 0  # tolerance and threshold may be 0, dt and window may not
    with pytest.raises(ValueError, match="^dt must be > 0"):
        iae([1.0], 0)
    with pytest.raises(ValueError, match="^window must be > 0"):
        held([IN], TOL, DT, window=0.0)
    with pytest.raises(ValueError, match=r"^fraction must be >= 0 and <= 1"):
        held([IN], TOL, DT, fraction=1.01)
    assert held([IN], TOL, DT, fraction=1) is True


@pytest.mark.parametrize(
    "call",
    [
        lambda a: iae(a, DT),
        lambda a: t1_curve(a, np.zeros((3, 6)), np.zeros((10, 6)), DT),
        lambda a: t1_curve(np.zeros((3, 10)), a, np.zeros((10, 6)), DT),
        lambda a: t1_curve(np.zeros((3, 10)), np.zeros((3, 6)), a, DT),
        lambda a: saturation_share(a, np.ones(6), [1.0, 1.0, 1.0], TOL),
        lambda a: saturation_share(np.zeros((2, 6)), a, [1.0, 1.0, 1.0], TOL),
        lambda a: relative_jacobian_error(a, np.ones((10, 6))),
        lambda a: relative_jacobian_error(np.ones((10, 6)), a),
        lambda a: contour_distance(a, circle(5.0)),
        lambda a: summarize_episode([1.0], DT, TOL, contour_distances=a),
    ],
    ids=[
        "errors",
        "features",
        "velocities",
        "jacobians",
        "sat-velocities",
        "limits",
        "J_hat",
        "J_true",
        "a",
        "contour_distances",
    ],
)
@pytest.mark.parametrize("dtype", [np.complex128, bool, str, object])
def test_arrays_must_be_real(call, dtype):
    with pytest.raises(TypeError, match="must be real numbers"):
        call(np.ones((3, 6), dtype=dtype))


# ---------------------------------------------------------------------- success words (SPEC section 7)
TOL = 0.03
IN, OUT = 0.01, 0.1  # an error inside and one outside TOL


def test_within_tolerance_is_the_closed_predicate():
    assert within_tolerance(0.03, 0.03) is True  # the boundary is inside
    assert within_tolerance(0.0300001, 0.03) is False
    assert within_tolerance(np.float32(0.01), 0.03) is True
    np.testing.assert_array_equal(within_tolerance(np.array([0.01, 0.03, 0.05]), 0.03), [True, True, False])


def test_reached_at_any_step_including_the_reset():
    assert reached([IN, OUT, OUT], TOL) is True  # k = 0 counts
    assert reached([OUT, OUT, TOL], TOL) is True
    assert reached([OUT] * 5, TOL) is False


def hold_errors(misses, n=200):
    """n samples inside TOL except at the given indices (counted from the end when negative)."""
    e = np.full(n, IN)
    e[list(misses)] = OUT
    return e


def test_held_needs_more_than_the_last_step():
    e = np.full(200, OUT)
    e[-1] = IN
    assert held(e, TOL, DT) is False  # inside at the last step only
    assert held(hold_errors([-1]), TOL, DT) is False  # 59/60 inside but out at the end
    assert held(hold_errors([]), TOL, DT) is True


def test_held_fraction_of_the_last_two_seconds():
    # 2 s at 30 Hz = the last 60 samples; 90% of them = 54
    six = [-2, -10, -20, -30, -40, -60]
    assert held(hold_errors(six), TOL, DT) is True  # 54 / 60
    assert held(hold_errors(six + [-50]), TOL, DT) is False  # 53 / 60
    # a miss just before the window does not count (a 61-sample window would give 54/61 < 0.9)
    assert held(hold_errors(six[:-1] + [-59, -61]), TOL, DT) is True
    # the window has exactly 60 samples: with fraction 1 a miss at -60 counts, one at -61 does not
    assert held(hold_errors([-60]), TOL, DT, fraction=1.0) is False
    assert held(hold_errors([-61]), TOL, DT, fraction=1.0) is True
    # any misses before the window are irrelevant
    assert held(hold_errors(range(0, 100)), TOL, DT) is True
    assert held(hold_errors(six), TOL, DT, window=1.0) is False  # 4 misses in the last 30: 26/30 < 0.9


def test_held_short_episode_uses_all_its_steps():
    assert held(np.full(10, IN), TOL, DT) is True
    assert held(hold_errors([0], n=10), TOL, DT) is True  # 9/10 = 0.9, the reset observation included
    assert held(hold_errors([0, 5], n=10), TOL, DT) is False  # 8/10
    assert held([IN], TOL, DT) is True
    with pytest.raises(ValueError, match="fraction"):
        held([IN], TOL, DT, fraction=1.5)
    with pytest.raises(ValueError, match="window"):
        held([IN], TOL, DT, window=0.0)


def test_last_entry_time_is_the_last_not_the_first_entry():
    e = np.full(40, OUT)
    e[5:10] = IN  # first entry at k = 5
    e[20:30] = IN  # last entry at k = 20
    assert last_entry_time(e, TOL, DT) == pytest.approx(20 * DT)
    e[30:] = IN  # staying inside from k = 20 on: still the entry at 20, not a later sample
    assert last_entry_time(e, TOL, DT) == pytest.approx(20 * DT)
    assert last_entry_time(np.full(5, IN), TOL, DT) == 0.0  # inside from the reset
    assert last_entry_time(np.full(5, OUT), TOL, DT) is None
    assert last_entry_time([OUT, OUT, IN], TOL, DT) == pytest.approx(2 * DT)


def test_saturation_share_counts_the_steps_after_the_first_reach():
    limits = np.array([0.06, 0.06, 0.2, 0.06, 0.06, 0.2])
    errors = [OUT, OUT, IN, OUT, IN]  # first reach at k = 2; steps k = 2, 3 follow it
    V = np.zeros((4, 6))
    V[0, 0] = V[1, 2] = 0.2  # saturated before the reach: ignored
    V[2, 4] = -0.06  # the step right after the reach, saturated (negative side)
    assert saturation_share(V, limits, errors, TOL) == 0.5
    V[2, 4] = -0.999 * 0.06  # at 99.9% of the limit: still saturated
    assert saturation_share(V, limits, errors, TOL) == 0.5
    V[2, 4] = -0.998 * 0.06
    assert saturation_share(V, limits, errors, TOL) == 0.0
    V[3, 5] = 0.25  # beyond the limit (a velocity after clipping never is, but it counts)
    assert saturation_share(V, limits, errors, TOL) == 0.5
    assert saturation_share(np.vstack([V, np.ones(6)]), limits, errors, TOL) == 0.5  # (T+1, n): last row ignored
    assert saturation_share(V, limits, [OUT] * 5, TOL) is None
    assert saturation_share(V, limits, [OUT] * 4 + [IN], TOL) is None  # reached at the last sample only
    with pytest.raises(ValueError, match="limits"):
        saturation_share(V, limits[:3], errors, TOL)
    with pytest.raises(ValueError, match="velocities"):
        saturation_share(V[:2], limits, errors, TOL)


def test_summarize_episode_success_words():
    e = hold_errors([-2, -10], n=100)
    e[:20] = OUT
    V = np.zeros((99, 6))
    out = summarize_episode(e, DT, TOL, velocities=V, velocity_limits=np.ones(6))
    assert out["held"] is True and out["reached"] is True and out["success"] is True
    assert out["last_entry_time"] == pytest.approx((100 - 1) * DT)  # re-entered after the miss at -2
    assert out["steps"] == 99 and out["T_max"] == 20
    assert out["saturation_share"] == 0.0
    failed = summarize_episode(e, DT, TOL, failure="out_of_view")
    assert failed["held"] is False and failed["reached"] is True
    assert held(e, TOL, DT, failure="physics") is False and held(e, TOL, DT, failure="") is True
    never = summarize_episode(np.full(10, OUT), DT, TOL)
    assert never["held"] is False and never["reached"] is False and never["last_entry_time"] is None
    with pytest.raises(ValueError, match="velocity_limits"):
        summarize_episode(e, DT, TOL, velocity_limits=np.ones(6))
    with pytest.raises(ValueError, match="together"):
        summarize_episode(e, DT, TOL, velocities=V)
    with pytest.raises(ValueError, match="together"):
        summarize_episode(e, DT, TOL, final_contour=circle(10.0))


def test_summarize_episode_held_needs_more_than_the_last_step():
    # The row's "held" is metrics.held, not "inside at the last step": these all end inside the tolerance.
    last_only = np.full(100, OUT)
    last_only[-1] = IN
    six = [-2, -10, -20, -30, -40, -60]
    for e, expected in ((last_only, False), (hold_errors(six + [-50]), False), (hold_errors(six), True)):
        assert e[-1] <= TOL
        out = summarize_episode(e, DT, TOL)
        assert out["held"] is expected is held(e, TOL, DT)
        assert out["reached"] is True
    assert summarize_episode(hold_errors([-1]), DT, TOL)["held"] is False  # 59 / 60, but out at the end


def l_shape(scale=2.0, center=(320.0, 240.0)):
    """An asymmetric closed outline (an L), resampled densely: its mirror image is a different shape."""
    from shapeservo_gym.features import resample_contour

    pts = np.array([[0, 0], [60, 0], [60, 15], [15, 15], [15, 40], [0, 40]], dtype=float) * scale
    return resample_contour(pts - pts.mean(axis=0) + center, 300)


def test_mirror_end_against_the_mirrored_goal():
    from shapeservo_gym.features import mirror_contour

    goal = l_shape()
    twin = mirror_contour(goal)
    d_goal, d_mirror = mirror_distances(twin, goal)
    assert d_mirror == pytest.approx(0.0, abs=1e-6) and d_goal > 5.0
    assert mirror_end(twin, goal) is True
    assert mirror_end(goal, goal) is False  # at the goal
    assert mirror_end(goal + [1.0, 0.5], goal) is False  # near the goal: under min_px
    assert mirror_end(goal + [200.0, 0.0], goal) is False  # far from both
    # the rule: d_mirror < ratio * d_goal and d_goal >= min_px
    assert mirror_end(twin, goal, min_px=d_goal + 1.0) is False
    summary = summarize_episode([OUT, IN], DT, TOL, final_contour=twin, goal_contour=goal)
    assert summary["mirror_end"] is True
    assert summary["final_contour_distance"] == pytest.approx(d_goal)
    assert summary["mirror_distance"] == pytest.approx(d_mirror)
