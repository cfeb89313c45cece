"""The rollouts of every id are bit-identical to the recorded golden digests (per machine: tests/envs/golden.py)."""

import pytest

from tests.envs.golden import load_golden, machine_fingerprint, rollout_digest


def test_golden_rollout(env_id):
    machines = load_golden()
    digest = rollout_digest(env_id)
    if any(recorded.get(env_id) == digest for recorded in machines.values()):
        return
    key = machine_fingerprint()
    if key not in machines:
        pytest.skip(f"{env_id}: this machine ({key}) has no recorded digests and matches none of the recorded "
                    "machines' (its numerics differ); record it with `python -m tests.envs.golden --add`")
    pytest.fail(
        f"{env_id}: the rollout changed on {key}. If the change of numerics is deliberate, bump the env version and "
        "regenerate with `python -m tests.envs.golden --write`."
    )


def test_machine_fingerprint_names_the_cpu_and_numpy_simd_level():
    key = machine_fingerprint()
    model, arch, simd = key.split(" / ")
    assert model and arch and simd.startswith("numpy ")
    assert key == machine_fingerprint()
