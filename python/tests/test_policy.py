"""Checkpoint policies from Python: policies/up-cube (MLP, observation normalizer) against a
numpy re-computation from its files, sampled actions, recurrent state per instance, and its
success over a few episodes against random actions; the vision student policies/up-cube-vision
on the voxel clouds of a `points` environment against the same student in a Rust loop."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

import inhand
from inhand import _native
from conftest import UP_CUBE, UP_CUBE_VISION


def read_safetensors(path) -> dict[str, np.ndarray]:
    """A minimal safetensors reader (f32 tensors only): header length, JSON header, data."""
    raw = path.read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + n])
    data = raw[8 + n :]
    out = {}
    for name, t in header.items():
        if name == "__metadata__":
            continue
        assert t["dtype"] == "F32"
        a, b = t["data_offsets"]
        out[name] = np.frombuffer(data[a:b], dtype="<f4").reshape(t["shape"])
    return out


def numpy_actor_mean(obs: np.ndarray, normalize: bool = True) -> np.ndarray:
    """up-cube's actor mean computed from its files with numpy (ELU MLP, linear head)."""
    meta = json.loads((UP_CUBE / "config.json").read_text())
    w = read_safetensors(UP_CUBE / "model.safetensors")
    x = obs.astype(np.float64)
    if normalize:
        norm = meta["obs_norm"]
        mean, var = np.asarray(norm["mean"]), np.asarray(norm["var"])
        x = np.clip((x - mean) / np.sqrt(np.maximum(var, 0.0) + 1e-8), -norm["clip"], norm["clip"])
    for i in range(len(meta["net"]["hidden"])):
        x = x @ w[f"actor.mlp.{i}.weight"] + w[f"actor.mlp.{i}.bias"]
        x = np.where(x > 0, x, np.expm1(np.minimum(x, 0)))
    return x @ w["actor.mu.weight"] + w["actor.mu.bias"]


def test_up_cube_loads_and_acts_with_its_normalizer(backend: str) -> None:
    policy = inhand.Policy.load(UP_CUBE)
    assert (policy.obs_dim, policy.action_dim) == (154, 20)
    assert policy.observation_space == "full" and not policy.recurrent
    assert policy.normalizes_observations and policy.task == "up@cube"
    assert json.loads(policy.task_config_json)["kind"] == "up"
    envs = inhand.make_vec(policy.task, backend=backend, num_envs=4, seed=0)
    obs, _ = envs.reset(seed=0)
    start = np.ones(4, dtype=bool)
    for _ in range(5):
        actions = policy.act(obs, episode_start=start)
        assert actions.shape == (4, 20) and actions.dtype == np.float32
        assert np.isfinite(actions).all() and (np.abs(actions) <= 1).all()
        expected = np.clip(numpy_actor_mean(obs), -1, 1)
        np.testing.assert_allclose(actions, expected, atol=2e-4)
        # The normalizer matters: without it the actions are far off.
        assert np.abs(np.clip(numpy_actor_mean(obs, normalize=False), -1, 1) - actions).max() > 0.05
        obs, _, terminated, truncated, _ = envs.step(actions)
        start = terminated | truncated
    # A run directory's `latest` pointer resolves too (checkpoint dir given directly here).
    assert policy.path.name == "up-cube"


def test_sampled_actions_are_seeded_and_spread_around_the_mean() -> None:
    obs = np.zeros((64, 154), dtype=np.float32)
    a = inhand.Policy.load(UP_CUBE, seed=1)
    b = inhand.Policy.load(UP_CUBE, seed=1)
    c = inhand.Policy.load(UP_CUBE, seed=2)
    mean = a.act(obs)
    sa, sb, sc = (p.act(obs, deterministic=False) for p in (a, b, c))
    np.testing.assert_array_equal(sa, sb)
    assert not np.array_equal(sa, sc) and not np.array_equal(sa, mean)
    assert (np.abs(sa) <= 1).all()
    # σ = exp(log_std) of the checkpoint: the spread of samples around the mean matches it.
    log_std = read_safetensors(UP_CUBE / "model.safetensors")["actor.log_std"][0]
    inside = np.abs(mean) < 0.5
    spread = np.std((sa - mean)[:, inside.all(axis=0)], axis=0)
    np.testing.assert_allclose(spread, np.exp(log_std)[inside.all(axis=0)], rtol=0.35)


def test_recurrent_state_is_per_instance_and_reset_by_the_mask(tmp_path) -> None:
    path = _native.write_untrained_checkpoint(str(tmp_path), network="gru", num_envs=2)
    policy = inhand.Policy.load(path)
    assert policy.recurrent and policy.prev_action_input and policy.task == "pendulum"
    rng = np.random.default_rng(0)
    seq = rng.normal(size=(6, 3, policy.obs_dim)).astype(np.float32)
    first = policy.act(seq[0])
    for t in range(1, 6):
        out = policy.act(seq[t])
    # Row 1 alone, acted on by a fresh policy, follows the same trajectory: rows are separate.
    alone = inhand.Policy.load(path)
    for t in range(6):
        row = alone.act(seq[t, 1:2])
    np.testing.assert_allclose(row, out[1:2], atol=1e-6)
    # Memory matters: the same observation after a history gives another action...
    fresh = inhand.Policy.load(path).act(seq[5])
    assert not np.allclose(fresh, out, atol=1e-6)
    # ...and an episode start resets that row only (hidden state and previous action).
    policy.reset_state()
    np.testing.assert_allclose(policy.act(seq[0]), first, atol=1e-7)
    for t in range(1, 5):
        policy.act(seq[t])
    mask = np.array([True, False, False])
    reset = policy.act(seq[5], episode_start=mask)
    np.testing.assert_allclose(reset[0], fresh[0], atol=1e-6)
    np.testing.assert_allclose(reset[1:], out[1:], atol=1e-6)


