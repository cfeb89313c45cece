"""The Pymunk boundary: the public fallback gives the same episodes, is really used, and fast snapshots are exact.

Replay on the default (fast) path for every preset is in ``test_scene.py``; here only what the switch adds.
"""

import gymnasium as gym
import numpy as np
import pymunk
import pymunk.batch
import pytest

import shapeservo_gym  # noqa: F401  (registers the env ids)
from shapeservo_gym.presets import make_preset
from shapeservo_gym.sim import Scene, pymunk_fast

ENV_ID = "ShapeServo/ElasticCable-v1"
LIMITS = np.array([0.06, 0.06, 0.2, 0.06, 0.06, 0.2])


@pytest.fixture
def restore_switch():
    previous = pymunk_fast.use_fallback(False)  # the fast path, whatever SHAPESERVO_PYMUNK_FALLBACK says
    yield
    pymunk_fast.use_fallback(previous)


def episode(seed=7):
    """One whole seeded episode with random actions: (observations, rewards, exact_replay at the end)."""
    env = gym.make(ENV_ID)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    observations, rewards = [obs], []
    while True:
        obs, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    exact = env.unwrapped.scene.exact_replay
    env.close()
    return observations, rewards, exact


def test_fallback_episode_is_bit_identical_and_uses_only_the_public_api(restore_switch, monkeypatch):
    assert pymunk_fast.fast_path_enabled()
    fast_obs, fast_rewards, fast_exact = episode()
    assert fast_exact and len(fast_obs) > 100  # a whole episode (truncated by the time limit)

    def private(*args, **kwargs):
        raise AssertionError("the fast path was used")

    for name in ("step", "read_bodies", "write_bodies", "read_impulses", "write_impulses"):
        monkeypatch.setattr(pymunk_fast._FastSpaceIO, name, private)
    monkeypatch.setattr(pymunk_fast, "_cp_space_step", private)
    monkeypatch.setattr(pymunk.batch, "get_space_bodies", private)
    monkeypatch.setattr(pymunk.batch, "set_space_bodies", private)
    public_steps = []
    public_step = pymunk.Space.step

    def counting_step(space, dt):
        public_steps.append(dt)
        public_step(space, dt)

    monkeypatch.setattr(pymunk.Space, "step", counting_step)
    pymunk_fast.use_fallback(True)
    assert not pymunk_fast.fast_path_enabled() and pymunk_fast.solver_cache_layout() is None
    slow_obs, slow_rewards, slow_exact = episode()
    assert not slow_exact
    substeps = gym.make(ENV_ID).unwrapped.scene_config.substeps
    assert len(public_steps) >= (len(slow_obs) - 1) * substeps  # every substep went through Space.step

    # Bit-equal, not just close: stepping and body reads are the same Chipmunk calls on the same doubles.
    # The one inexact part, the reset's goal-sampling copies of the stepped start (no warm-start impulses
    # on the fallback), differs by ~1e-8 m here, far below a pixel of the camera image the goal features
    # come from, and the kinematic grippers' goal poses do not depend on it.
    assert len(slow_obs) == len(fast_obs)
    for fast, slow in zip(fast_obs, slow_obs):
        for key in fast:
            np.testing.assert_array_equal(slow[key], fast[key], err_msg=key)
    np.testing.assert_array_equal(slow_rewards, fast_rewards)


