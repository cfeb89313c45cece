"""Per-object exploration options: ``from_env`` applies them under explicit options, never to the laws."""

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

import shapeservo_gym
from baselines.controllers import CONTROLLERS, FTSMC, RLS
from baselines.controllers import object_defaults as od
from baselines.controllers.jacobian_priors import prior_jacobian
from baselines.controllers.oracles import OracleFTSMC

TABLE = {"LinearSponge": {"exploration_pause": 6, "exploration_steps": 5}}


@pytest.fixture
def table(monkeypatch):
    monkeypatch.setattr(od, "OBJECT_DEFAULTS", od._frozen(TABLE))


@pytest.fixture(scope="module")
def sponge():
    env = gym.make("ShapeServo/LinearSponge-v1")
    yield env
    env.close()


def test_the_table_holds_only_exploration_options_of_known_objects():
    assert set(od.OBJECT_DEFAULTS) <= set(shapeservo_gym.OBJECT_NAMES)
    for opts in od.OBJECT_DEFAULTS.values():
        assert opts and set(opts) <= od.EXPLORATION_OPTIONS


def test_a_law_option_in_the_table_is_refused():
    with pytest.raises(ValueError, match=r"OBJECT_DEFAULTS\['NHBeam'\] sets \['damping'\]"):
        od._frozen({"NHBeam": {"damping": 0.1, "exploration_steps": 2}})


def test_the_table_is_read_only():
    with pytest.raises(TypeError):
        od.OBJECT_DEFAULTS["NHBeam"] = {}  # type: ignore[index]
    with pytest.raises(TypeError):
        od.OBJECT_DEFAULTS["LinearSponge"]["exploration_pause"] = 0  # type: ignore[index]
    od.object_defaults("LinearSponge").clear()  # a copy
    assert od.OBJECT_DEFAULTS["LinearSponge"]


@pytest.mark.usefixtures("table")
@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_from_env_applies_the_objects_entry_under_explicit_options(sponge, name):
    cls = CONTROLLERS[name]
    policy = cls.from_env(sponge)
    assert (policy.exploration_pause, policy.exploration_steps) == (6, 5)
    assert policy.exploration_length == 6 * (4 * 5 + 3 * 6)  # the schedule the options give
    policy = cls.from_env(sponge, exploration_steps=2)  # an explicit option wins
    assert (policy.exploration_pause, policy.exploration_steps) == (6, 2)
    generic = cls.from_env(sponge, object_defaults=False)
    assert (generic.exploration_pause, generic.exploration_steps) == (0, 3)


@pytest.mark.usefixtures("table")
def test_other_objects_and_bare_envs_get_the_generic_defaults():
    cable = gym.make("ShapeServo/ElasticCable-v1")
    try:
        policy = RLS.from_env(cable)  # no entry for this object in the patched table
        assert (policy.exploration_steps, policy.exploration_fit) == (3, "global")
    finally:
        cable.close()
    bare = SimpleNamespace(unwrapped=SimpleNamespace(control_dt=1 / 30, velocity_limits=np.full(6, 0.05)))
    assert FTSMC.from_env(bare).exploration_pause == 0  # no object_name
    assert od.object_defaults(None) == {} and od.object_defaults("NHBeam") == {}


@pytest.mark.usefixtures("table")
def test_the_oracle_takes_the_entry_and_still_does_not_explore(sponge):
    oracle = OracleFTSMC.from_env(sponge)
    assert oracle.exploration_pause == 6 and oracle.exploration_length == 0  # J(0) is the oracle's


@pytest.mark.parametrize("value", [1, "yes", None])
def test_object_defaults_must_be_a_bool(sponge, value):
    with pytest.raises(TypeError, match="^object_defaults must be a bool"):
        FTSMC.from_env(sponge, object_defaults=value)


def test_the_committed_entries_reach_the_policies_and_change_the_exploration():
    assert od.OBJECT_DEFAULTS  # the table is not empty
    for obj, opts in od.OBJECT_DEFAULTS.items():
        env = gym.make(shapeservo_gym.resolve_env_id(obj))
        strokes = {key: value for key, value in opts.items() if key != "jacobian_prior"}
        try:
            for cls in CONTROLLERS.values():
                policy, generic = cls.from_env(env), cls.from_env(env, object_defaults=False)
                assert {key: getattr(policy, key) for key in strokes} == strokes, (cls.__name__, obj)
                assert generic.initial_jacobian is None and generic.exploration_length > 0
                if opts.get("jacobian_prior"):  # J(0) is the object's prior: no exploration
                    assert np.array_equal(policy.initial_jacobian, prior_jacobian(obj, "moments"))
                    assert policy.exploration_length == 0
                    explored = cls.from_env(env, jacobian_prior=False)  # the paper's exploration, with the entry's fit
                    assert explored.initial_jacobian is None and explored.exploration_length > 0
                    assert {key: getattr(explored, key) for key in strokes} == strokes
                else:
                    assert policy.initial_jacobian is None
                    assert policy.exploration_fit != generic.exploration_fit or not np.array_equal(
                        policy._exploration_schedule(), generic._exploration_schedule()
                    )  # the entry changes the strokes or their fit
        finally:
            env.close()


