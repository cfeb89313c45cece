"""Soak and fault tests (issue #17 item 3): the soak's checks catch what they claim, a short soak through the same
code path has no violation, extreme action sequences under every perturbation family stay finite and in space.
"""

from __future__ import annotations

import json
import mmap
import sys

import gymnasium as gym
import numpy as np
import pytest

import shapeservo_gym
from baselines import soak
from baselines.cli import script_main
from shapeservo_gym.perturbations import FAMILIES, PerturbationConfig

ALL = PerturbationConfig.from_levels(**dict.fromkeys(FAMILIES, 3))


# ---------------------------------------------------------------- the RSS slope and reading


def test_slope_of_synthetic_lines():
    x = np.arange(2000)
    assert soak.slope(x, 3.5 * x + 70_000.0) == pytest.approx(3.5, rel=1e-12)
    assert soak.slope(x, np.full(2000, 65_536.0)) == 0.0
    assert soak.slope([0, 1], [10.0, 8.0]) == pytest.approx(-2.0)
    assert soak.slope([5.0, 1.0, 3.0], [50.0, 10.0, 30.0]) == pytest.approx(10.0)  # order does not matter


def test_slope_of_noisy_page_quantised_rss():
    # what RSS looks like: 4 kB pages, a 0.25 kB/reset leak, allocator noise of +-40 kB
    rng = np.random.default_rng(0)
    x = np.arange(2000)
    y = 4.0 * np.floor((60_000 + 0.25 * x + rng.normal(0, 40, x.size)) / 4.0)
    assert soak.slope(x, y) == pytest.approx(0.25, abs=0.02)
    steps = np.array([0, 0, 0, 1, 1, 1, 1, 2, 2, 2], dtype=float) * 4.0  # a sawtooth that returns: no growth
    assert abs(soak.slope(np.arange(10), np.tile(steps[:5], 2))) < 1.0


def test_slope_edge_cases():
    assert np.isnan(soak.slope([], []))
    assert np.isnan(soak.slope([1.0], [2.0]))
    assert np.isnan(soak.slope([0, 1, 2], [1.0, np.nan, 3.0]))  # RSS not readable
    with pytest.raises(ValueError, match="constant"):
        soak.slope([3, 3, 3], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="one length"):
        soak.slope([0, 1, 2], [1.0, 2.0])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc/self/statm is Linux's")
