"""Same seed, same numbers: the Python env against a rollout that never leaves Rust
(`inhand._native.rust_rollout`, the environment built by the CLI's `inhand::envs` and stepped
through `VecEnv` directly), and two Python envs against each other."""

from __future__ import annotations

import json

import numpy as np
import pytest

import inhand
from inhand import _native
from conftest import SHORT, UP_CUBE, random_actions


def python_rollout(envs: inhand.InhandVectorEnv, actions: np.ndarray, seed: int) -> dict:
    obs, _ = envs.reset(seed=seed)
    out = {"obs": [obs], "reward": [], "terminated": [], "truncated": [], "final_obs": []}
    for a in actions:
        obs, reward, terminated, truncated, info = envs.step(a)
        final = np.full_like(obs, np.nan)
        for i in np.flatnonzero(info.get("_final_obs", np.zeros(len(obs), bool))):
            final[i] = info["final_obs"][i]
        for key, value in zip(out, (obs, reward, terminated, truncated, final)):
            out[key].append(value)
    return {k: np.stack(v) for k, v in out.items()}


@pytest.mark.parametrize(
    ("task", "space", "config"),
    [("up@cube", "full", SHORT), ("down-table@cube", "reduced", SHORT), ("lift@cube", "full", {})],
)
def test_python_env_matches_a_rust_rollout(backend: str, task: str, space: str, config: dict) -> None:
    n, steps, seed = 3, 14, 11
    actions = random_actions(steps, n, seed=1)
    envs = inhand.make_vec(task, backend=backend, num_envs=n, seed=seed, config=config,
                           observation_space=space, num_threads=2)
    ours = python_rollout(envs, actions, seed)
    rust = _native.rust_rollout(task, backend, n, seed, json.dumps(config), space, 1,
                                actions=actions)
    for key in ("obs", "reward", "terminated", "truncated"):
        np.testing.assert_array_equal(ours[key], rust[key], err_msg=key)
    done = rust["terminated"] | rust["truncated"]
    np.testing.assert_array_equal(ours["final_obs"][done], rust["final_obs"][done])
    if config:
        assert done.any(), "the rollout should cross an autoreset"


def test_same_seed_same_numbers_different_seed_different(backend: str) -> None:
    actions = random_actions(10, 2, seed=3)
    make = lambda: inhand.make_vec("up@cube", backend=backend, num_envs=2, config=SHORT)
    a = python_rollout(make(), actions, seed=5)
    b = python_rollout(make(), actions, seed=5)
    c = python_rollout(make(), actions, seed=6)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert not np.array_equal(a["obs"], c["obs"])


def test_policy_in_python_matches_the_rust_evaluation_loop(backend: str) -> None:
    """Policy.act with episode_start masks acts exactly like `inhand eval`'s loop."""
    n, steps, seed = 2, 12, 4
    policy = inhand.Policy.load(UP_CUBE)
    envs = inhand.make_vec("up@cube", backend=backend, num_envs=n, seed=seed, config=SHORT)
    obs, _ = envs.reset(seed=seed)
    start = np.ones(n, dtype=bool)
    taken, seen = [], [obs]
    space = envs.single_action_space
    for _ in range(steps):
        actions = policy.act(obs, episode_start=start, low=space.low, high=space.high)
        obs, _, terminated, truncated, _ = envs.step(actions)
        start = terminated | truncated
        taken.append(actions)
        seen.append(obs)
    rust = _native.rust_rollout("up@cube", backend, n, seed, json.dumps(SHORT), "full", None,
                                policy=str(UP_CUBE), steps=steps)
    np.testing.assert_array_equal(np.stack(taken), rust["actions"])
    np.testing.assert_array_equal(np.stack(seen), rust["obs"])