def test_public_and_fast_body_io_agree_bit_for_bit(restore_switch):
    scene = Scene(make_preset("NHBeam"))
    for v in np.random.default_rng(0).uniform(-1, 1, (20, 6)) * LIMITS:
        scene.step(v)
    bodies = [*scene.object.bodies, *scene.grippers]
    fast, layout = pymunk_fast.bind(scene.space, bodies), pymunk_fast.solver_cache_layout()
    pymunk_fast.use_fallback(True)
    public = pymunk_fast.bind(scene.space, bodies)
    assert fast.fast and fast.exact and not public.fast and not public.exact
    assert public.n_impulses == 0 and public.read_impulses().shape == (0,)
    records = fast.read_bodies()
    np.testing.assert_array_equal(public.read_bodies(), records)
    changed = records + np.random.default_rng(1).normal(0.0, 1e-3, records.shape)
    public.write_bodies(changed)
    np.testing.assert_array_equal(fast.read_bodies(), changed)
    fast.write_bodies(records)
    np.testing.assert_array_equal(public.read_bodies(), records)
    # the fast path's impulses are the solver's own: a write shows in Pymunk's public getter
    impulses = fast.read_impulses()
    assert impulses.shape == (fast.n_impulses,) and impulses.any()
    fast.write_impulses(impulses * 2.0)
    np.testing.assert_array_equal(fast.read_impulses(), impulses * 2.0)
    k = 0
    for c in scene.space.constraints:  # the impulses are in constraint order, sizes from the layout
        if type(c) in layout:
            size = layout[type(c)][1]
            expected = np.hypot(*impulses[k : k + 2]) if size == 2 else abs(impulses[k])
            assert c.impulse == pytest.approx(2.0 * expected, rel=1e-15, abs=0.0)
            k += size
    assert k == fast.n_impulses


def test_the_switch_binds_once_and_fast_snapshots_stay_exact(restore_switch, monkeypatch):
    velocities = np.random.default_rng(4).uniform(-1, 1, (80, 6)) * LIMITS
    fast = Scene(make_preset("ElasticCable"))
    pymunk_fast.use_fallback(True)  # later scenes only: this one keeps its fast path
    public = Scene(make_preset("ElasticCable"))
    assert fast.exact_replay and not public.exact_replay
    for v in velocities[:40]:
        fast.step(v)
        public.step(v)
    snapshot = fast.get_state()
    assert snapshot["impulses"].any() and public.get_state()["impulses"].shape == (0,)
    for v in velocities[40:]:
        fast.step(v)
    final = fast.get_state()
    fast.set_state(snapshot)
    for v in velocities[40:]:
        fast.step(v)
    for key, value in final.items():
        np.testing.assert_array_equal(fast.get_state()[key], value, err_msg=key)
    with pytest.raises(ValueError, match="impulses"):
        public.set_state(snapshot)  # a fast snapshot carries impulses a fallback scene cannot restore
    # the environment variable selects the fallback (read at import; use_fallback(None) re-reads it)
    monkeypatch.setenv(pymunk_fast.ENV_VAR, "1")
    pymunk_fast.use_fallback(None)
    assert not pymunk_fast.fast_path_enabled()
    monkeypatch.setenv(pymunk_fast.ENV_VAR, "0")
    pymunk_fast.use_fallback(None)
    assert pymunk_fast.fast_path_enabled()


@pytest.mark.parametrize("bad", [1, 0, "yes", 1.0])
def test_use_fallback_takes_a_bool_or_none(restore_switch, bad):
    with pytest.raises(TypeError, match="^flag must be a bool"):
        pymunk_fast.use_fallback(bad)
    assert pymunk_fast.fast_path_enabled()  # a rejected flag changes nothing
    assert pymunk_fast.use_fallback(np.bool_(True)) is False and not pymunk_fast.fast_path_enabled()


def test_scenes_make_no_new_pymunk_buffers_once_warm(restore_switch, monkeypatch):
    """Pymunk 7.4 never frees a ``pymunk.batch.Buffer``: once a thread has its buffers, no scene, copy, step or
    snapshot write may make a new one (found by the soak run: 14 kB per reset of the cable with two per scene).
    """
    import threading

    env = gym.make(ENV_ID)
    env.reset(seed=3)  # warm: this thread's read buffer and the write buffer of the cable's record length
    made = []
    original = pymunk.batch.Buffer
    monkeypatch.setattr(pymunk.batch, "Buffer", lambda: made.append(1) or original())
    env.reset(seed=4)  # the start, the goal sampler's scene copies
    for _ in range(5):
        env.step(np.zeros(6, np.float32))
    env.unwrapped.deformation_jacobian(method="quasi_static")  # 12 more copies
    env.reset(seed=5)
    env.close()
    assert made == []
    states = []
    worker = threading.Thread(target=lambda: states.append(pymunk_fast._thread_buffers()))
    worker.start()
    worker.join()
    assert len(made) == 1  # a new thread makes its own read buffer, this one keeps its own
    mine = pymunk_fast._thread_buffers()
    assert states[0][0] is not mine[0] and pymunk_fast._thread_buffers() is mine