def test_rss_reading_sees_an_allocation():
    before = soak.rss_kb()
    block = np.ones(64 * 1024 * 1024 // 8)  # 64 MiB, every page touched
    after = soak.rss_kb()
    assert before > 1000 and after - before > 48 * 1024
    del block


# ---------------------------------------------------------------- the checks, on synthetic values


def _space_and_obs():
    env = gym.make("ShapeServo/RigidBox-v1")
    obs, _ = env.reset(seed=0)
    env.close()
    return env.observation_space, obs


def test_check_observation_names_each_problem():
    space, obs = _space_and_obs()
    assert soak.check_observation(space, obs) == []

    def broken(key, value):
        return soak.check_observation(space, {**obs, key: value})

    bad = obs["observation"].copy()
    bad[0] = np.nan
    assert broken("observation", bad) == ["observation: 1 non-finite value(s)"]
    bad[0] = np.inf
    assert broken("observation", bad) == ["observation: 1 non-finite value(s)"]
    bad = obs["achieved_goal"].copy()
    bad[2] = 1.5  # the features are in [-1, 1]
    assert "achieved_goal: not in Box" in broken("achieved_goal", bad)[0]
    assert "dtype float64" in broken("desired_goal", obs["desired_goal"].astype(np.float64))[0]
    assert "shape (9,)" in broken("desired_goal", obs["desired_goal"][:9])[0]
    assert soak.check_observation(space, {k: v for k, v in obs.items() if k != "observation"}) == [
        "missing key 'observation'"
    ]
    assert soak.check_observation(space, {**obs, "extra": np.zeros(1)}) == ["extra key 'extra'"]
    assert soak.check_observation(space, [1.0]) == ["observation is a list, not a dict"]


def test_check_step_names_reward_and_failure_problems():
    space, obs = _space_and_obs()
    assert soak.check_step(space, obs, -0.5, False, {"failure": None}) == []
    assert soak.check_step(space, obs, -0.5, True, {"failure": "out_of_view"}) == []
    assert soak.check_step(space, obs, float("nan"), False, {"failure": None}) == ["non-finite reward nan"]
    assert soak.check_step(space, obs, -0.5, False, {"failure": "physics"}) == [
        "failure 'physics' without terminated"
    ]
    assert soak.check_step(space, obs, -0.5, True, {"failure": "exploded"}) == ["unknown failure kind 'exploded'"]


def test_action_sources():
    space = gym.spaces.Box(-1.0, 1.0, (6,), np.float32)
    rng = np.random.default_rng(1)
    random = soak.ActionSource("random", space, rng)
    a = np.array([random() for _ in range(500)])
    assert a.dtype == np.float32 and all(space.contains(x) for x in a) and a.std() > 0.5
    saturated = soak.ActionSource("saturated", space, rng)
    s = np.array([saturated() for _ in range(3000)])
    assert s.dtype == np.float32 and set(np.unique(s)) == {-1.0, 1.0}
    changes = np.flatnonzero(np.any(s[1:] != s[:-1], axis=1)) + 1
    runs = np.diff(np.concatenate([[0], changes, [len(s)]]))
    assert runs[:-1].max() <= soak.MAX_HOLD and runs.mean() > 10  # held 1..MAX_HOLD steps (equal draws merge)
    assert not np.any(soak.ActionSource("zero", space, rng)())
    with pytest.raises(ValueError, match="policy"):
        soak.ActionSource("bang", space, rng)


# ---------------------------------------------------------------- the soak catches injected faults


class Corrupt(gym.Wrapper):
    """Corrupts the env's output once per run (``done`` is shared by the conditions' envs), at step ``at`` of the
    first episode; ``leak``: keeps 256 kB more at every reset.
    """

    def __init__(self, env, fault, at, done):
        super().__init__(env)
        self.fault, self.at, self.t, self.done, self.hoard = fault, at, 0, done, []

    def reset(self, **kwargs):
        self.t = 0
        if self.fault == "leak":
            # 256 kB kept per reset, in a fresh anonymous mapping written through: the pages are new to the
            # process whatever the allocator has free (a heap block could reuse pages already resident)
            block = mmap.mmap(-1, 256 * 1024)
            block.write(b"\x01" * (256 * 1024))
            self.hoard.append(block)
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.t += 1
        if self.t != self.at or self.fault == "leak" or self.done:
            return obs, reward, terminated, truncated, info
        self.done.append(self.t)  # once
        obs = {k: v.copy() for k, v in obs.items()}
        if self.fault == "nan":
            obs["observation"][3] = np.nan
        elif self.fault == "out_of_space":
            obs["achieved_goal"][0] = 1.25
        elif self.fault == "float64":
            obs["desired_goal"] = obs["desired_goal"].astype(np.float64)
        elif self.fault == "missing_key":
            del obs["achieved_goal"]
        elif self.fault == "reward":
            reward = float("inf")
        elif self.fault == "silent_failure":
            info = {**info, "failure": "physics"}
        elif self.fault == "exception":
            raise RuntimeError("injected fault")
        return obs, reward, terminated, truncated, info


def _inject(monkeypatch, fault, at=40):
    real, done = soak.make_env, []
    monkeypatch.setattr(soak, "make_env", lambda env_id, cfg: Corrupt(real(env_id, cfg), fault, at, done))


@pytest.mark.parametrize(
    "fault, words",
    [
        ("nan", "observation: 1 non-finite"),
        ("out_of_space", "achieved_goal: not in Box"),
        ("float64", "dtype float64"),
        ("missing_key", "missing key 'achieved_goal'"),
        ("reward", "non-finite reward"),
        ("silent_failure", "failure 'physics' without terminated"),
    ],
)
def test_the_soak_catches_an_injected_fault(monkeypatch, fault, words):
    _inject(monkeypatch, fault)
    (r,) = soak.run_soak(["RigidBox"], 120, resets=0, seed=0)
    assert r["violations"] == 1 and r["steps"] == 120
    (ex,) = r["examples"]
    assert words in ex["problem"]
    assert ex["condition"] == "nominal" and ex["episode"] == 0 and ex["step"] == 40 and ex["phase"] == "step"
    assert not soak.passed([r])


def test_an_exception_is_recorded_with_its_traceback_and_the_run_goes_on(monkeypatch):
    _inject(monkeypatch, "exception")
    (r,) = soak.run_soak(["RigidBox"], 500, resets=0, seed=0)
    assert r["exceptions"] == 1 and r["violations"] == 1 and not soak.passed([r])
    (ex,) = r["exception_details"]
    assert ex["error"] == "RuntimeError: injected fault" and ex["step"] == 40
    assert "Traceback" in ex["traceback"] and "injected fault" in ex["traceback"]
    assert r["steps"] == 500 and r["ends"]["exception"] == 1  # the episode ended there, the next ones ran


def test_an_env_that_always_raises_is_abandoned_not_looped(monkeypatch):
    def broken(env_id, cfg):
        raise RuntimeError("cannot build")

    monkeypatch.setattr(soak, "make_env", broken)
    with pytest.raises(RuntimeError, match="cannot build"):  # construction is not part of a transition
        soak.run_soak(["RigidBox"], 100, resets=0, seed=0)

    class NoReset(gym.Wrapper):
        def reset(self, **kwargs):
            raise ValueError("no reset")

    real = gym.make
    monkeypatch.setattr(soak, "make_env", lambda env_id, cfg: NoReset(real(env_id)))
    (r,) = soak.run_soak(["RigidBox"], 100, resets=0, seed=0)
    assert r["steps"] == 0 and r["exceptions"] == soak.MAX_CONSECUTIVE_ERRORS
    assert any("abandoned" in ex["problem"] for ex in r["examples"])


def test_the_memory_probe_sees_an_injected_leak(monkeypatch):
    _inject(monkeypatch, "leak")
    freed = [np.full(32 * 1024, 1.0) for _ in range(48)]  # resident heap blocks, freed: what earlier tests leave
    del freed
    rec = soak._Record()
    mem = soak.memory_probe("ShapeServo/RigidBox-v1", 24, np.random.default_rng(0), rec, None, warmup=2)
    assert rec.violations == 0 and len(mem["rss_kb"]) == 24
    assert mem["kb_per_reset"] == pytest.approx(256.0, rel=0.25)
    assert mem["end_kb"] - mem["start_kb"] > 23 * 200
    r = {"violations": 0, "exceptions": 0, "memory": mem}
    assert not soak.passed([r]) and soak.passed([r], max_kb_per_reset=1000.0)


def test_the_cli_exits_nonzero_on_a_fault_and_reports_it(monkeypatch, tmp_path):
    _inject(monkeypatch, "nan")
    argv = ["--objects", "RigidBox", "--steps", "100", "--resets", "0", "--out", str(tmp_path),
            "--report", str(tmp_path / "soak.md"), "--no-progress"]  # fmt: skip
    assert script_main("soak", argv) == 1
    data = json.loads((tmp_path / "soak.json").read_text())
    assert data["passed"] is False and data["results"][0]["violations"] == 1
    text = (tmp_path / "soak.md").read_text()
    assert "**FAIL**" in text and "## Violations" in text and "non-finite" in text


def _fake_result(name="RigidBox", kb_per_reset=0.004, violations=0):
    return {
        "object": name, "env_id": shapeservo_gym.resolve_env_id(name), "seed": 0, "steps": 100, "episodes": 2,
        "violations": violations, "exceptions": 0, "examples": [], "exception_details": [],
        "steps_by_cell": {"nominal/random": 60, "camera/saturated": 40},
        "episodes_by_cell": {"nominal/random": 1, "camera/saturated": 1},
        "ends": {"truncated": 1, "failure:out_of_view": 1}, "failures": {"camera/out_of_view": 1},
        "rss_steps": [0, 50, 100], "rss_steps_kb": [60_000.0, 60_004.0, 60_008.0], "kb_per_1000_steps": 80.0,
        "memory": {"rss_kb": [61_000.0, 61_000.0 + kb_per_reset], "kb_per_reset": kb_per_reset,
                   "start_kb": 61_000.0, "end_kb": 61_000.0 + kb_per_reset, "warmup": 50},
        "pymunk_fast_path": True, "wall_s": {"long_run": 1.0, "memory_probe": 2.0, "total": 3.0},
    }  # fmt: skip


def test_the_report_states_the_figures_and_the_verdict():
    good = soak.markdown([_fake_result()], "python scripts/soak.py", "a machine", "2026-01-01 00:00 UTC", 90.0, 2)
    assert "**PASS**" in good and "| ShapeServo/RigidBox-v1 | 100 | 2 | 0 | 0 | 1 | 0 | 1 | 2 |" in good
    assert "| 0.004 | 80.00 | 3 |" in good and "| camera | 0 / 0 | 40 / 1 | 0 / 0 | 1 |" in good
    assert "No memory probe grew faster than 1 kB per reset." in good and "No violation" in good
    leaky = soak.markdown([_fake_result(kb_per_reset=9.5)], "cmd", "m", "d", 1.0, 1)
    assert "**FAIL**" in leaky and "**Memory check failed**" in leaky and "RigidBox (9.50)" in leaky
    assert not soak.passed([_fake_result(violations=1)])


def test_the_report_is_rendered_again_from_the_json(tmp_path):
    payload = {"command": "python scripts/soak.py", "machine": "m", "date": "d", "wall_s": 3.0, "workers": 1,
               "max_kb_per_reset": 1.0, "passed": True, "results": [_fake_result()]}  # fmt: skip
    payload["results"][0]["kb_per_1000_steps"] = None  # NaN is stored as null
    (tmp_path / "soak.json").write_text(json.dumps(payload))
    argv = ["--from-json", str(tmp_path / "soak.json"), "--out", str(tmp_path), "--report", str(tmp_path / "r.md")]
    assert script_main("soak", argv) == 0
    text = (tmp_path / "r.md").read_text()
    assert "**PASS**" in text and "| 0.004 | n/a | 3 |" in text and (tmp_path / "rss.png").exists()


# ---------------------------------------------------------------- a short soak, the same code path


def test_a_short_soak_has_no_violation(tmp_path):
    argv = ["--objects", "ElasticCable", "RigidBox", "--steps", "1500", "--resets", "3", "--warmup-resets", "2",
            "--seed", "5", "--out", str(tmp_path), "--report", str(tmp_path / "soak.md"), "--no-progress",
            "--max-kb-per-reset", "1e6"]  # fmt: skip  (3 resets are no estimate of the growth)
    assert script_main("soak", argv) == 0
    data = json.loads((tmp_path / "soak.json").read_text())
    assert data["passed"] is True
    for r in data["results"]:
        assert r["steps"] == 1500 and r["violations"] == 0 and r["exceptions"] == 0
        assert sum(r["steps_by_cell"].values()) == 1500 and r["episodes"] >= 4
        assert len(r["memory"]["rss_kb"]) == 3 and r["memory"]["start_kb"] > 0
        assert set(r["failures"]) <= {f"{c}/{k}" for c, _ in soak.CONDITIONS for k in ("out_of_view", "physics")}
    assert (tmp_path / "rss.png").stat().st_size > 1000
    assert "**PASS**" in (tmp_path / "soak.md").read_text()


def test_the_soak_is_reproducible_and_independent_of_the_workers():
    one = soak.run_soak(["PlasticFolder", "RigidBox"], 700, resets=0, seed=3)
    two = soak.run_soak(["PlasticFolder", "RigidBox"], 700, resets=0, seed=3, workers=2)
    alone = soak.run_soak(["RigidBox"], 700, resets=0, seed=3)
    keys = ("steps", "episodes", "steps_by_cell", "episodes_by_cell", "ends", "failures")
    for a, b in zip(one, two):
        assert {k: a[k] for k in keys} == {k: b[k] for k in keys}
    assert {k: alone[0][k] for k in keys} == {k: one[1][k] for k in keys}


def test_every_condition_and_policy_is_visited(monkeypatch):
    # episodes of 20 steps (a shorter TimeLimit), so that 18 episodes -- every (condition, policy) -- are cheap
    monkeypatch.setattr(soak, "make_env", lambda env_id, cfg: gym.make(env_id, perturbations=cfg, max_episode_steps=20))
    rec = soak._Record()
    out = soak.long_run("ShapeServo/RigidBox-v1", 18 * 20, np.random.default_rng(0), rec)
    assert rec.violations == 0 and out["episodes"] >= 18 and out["steps"] == 360
    assert set(rec.steps) == {f"{c}/{p}" for c, _ in soak.CONDITIONS for p in soak.POLICIES}
    assert rec.ends["truncated"] + sum(v for k, v in rec.ends.items() if k.startswith("failure:")) == out["episodes"]
    assert len(out["rss_kb"]) == 1 + 360 // soak.RSS_EVERY_STEPS


# ---------------------------------------------------------------- extreme action sequences, every id


def _checked_episode(env, policy, steps_after_end=15):
    """Run ``policy(t, info)`` for a whole episode and ``steps_after_end`` more steps (no reset); check each."""
    space = env.observation_space
    obs, info = env.reset(seed=11)
    assert soak.check_observation(space, obs) == []
    failures, ended, t = set(), None, 0
    while True:
        action = policy(t, info)
        obs, reward, terminated, truncated, info = env.step(action)
        t += 1
        assert soak.check_step(space, obs, reward, terminated, info) == [], (t, info["failure"])
        for key in ("features", "contour", "gripper_poses", "velocity", "grasp_strain"):
            assert np.isfinite(info[key]).all(), key
        failures.add(info["failure"])
        if ended is None and (terminated or truncated):
            ended = t
        if ended is not None and t >= ended + steps_after_end:
            return failures - {None}, info, ended


def _bang_bang(seed):
    rng = np.random.default_rng(seed)
    return lambda t, info: rng.choice(np.array([-1.0, 1.0], dtype=np.float32), size=6)


def _to_the_corner(t, info):
    sign = 1.0 if (t // 150) % 2 == 0 else -1.0  # up-right at full speed, then down-left, ...
    return np.array([sign, sign, sign, sign, sign, -sign], dtype=np.float32)


def _stretch(t, info):
    """Each gripper straight away from the other at full speed, twisting in opposite senses."""
    p = info["gripper_poses"]
    d = p[1, :2] - p[0, :2]
    u = d / max(np.linalg.norm(d), 1e-9)
    return np.array([-u[0], -u[1], 1.0, u[0], u[1], -1.0], dtype=np.float32)


@pytest.mark.parametrize("perturbations", [None, ALL], ids=["nominal", "all-families-level-3"])
def test_bang_bang_for_a_whole_episode_stays_finite_and_in_space(env_id, perturbations):
    env = gym.make(env_id, perturbations=perturbations)
    failures, info, ended = _checked_episode(env, _bang_bang(0))
    assert failures <= {"out_of_view", "physics"} and ended <= 450
    env.close()


def test_grippers_driven_to_the_workspace_bound_stay_inside_it(env_id):
    env = gym.make(env_id, perturbations=PerturbationConfig.from_levels(actuation=3, camera=3))
    base = env.unwrapped
    m, w, h = base.scene_config.workspace_margin, base.camera_config.width_m, base.camera_config.height_m
    at_bound = 0

    def policy(t, info):
        nonlocal at_bound
        xy = info["gripper_poses"][:, :2]
        assert np.all(xy >= m - 1e-9) and np.all(xy[:, 0] <= w - m + 1e-9) and np.all(xy[:, 1] <= h - m + 1e-9)
        at_bound += bool(np.any(np.minimum(xy - m, [w - m, h - m] - xy) < 0.005))
        return _to_the_corner(t, info)

    failures, info, ended = _checked_episode(env, policy)
    # every id: the grippers stop at the bound, the object swings out of the view, reported as a failure; the
    # steps after the end (no reset) stay finite and in space (_checked_episode)
    assert failures == {"out_of_view"} and info["failure"] == "out_of_view" and ended < 450
    assert at_bound > 0 or ended < 200
    env.close()


def test_stretching_the_object_apart_strains_the_grasp_not_the_numbers(env_id):
    env = gym.make(env_id, perturbations=PerturbationConfig.from_levels(unknown_object=3, time_varying=3))
    strain, slipped = [], []

    def policy(t, info):
        strain.append(info["grasp_strain"].max())
        slipped.append(bool(np.any(info["grasp_slip"])))
        return _stretch(t, info)

    failures, info, _ = _checked_episode(env, policy)
    assert failures <= {"out_of_view", "physics"}
    # the impossible motion is taken up by the grasp (strain, reported as a slip), not by the numbers
    assert max(strain) > 0.1 and any(slipped) and min(strain) >= 0.0
    env.close()


# ---------------------------------------------------------------- the long version


@pytest.mark.slow
def test_soak_ten_thousand_steps_per_id():
    results = soak.run_soak(shapeservo_gym.OBJECT_NAMES, 10_000, resets=0, seed=1, workers=2)
    for r in results:
        assert r["steps"] == 10_000, r["env_id"]
        assert r["violations"] == 0 and r["exceptions"] == 0, (r["env_id"], r["examples"], r["exception_details"])
        assert set(r["steps_by_cell"]) == {f"{c}/{p}" for c, _ in soak.CONDITIONS for p in soak.POLICIES}
