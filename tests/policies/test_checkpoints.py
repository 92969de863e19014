"""Native checkpoints: round trip and clear errors for unreadable or mismatched files."""

from __future__ import annotations

import json

import pytest
import torch

from fpg_gym.policies import load_policy


def test_round_trip(tmp_path, policy_factory):
    policy = policy_factory(dtype=torch.float32)
    policy.save(tmp_path / "ck")
    loaded = load_policy(tmp_path / "ck")
    x, t = torch.randn(2, 8, 2), torch.tensor([3, 50])
    cond = policy.encode({"obs": torch.randn(2, 2, 3)})
    assert torch.equal(policy.predict_eps(x, t, cond), loaded.predict_eps(x, t, cond))
    assert loaded.scheduler_config == policy.scheduler_config


def test_bad_checkpoints(tmp_path, policy_factory):
    with pytest.raises(ValueError, match="does not exist"):
        load_policy(tmp_path / "nope")
    with pytest.raises(ValueError, match="unknown builtin"):
        load_policy("builtin:does-not-exist")
    path = tmp_path / "ck"
    policy_factory(dtype=torch.float32).save(path)
    meta = json.loads((path / "config.json").read_text())

    (path / "config.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_policy(path)
    (path / "config.json").write_text(json.dumps({**meta, "format": "something-else"}))
    with pytest.raises(ValueError, match="expected format"):
        load_policy(path)
    (path / "config.json").write_text(json.dumps({**meta, "version": 99}))
    with pytest.raises(ValueError, match="version"):
        load_policy(path)
    (path / "config.json").write_text(json.dumps({**meta, "kind": "transformer"}))
    with pytest.raises(ValueError, match="unknown policy kind"):
        load_policy(path)
    (path / "config.json").write_text(json.dumps({**meta, "policy": {**meta["policy"], "horizon_": 3}}))
    with pytest.raises(ValueError, match="unknown keys"):
        load_policy(path)
    (path / "config.json").write_text(json.dumps({**meta, "policy": {**meta["policy"], "obs_dim": 5}}))
    with pytest.raises(ValueError, match="shape"):
        load_policy(path)
    (path / "config.json").write_text(json.dumps(meta))
    (path / "model.safetensors").write_bytes(b"\x00" * 16)
    with pytest.raises(ValueError, match="safetensors"):
        load_policy(path)
