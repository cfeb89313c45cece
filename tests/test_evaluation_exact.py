"""The harness on a scripted env: every recorded field, and the summary row, against values known in advance.

Written for the mutation run (docs/testing.md). :class:`ScriptedEnv` implements only the public API the
harness uses (``reset``/``step`` infos, ``control_dt``, ``success_tolerance``, ``velocity_limits``,
``deformation_jacobian``), with errors, contours and the oracle Jacobian chosen in advance, so that each number
of the record and of its summary is known before the episode runs.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from baselines.evaluation import EpisodeRecord, evaluate, is_oracle, run_episode, task_seeds

ERRORS = [0.5, 0.3, 0.1, 0.02, 0.01, 0.015, 0.004, 0.02, 0.01, 0.005, 0.002]  # k = 0 .. 10
J_TRUE = np.vstack((np.eye(6), np.zeros((4, 6))))
SQUARE = np.array([[0.0, 0.0], [40.0, 0.0], [40.0, 40.0], [0.0, 40.0]]) + 300.0
FAKE_ID = "MutationScripted-v0"


class ScriptedEnv(gym.Env):
    """Errors ``ERRORS[k]``; the contour at step k is the goal square moved k px to the right."""

    metadata: dict = {"render_modes": []}
    control_dt = 0.1
    success_tolerance = 0.03
    LIMITS = np.array([0.06, 0.06, 0.2, 0.06, 0.06, 0.2])

    def __init__(self, steps=10, fail_at=None, probe_fails_at=(), limits=True):
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (10,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (6,), np.float32)
        self.steps, self.fail_at, self.probe_fails_at = steps, fail_at, set(probe_fails_at)
        if limits:  # without: an env that does not expose its limits at all
            self.velocity_limits = self.LIMITS
        self.k = 0
        self.seeds = []

    def _info(self):
        return {
            "shape_error": ERRORS[self.k],
            "features": np.full(10, float(self.k)),
            "contour": SQUARE + [float(self.k), 0.0],
            "failure": "slipped" if self.k == self.fail_at else None,
        }

    def reset(self, *, seed=None, options=None):
        self.k = 0
        self.seeds.append(seed)
        info = self._info()
        info.update(goal_features=np.arange(10.0), goal_contour=SQUARE.copy())
        return np.zeros(10, np.float32), info

    def step(self, action):
        assert np.shape(action) == (6,)
        self.k += 1
        info = self._info()
        info["velocity"] = np.asarray(action, np.float64) * self.LIMITS
        done = self.k >= self.steps or self.k == self.fail_at
        return np.zeros(10, np.float32), 0.0, done, False, info

    def deformation_jacobian(self, method):
        assert method == "quasi_static"
        if self.k in self.probe_fails_at:
            raise RuntimeError("a probe left the view")
        return J_TRUE


if FAKE_ID not in gym.registry:
    gym.register(id=FAKE_ID, entry_point=ScriptedEnv)


class RecordingPolicy:
    """Acts (0.5, 0, ...) batched like SB3 ((1, 6)); its estimate at step k is (1 + k / 10) J_TRUE."""

    def __init__(self):
        self.calls, self.resets, self.k = [], 0, 0

    def reset(self):
        self.resets += 1
        self.k = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=False):
        self.calls.append((state, None if episode_start is None else episode_start.tolist(), deterministic))
        self.k += 1
        return np.array([[0.5, 0.0, 0.0, 0.0, 0.0, 0.0]], np.float32), (0 if state is None else state) + 1

    @property
    def jacobian(self):
        return (1.0 + self.k / 10) * J_TRUE  # relative error to J_TRUE after step k: k / 10


def test_run_episode_records_what_the_env_reported():
    env = ScriptedEnv()
    policy = RecordingPolicy()
    rec = run_episode(env, policy, seed=7, policy_name="P", oracle_every=3)
    assert env.seeds == [7] and policy.resets == 1
    # SB3's protocol: the state is passed back, episode_start is [True] only on the first call
    assert policy.calls[0] == (None, [True], True)
    assert [c[0] for c in policy.calls] == [None, *range(1, 10)]
    assert all(c[1] == [False] and c[2] is True for c in policy.calls[1:])
    assert rec.env_id == "ScriptedEnv" and rec.policy == "P" and rec.seed == 7  # no spec: the class name
    assert rec.steps == 10 and rec.failure is None and not rec.oracle
    np.testing.assert_array_equal(rec.errors, ERRORS)
    np.testing.assert_array_equal(rec.features[:, 0], np.arange(11.0))
    np.testing.assert_array_equal(rec.goal_features, np.arange(10.0))
    np.testing.assert_array_equal(rec.velocities, np.tile([0.03, 0, 0, 0, 0, 0], (10, 1)))
    # default cadence 5: k = 0, 5, 10 (10 is a multiple of 5: the last one is not added twice)
    assert [c[0, 0] - 300.0 for c in rec.contours] == [0.0, 5.0, 10.0]
    np.testing.assert_array_equal(rec.velocity_limits, ScriptedEnv.LIMITS)
    assert rec.dt == 0.1 and rec.tolerance == 0.03
    # the estimate after step k is compared at k = 3, 6, 9: relative errors k / 10
    assert rec.jacobians.shape == (10, 10, 6)
    assert rec.jacobian_error == pytest.approx({3: 0.3, 6: 0.6, 9: 0.9})


def test_contour_cadence_keeps_the_first_and_the_last():
    rec = run_episode(ScriptedEnv(steps=7), RecordingPolicy(), seed=0, contour_every=3)
    assert [c[0, 0] - 300.0 for c in rec.contours] == [0.0, 3.0, 6.0, 7.0]


def test_no_oracle_where_the_probe_fails_or_the_step_failed():
    env = ScriptedEnv(steps=10, fail_at=8, probe_fails_at={4})
    rec = run_episode(env, RecordingPolicy(), seed=0, oracle_every=2)
    assert rec.steps == 8 and rec.failure == "slipped"
    assert rec.jacobian_error == pytest.approx({2: 0.2, 6: 0.6})  # not 4 (probe left the view), not 8 (failed)


def test_summary_row_of_the_scripted_episode():
    rec = run_episode(ScriptedEnv(), RecordingPolicy(), seed=3, policy_name="P", oracle_every=3)
    row = rec.summary()
    assert (row["env_id"], row["policy"], row["seed"], row["oracle"]) == ("ScriptedEnv", "P", 3, False)
    assert row["tolerance"] == 0.03 and row["failure"] == ""
    assert row["jacobian_error"] == pytest.approx(0.6)  # the median of 0.3, 0.6, 0.9
    assert row["final_contour_distance"] == pytest.approx(10.0)  # the last contour: 10 px to the right
    assert row["final_contour_distance"] == pytest.approx(rec.final_contour_distance)
    assert row["mirror_end"] is False  # a square is its own mirror image: never nearer its mirror
    assert row["saturation_share"] == 0.0  # half the limit is never at it
    assert row["T_max"] == 3 and row["reached"] is True and row["steps"] == 10
    assert row["IAE"] == pytest.approx(sum(ERRORS) * 0.1)


def test_summary_of_a_failed_episode_without_limits_or_oracle():
    rec = run_episode(ScriptedEnv(fail_at=4, limits=False), RecordingPolicy(), seed=0)
    assert rec.velocity_limits is None
    row = rec.summary()
    assert row["failure"] == "slipped" and row["held"] is False
    assert "saturation_share" not in row  # no limits: not measured, and no error
    assert math.isnan(row["jacobian_error"])  # oracle_every = 0: not measured


def test_curves_hold_the_per_step_signals():
    rec = run_episode(ScriptedEnv(), RecordingPolicy(), seed=5)
    curves = rec.curves()
    for key in ("errors", "velocities", "contours", "goal_contour", "dt", "tolerance", "seed"):
        value = curves[key]
        expected = getattr(rec, key)
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(value, expected)
        else:
            assert value is expected or value == expected, key
    assert (curves["held"], curves["reached"], curves["success"]) == (rec.held, True, True)
    assert (curves["oracle"], curves["failure"], curves["steps"]) == (False, None, 10)
    assert curves["final_contour_distance"] == pytest.approx(10.0)


def test_evaluate_runs_the_seeds_with_the_env_options():
    policy = RecordingPolicy()
    recs = evaluate(FAKE_ID, policy, [11, 12], policy_name="Q", env_kwargs={"steps": 4}, contour_every=2)
    assert [r.seed for r in recs] == [11, 12] and {r.policy for r in recs} == {"Q"}
    assert {r.env_id for r in recs} == {FAKE_ID}  # made by gym.make: the spec's id
    assert [r.steps for r in recs] == [4, 4] and [len(r.contours) for r in recs] == [3, 3]
    assert policy.resets == 2
    default = evaluate(FAKE_ID, RecordingPolicy(), env_kwargs={"steps": 1})
    assert [r.seed for r in default] == task_seeds()  # the reporting seeds by default


def test_an_object_that_says_it_is_an_oracle_is_one():
    class Privileged(RecordingPolicy):
        oracle = True

    assert is_oracle(Privileged()) and is_oracle(Privileged(), "MyOracle")
    assert not is_oracle(RecordingPolicy(), "MyPolicy")
    assert run_episode(ScriptedEnv(steps=1), Privileged(), seed=0).oracle is True
    assert isinstance(run_episode(ScriptedEnv(steps=1), Privileged(), seed=0), EpisodeRecord)
    # a policy named like an oracle is one, whatever the object says
    assert run_episode(ScriptedEnv(steps=1), RecordingPolicy(), seed=0, policy_name="Oracle-pose").oracle is True


def test_default_policy_name():
    assert run_episode(ScriptedEnv(steps=1), RecordingPolicy(), seed=0).policy == "policy"
    assert evaluate(FAKE_ID, RecordingPolicy(), [0], env_kwargs={"steps": 1})[0].policy == "policy"
