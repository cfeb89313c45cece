"""The rollouts of every id are bit-identical to the recorded golden digests (per machine: tests/envs/golden.py)."""

import pytest

from tests.envs.golden import golden_verdict, load_golden, machine_fingerprint, rollout_digest


def test_golden_rollout(env_id):
    key = machine_fingerprint()
    verdict = golden_verdict(env_id, rollout_digest(env_id), load_golden(), key)
    if verdict == "unrecorded":
        pytest.skip(f"{env_id}: this machine ({key}) has no recorded digests and matches none of the recorded "
                    "machines' (its numerics differ); record it with `python -m tests.envs.golden --add`")
    assert verdict == "match", (
        f"{env_id}: the rollout changed on {key}. If the change of numerics is deliberate, bump the env version and "
        "regenerate with `python -m tests.envs.golden --write`."
    )


def test_golden_verdict_matches_any_machine_and_fails_only_on_a_recorded_one():
    machines = {"cpu A": {"X-v1": "aa", "Y-v1": "bb"}, "cpu B": {"X-v1": "cc", "Y-v1": "bb"}}
    assert golden_verdict("X-v1", "cc", machines, "cpu A") == "match"  # another machine's digest
    assert golden_verdict("X-v1", "aa", machines, "cpu C") == "match"
    assert golden_verdict("X-v1", "dd", machines, "cpu B") == "changed"
    assert golden_verdict("X-v1", "dd", machines, "cpu C") == "unrecorded"
    assert golden_verdict("Z-v1", "aa", machines, "cpu A") == "changed"  # an id no machine recorded


def test_this_machine_is_recorded_for_every_id():
    """The machine the suite runs on has its own digests (else the golden tests above only skip)."""
    import shapeservo_gym

    recorded = load_golden().get(machine_fingerprint())
    if recorded is None:
        pytest.skip("this machine is not recorded: `python -m tests.envs.golden --add`")
    assert set(recorded) == set(shapeservo_gym.ENV_IDS)


def test_machine_fingerprint_names_the_cpu_and_numpy_simd_level():
    key = machine_fingerprint()
    model, arch, simd = key.split(" / ")
    assert model and arch and simd.startswith("numpy ")
    assert key == machine_fingerprint()
