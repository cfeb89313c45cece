"""ShapeServoVectorEnv: the same episodes and batches as Gymnasium's vector envs, and its error handling."""

import multiprocessing
import os
import signal

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import shapeservo_gym
from shapeservo_gym.envs.shape_servo_env import ShapeServoEnv
from shapeservo_gym.vector import ShapeServoVectorEnv
from shapeservo_gym.vector.shared_info import InfoLayout, buffer_size, carve

ENV = "ShapeServo/ElasticCable-v1"
HAS_FORK = "fork" in multiprocessing.get_all_start_methods()


def assert_same(a, b, where="batch"):
    """Equal batches: same keys in the same order, same types, dtypes, shapes and values (bit for bit)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), f"{where}: keys {list(a)} != {list(b)}"
        for key in a:
            assert_same(a[key], b[key], f"{where}[{key!r}]")
        return
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{k}]")
        return
    assert type(a) is type(b), f"{where}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, f"{where}: {a.dtype}{a.shape} != {b.dtype}{b.shape}"
        if a.dtype == object:
            assert a.tolist() == b.tolist(), where
        else:
            np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b, where


def rollout(vec, steps, seed=3, scale=1.0):
    """Every batch of a seeded rollout (reset, then random actions; autoresets included)."""
    out = [vec.reset(seed=seed)]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        out.append(vec.step((rng.uniform(-1, 1, size=(vec.num_envs, 6)) * scale).astype(np.float32)))
    vec.close()
    return out


@pytest.mark.parametrize(
    "num_envs, kwargs",
    [(2, {}), (3, {"main_process_env": False}), (2, {"pin": False, "spin_s": 0.0})],
    ids=["default", "all-in-workers-3", "unpinned-blocking"],
)
def test_same_episodes_and_batches_as_sync_vector_env(num_envs, kwargs):
    # 15-step episodes over 40 steps: two autoresets per env; the full-scale random actions also end some
    # episodes early (a failure puts a string into info["failure"], an object value of the layout)
    expected = rollout(gym.make_vec(ENV, num_envs, vectorization_mode="sync", max_episode_steps=15), 40)
    got = rollout(ShapeServoVectorEnv(num_envs, max_episode_steps=15, **kwargs), 40)
    for k, (a, b) in enumerate(zip(expected, got, strict=True)):
        assert_same(a, b, f"call {k}")
    dones = np.array([np.logical_or(s[2], s[3]) for s in expected[1:]])
    assert dones.sum(axis=0).min() >= 2  # the autoresets really happened in every env


def test_explicit_reset_after_an_episode_end_clears_the_pending_autoreset():
    # Both envs truncate at step 4 (an autoreset is then pending); an explicit reset() must cancel it, so
    # the next step is a real step from the new episode, as in Gymnasium's SyncVectorEnv (not a reset).
    def run(vec):
        try:
            out = [vec.reset(seed=3)]
            action = np.full((2, 6), 0.2, dtype=np.float32)
            for _ in range(4):
                out.append(vec.step(action))
            assert out[-1][3].all() and not out[-2][3].any()  # just ended: both truncated at step 4
            out.append(vec.reset(seed=11))
            out.append(vec.step(-action))
        finally:
            vec.close()
        return out

    expected = run(gym.make_vec(ENV, 2, vectorization_mode="sync", max_episode_steps=4))
    got = run(ShapeServoVectorEnv(2, max_episode_steps=4))
    for k, (a, b) in enumerate(zip(expected, got, strict=True)):
        assert_same(a, b, f"call {k}")
    assert np.all(got[-1][1] != 0.0)  # a step's reward, not the 0 of an autoreset


def test_info_masks_and_values_are_fresh_arrays_per_key_and_call():
    # The reset infos have the template's layout and are batched from the shared slots (InfoLayout.batch);
    # the step infos (no goal_* keys) are merged like Gymnasium's. Either way a caller may edit a batch in
    # place: one key's mask ("_key") or values must not be another key's, nor those of another call.
    vec = ShapeServoVectorEnv(2)
    try:
        batches = [vec.reset(seed=4)[1]]
        batches.append(vec.step(np.zeros((2, 6)))[-1])
        kept = [{key: value.copy() for key, value in batch.items()} for batch in batches]
        for batch in batches:
            masks = [key for key in batch if key.startswith("_")]
            assert len(masks) == len(batch) // 2
            assert all(batch[key].dtype == np.bool_ and batch[key].all() for key in masks)
            batch["_features"][0] = False  # edit one mask and one value in place ...
            batch["features"][1] = 7.0
            assert all(batch[key].all() for key in masks if key != "_features")  # ... no other key's mask
        batches.append(vec.reset(seed=5)[1])  # ... nor those of the next calls
        batches.append(vec.step(np.full((2, 6), 0.5))[-1])
        for batch in batches[2:]:
            assert all(batch[key].all() for key in batch if key.startswith("_"))
            assert not np.any(batch["features"] == 7.0)
        for batch, before in zip(batches[:2], kept, strict=True):  # later calls overwrite no earlier batch
            for key in before:
                if key not in ("_features", "features"):
                    assert_same(batch[key], before[key], key)
            assert batch["_features"].tolist() == [False, True]
        assert not np.array_equal(batches[2]["goal_features"], batches[0]["goal_features"])  # really new values
        arrays = [v for batch in batches for v in batch.values() if isinstance(v, np.ndarray)]
        for i, x in enumerate(arrays):  # no two arrays of one call, or of two calls, share memory
            assert not any(np.shares_memory(x, y) for y in arrays[i + 1 :])
    finally:
        vec.close()  # also on a failure: the vector env pins this process to one core


def test_make_vec_builds_it_with_the_registered_kwargs():
    vec = gym.make_vec("ShapeServo/RigidBox-v1", num_envs=2, reward_type="sparse", max_episode_steps=7)
    assert isinstance(vec, ShapeServoVectorEnv)
    assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert vec.get_attr("object_name") == ("RigidBox", "RigidBox")
    assert vec.get_attr("reward_type") == ("sparse", "sparse")
    assert vec.observation_space == gym.vector.utils.batch_space(vec.single_observation_space, 2)
    vec.reset(seed=0)
    truncated = [vec.step(np.zeros((2, 6)))[3] for _ in range(7)]
    assert not any(t.any() for t in truncated[:-1]) and truncated[-1].all()  # max_episode_steps reached
    vec.close()
    assert vec.closed


def test_unknown_or_bad_arguments_raise_before_any_process_starts():
    before = multiprocessing.active_children()
    with pytest.raises(TypeError, match="rewrd_type"):
        ShapeServoVectorEnv(2, rewrd_type="dense")
    with pytest.raises(ValueError, match="unknown environment"):
        ShapeServoVectorEnv(2, object_name="Cable")
    with pytest.raises(TypeError, match="^env must be a str"):
        ShapeServoVectorEnv(2, object_name=None)
    for bad, error in [
        ({"num_envs": 0}, ValueError),
        ({"num_envs": 1.5}, TypeError),
        ({"num_envs": True}, TypeError),
        ({"max_episode_steps": 0}, ValueError),
        ({"max_episode_steps": "450"}, TypeError),
        ({"spin_s": -1.0}, ValueError),
        ({"spin_s": float("nan")}, ValueError),
        ({"spin_s": False}, TypeError),
        ({"context": "thread"}, ValueError),
        ({"context": 1}, TypeError),
        ({"pin": "yes"}, TypeError),
        ({"pin": 1}, TypeError),
        ({"main_process_env": 0}, TypeError),
    ]:
        with pytest.raises(error, match=f"^{next(iter(bad))} must"):
            ShapeServoVectorEnv(**{"num_envs": 2, **bad})
    with pytest.raises(ValueError, match="next step only"):
        ShapeServoVectorEnv(2, autoreset_mode=AutoresetMode.SAME_STEP)
    assert multiprocessing.active_children() == before
    ShapeServoVectorEnv(1, autoreset_mode=AutoresetMode.NEXT_STEP).close()  # the one mode it has is accepted


def test_bad_actions_raise_and_lose_nothing():
    vec, ref = ShapeServoVectorEnv(2), SyncVectorEnv([lambda: gym.make(ENV)] * 2)
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros((2, 6)))
    assert_same(vec.reset(seed=9), ref.reset(seed=9))
    nan = np.zeros((2, 6))
    nan[1, 4] = np.nan
    for bad, match in [
        (np.zeros((2, 5)), r"shape \(2, 6\)"),
        (np.zeros(6), r"shape \(2, 6\)"),
        (nan, r"finite.*\[1\]"),
    ]:
        with pytest.raises(ValueError, match=match):
            vec.step(bad)
    for bad in ([["a"] * 6] * 2, np.zeros((2, 6), np.complex64), np.zeros((2, 6), bool)):
        with pytest.raises(TypeError, match="actions must be real numbers"):
            vec.step(bad)
    action = np.full((2, 6), 0.3)
    assert_same(vec.step(action), ref.step(action))  # the rejected actions reached no env
    vec.close()
    ref.close()


def test_step_async_wait_call_set_attr_render():
    vec = ShapeServoVectorEnv(2, render_mode="rgb_array")
    vec.reset(seed=1)
    vec.step_async(np.zeros((2, 6)))
    with pytest.raises(RuntimeError, match="pending"):
        vec.reset()
    obs, *_ = vec.step_wait(timeout=30)
    with pytest.raises(RuntimeError, match="without a pending"):
        vec.step_wait()
    frames = vec.render()
    assert len(frames) == 2 and all(f.shape == (480, 640, 3) and f.dtype == np.uint8 for f in frames)
    assert vec.call("control_dt") == (1 / 30, 1 / 30)
    jac = vec.call("deformation_jacobian", delta=0.5)
    assert len(jac) == 2 and all(j.shape == (10, 6) and np.all(np.isfinite(j)) for j in jac)
    vec.set_attr("success_tolerance", [0.5, 1e-9])
    assert vec.get_attr("success_tolerance") == (0.5, 1e-9)
    _, _, _, _, info = vec.step(np.zeros((2, 6)))
    assert info["is_success"].tolist() == [True, False]  # the new tolerances are used by each env
    with pytest.raises(ValueError, match="one value or 2"):
        vec.set_attr("success_tolerance", [0.1])
    with pytest.raises(ValueError, match="call step"):
        vec.call("step", np.zeros(6))
    vec.close()
    with pytest.raises(RuntimeError, match="closed"):
        vec.reset()


@pytest.mark.parametrize("main_process_env", [True, False])
def test_errors_in_an_env_are_raised_and_the_envs_stay_in_step(main_process_env):
    vec = ShapeServoVectorEnv(2, main_process_env=main_process_env)
    vec.reset(seed=2)
    # raised in every env: the caller's env 0 raises it as such, a worker's as a RuntimeError naming it
    error = ValueError if main_process_env else RuntimeError
    with pytest.raises(error, match="delta must be"):
        vec.call("deformation_jacobian", delta=5.0)
    vec.step(np.zeros((2, 6)))  # every reply was collected: the protocol is still in step
    vec.close()


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs SIGKILL")
def test_a_dead_worker_is_reported():
    vec = ShapeServoVectorEnv(2)
    vec.reset(seed=0)
    os.kill(vec._workers[0].pid, signal.SIGKILL)
    vec._workers[0].join()
    with pytest.raises(RuntimeError, match="worker 0 exited"):
        vec.step(np.zeros((2, 6)))
    with pytest.raises(RuntimeError, match="lost a worker"):
        vec.step(np.zeros((2, 6)))
    vec.close()


@pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="no CPU affinity on this platform")
def test_pinning_is_undone_at_close():
    before = os.sched_getaffinity(0)
    vec = ShapeServoVectorEnv(2)
    cores = sorted(before)
    assert os.sched_getaffinity(0) == {cores[0]}
    assert os.sched_getaffinity(vec._workers[0].pid) == {cores[1 % len(cores)]}
    vec.close()
    assert os.sched_getaffinity(0) == before
    ShapeServoVectorEnv(1).close()  # one env, no worker: nothing to pin
    single = ShapeServoVectorEnv(1)
    assert os.sched_getaffinity(0) == before
    single.close()
    unpinned = ShapeServoVectorEnv(2, pin=False)
    assert os.sched_getaffinity(0) == before and os.sched_getaffinity(unpinned._workers[0].pid) == before
    unpinned.close()


def _info_with_extra_key(self, poses, error, success):
    info = _ORIGINAL_INFO(self, poses, error, success)
    if int(info["shape_error"] * 1e5) % 3 == 0:  # about one step in three, differing between envs
        info["note"] = {"large_error": True}  # another key set and a nested dict: sent whole
    return info


_ORIGINAL_INFO = ShapeServoEnv._info


@pytest.mark.skipif(not HAS_FORK, reason="the patched env reaches the workers by fork")
def test_infos_that_do_not_fit_the_layout_are_merged_like_gymnasium(monkeypatch):
    monkeypatch.setattr(ShapeServoEnv, "_info", _info_with_extra_key)
    expected = rollout(gym.make_vec(ENV, 2, vectorization_mode="sync", max_episode_steps=15), 20, scale=0.3)
    got = rollout(ShapeServoVectorEnv(2, max_episode_steps=15, context="fork"), 20, scale=0.3)
    notes = [step[-1].get("_note", np.zeros(2, bool)) for step in expected]
    assert any(n.all() for n in notes) and any(n.any() and not n.all() for n in notes)  # both cases occur
    for k, (a, b) in enumerate(zip(expected, got, strict=True)):
        assert_same(a, b, f"call {k}")


def test_spawn_context_gives_the_same_episodes():
    expected = rollout(gym.make_vec(ENV, 2, vectorization_mode="sync"), 5)
    got = rollout(ShapeServoVectorEnv(2, context="spawn"), 5)
    for a, b in zip(expected, got, strict=True):
        assert_same(a, b)


# ---------------------------------------------------------------------------------------------- the layout
def _gymnasium_batch(infos):
    env = SyncVectorEnv([lambda: gym.make(ENV)])  # any VectorEnv: only its _add_info is used
    env.num_envs = len(infos)
    out = {}
    for i, info in enumerate(infos):
        out = env._add_info(out, info, i)
    env.close()
    return out


def test_info_layout_batches_exactly_like_add_info():
    template = {
        "f": 1.5,
        "i": 3,
        "b": True,
        "n32": np.float32(2.0),
        "arr": np.arange(6.0).reshape(2, 3),
        "mask": np.array([True, False]),
        "npbool": np.bool_(True),
        "none": None,
        "text": "x",
    }
    infos = [template, {**template, "f": -2.0, "arr": np.ones((2, 3)), "none": "out_of_view", "npbool": np.False_}]
    layout = InfoLayout(template, 2)
    assert [k for k, *_ in layout.slots] == ["f", "i", "b", "n32", "arr", "mask"]
    assert layout.objects == ["npbool", "none", "text"]
    buffer = bytearray(buffer_size(layout.specs()))
    views = carve(buffer, layout.specs())
    objects = []
    for i, info in enumerate(infos):
        assert layout.fits(info)
        objects.append(layout.write(views, i, info))
    assert_same(layout.batch(views, objects), _gymnasium_batch(infos))
    assert_same(layout.read(views, 1, objects[1]), infos[1])
    for misfit in (
        {**template, "f": 1},
        {**template, "arr": np.ones(6)},
        {**template, "arr": np.ones((2, 3), int)},
        {k: template[k] for k in reversed(template)},
        {**template, "extra": 0},
        {**template, "none": {}},
    ):
        assert not layout.fits(misfit)


def test_carve_lays_arrays_out_without_overlap():
    specs = [("a", (3,), np.bool_), ("b", (2, 2), np.float64), ("c", (5,), np.float32)]
    buffer = bytearray(buffer_size(specs))
    views = carve(buffer, specs)
    for name, view in views.items():
        view[...] = {"a": True, "b": 7.0, "c": -1.0}[name]
    assert views["a"].all() and (views["b"] == 7.0).all() and (views["c"] == -1.0).all()
    with pytest.raises(ValueError, match="smaller than the layout"):
        carve(bytearray(8), specs)


def test_every_registered_id_has_the_vector_entry_point():
    for env_id in shapeservo_gym.ENV_IDS:
        assert gym.spec(env_id).vector_entry_point == "shapeservo_gym.vector:ShapeServoVectorEnv"


def test_step_infos_use_the_shared_layout_and_reset_infos_are_sent_whole():
    """The layout is learned from a step info: every plain step's info fits it (no pickling of the info)."""
    vec = ShapeServoVectorEnv(2, pin=False)
    single = gym.make(ENV)
    _, reset_info = single.reset(seed=0)
    *_, step_info = single.step(np.zeros(6, np.float32))
    layout = vec._slots.layout
    assert layout.fits(step_info) and not layout.fits(reset_info)
    assert "goal_contour" not in {key for key, _, _ in layout.specs()}
    vec.close()
    single.close()