def test_the_chosen_objects_start_from_the_prior_and_the_others_explore():
    """The entries chosen on the tuning tasks (docs/design_notes.md): four objects start from their prior, the
    wallet and the box explore; the sponge keeps its rests for ``jacobian_prior=False`` (6 x (4 x 3 + 3 x 6))."""
    with_prior = {obj for obj, opts in od.OBJECT_DEFAULTS.items() if opts.get("jacobian_prior")}
    assert with_prior == {"ElasticCable", "LinearSponge", "PlasticFolder", "NHBeam"}
    assert not od.object_defaults("ArticulatedWallet").get("jacobian_prior")
    env = gym.make("ShapeServo/LinearSponge-v1")
    try:
        assert FTSMC.from_env(env).exploration_length == 0
        assert FTSMC.from_env(env, jacobian_prior=False).exploration_length == 180
    finally:
        env.close()


PRIOR_TABLE = {"LinearSponge": {"jacobian_prior": True}}


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_an_entry_with_the_prior_starts_from_it_unless_told_otherwise(monkeypatch, sponge, name):
    monkeypatch.setattr(od, "OBJECT_DEFAULTS", od._frozen(PRIOR_TABLE))
    cls, prior = CONTROLLERS[name], prior_jacobian("LinearSponge", "moments")
    policy = cls.from_env(sponge)
    assert np.array_equal(policy.initial_jacobian, prior) and policy.exploration_length == 0
    for explored in (cls.from_env(sponge, jacobian_prior=False), cls.from_env(sponge, object_defaults=False)):
        assert explored.initial_jacobian is None and explored.exploration_length > 0
    own = np.full((10, 6), 0.5)
    assert np.array_equal(cls.from_env(sponge, initial_jacobian=own).initial_jacobian, own)  # an explicit J(0) wins
    oracle = OracleFTSMC.from_env(sponge)  # the oracle never takes the prior: J(0) is the simulator's
    assert oracle.exploration_length == 0 and not np.array_equal(oracle.initial_jacobian, prior)


def test_the_prior_needs_the_feature_parameters_it_was_measured_with():
    cable = gym.make("ShapeServo/ElasticCable-v1", features="points", feature_params={"n_points": 20})
    try:
        policy = RLS.from_env(cable)  # the cable's entry asks for the prior; there is none for 20 points
        assert policy.initial_jacobian is None and policy.exploration_length > 0
        with pytest.raises(ValueError, match=r"'points' and feature parameters \{'n_points': 20\}"):
            RLS.from_env(cable, jacobian_prior=True)
    finally:
        cable.close()
    fourier = gym.make("ShapeServo/ElasticCable-v1", features="fourier")  # a set the priors were not checked on
    try:
        assert RLS.from_env(fourier).exploration_length > 0
    finally:
        fourier.close()
    reflection = gym.make("ShapeServo/ElasticCable-v1", features="moments_reflection")
    try:
        prior = prior_jacobian("ElasticCable", "moments_reflection")
        assert np.array_equal(RLS.from_env(reflection).initial_jacobian, prior)
    finally:
        reflection.close()


@pytest.mark.usefixtures("table")
def test_tune_generic_builds_the_controllers_without_the_table():
    from baselines.cli.tune import _job

    env_kwargs = {"goal_difficulty": "default"}
    (tuned,) = _job(("ShapeServo/LinearSponge-v1", ("FTSMC",), 2000, {}, env_kwargs, False, 0, False))
    (generic,) = _job(("ShapeServo/LinearSponge-v1", ("FTSMC",), 2000, {}, env_kwargs, False, 0, True))
    (explicit,) = _job(
        ("ShapeServo/LinearSponge-v1", ("FTSMC",), 2000, {"object_defaults": False}, env_kwargs, False, 0, False)
    )
    for key, value in generic.items():
        assert value == explicit[key] or (value != value and explicit[key] != explicit[key]), key  # NaN: both
    assert tuned["IAE"] != generic["IAE"]  # the sponge's entry changed the episode
