"""The peer benchmark's machinery (baselines.peer), with this suite's own env standing in for the peer.

No network and no side environment: the worker runs under this interpreter with the RigidBox id as the
"peer", so the protocol, the pairing and the ratios are checked without gym-pusht.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

import baselines.peer as peer
from baselines.peer import PeerProcess, PeerSpec, peer_comparison, peer_markdown


@pytest.fixture
def self_peer(monkeypatch):
    spec = PeerSpec("shapeservo-gym", "shapeservo_gym", "ShapeServo/RigidBox-v1", {"contour_source": "geometric"})
    monkeypatch.setitem(peer.PEERS, "self", spec)
    return Path(sys.executable)


def test_worker_protocol(self_peer):
    with PeerProcess("self", python=self_peer, max_episode_steps=20) as proc:
        versions = proc.versions()
        assert versions["gymnasium"] and versions["pymunk"].startswith("7")
        assert proc.rate(30, include_resets=False) > 0  # crosses an episode end (20 steps)
        assert proc.rate(30, include_resets=True) > 0
        assert proc.reset_ms(2) > 0
        with pytest.raises(TypeError, match="^include_resets"):
            proc.rate(10, include_resets=1)
        with pytest.raises(ValueError, match="^steps"):
            proc.rate(0, include_resets=False)
    proc.close()  # twice is safe
    with pytest.raises(RuntimeError, match="exited"):
        proc.rate(10, include_resets=False)


def test_comparison_pairs_every_figure(self_peer):
    result = peer_comparison(["ShapeServo/RigidBox-v1"], "self", rounds=2, steps=20, resets=1, python=self_peer)
    assert result["peer"]["env_id"] == "ShapeServo/RigidBox-v1"
    row = result["ids"]["ShapeServo/RigidBox-v1"]
    for key in ("excl", "incl"):
        assert len(row[key]["ratios"]) == 2 and all(r > 0 for r in row[key]["ratios"])
        assert row[key]["ours"] > 0 and row[key]["peer"] > 0
    assert row["reset"]["ours_ms"] > 0 and row["reset"]["in_steps"] > 0
    text = peer_markdown(result)
    assert "ShapeServo/RigidBox-v1" in text and f"**{row['excl']['ratio']:.2f}x**" in text


def test_unknown_peer_is_named():
    with pytest.raises(ValueError, match="^peer must be one of.*pusht"):
        PeerProcess("pushT")