def test_recurrent_policy_matches_the_rust_loop_across_episode_ends(tmp_path) -> None:
    path = _native.write_untrained_checkpoint(str(tmp_path), network="gru", num_envs=2)
    policy = inhand.Policy.load(path)
    envs = inhand.make_vec("pendulum", num_envs=2, seed=3)
    steps = envs.max_episode_steps + 5
    obs, _ = envs.reset(seed=3)
    start = np.ones(2, dtype=bool)
    low, high = envs.single_action_space.low, envs.single_action_space.high
    taken = []
    for _ in range(steps):
        # Mapped from [-1, 1] to the pendulum's torque bounds as `inhand eval` maps them.
        env_a = policy.act(obs, episode_start=start, low=low, high=high)
        assert (env_a >= low).all() and (env_a <= high).all()
        obs, _, terminated, truncated, _ = envs.step(env_a)
        start = terminated | truncated
        taken.append(env_a)
    rust = _native.rust_rollout("pendulum", "rapier", 2, 3, "{}", None, None,
                                policy=str(path), steps=steps)
    assert (rust["truncated"] | rust["terminated"]).any()
    np.testing.assert_array_equal(np.stack(taken), rust["actions"])


def success_count(backend: str, policy: inhand.Policy | None, n: int = 16) -> int:
    """Successes in the first episode of `n` instances on the checkpoint's evaluation goals
    (θ̄ = 0.4, no curriculum, no goal resampling: what `inhand eval` runs)."""
    config = json.loads(inhand.Policy.load(UP_CUBE).task_config_json)
    config["goal_curriculum"] = None
    config["goals"]["resample_on_success"] = False
    config["goals"]["exclude_start_within_threshold"] = True
    config["termination"]["success_threshold_rad"] = 0.4
    config["reorient_reward"]["bonus_threshold_rad"] = 0.4
    envs = inhand.make_vec("up@cube", backend=backend, num_envs=n, seed=0, config=config)
    obs, _ = envs.reset(seed=0)
    rng = np.random.default_rng(0)
    start, finished, successes = np.ones(n, bool), np.zeros(n, bool), 0
    while not finished.all():
        if policy is None:
            actions = rng.uniform(-1, 1, size=(n, 20)).astype(np.float32)
        else:
            actions = policy.act(obs, episode_start=start)
        obs, _, terminated, truncated, info = envs.step(actions)
        start = terminated | truncated
        first = start & ~finished
        if first.any():
            successes += int(info["final_info"]["episode"]["success"][first].sum())
        finished |= start
    return successes


def test_up_cube_beats_random_actions(backend: str) -> None:
    """16 episodes at θ̄ = 0.4 (the policy reaches 0.79 at θ̄ = 0.4 on 3 × 50; random actions 0.02)."""
    policy = success_count(backend, inhand.Policy.load(UP_CUBE))
    random = success_count(backend, None)
    assert policy >= 3 and policy > random + 1, (policy, random)


def test_vision_student_acts_on_voxel_clouds_as_in_the_rust_loop(backend: str) -> None:
    policy = inhand.Policy.load(UP_CUBE_VISION)
    assert policy.vision and policy.recurrent and policy.observation_space == "points"
    # Its own cameras, points and 6 mm voxels (configs/vision-lite.toml); 4-step episodes, so
    # 6 steps cross an autoreset.
    config = {
        "termination.max_episode_steps": 4,
        "points.width_px": 160,
        "points.height_px": 120,
        "points.cloud.voxel_m": 0.006,
        "points.cloud.scene_points": 4000,
        "points.cloud.goal_points": 2000,
    }
    envs = inhand.make_vec(
        "up@cube", backend=backend, num_envs=2, seed=1, observation_space="points", config=config
    )
    assert envs.single_observation_space.shape == (policy.obs_dim,)
    obs, _ = envs.reset(seed=1)
    start, taken, ends, steps = np.ones(2, dtype=bool), [], 0, 6
    # Mapped to the env's bounds as `inhand eval` maps them (for [-1, 1] this only rounds).
    low, high = envs.single_action_space.low, envs.single_action_space.high
    for _ in range(steps):
        actions = policy.act(
            obs, episode_start=start, clouds=envs.voxel_clouds(), low=low, high=high
        )
        assert actions.shape == (2, 20) and np.all(np.abs(actions) <= 1.0)
        obs, _, terminated, truncated, _ = envs.step(actions)
        start = terminated | truncated
        ends += int(start.sum())
        taken.append(actions)
    assert ends >= 2, "both episodes ended within the 6 steps"
    rust = _native.rust_rollout("up@cube", backend, 2, 1, json.dumps(config), "points", None,
                                policy=str(UP_CUBE_VISION), steps=steps)
    np.testing.assert_array_equal(np.stack(taken), rust["actions"])

    clouds = envs.voxel_clouds()
    with pytest.raises(ValueError, match="needs `clouds`"):
        policy.act(obs)
    with pytest.raises(ValueError, match="trained on 0.006 m voxels"):
        policy.act(obs, clouds=[dict(c, voxel_m=0.003) for c in clouds])
    with pytest.raises(ValueError, match="clouds has 1 entries"):
        policy.act(obs, clouds=clouds[:1])
    bad = dict(clouds[0], features=np.full_like(clouds[0]["features"], np.nan))
    with pytest.raises(ValueError, match="non-finite"):
        policy.act(obs, clouds=[bad, clouds[1]])
    dense = inhand.Policy.load(UP_CUBE)
    assert not dense.vision
    with pytest.raises(ValueError, match="for vision students"):
        dense.act(np.zeros((2, dense.obs_dim), np.float32), clouds=clouds)
