"""The rollouts of every id are bit-identical to the recorded golden digests (this machine's numerics)."""

import json

from tests.envs.golden import GOLDEN_PATH, rollout_digest


def test_golden_rollout(env_id):
    golden = json.loads(GOLDEN_PATH.read_text())
    assert rollout_digest(env_id) == golden[env_id], (
        f"{env_id}: the rollout changed. If the change of numerics is deliberate, bump the env version and "
        "regenerate with `python -m tests.envs.golden --write`."
    )
