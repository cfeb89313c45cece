"""ShapeServoSB3VecEnv: DummyVecEnv's transitions bit for bit, SB3's VecEnv API, make_vec_env, argument checks.

No timing here: ``baselines.rl.vec_env.ppo_rollout_rate`` is the benchmark.
"""

import csv

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

from baselines.rl.envs import VEC_ENV_KINDS, make_env, make_vec_env
from baselines.rl.vec_env import ShapeServoSB3VecEnv, ppo_rollout_rate

ENV = "ShapeServo/ElasticCable-v1"
EPISODE = 20


def face(n_envs=2, env_kwargs=None, **kwargs):
    kwargs.setdefault("pin", False)  # pytest-xdist runs two of these at once on small machines
    return ShapeServoSB3VecEnv(ENV, n_envs, env_kwargs={"max_episode_steps": EPISODE, **(env_kwargs or {})}, **kwargs)


def dummy(n_envs=2, env_kwargs=None, **kwargs):
    env_kwargs = {"max_episode_steps": EPISODE, **(env_kwargs or {})}
    return DummyVecEnv([make_env(ENV, rank, env_kwargs=env_kwargs, **kwargs) for rank in range(n_envs)])


def assert_same(a, b, where):
    """Same type and value, bit for bit (arrays: dtype, shape, values); dicts key by key."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{where}: keys {sorted(a)} != {sorted(b)}"
        for key in a:
            if where.endswith("['episode']") and key == "t":  # Monitor's wall-clock time
                continue
            assert_same(a[key], b[key], f"{where}[{key!r}]")
        return
    assert type(a) is type(b), f"{where}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, f"{where}: {a.dtype}{a.shape} != {b.dtype}{b.shape}"
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def run(venv, steps, seed=3, scale=1.0, options=None):
    """Every result of a seeded run: reset (obs, reset_infos), then steps (obs, rewards, dones, infos, reset_infos)."""
    rng = np.random.default_rng(0)
    try:
        venv.seed(seed)
        if options is not None:
            venv.set_options(options)
        out = [(venv.reset(), list(venv.reset_infos))]
        for _ in range(steps):
            actions = (rng.uniform(-1, 1, size=(venv.num_envs, 6)) * scale).astype(np.float32)
            out.append((*venv.step(actions), list(venv.reset_infos)))
        out.append([venv.get_attr(name) for name in ("episode_returns", "episode_lengths", "total_steps")])
    finally:
        venv.close()
    return out


def assert_same_runs(expected, got):
    for k, (a, b) in enumerate(zip(expected, got, strict=True)):
        assert len(a) == len(b)
        for j, (x, y) in enumerate(zip(a, b, strict=True)):
            if isinstance(x, list):
                assert len(x) == len(y), f"call {k}, item {j}"
                for i, (u, v) in enumerate(zip(x, y, strict=True)):
                    assert_same(u, v, f"call {k}, item {j}, env {i}")
            else:
                assert_same(dict(x) if isinstance(x, dict) else x, y, f"call {k}, item {j}")


def episode_ends(results):
    """(truncations, terminations) per env over the steps of a run."""
    n_envs = len(results[0][1])
    ends = [[infos[i] for _, _, dones, infos, _ in results[1:-1] if dones[i]] for i in range(n_envs)]
    truncs = [sum(info["TimeLimit.truncated"] for info in env) for env in ends]
    return truncs, [len(env) - t for env, t in zip(ends, truncs)]


@pytest.mark.parametrize(
    "n_envs, env_kwargs, face_kwargs",
    [
        (2, {}, {}),  # time limits (every 20 steps) and full-scale random actions
        (2, {"success_tolerance": 0.12}, {}),  # some successes: terminated, is_success
        (3, {}, {"main_process_env": False, "pin": True}),  # every env in a worker
    ],
    ids=["time-limit", "success", "all-in-workers"],
)
def test_same_transitions_as_dummy_vec_env(n_envs, env_kwargs, face_kwargs):
    expected = run(dummy(n_envs, env_kwargs), 45)
    got = run(face(n_envs, env_kwargs, **face_kwargs), 45)
    assert_same_runs(expected, got)
    for _, rewards, dones, infos, _ in got[1:-1]:
        assert rewards.dtype == np.float32 and dones.dtype == np.bool_
        for info, done in zip(infos, dones):
            assert ("terminal_observation" in info) == ("episode" in info) == done
    truncs, terms = episode_ends(got)
    assert min(t + e for t, e in zip(truncs, terms)) >= 2  # every env crossed episode ends
    if env_kwargs:
        assert min(terms) >= 1  # ... some of them terminations, with is_success
        ends = [info for _, _, _, infos, _ in got[1:-1] for info in infos if "episode" in info]
        assert any(info["is_success"] and info["episode"]["is_success"] for info in ends)
    else:
        assert min(truncs) >= 1


def test_per_env_reset_options_as_dummy_vec_env():
    probe = gym.make(ENV)
    poses = probe.reset(seed=0)[1]["gripper_poses"]
    probe.close()
    options = [{}, {"goal_gripper_poses": poses}]
    assert_same_runs(run(dummy(), 25, options=options), run(face(), 25, options=options))


def test_seeded_reset_reproduces():
    venv = face()
    try:
        rng = np.random.default_rng(1)
        firsts = []
        for seed in (7, 7, 8):
            venv.seed(seed)
            firsts.append((venv.reset(), [dict(info) for info in venv.reset_infos]))
            for _ in range(25):  # crosses an episode end, so the next reset() also cancels nothing pending
                venv.step(rng.uniform(-1, 1, size=(2, 6)).astype(np.float32))
        for key in firsts[0][0]:
            np.testing.assert_array_equal(firsts[0][0][key], firsts[1][0][key])
        for a, b in zip(firsts[0][1], firsts[1][1], strict=True):
            assert_same(a, b, "reset info")
        assert not np.array_equal(firsts[0][0]["desired_goal"], firsts[2][0]["desired_goal"])
        assert venv._seeds == [None, None]  # the seeds are used once, as in SB3's VecEnvs
    finally:
        venv.close()


def test_attributes_methods_and_wrappers():
    venv = face(env_kwargs={"render_mode": "rgb_array"})
    try:
        venv.seed(0)
        venv.reset()
        assert venv.render_mode == "rgb_array"
        assert venv.get_attr("object_name") == ["ElasticCable", "ElasticCable"]
        assert venv.get_attr("success_tolerance", indices=1) == [0.03]
        venv.set_attr("success_tolerance", 0.5, indices=[1])  # the env itself sees it (set_wrapper_attr)
        assert venv.get_attr("success_tolerance") == [0.03, 0.5]
        assert venv.env_method("velocity_to_action", np.zeros(6), indices=[1, 1])[1].dtype == np.float32
        distances = venv.env_method("contour_distance")
        assert len(distances) == 2 and all(isinstance(d, float) and d > 0 for d in distances)
        assert venv.has_attr("object_name") and not venv.has_attr("no_such_attribute")
        for indices in (0, [1]):  # env 0 in this process, env 1 in a worker: both raise AttributeError
            with pytest.raises(AttributeError, match="no_such_attribute"):
                venv.get_attr("no_such_attribute", indices=indices)
        for indices in (0, 1):  # a worker's TypeError comes back as a TypeError too
            with pytest.raises(TypeError, match="argument"):
                venv.env_method("contour_distance", 1, 2, 3, indices=indices)
        venv.step(np.zeros((2, 6), dtype=np.float32))  # the envs still work after the errors
        # Monitor's own attributes and methods are answered by the face's Monitors
        assert venv.get_attr("total_steps") == [1, 1]
        assert venv.env_method("get_episode_lengths") == [[], [1]]  # env 1's loose tolerance: a success
        assert venv.get_attr("info_keywords") == [("is_success",), ("is_success",)]
        assert venv.env_is_wrapped(Monitor) == [True, True]
        assert venv.env_is_wrapped(gym.wrappers.TimeLimit, indices=[1]) == [True]
        assert venv.env_is_wrapped(gym.wrappers.ClipAction) == [False, False]
        frame = venv.render()
        single = venv.get_images()[0]
        assert frame.shape == (2 * single.shape[0], *single.shape[1:]) and frame.dtype == np.uint8  # tiled
        for name in ("reset", "step", "close"):
            with pytest.raises(ValueError, match="method_name"):
                venv.env_method(name)
    finally:
        venv.close()


@pytest.mark.parametrize(
    "call, error, match",
    [
        (lambda v: v.get_attr(3), TypeError, "attr_name"),
        (lambda v: v.set_attr(None, 1), TypeError, "attr_name"),
        (lambda v: v.env_method(b"render"), TypeError, "method_name"),
        (lambda v: v.get_attr("object_name", indices=2), ValueError, "indices"),
        (lambda v: v.get_attr("object_name", indices=[0.0]), TypeError, "indices"),
        (lambda v: v.env_is_wrapped("Monitor"), TypeError, "wrapper_class"),
        (lambda v: v.step(np.zeros((3, 6))), ValueError, "actions"),
        (lambda v: v.step(np.full((2, 6), np.nan)), ValueError, "actions"),
    ],
)
def test_bad_calls_raise_naming_the_argument(call, error, match, shared_face):
    with pytest.raises(error, match=match):
        call(shared_face)


@pytest.fixture(scope="module")
def shared_face():
    venv = face()
    venv.seed(0)
    venv.reset()
    yield venv
    venv.close()


def test_close_twice_and_use_after_close(tmp_path):
    venv = face(monitor_dir=tmp_path)
    venv.reset()
    venv.step_async(np.zeros((2, 6), dtype=np.float32))  # closing with a step pending is fine too
    venv.close()
    venv.close()
    with pytest.raises(RuntimeError, match="closed"):
        venv.reset()


def test_monitor_files_as_make_env(tmp_path):
    for kind in ("dummy", "shapeservo"):
        venv = make_vec_env(
            ENV, 2, env_kwargs={"max_episode_steps": EPISODE}, monitor_dir=tmp_path / kind, vec_env=kind
        )
        run(venv, 45)
    rows = {}
    for kind in ("dummy", "shapeservo"):
        rows[kind] = []
        for rank in (0, 1):
            lines = (tmp_path / kind / f"{rank}.monitor.csv").read_text().splitlines()
            assert '"env_id": "ShapeServo/ElasticCable-v1"' in lines[0]
            rows[kind].append([(r["r"], r["l"], r["is_success"]) for r in csv.DictReader(lines[1:])])
    assert rows["shapeservo"] == rows["dummy"] and all(len(r) == 2 for r in rows["dummy"])


def test_ppo_learns_through_the_face_and_vec_normalize():
    venv = make_vec_env(ENV, 2, env_kwargs={"max_episode_steps": EPISODE}, normalize=True)
    try:
        assert isinstance(venv, VecNormalize) and isinstance(venv.unwrapped, ShapeServoSB3VecEnv)
        venv.seed(0)
        model = PPO(
            "MultiInputPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, policy_kwargs={"net_arch": [16, 16]}
        )
        model.learn(256)
        assert model.num_timesteps == 256
        assert len(model.ep_info_buffer) >= 4  # the Monitors' episodes reached PPO
        assert venv.obs_rms["observation"].count > 256
    finally:
        venv.close()


def test_make_vec_env_picks_the_face_for_several_envs():
    assert "shapeservo" in VEC_ENV_KINDS
    built = {
        (2, "auto"): ShapeServoSB3VecEnv,
        (1, "auto"): DummyVecEnv,
        (1, "shapeservo"): ShapeServoSB3VecEnv,
        (2, "dummy"): DummyVecEnv,
        (2, "subproc"): SubprocVecEnv,
    }
    for (n_envs, kind), cls in built.items():
        venv = make_vec_env("ElasticCable", n_envs, vec_env=kind)
        try:
            assert type(venv) is cls and venv.num_envs == n_envs, (n_envs, kind)
        finally:
            venv.close()


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"n_envs": 0}, ValueError, "n_envs"),
        ({"n_envs": True}, TypeError, "n_envs"),
        ({"n_envs": 2.0}, TypeError, "n_envs"),
        ({"env_id": 3}, TypeError, "env"),
        ({"env_id": "NoSuchObject"}, ValueError, "env"),
        ({"env_kwargs": [("reward_type", "sparse")]}, TypeError, "env_kwargs"),
        ({"env_kwargs": {"max_episode_steps": 0}}, ValueError, "max_episode_steps"),
        ({"env_kwargs": {"max_episode_steps": 2.5}}, TypeError, "max_episode_steps"),
        ({"env_kwargs": {"autoreset_mode": "same-step"}}, TypeError, "autoreset_mode"),
        ({"env_kwargs": {"no_such_kwarg": 1}}, TypeError, "no_such_kwarg"),
        ({"env_kwargs": {"reward_type": "nope"}}, ValueError, "reward_type"),
        ({"monitor_dir": 3}, TypeError, "monitor_dir"),
        ({"append_monitor": 1}, TypeError, "append_monitor"),
        ({"info_keywords": "is_success"}, TypeError, "info_keywords"),
        ({"pin": "yes"}, TypeError, "pin"),
        ({"spin_s": -1.0}, ValueError, "spin_s"),
        ({"context": "thread"}, ValueError, "context"),
    ],
)
def test_bad_arguments_raise_naming_them(kwargs, error, match):
    with pytest.raises(error, match=match):
        ShapeServoSB3VecEnv(**{"env_id": ENV, "n_envs": 2, **kwargs})


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"vec_env": "fork"}, ValueError, "vec_env"),
        ({"vec_env": ["shapeservo", 2]}, TypeError, "vec_env"),
        ({"vec_env": ()}, ValueError, "vec_env"),
        ({"n_steps": 0}, ValueError, "n_steps"),
        ({"repeats": 1.5}, TypeError, "repeats"),
        ({"n_envs": 0}, ValueError, "n_envs"),
        ({"warmup_steps": -1}, ValueError, "warmup_steps"),
        ({"torch_threads": 0}, ValueError, "torch_threads"),
        ({"env_id": "NoSuchObject"}, ValueError, "env"),
    ],
)
def test_benchmark_checks_its_arguments_before_running(kwargs, error, match):
    with pytest.raises(error, match=match):
        ppo_rollout_rate(**kwargs)


def test_replay_vec_env_replays_the_real_transitions_in_a_cycle():
    from baselines.rl.vec_env import ReplayVecEnv

    length = EPISODE + 5  # across an episode's end: a done with its terminal observation
    replay = ReplayVecEnv(dummy(), length, seed=3)
    real = dummy()
    real.seed(3)
    real.action_space.seed(3)
    assert_same(replay.reset(), real.reset(), "reset")
    assert replay.num_envs == 2 and replay.render_mode is None
    recorded = []
    for k in range(length):
        actions = np.stack([real.action_space.sample() for _ in range(2)])
        expected = real.step(actions)
        got = replay.step(np.zeros((2, 6), dtype=np.float32))  # the actions do not matter
        for name, a, b in zip(("obs", "rewards", "dones", "infos"), got, expected, strict=True):
            if name == "infos":
                for i, (ia, ib) in enumerate(zip(a, b, strict=True)):
                    ia, ib = dict(ia), dict(ib)
                    ia.pop("episode", None), ib.pop("episode", None)  # Monitor's wall-clock times
                    assert_same(ia, ib, f"step {k} info {i}")
            else:
                assert_same(a, b, f"step {k} {name}")
        recorded.append(got)
    real.close()
    assert any(d.any() for _, _, d, _ in recorded)
    again = replay.step(np.zeros((2, 6), dtype=np.float32))  # the cycle starts over
    assert again[0]["achieved_goal"].tobytes() == recorded[0][0]["achieved_goal"].tobytes()
    with pytest.raises(AttributeError, match="no env attributes"):
        replay.get_attr("unwrapped")
    with pytest.raises(ValueError, match="length"):
        ReplayVecEnv(dummy(), 0)


def test_replay_kind_measures_the_learner_alone():
    rates = ppo_rollout_rate(ENV, vec_env="replay", n_steps=8, repeats=1, warmup_steps=2)
    assert set(rates) == {"replay"} and rates["replay"] > 0.0


def test_rollout_runs_keep_every_repeat_and_the_rate_is_their_median(monkeypatch):
    import baselines.rl.vec_env as vec_env

    calls = []

    def fake_rate(env_id, kind, n_envs, n_steps, seed, warmup_steps):
        calls.append(kind)
        return float(len(calls))

    monkeypatch.setattr(vec_env, "_rollout_rate", fake_rate)
    runs = vec_env.ppo_rollout_runs(ENV, vec_env=("shapeservo", "subproc"), repeats=3)
    # the kinds take turns, reversed every other repeat: shapeservo, subproc | subproc, shapeservo | ...
    assert calls == ["shapeservo", "subproc", "subproc", "shapeservo", "shapeservo", "subproc"]
    assert runs == {"shapeservo": [1.0, 4.0, 5.0], "subproc": [2.0, 3.0, 6.0]}
    calls.clear()
    assert vec_env.ppo_rollout_rate(ENV, vec_env=("shapeservo", "subproc"), repeats=3) == {"shapeservo": 4.0,
                                                                                           "subproc": 3.0}


def test_ppo_step_anatomy_times_env0_beside_ppo_and_in_a_loop():
    from baselines.rl.vec_env import ppo_step_anatomy

    r = ppo_step_anatomy("RigidBox", n_steps=6, repeats=1, warmup_steps=2)
    assert set(r) == {"env0_in_ppo_us", "env0_in_loop_us", "loop_us_per_env_step"}
    assert all(np.isfinite(v) and v > 0 for v in r.values())
    with pytest.raises(ValueError, match="warmup_steps"):
        ppo_step_anatomy("RigidBox", warmup_steps=0)
